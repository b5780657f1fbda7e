"""How much ``plan-kg evaluate --jobs N`` speeds an evaluation up, as ratios measured in one run.

    python benchmarks/evaluate_jobs.py [--tasks 20] [--server-tasks 8] [--data ../shared/data/robothow]
                                       [--out bench-out/evaluate-jobs] [--skip-server]

1. Local backend: PLAN with the packaged Gemma 3 270M (greedy, one thread a process) on the first ``--tasks``
   RobotHow tasks, ``--jobs 1`` and then ``--jobs 2``; the wall time of each whole command (model loads and
   scoring included) and their ratio; the plans of the two runs compared.
2. HTTP backend: ``transformers serve`` on 127.0.0.1 (as tests/test_backends_openai.py starts it), serving the
   converted Gemma 3 270M from plan-kg's model cache; PLAN through the "openai" backend (selector "generate":
   the server gives no log-probabilities to score steps with) on the first ``--server-tasks`` tasks,
   ``--jobs 1`` and then ``--jobs 4`` against the same server.

Every command runs in a child process into a fresh --out folder, metric S-BLEU alone (scoring is not what is
measured). The load average (``os.getloadavg``) is recorded before and after each command: on a machine
shared with other work, a ratio below the number of jobs says as much about the load as about plan-kg.
Writes ``evaluate-jobs.json`` into --out and prints it. Not part of the test suite.
"""

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SHARED_ROBOTHOW = ROOT.parent / "shared" / "data" / "robothow"


def free_port() -> int:
    import socket

    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def evaluate(out: Path, data: Path, tasks: int, jobs: int, extra=(), env=None) -> dict:
    """One ``plan-kg evaluate`` command, timed from start to exit."""
    command = [sys.executable, "-m", "plan_kg", "evaluate", "--dataset", "robothow", "--data", str(data),
               "--planner", "plan", "--limit", str(tasks), "--metric", "sbleu", "--jobs", str(jobs),
               "--out", str(out), "--json", *extra]
    load_before = os.getloadavg()
    started = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True, env={**os.environ, **(env or {})})
    seconds = time.perf_counter() - started
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(command)} failed:\n{done.stderr[-3000:]}")
    summary = json.loads(done.stdout)["summary"]["plan"]
    records = [json.loads(line) for line in (out / "plans.jsonl").read_text(encoding="utf-8").splitlines()]
    result = {
        "jobs": jobs,
        "tasks": summary["tasks"],
        "errors": summary["errors"],
        "wall_seconds": round(seconds, 1),
        "planner_seconds": summary["seconds"],  # the tasks' own times added up
        "load_before": [round(x, 2) for x in load_before],
        "load_after": [round(x, 2) for x in os.getloadavg()],
    }
    print(json.dumps(result), flush=True)
    return result | {"plans": {r["id"]: r["steps"] for r in records}}


def compare(one: dict, many: dict) -> dict:
    plans_one, plans_many = one.pop("plans"), many.pop("plans")
    return {
        "jobs_1": one,
        f"jobs_{many['jobs']}": many,
        "speed_ratio": round(one["wall_seconds"] / many["wall_seconds"], 2),
        "same_plans": plans_one == plans_many,
        "plans_differing": sorted(k for k in plans_one if plans_one[k] != plans_many.get(k)),
    }


def start_server(model: str, log: Path):
    port = free_port()
    serve = [str(Path(sys.executable).with_name("transformers")), "serve", model, "--host", "127.0.0.1",
             "--port", str(port), "--device", "cpu", "--log-level", "warning"]
    if shutil.which("timeout"):
        serve = ["timeout", "3600", *serve]  # gone by itself within the hour even if this script is killed
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "TRANSFORMERS_OFFLINE": "1"}
    with open(log, "wb") as output:
        server = subprocess.Popen(serve, stdout=output, stderr=subprocess.STDOUT, env=env)
    deadline = time.monotonic() + 300
    while True:
        try:
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/health", timeout=2):
                return server, f"http://127.0.0.1:{port}/v1"
        except OSError:
            if server.poll() is not None or time.monotonic() > deadline:
                server.kill()
                raise SystemExit(f"transformers serve did not start; see {log}") from None
            time.sleep(0.5)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", type=int, default=20)
    parser.add_argument("--server-tasks", type=int, default=8)
    parser.add_argument("--server-jobs", type=int, default=4)
    parser.add_argument("--data", type=Path, default=SHARED_ROBOTHOW)
    parser.add_argument("--out", type=Path, default=ROOT / "bench-out" / "evaluate-jobs")
    parser.add_argument("--skip-server", action="store_true")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    scratch = Path(tempfile.mkdtemp(prefix="runs-", dir=args.out))
    report = {"machine": f"{os.cpu_count()} cores", "load_before": [round(x, 2) for x in os.getloadavg()]}

    one = evaluate(scratch / "local-1", args.data, args.tasks, 1)
    two = evaluate(scratch / "local-2", args.data, args.tasks, 2)
    report["local"] = compare(one, two)

    if not args.skip_server:
        from plan_kg import config

        model = str(config.cache_dir("models") / "gemma-3-270m")  # converted by the local runs above
        server, base_url = start_server(model, scratch / "serve.log")
        try:
            remote = ("--backend", "openai", "--model", model)
            # transformers serve gives no log-probabilities, so PLAN generates each step (selector "generate")
            # instead of scoring the admissible ones; set in a home of its own, the models cache shared.
            home = scratch / "server-home"
            home.mkdir()
            (home / "config.toml").write_text('[plan]\nselector = "generate"\n', encoding="utf-8")
            env = {"OPENAI_BASE_URL": base_url, "PLAN_KG_HOME": str(home),
                   "PLAN_KG_CACHE": str(config.cache_dir("models").parent)}
            one = evaluate(scratch / "server-1", args.data, args.server_tasks, 1, remote, env)
            many = evaluate(scratch / "server-n", args.data, args.server_tasks, args.server_jobs, remote, env)
            report["server"] = compare(one, many)
        finally:
            server.terminate()
            try:
                server.wait(20)
            except subprocess.TimeoutExpired:
                server.kill()
    report["load_after"] = [round(x, 2) for x in os.getloadavg()]
    (args.out / "evaluate-jobs.json").write_text(json.dumps(report, indent=2) + "\n")
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
