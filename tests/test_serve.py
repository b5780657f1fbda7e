"""``plan-kg serve`` as its users meet it: one real server for the module, started in a child process on a free
loopback port with the packaged Gemma 3 270M, one worker, a queue of two and plans of at most three steps (the
tests are of the plumbing, not of plan quality); every request carries its token.

The API's answers are compared with what the commands print (``plan --json``, ``subgraph --json``,
``execute --json``, ``plugins --json``), bad input of every endpoint gets a 4xx with one line, a full queue a
503 at once, a client that goes away its place back; a worker that dies is replaced; ``plan-kg plan`` plans
on the server without importing torch; and the page, in headless Chromium, plans "Watch TV" and draws it.
"""

import http.client
import json
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
import urllib.parse
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
from conftest import free_port, run_plan_kg, start_serve, stop_serve

pytestmark = pytest.mark.slow
STEPS = 3  # the server's --max-steps: a plan here takes seconds


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    folder = tmp_path_factory.mktemp("serve")
    token = secrets.token_urlsafe(18)
    log = folder / "server.log"
    process, url = start_serve("--queue", 2, "--max-steps", STEPS, log=log,
                               env={"PLAN_KG_HOME": str(folder / "home"), "PLAN_KG_SERVE_TOKEN": token})
    yield Server(url, token, process, log)
    assert stop_serve(process) == 0
    assert token not in log.read_text(encoding="utf-8")  # nor anywhere in what it wrote, after all the tests


class Server:
    def __init__(self, url, token, process, log):
        self.url, self.token, self.process, self.log = url, token, process, log
        parts = urllib.parse.urlsplit(url)
        self.host, self.port = parts.hostname, parts.port

    def request(self, method, path, body=None, headers=None, token=True, timeout=600):
        """(status, headers, JSON or text) of one request; ``body`` a dict (sent as JSON) or bytes."""
        sent = {"Content-Type": "application/json"} if body is not None else {}
        if token:
            sent["Authorization"] = f"Bearer {self.token}"
        sent.update(headers or {})
        data = json.dumps(body).encode() if isinstance(body, dict | list) else body
        connection = http.client.HTTPConnection(self.host, self.port, timeout=timeout)
        try:
            connection.request(method, path, body=data, headers=sent)
            response = connection.getresponse()
            text = response.read().decode("utf-8")
        finally:
            connection.close()
        try:
            return response.status, response.headers, json.loads(text)
        except ValueError:
            return response.status, response.headers, text

    def health(self):
        status, _, body = self.request("GET", "/v1/health")
        assert status == 200, body
        return body

    def open_request(self, body):
        """A plan request whose answer nobody reads yet: its socket, to read or close (a client going away)."""
        payload = json.dumps(body).encode()
        sock = socket.create_connection((self.host, self.port))
        sock.sendall(b"POST /v1/plan HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n"
                     b"Content-Type: application/json\r\n"
                     + f"Authorization: Bearer {self.token}\r\nContent-Length: {len(payload)}\r\n\r\n".encode()
                     + payload)
        return sock


def wait_for(condition, seconds=120):
    deadline = time.monotonic() + seconds
    while not condition():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.1)


def one_line_error(body, token):
    assert isinstance(body, dict) and set(body) == {"error"}, body
    assert body["error"] and "\n" not in body["error"] and token not in body["error"]
    assert "Traceback" not in body["error"]
    return body["error"]


# What the server loaded, and its token.


def test_health_says_what_the_server_loaded_and_wants_its_token(server):
    health = server.health()
    assert (health["status"], health["backend"], health["model"], health["domain"]) == \
        ("ok", "hf", "gemma-3-270m", "robothow")
    assert health["settings"]["max_steps"] == STEPS and {"robothow", "wikihow", "open"} <= set(health["domains"])
    assert health["settings"]["width"] == 8 and "no-adaption" in health["ablations"]
    assert health["pool"]["workers"] == 1 and health["pool"]["queue_limit"] == 2
    for headers in ({}, {"Authorization": "Bearer wrong"}, {"Authorization": f"Basic {server.token}"}):
        status, answer_headers, body = server.request("GET", "/v1/health", headers=headers, token=False)
        assert status == 401 and answer_headers["WWW-Authenticate"] == "Bearer"
        assert "token" in one_line_error(body, server.token)
    # In the query string it is no token (and the log, which never holds a query string, stays clean).
    status, _, _ = server.request("GET", f"/v1/health?token={server.token}", token=False)
    assert status == 401
    # The page and its assets hold no data: they load without it (the page asks for it).
    status, headers, page = server.request("GET", "/", token=False)
    assert status == 200 and "<svg id=\"graph\"" in page and "default-src 'self'" in headers["Content-Security-Policy"]
    assert server.request("GET", "/static/app.js", token=False)[0] == 200


def test_the_openapi_schema_describes_the_endpoints(server):
    status, _, schema = server.request("GET", "/v1/openapi.json")
    assert status == 200
    assert {"/v1/plan", "/v1/plan/stream", "/v1/subgraph", "/v1/execute", "/v1/plugins", "/v1/health"} <= \
        set(schema["paths"])
    assert "task" in schema["components"]["schemas"]["PlanRequest"]["required"]


# The same JSON as the commands print.


@pytest.fixture(scope="module")
def watch_tv(server):
    status, headers, plan = server.request("POST", "/v1/plan", {"task": "Watch TV", "settings": {"max_steps": STEPS}})
    assert status == 200, plan
    assert float(headers["X-Plan-Seconds"]) > 0
    return plan


def default_port(home: Path, port: int) -> None:
    """Point ``plan``'s default address at ``port`` (``[serve] port``): 7526 itself may be in use here."""
    home.mkdir(parents=True, exist_ok=True)
    (home / "config.toml").write_text(f"[serve]\nport = {port}\n", encoding="utf-8")


def test_plan_gives_what_plan_json_prints_in_a_process_of_its_own(server, watch_tv, plan_kg_home, monkeypatch):
    # No server on the default address (nothing listens there): plan plans in its own process, as before.
    monkeypatch.delenv("PLAN_KG_SERVER")
    default_port(plan_kg_home, free_port())
    local = run_plan_kg("plan", "Watch TV", "--json", "--max-steps", STEPS, timeout=900)
    assert local.returncode == 0, local.stderr
    expected = json.loads(local.stdout)
    assert watch_tv["steps"] == expected["steps"] and len(watch_tv["steps"]) == STEPS
    assert watch_tv.keys() == expected.keys() and watch_tv["trace"].keys() == expected["trace"].keys()
    for key in ("entities", "seeds", "edges", "admissible_prompt", "exemplars", "consensus", "settings"):
        assert watch_tv["trace"][key] == expected["trace"][key], key
    assert "Loading models" in local.stderr and "server" not in local.stderr


CLIENT = """
import json, sys, time
started = time.perf_counter()
from plan_kg.cli import main
code = main(sys.argv[1:])
print(json.dumps({"code": code, "seconds": time.perf_counter() - started,
                  "heavy": sorted(m for m in ("torch", "transformers", "sentence_transformers") if m in sys.modules)}),
      file=sys.stderr)
"""


def client(*args, env=None):
    """``plan-kg ARGS`` in a child process that reports its exit code and which heavy modules it imported."""
    done = subprocess.run([sys.executable, "-c", CLIENT, *map(str, args)], capture_output=True, text=True,
                          env={**os.environ, **(env or {})}, timeout=600)
    report = json.loads(done.stderr.strip().splitlines()[-1])
    return report, done.stdout, done.stderr


def test_plan_uses_a_running_server_and_imports_no_model_library(server, watch_tv, plan_kg_home, monkeypatch):
    token = {"PLAN_KG_SERVE_TOKEN": server.token}
    report, out, err = client("plan", "Watch TV", "--server", server.url, "--json", "--max-steps", STEPS, env=token)
    assert report["code"] == 0, err
    assert report["heavy"] == []  # so it starts in a fraction of a second (the figures: benchmarks/serve.py)
    assert json.loads(out)["steps"] == watch_tv["steps"]
    assert f"Planning on the server at {server.url}" in err
    # PLAN_KG_SERVER names it as well; the table is the one the local path prints, --explain too; a setting given
    # with -o travels (a backend's option cannot: below).
    report, out, err = client("plan", "Watch TV", "--max-steps", STEPS, "-o", "width", 8, "--explain",
                              env={**token, "PLAN_KG_SERVER": server.url})
    assert report["code"] == 0 and report["heavy"] == [], err
    assert all(step in out for step in watch_tv["steps"]) and "Plan: Watch TV (robothow)" in out
    kept = f"Subgraph: {len(watch_tv['trace']['edges'])} of {watch_tv['trace']['subgraph_edges']} edges kept"
    assert kept in out and "Consensus" in out and "Timings: parsing" in out
    # Found on the default address, named by nobody; --no-server still plans here.
    monkeypatch.delenv("PLAN_KG_SERVER")
    default_port(plan_kg_home, server.port)
    report, out, err = client("plan", "Watch TV", "--json", "--max-steps", STEPS, env=token)
    assert report["code"] == 0 and report["heavy"] == [] and json.loads(out)["steps"] == watch_tv["steps"]
    assert f"Planning on the server at {server.url} (hf gemma-3-270m)" in err
    report, _, err = client("plan", "Watch TV", "--domain", "cooking", env=token)
    assert report["code"] == 1 and error_line(err).startswith(f"Error: the server at {server.url} refused the task: "
                                                             "unknown domain 'cooking'")
    report, _, err = client("plan", "Watch TV", "--domain", "cooking", "--no-server", env=token)
    assert report["code"] == 1 and error_line(err).startswith("Error: unknown domain 'cooking'")  # checked here
    assert "Planning on the server" not in err


def error_line(err):
    lines = [line for line in err.splitlines() if line.startswith("Error: ")]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def test_plan_on_a_named_server_says_what_cannot_travel(server):
    token = {"PLAN_KG_SERVE_TOKEN": server.token}
    for extra in (("--model", "gpt2"), ("--db", "other.sqlite"), ("--domain", "my-steps.txt"), ("-o", "threads", 2)):
        report, _, err = client("plan", "Watch TV", "--server", server.url, *extra, env=token)
        assert report["code"] == 1 and "cannot be sent to a server" in error_line(err)
    report, _, err = client("plan", "Watch TV", "--server", server.url)  # no token
    assert report["code"] == 1 and "needs its token" in error_line(err)
    report, _, err = client("plan", "   ", "--server", server.url, env=token)
    assert report["code"] == 1 and error_line(err) == "Error: the task is empty: give a task such as 'Watch TV'"
    closed = f"http://127.0.0.1:{free_port()}"
    report, _, err = client("plan", "Watch TV", "--server", closed, env=token)
    assert report["code"] == 1 and error_line(err).startswith(f"Error: no plan-kg server answers at {closed}")
    assert report["heavy"] == []


def events_of(text):
    found = []
    for block in text.strip().split("\n\n"):
        lines = dict(line.split(": ", 1) for line in block.splitlines())
        found.append((lines["event"], json.loads(lines["data"])))
    return found


def streamed(server, body):
    """The events of ``/v1/plan/stream``, each with the time it arrived (read as they come)."""
    connection = http.client.HTTPConnection(server.host, server.port, timeout=600)
    connection.request("POST", "/v1/plan/stream", body=json.dumps(body).encode(),
                       headers={"Content-Type": "application/json", "Authorization": f"Bearer {server.token}"})
    response = connection.getresponse()
    assert response.status == 200 and response.headers["Content-Type"].startswith("text/event-stream")
    found, block = [], []
    while line := response.readline().decode("utf-8"):
        if line.strip():
            block.append(line)
            continue
        (name, data), = events_of("".join(block))
        found.append((name, data, time.monotonic()))
        block = []
    connection.close()
    return found


def test_stream_sends_each_stage_as_it_is_made_then_the_plan_itself(server, watch_tv):
    arrived = streamed(server, {"task": "Watch TV"})
    events = [(name, data) for name, data, _ in arrived]
    names = [name for name, _ in events]
    assert names[0] in ("queued", "started") and "started" in names
    assert names[names.index("started") + 1:] == ["subgraph"] + ["step"] * (names.count("step")) + \
        ["consensus"] * ("consensus" in names) + ["plan"]
    plan = events[-1][1]
    assert plan["steps"] == watch_tv["steps"]
    graph = dict(events)["subgraph"]
    assert graph["edges"] == plan["trace"]["edges"] and len(graph["links"]) == len(graph["edges"])
    hints = set(plan["trace"]["admissible_prompt"])
    assert all(set(link["hints"]) <= hints for link in graph["links"])
    assert any(link["hints"] for link in graph["links"])  # "find tv" comes from tv's edges
    steps = [data for name, data in events if name == "step"]
    assert [step["step"] for step in steps if step["step"]] == plan["trace"]["consensus"]["model_steps"]
    assert all(step["candidates"] and "source" in step["candidates"][0] for step in steps if step["step"])
    assert [{key: step[key] for key in ("generated", "step", "score", "candidates")} for step in steps] == \
        plan["trace"]["steps"] and [step["number"] for step in steps] == list(range(1, len(steps) + 1))
    # Live: the subgraph came before the steps were chosen, and each step as it was chosen, not with the plan.
    at = {name: seconds for name, _, seconds in reversed(arrived)}  # each event's first arrival
    assert at["plan"] - at["subgraph"] >= 0.8 * plan["timings"]["selection"] > 0
    assert at["plan"] - at["step"] >= 0.2 * plan["timings"]["selection"]


def test_a_composite_task_streams_each_part_in_turn_and_plan_explains_each(server):
    task = "Watch TV and wash the dishes"
    events = [(name, data) for name, data, _ in streamed(server, {"task": task, "settings": {"max_steps": 2}})]
    parts = [(name, data["part"]) for name, data in events if name in ("subgraph", "step", "consensus")]
    assert [part for _, part in parts] == sorted(part for _, part in parts) and {part for _, part in parts} == {0, 1}
    assert [data["task"] for name, data in events if name == "subgraph"] == ["Watch TV", "wash the dishes"]
    plan = events[-1][1]
    assert events[-1][0] == "plan" and len(plan["trace"]["parts"]) == 2
    # plan --explain from the server's answer: each part's own subgraph, as its trace counts it.
    report, out, err = client("plan", task, "--server", server.url, "--explain", "--max-steps", 2,
                              env={"PLAN_KG_SERVE_TOKEN": server.token})
    assert report["code"] == 0 and report["heavy"] == [], err
    assert "Part 1: Watch TV" in out and "Part 2: wash the dishes" in out
    for part in plan["trace"]["parts"]:
        assert f"Subgraph: {len(part['edges'])} of {part['subgraph_edges']} edges kept" in out


def test_subgraph_execute_plugins_and_options_give_what_their_commands_print(server, cli, tmp_path):
    status, _, subgraph = server.request("POST", "/v1/subgraph", {"task": "Watch TV", "settings": {"hops": 1,
                                                                                                  "top_k": 3}})
    code, out, err = cli("subgraph", "Watch TV", "--hops", 1, "--top-k", 3, "--json")
    assert status == 200 and code == 0, err
    assert subgraph == json.loads(out) and subgraph["edges"] and subgraph["kept"] == 3

    steps = ["walk to living_room", "find tv", "switch on tv", "find remote_control"]
    status, _, verdict = server.request("POST", "/v1/execute", {"task": "Watch TV", "steps": steps, "trace": {}})
    (tmp_path / "plan.json").write_text(json.dumps(steps), encoding="utf-8")
    code, out, _ = cli("execute", tmp_path / "plan.json", "--json")
    assert status == 200 and code == 2  # the scene has no remote control: not executable, and said so
    assert verdict == json.loads(out)
    assert [s["status"] for s in verdict["steps"]][:3] == ["executed"] * 3

    status, _, plugins = server.request("GET", "/v1/plugins")
    code, out, _ = cli("plugins", "--json")
    assert status == 200 and plugins == json.loads(out)

    status, _, options = server.request("GET", "/v1/options")
    code, out, _ = cli("options", "--json")
    assert status == 200 and options == json.loads(out)


# Bad input: a 4xx with one line, on every endpoint; the server answers on.

BIG = b'{"task": "' + b"x" * (1024 * 1024) + b'"}'
BAD = [
    # (method, path, body, extra headers, status)
    ("POST", "/v1/plan", {}, {}, 400),
    ("POST", "/v1/plan", {"task": 7}, {}, 400),
    ("POST", "/v1/plan", {"task": ""}, {}, 400),
    ("POST", "/v1/plan", {"task": " \t\n"}, {}, 400),
    ("POST", "/v1/plan", {"task": "x" * 10_000}, {}, 400),
    ("POST", "/v1/plan", {"task": "📺📺📺"}, {}, 400),
    ("POST", "/v1/plan", b'{"task": "Watch TV"', {}, 400),
    ("POST", "/v1/plan", b"[1, 2]", {}, 400),
    ("POST", "/v1/plan", b'"Watch TV"', {}, 400),
    ("POST", "/v1/plan", b"", {}, 400),
    ("POST", "/v1/plan", b"\xff\xfe not utf-8", {}, 400),
    ("POST", "/v1/plan", {"task": "Watch TV", "extra": 1}, {}, 400),
    ("POST", "/v1/plan", {"task": "Watch TV", "domain": "cooking"}, {}, 400),
    ("POST", "/v1/plan", {"task": "Watch TV", "domain": "/etc/passwd"}, {}, 400),
    ("POST", "/v1/plan", {"task": "Watch TV", "domain": "../shared/data/wikihow/steps.json"}, {}, 400),
    ("POST", "/v1/plan", {"task": "Watch TV", "settings": {"steps_file": "/etc/passwd"}}, {}, 400),
    ("POST", "/v1/plan", {"task": "Watch TV", "settings": {"hopz": 2}}, {}, 400),
    ("POST", "/v1/plan", {"task": "Watch TV", "settings": {"hops": "2"}}, {}, 400),
    ("POST", "/v1/plan", {"task": "Watch TV", "settings": {"hops": True}}, {}, 400),
    ("POST", "/v1/plan", {"task": "Watch TV", "settings": {"adaption": 0}}, {}, 400),
    ("POST", "/v1/plan", {"task": "Watch TV", "settings": {"hops": 9}}, {}, 400),
    ("POST", "/v1/plan", {"task": "Watch TV", "settings": {"max_steps": 0}}, {}, 400),
    ("POST", "/v1/plan", {"task": "Watch TV", "settings": {"max_steps": 10**9}}, {}, 400),
    ("POST", "/v1/plan", b'{"task": "Watch TV", "settings": {"threshold": NaN}}', {}, 400),
    ("POST", "/v1/plan", {"task": "Watch TV", "settings": {"selector": "oracle"}}, {}, 400),
    ("POST", "/v1/plan", {"task": "Watch TV", "settings": {"retrieve_by": "magic"}}, {}, 400),
    ("POST", "/v1/plan", {"task": "Watch TV", "settings": {"scene": "../../etc/passwd"}}, {}, 400),
    ("POST", "/v1/plan", {"task": "Watch TV", "settings": []}, {}, 400),
    ("POST", "/v1/plan", {"task": "Watch TV", "settings": {"selector": "generate", "width": 4}}, {}, 400),
    ("POST", "/v1/plan", {"task": "Watch TV", "settings": {"scene": 7}}, {}, 400),
    ("POST", "/v1/plan", {"task": "Watch TV", "preset": "best"}, {}, 400),
    ("POST", "/v1/plan", {"task": "Watch TV", "ablation": ["no-brain"]}, {}, 400),
    ("POST", "/v1/plan", {"task": "Watch TV", "ablation": "no-adaption"}, {}, 400),
    ("POST", "/v1/plan", {"task": "Watch TV", "seed": "1"}, {}, 400),
    ("POST", "/v1/plan", b'{"task": "Watch TV"}', {"Content-Type": "text/plain"}, 415),
    ("POST", "/v1/plan", BIG, {}, 413),
    ("POST", "/v1/plan/stream", {"task": ""}, {}, 400),
    ("POST", "/v1/plan/stream", {"task": "Watch TV", "settings": {"hops": 0.5}}, {}, 400),
    ("POST", "/v1/plan/stream", BIG, {}, 413),
    ("POST", "/v1/subgraph", {}, {}, 400),
    ("POST", "/v1/subgraph", {"task": "\x00"}, {}, 400),
    ("POST", "/v1/subgraph", {"task": "Watch TV", "hops": 2}, {}, 400),
    ("POST", "/v1/subgraph", {"task": "Watch TV", "settings": {"hops": 4}}, {}, 400),
    ("POST", "/v1/subgraph", {"task": "Watch TV", "settings": {"top_k": 0}}, {}, 400),
    ("POST", "/v1/subgraph", {"task": "Watch TV", "settings": {"top_k": 1000}}, {}, 400),
    ("POST", "/v1/subgraph", {"task": "Watch TV", "settings": {"hopz": 1}}, {}, 400),
    ("POST", "/v1/subgraph", {"task": "Watch TV", "domain": "/etc/passwd"}, {}, 400),
    ("POST", "/v1/subgraph", {"task": "Watch TV", "db": "/etc/passwd"}, {}, 400),
    ("POST", "/v1/subgraph", b"{", {}, 400),
    ("POST", "/v1/subgraph", BIG, {}, 413),
    ("POST", "/v1/execute", {}, {}, 400),
    ("POST", "/v1/execute", {"steps": "walk to kitchen"}, {}, 400),
    ("POST", "/v1/execute", {"steps": [1, 2]}, {}, 400),
    ("POST", "/v1/execute", {"steps": []}, {}, 400),
    ("POST", "/v1/execute", {"steps": ["  "]}, {}, 400),
    ("POST", "/v1/execute", {"steps": ["walk to kitchen"] * 101}, {}, 400),
    ("POST", "/v1/execute", {"steps": ["walk to " + "x" * 600]}, {}, 400),
    ("POST", "/v1/execute", {"steps": ["fly to the moon"]}, {}, 400),
    ("POST", "/v1/execute", {"steps": ["walk to kitchen"], "scene": "NoSuchScene"}, {}, 400),
    ("POST", "/v1/execute", {"steps": ["walk to kitchen"], "scene": "/etc/passwd"}, {}, 400),
    ("POST", "/v1/execute", BIG, {}, 413),
    ("GET", "/v1/nothing", None, {}, 404),
    ("GET", "/../../etc/passwd", None, {}, 404),
    ("GET", "/static/../app.py", None, {}, 404),
    ("DELETE", "/v1/plan", None, {}, 405),
    ("GET", "/v1/plan", None, {}, 405),
    ("GET", "/v1/health", None, {"Host": "attacker.example"}, 400),
]


@pytest.mark.parametrize(("method", "path", "body", "headers", "expected"), BAD,
                         ids=[f"{m} {p} {i}" for i, (m, p, *_rest) in enumerate(BAD)])
def test_bad_input_gets_a_4xx_with_one_line(server, method, path, body, headers, expected):
    status, _, answer = server.request(method, path, body, headers)
    assert status == expected, answer
    one_line_error(answer, server.token)


def test_a_body_sent_in_chunks_is_cut_off_at_the_limit(server):
    connection = http.client.HTTPConnection(server.host, server.port, timeout=60)
    chunks = (b'{"task": "' + b"x" * 65536 for _ in range(32))  # 2 MB in all, no Content-Length
    connection.request("POST", "/v1/plan", body=chunks, encode_chunked=True,
                       headers={"Content-Type": "application/json", "Authorization": f"Bearer {server.token}"})
    response = connection.getresponse()
    assert response.status == 413 and "larger than" in json.loads(response.read())["error"]
    connection.close()
    assert server.health()["status"] == "ok"


@pytest.mark.shared_data
def test_no_hostile_task_of_the_shared_set_gets_a_500(server, shared):
    tasks = json.loads((shared / "bad-inputs" / "tasks.json").read_text(encoding="utf-8"))
    heads = [line.split("\t")[1] for line in (shared / "bad-inputs" / "hostile-texts.tsv")
             .read_text(encoding="utf-8").splitlines() if line.count("\t") >= 2]
    planned = 0
    for task in tasks:
        status, _, answer = server.request("POST", "/v1/plan", {"task": task, "settings": {"max_steps": 1}})
        assert status in (200, 400), (task[:40], answer)
        if status == 200:
            planned += 1
            assert len(answer["steps"]) <= 1 and answer["task"] == " ".join(task.replace("\x00", " ").split())
        else:
            one_line_error(answer, server.token)
        for path, body in (("/v1/subgraph", {"task": task}), ("/v1/execute", {"steps": [task]})):
            status, _, answer = server.request("POST", path, body)
            assert status in (200, 400), (path, task[:40], answer)
    assert planned >= 6  # Chinese, the injection, shell syntax, a fake prompt, gibberish, NUL, shouting
    for head in heads:  # Cypher and SQL injections, $ parameters, backslashes, a 10,000-character text
        status, _, answer = server.request("POST", "/v1/subgraph", {"task": head})
        assert status in (200, 400), (head[:40], answer)
    # Every file of the set as a body, as it is (malformed rows, a cut gzip, Latin-1, CSV): refused, with one line.
    for path in sorted((shared / "bad-inputs").iterdir()):
        for endpoint in ("/v1/plan", "/v1/plan/stream", "/v1/subgraph", "/v1/execute"):
            status, _, answer = server.request("POST", endpoint, path.read_bytes())
            assert status in (400, 413), (path.name, endpoint, answer)
            one_line_error(answer, server.token)
    assert server.health()["status"] == "ok"


# The queue.


def test_a_full_queue_gets_503_at_once_and_a_client_gone_frees_its_place(server):
    busy = server.open_request({"task": "Make coffee", "settings": {"max_steps": 8}})
    wait_for(lambda: server.health()["pool"]["busy"] == 1)
    waiting = [server.open_request({"task": "Wash dishes"}) for _ in range(2)]
    wait_for(lambda: server.health()["pool"]["queued"] == 2)
    started = time.monotonic()
    status, headers, answer = server.request("POST", "/v1/plan", {"task": "Watch TV"})
    assert time.monotonic() - started < 2  # at once, not after the queue moved
    assert status == 503 and int(headers["Retry-After"]) >= 1 and "queue is full" in one_line_error(answer, "-")
    for sock in waiting:
        sock.close()  # their clients go away before a worker got to them
    wait_for(lambda: server.health()["pool"]["queued"] == 0, seconds=10)
    assert server.health()["pool"]["busy"] == 1  # the running plan is finished, its answer still wanted
    with busy.makefile("rb") as answer_file:
        assert answer_file.readline().startswith(b"HTTP/1.1 200")
    busy.close()


def test_load_every_request_is_answered_and_quick_requests_do_not_wait_for_plans(server):
    """A bounded load: 4 clients, 2 one-step plans each (a client told 503 comes back after Retry-After, at most
    20 times), while another asks for subgraphs; the whole test stops by itself within its deadline. (The
    throughput figures come from benchmarks/serve.py.)"""
    deadline = time.monotonic() + 600
    tasks = ["Watch TV", "Wash dishes", "Brush teeth", "Read book"]
    outcomes: list = []
    quick_seconds: list = []
    stop = threading.Event()

    def plans(task):
        for _ in range(2):
            for _attempt in range(20):
                assert time.monotonic() < deadline
                status, headers, answer = server.request("POST", "/v1/plan",
                                                         {"task": task, "settings": {"max_steps": 1}})
                outcomes.append(status)
                if status != 503:
                    break
                time.sleep(min(int(headers["Retry-After"]), 5))
            assert status == 200, answer
            yield answer["steps"]

    def quick():
        while not stop.is_set():
            started = time.monotonic()
            status, _, _ = server.request("POST", "/v1/subgraph", {"task": "Watch TV", "settings": {"hops": 2}})
            quick_seconds.append(time.monotonic() - started)
            assert status == 200
            time.sleep(0.2)

    rss_before = rss(server.health()["pool"]["pids"][0])
    with ThreadPoolExecutor(5) as pool:
        watcher = pool.submit(quick)
        results = dict(zip(tasks, pool.map(lambda task: list(plans(task)), tasks), strict=True))
        stop.set()
        watcher.result()
    assert set(outcomes) <= {200, 503} and outcomes.count(200) == 8
    assert all(len({tuple(steps) for steps in results[task]}) == 1 for task in tasks)  # the same plan each time
    assert quick_seconds and max(quick_seconds) < 5  # a subgraph never waited in the plans' queue
    assert rss(server.health()["pool"]["pids"][0]) < rss_before * 1.5
    assert server.health()["pool"]["queued"] == 0


def rss(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) * 1024
    raise AssertionError(f"no VmRSS for {pid}")


def test_a_worker_that_dies_fails_one_request_and_is_replaced(server):
    (pid,) = server.health()["pool"]["pids"]
    doomed = server.open_request({"task": "Make coffee", "settings": {"max_steps": 8}})
    wait_for(lambda: server.health()["pool"]["busy"] == 1)
    os.kill(pid, signal.SIGKILL)  # as the kernel's out-of-memory killer would
    with doomed.makefile("rb") as answer_file:
        head = answer_file.readline()
        rest = answer_file.read().decode()
    doomed.close()
    assert head.startswith(b"HTTP/1.1 503") and "died" in rest and "retry-after: 5" in rest.lower()
    wait_for(lambda: server.health()["pool"]["alive"] == 1 and server.health()["pool"]["pids"] != [pid], 600)
    status, _, answer = server.request("POST", "/v1/plan", {"task": "Watch TV", "settings": {"max_steps": 1}})
    assert status == 200 and answer["steps"]


# The page.


def chromium():
    path = shutil.which("chromium")
    if path is None:
        pytest.skip("Debian's chromium is not installed (apt-get install chromium)")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.skip("Playwright is not installed (pip install playwright)")
    return path, sync_playwright


CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync"]


@pytest.mark.browser
def test_the_page_plans_watch_tv_and_draws_its_subgraph(server, watch_tv, tmp_path):
    path, sync_playwright = chromium()
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=path, args=CHROMIUM_ARGS)
        try:
            page = browser.new_page(viewport={"width": 1400, "height": 1000})
            problems: list = []
            page.on("pageerror", lambda error: problems.append(str(error)))
            page.on("console", lambda message: problems.append(message.text) if message.type == "error" else None)
            outside: list = []
            page.on("request", lambda request: outside.append(request.url)
                    if not request.url.startswith(server.url) and not request.url.startswith("data:") else None)
            page.goto(f"{server.url}/#token={server.token}")  # the fragment never reaches the server
            page.locator("#status", has_text="Ready").wait_for(timeout=30_000)
            assert page.evaluate("location.hash") == ""
            page.fill("#task", "Watch TV")
            page.fill("#max-steps", str(STEPS))
            page.click("#go")
            page.locator("#plan .badge").first.wait_for(timeout=300_000)  # the plan, with the simulator's verdicts
            assert page.locator("#plan li .text").all_inner_texts() == watch_tv["steps"]
            assert page.locator("#steps li").count() == STEPS
            assert "candidates it beat" in page.locator("#steps li details summary").first.inner_text()
            assert page.locator("#plan .badge").count() == STEPS
            graph = page.locator("#graph")
            assert graph.locator(".node.seed").count() == len(watch_tv["trace"]["seeds"])
            assert graph.locator("line.edge.kept").count() == len(watch_tv["trace"]["edges"])
            assert graph.locator(".hint").count() == len(watch_tv["trace"]["admissible_prompt"])
            assert graph.locator("path.link").count() >= 1
            assert "tv" in graph.locator(".node.seed text").all_text_contents()
            page.screenshot(path=tmp_path / "page.png", full_page=True)
            assert (tmp_path / "page.png").stat().st_size > 10_000
            # A subgraph of 100 edges: drawn whole, every edge a line (its time: benchmarks/serve.py).
            drawn = page.evaluate("""() => {
                const edges = Array.from({length: 100}, (_, i) => ({head: 'c' + (i % 25), relation: 'UsedFor',
                    tail: 't' + i, weight: 1, hop: 1 + i % 3, adapted: i < 20 ? 0.8 : null}));
                const links = edges.map((_, i) => ({hints: i < 20 ? ['find tv'] : [], sentences: []}));
                window.planKg.drawGraph({edges, seeds: ['c0', 'c1'], links, hints: ['find tv'], room: null});
                return document.querySelectorAll('#graph line.edge').length;
            }""")
            assert drawn == 100
            assert problems == [] and outside == []  # works offline: nothing asked of another host
        finally:
            browser.close()
