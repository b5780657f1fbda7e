"""What ``plan-kg serve`` buys, measured in one run against issue 25's goals.

    python benchmarks/serve.py [--requests 50] [--clients 10] [--max-steps 20] [--out bench-out/serve]
    python benchmarks/serve.py --quick        # a short run that shows the script works, not the figures

1. Start-up. With a server running (``--workers 1``, one plan done to warm it), ``plan-kg plan "Watch TV"``
   (the client path) is timed from start to exit, against the planning time of that same request (the plan's
   ``timings.total``, what the planner measured in the worker); goal: at most 1.2x. Then ``plan-kg plan
   "Watch TV" --no-server`` against its own planning time, the figure a server is meant to beat (2.08x in
   issue 25), and the client's import of the command line alone.
2. Throughput. ``--requests`` plans from ``--clients`` concurrent clients (household tasks in turn), against a
   server with ``--workers 1`` and then ``2`` (its queue holds every client, so none is refused): errors, lost
   requests, wall time, requests a second, p50 and p95 latency, and the RSS of the server and its workers
   at start and end; the ratio of the two throughputs (goal: 2 workers at least 1.7x 1, on 2 cores).
3. Refusals. A full queue (``--queue 1``, the worker busy, one waiting): how long the 503 takes; a 1 MB body:
   its 413 and how long that takes.
4. The page. Headless Chromium (Debian's, with Playwright): the first contentful paint of ``/`` (goal: under
   1 s on loopback), and the time to draw a subgraph of 100 edges.

Every server binds 127.0.0.1 on a free port and is stopped by its PID. The load average (``os.getloadavg``)
is recorded around each part: on a machine shared with other work, the ratios say as much about the load as
about plan-kg. Writes ``serve.json`` into --out and prints it. Not part of the test suite.
"""

import argparse
import http.client
import json
import os
import re
import shutil
import signal
import statistics
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TASKS = ["Watch TV", "Wash dishes", "Brush teeth", "Make coffee", "Read book", "Go to sleep", "Take a shower",
         "Clean the floor", "Listen to music", "Turn on light"]
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync"]


def load() -> list[float]:
    return [round(x, 2) for x in os.getloadavg()]


class Server:
    """``plan-kg serve --port 0 ARGS`` in a child process, ready once it prints its address."""

    def __init__(self, *args, log: Path):
        with open(log, "w") as stderr:  # the child keeps its own copy
            self.process = subprocess.Popen([sys.executable, "-m", "plan_kg", "serve", "--port", "0",
                                             *map(str, args)], stdout=subprocess.PIPE, stderr=stderr, text=True)
        started = time.perf_counter()
        for line in self.process.stdout:
            found = re.search(r"plan-kg serve: http://127\.0\.0\.1:(\d+)", line)
            if found:
                self.port = int(found.group(1))
                self.url = f"http://127.0.0.1:{self.port}"
                self.start_seconds = round(time.perf_counter() - started, 1)
                threading.Thread(target=self.process.stdout.read, daemon=True).start()
                return
        raise SystemExit(f"plan-kg serve did not start: {log.read_text()[-3000:]}")

    def request(self, method: str, path: str, body=None, timeout=1800):
        data = json.dumps(body).encode() if isinstance(body, dict) else body
        connection = http.client.HTTPConnection("127.0.0.1", self.port, timeout=timeout)
        try:
            connection.request(method, path, body=data, headers={"Content-Type": "application/json"} if data else {})
            response = connection.getresponse()
            return response.status, dict(response.headers), response.read()
        finally:
            connection.close()

    def rss(self) -> dict:
        """Megabytes resident in the server process and in its worker processes together."""
        workers = []
        for task in Path(f"/proc/{self.process.pid}/task").iterdir():
            workers += [int(child) for child in (task / "children").read_text().split()]
        return {"server_mb": round(resident(self.process.pid) / 2**20),
                "workers_mb": round(sum(resident(pid) for pid in workers) / 2**20)}

    def stop(self) -> None:
        self.process.send_signal(signal.SIGTERM)
        try:
            self.process.wait(60)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()


def resident(pid: int) -> int:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    except FileNotFoundError:
        pass
    return 0  # gone (a resource tracker, say)


def plan_body(task: str, max_steps: int | None) -> dict:
    return {"task": task, "settings": {"max_steps": max_steps} if max_steps else {}}


def startup(server: Server, max_steps: int | None) -> dict:
    """``plan-kg plan "Watch TV"`` through the server, then in its own process."""
    steps = ["--max-steps", str(max_steps)] if max_steps else []
    status, _, _ = server.request("POST", "/v1/plan", plan_body("Watch TV", max_steps))  # the server's first plan
    assert status == 200  # warms what a first plan warms (the pool's embeddings, the model's first call)
    result: dict = {"load_before": load()}
    started = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "plan_kg", "plan", "Watch TV", "--server", server.url, "--json",
                           *steps], capture_output=True, text=True)
    wall = time.perf_counter() - started
    assert done.returncode == 0, done.stderr
    planning = json.loads(done.stdout)["timings"]["total"]  # the planner's own time for this very request
    started = time.perf_counter()
    imported = subprocess.run([sys.executable, "-c", "import plan_kg.cli; plan_kg.cli.make_app()"], check=True)
    assert imported.returncode == 0
    result["client"] = {"wall_seconds": round(wall, 2), "plan_seconds": round(planning, 2),
                        "ratio": round(wall / planning, 2),
                        "import_seconds": round(time.perf_counter() - started, 2)}
    started = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "plan_kg", "plan", "Watch TV", "--no-server", "--json", *steps],
                          capture_output=True, text=True)
    wall = time.perf_counter() - started
    assert done.returncode == 0, done.stderr
    planning = json.loads(done.stdout)["timings"]["total"]
    result["no_server"] = {"wall_seconds": round(wall, 2), "plan_seconds": round(planning, 2),
                           "ratio": round(wall / planning, 2)}
    result["load_after"] = load()
    print(json.dumps({"startup": result}), flush=True)
    return result


def throughput(workers: int, requests: int, clients: int, max_steps: int | None, out: Path) -> dict:
    server = Server("--workers", workers, "--queue", clients, log=out / f"server-{workers}.log")
    try:
        # One plan first, so that every worker has warmed its caches before the clock starts.
        with ThreadPoolExecutor(workers) as warm:
            list(warm.map(lambda task: server.request("POST", "/v1/plan", plan_body(task, max_steps)),
                          TASKS[:workers]))
        rss_start, load_before = server.rss(), load()
        latencies: list[float] = []
        statuses: list[int] = []

        def one(i: int) -> None:
            started = time.perf_counter()
            status, _, body = server.request("POST", "/v1/plan", plan_body(TASKS[i % len(TASKS)], max_steps))
            latencies.append(time.perf_counter() - started)
            statuses.append(status if status != 200 or json.loads(body)["steps"] is not None else -1)

        started = time.perf_counter()
        with ThreadPoolExecutor(clients) as pool:
            list(pool.map(one, range(requests)))
        wall = time.perf_counter() - started
        latencies.sort()
        result = {
            "workers": workers, "requests": requests, "clients": clients, "start_seconds": server.start_seconds,
            "answered": len(statuses), "ok": statuses.count(200), "errors": len(statuses) - statuses.count(200),
            "lost": requests - len(statuses), "wall_seconds": round(wall, 1),
            "per_second": round(requests / wall, 3),
            "p50_seconds": round(statistics.median(latencies), 2),
            "p95_seconds": round(latencies[min(len(latencies) - 1, round(0.95 * (len(latencies) - 1)))], 2),
            "rss_start": rss_start, "rss_end": server.rss(),
            "load_before": load_before, "load_after": load(),
        }
    finally:
        server.stop()
    print(json.dumps({"throughput": result}), flush=True)
    return result


def refusals(out: Path, max_steps: int | None) -> dict:
    server = Server("--workers", 1, "--queue", 1, log=out / "server-refusals.log")
    try:
        busy = threading.Thread(target=server.request, args=("POST", "/v1/plan", plan_body("Make coffee", 8)))
        busy.start()
        waiting = None
        for _ in range(600):  # the first plan running, then one waiting
            health = json.loads(server.request("GET", "/v1/health")[2])["pool"]
            if health["busy"] == 1 and waiting is None:
                waiting = threading.Thread(target=server.request, args=("POST", "/v1/plan", plan_body("Read book", 1)))
                waiting.start()
            if health["queued"] == 1:
                break
            time.sleep(0.05)
        started = time.perf_counter()
        status, headers, _ = server.request("POST", "/v1/plan", plan_body("Watch TV", max_steps))
        full = {"status": status, "retry_after": headers.get("retry-after"),
                "seconds": round(time.perf_counter() - started, 3)}
        big = b'{"task": "' + b"x" * (1024 * 1024) + b'"}'
        started = time.perf_counter()
        status, _, _ = server.request("POST", "/v1/plan", big)
        large = {"status": status, "seconds": round(time.perf_counter() - started, 3)}
        busy.join()
        if waiting is not None:
            waiting.join()
    finally:
        server.stop()
    result = {"full_queue": full, "one_megabyte": large}
    print(json.dumps({"refusals": result}), flush=True)
    return result


def page(server: Server) -> dict:
    chromium = shutil.which("chromium")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        return {"skipped": "Playwright is not installed"}
    if chromium is None:
        return {"skipped": "Debian's chromium is not installed"}
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=chromium, args=CHROMIUM_ARGS)
        try:
            paints = []
            for _ in range(3):  # a fresh page each time; the first one also pays the browser's own start
                tab = browser.new_page()
                tab.goto(server.url + "/")
                tab.locator("#status", has_text="Ready").wait_for(timeout=30_000)
                paints.append(tab.evaluate(
                    "performance.getEntriesByName('first-contentful-paint')[0].startTime"))
                tab.close()
            tab = browser.new_page(viewport={"width": 1400, "height": 1000})
            tab.goto(server.url + "/")
            drawn = [tab.evaluate("""() => {
                const edges = Array.from({length: 100}, (_, i) => ({head: 'c' + (i % 25), relation: 'UsedFor',
                    tail: 't' + i, weight: 1, hop: 1 + i % 3, adapted: i < 20 ? 0.8 : null}));
                const links = edges.map((_, i) => ({hints: i < 20 ? ['find tv'] : [], sentences: []}));
                return window.planKg.drawGraph({edges, seeds: ['c0', 'c1'], links, hints: ['find tv'], room: null});
            }""") for _ in range(3)]
        finally:
            browser.close()
    result = {"first_paint_ms": [round(p) for p in paints], "draw_100_edges_ms": [round(d) for d in drawn]}
    print(json.dumps({"page": result}), flush=True)
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--requests", type=int, default=50)
    parser.add_argument("--clients", type=int, default=10)
    parser.add_argument("--max-steps", type=int, default=None, help="Steps a plan at most (default: the planner's 20)")
    parser.add_argument("--out", type=Path, default=ROOT / "bench-out" / "serve")
    parser.add_argument("--quick", action="store_true", help="6 requests from 3 clients, 2 steps a plan")
    options = parser.parse_args()
    if options.quick:
        options.requests, options.clients, options.max_steps = 6, 3, 2
    options.out.mkdir(parents=True, exist_ok=True)
    report: dict = {"options": {k: str(v) for k, v in vars(options).items()}, "cpus": os.cpu_count(),
                    "load_start": load()}
    server = Server("--workers", 1, log=options.out / "server-startup.log")
    try:
        report["startup"] = startup(server, options.max_steps)
        report["page"] = page(server)
    finally:
        server.stop()
    report["throughput"] = [throughput(workers, options.requests, options.clients, options.max_steps, options.out)
                            for workers in (1, 2)]
    one, two = report["throughput"]
    report["throughput_ratio"] = round(two["per_second"] / one["per_second"], 2)
    report["refusals"] = refusals(options.out, options.max_steps)
    report["load_end"] = load()
    (options.out / "serve.json").write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
