"""How ``plan-kg serve`` starts and stops: what it refuses before loading anything, and that SIGTERM and Ctrl-C
stop it and its workers cleanly, while loading and while serving. The servers here plan with a tiny random
GPT-2 built by the test (this is plumbing: the API's own tests, test_serve.py, use the packaged model)."""

import inspect
import json
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest
from conftest import build_tiny_gpt2, run_plan_kg, start_serve, stop_serve


def test_serve_takes_every_planner_option_of_plan(cli):
    from plan_kg.cli import plan, serve

    planner = set(inspect.signature(plan.plan).parameters) - set(serve.NOT_PLANNER)
    assert planner <= set(inspect.signature(serve.serve).parameters)
    assert {"host", "port", "token", "workers", "queue"} <= set(inspect.signature(serve.serve).parameters)
    code, out, _ = cli("serve", "--help")
    assert code == 0 and all(flag in out for flag in ("--hops", "--ablation", "--execute", "--option", "--token"))
    from plan_kg.cli import PAIR

    # As plan reads them: the -o settings, the ablations over them, the named settings over both; -o keys that
    # are no setting go to the backend.
    values = {name: None for name in planner} | {"ablation": ["no-adaption", "no-voters"], "execute": True,
                                                 "hops": 2, "model": "gpt2", "db": "graph.sqlite", "seed": 0,
                                                 "option": [f"threads{PAIR}2", f"width{PAIR}4", f"voters{PAIR}2",
                                                            f"hops{PAIR}1"]}
    assert serve.planner_options(values) == {"model": "gpt2", "seed": 0, "store_options": {"db": "graph.sqlite"},
                                             "backend_options": {"threads": "2"}, "width": "4", "voters": 0,
                                             "adaption": False, "execute": True, "hops": 2}


def test_a_bad_setting_or_backend_option_fails_before_any_model_loads():
    for args, message in ((("-o", "hopz", "2"), "no option 'hopz'"), (("--hops", "7"), "hops must be 1, 2 or 3"),
                          (("--ablation", "no-brain"), "unknown ablation 'no-brain'")):
        done = run_plan_kg("serve", "--port", "0", *args, timeout=120)
        assert done.returncode == 1 and done.stdout == "", done.stderr
        assert len(done.stderr.splitlines()) == 1 and message in done.stderr, done.stderr


def test_an_address_other_machines_reach_needs_a_token():
    done = run_plan_kg("serve", "--host", "0.0.0.0", env={"PLAN_KG_SERVE_TOKEN": ""}, timeout=120)
    assert done.returncode == 1 and done.stdout == ""
    assert done.stderr.startswith("Error: --host 0.0.0.0 can be reached from other machines: give a token in "
                                  "PLAN_KG_SERVE_TOKEN") and len(done.stderr.splitlines()) == 1


def test_a_port_in_use_fails_before_any_model_loads():
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        done = run_plan_kg("serve", "--port", port, timeout=120)
    assert done.returncode == 1
    assert done.stderr.splitlines() == [f"Error: cannot listen on 127.0.0.1:{port}: Address already in use"]


@pytest.fixture(scope="module")
def tiny_model(tmp_path_factory):
    return build_tiny_gpt2(tmp_path_factory.mktemp("tiny-gpt2"))


def children(pid: int) -> set[int]:
    found = set()
    for task in Path(f"/proc/{pid}/task").iterdir():
        found.update(int(child) for child in (task / "children").read_text().split())
    return found


def gone(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0] == "Z"
    except FileNotFoundError:
        return True


def all_gone(pids, seconds=20) -> bool:
    """Whether every process of ``pids`` has ended within ``seconds`` (multiprocessing's resource tracker, a
    child too, ends once its parent has gone)."""
    deadline = time.monotonic() + seconds
    while not all(gone(pid) for pid in pids):
        if time.monotonic() > deadline:
            return False
        time.sleep(0.1)
    return True


@pytest.mark.slow
@pytest.mark.parametrize(("stop", "count"), [(signal.SIGTERM, 2), (signal.SIGINT, 1)], ids=["SIGTERM", "Ctrl-C"])
def test_a_signal_stops_a_serving_server_and_its_workers(tiny_model, tmp_path, stop, count):
    log = tmp_path / "server.log"
    process, url = start_serve("--model", tiny_model, "--workers", count, "--threshold", 0, log=log)
    try:
        with urllib.request.urlopen(f"{url}/v1/health", timeout=30) as response:  # loopback: no token wanted
            health = json.loads(response.read())
        assert health["pool"]["alive"] == count and health["model"] == tiny_model
        request = urllib.request.Request(f"{url}/v1/plan", data=json.dumps(
            {"task": "Watch TV", "settings": {"max_steps": 2}}).encode(), headers={"Content-Type": "application/json"})
        with urllib.request.urlopen(request, timeout=300) as response:
            assert len(json.loads(response.read())["steps"]) <= 2
        workers = set(health["pool"]["pids"])
        assert workers <= children(process.pid)
    finally:
        code = stop_serve(process, stop)
    assert code == 0
    text = log.read_text(encoding="utf-8")
    assert text.rstrip().endswith("plan-kg serve: stopped") and "Traceback" not in text
    assert all(gone(pid) for pid in workers)  # the workers, stopped before the server exits


@pytest.mark.slow
def test_sigterm_while_the_models_load_stops_the_workers_too(tiny_model, tmp_path):
    log = tmp_path / "server.log"
    with open(log, "w") as stderr:
        process = subprocess.Popen([sys.executable, "-m", "plan_kg", "serve", "--port", "0", "--model", tiny_model,
                                    "--workers", "2"], stdout=subprocess.PIPE, stderr=stderr, text=True)
    try:
        deadline = time.monotonic() + 120
        while "Loading models" not in log.read_text(encoding="utf-8") or len(children(process.pid)) < 2:
            assert time.monotonic() < deadline and process.poll() is None, log.read_text(encoding="utf-8")
            time.sleep(0.05)
        workers = children(process.pid)
    finally:
        code = stop_serve(process)
    assert code == 0 and process.stdout.read() == ""  # never said it was ready
    assert "Traceback" not in log.read_text(encoding="utf-8")
    assert all_gone(workers)
