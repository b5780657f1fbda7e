"""``plan-kg evaluate --jobs N``: worker processes give the plans one process gives; Ctrl-C stops them all and a
rerun resumes; SIGTERM stops them all too. The planners use a tiny random GPT-2 built here (cheap to load in
every worker), at most four steps a plan and the step threshold at 0, so that a match however poor does not
end a plan."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import DATA, build_tiny_gpt2

pytestmark = pytest.mark.slow  # worker processes, each loading the translator and a model

FAST = ("--metric", "sbleu")


@pytest.fixture(scope="module")
def tiny_model(tmp_path_factory):
    return build_tiny_gpt2(tmp_path_factory.mktemp("tiny-gpt2"))


@pytest.fixture
def small_plans(plan_kg_home):
    plan_kg_home.mkdir(parents=True, exist_ok=True)
    (plan_kg_home / "config.toml").write_text("[plan]\nthreshold = 0.0\nmax_steps = 4\n", encoding="utf-8")


def plans_of(out: Path) -> dict:
    records = [json.loads(line) for line in (out / "plans.jsonl").read_text(encoding="utf-8").splitlines()]
    return {(r["planner"], r["id"]): r for r in records}


def test_two_jobs_plan_what_one_job_plans(cli, tiny_model, small_plans, tmp_path):
    args = ("evaluate", "--dataset", "robothow", "--data", DATA / "robothow", "--planner", "plan", "--planner",
            "vanilla", "--limit", "4", "--model", tiny_model, *FAST, "--json")
    code, one, err = cli(*args, "--out", tmp_path / "one")
    assert code == 0, err
    code, two, err = cli(*args, "--out", tmp_path / "two", "--jobs", "2")
    assert code == 0, err
    sequential, parallel = plans_of(tmp_path / "one"), plans_of(tmp_path / "two")
    assert len(sequential) == 8 and sequential.keys() == parallel.keys()
    assert all(record["error"] is None for record in sequential.values())
    assert sum(bool(record["steps"]) for record in sequential.values()) >= 3  # some plans to compare
    for key, record in sequential.items():
        assert parallel[key]["steps"] == record["steps"], key
        assert parallel[key]["trace"].keys() == record["trace"].keys()
    summary = lambda text: {name: {k: v for k, v in entry.items() if k != "seconds"}  # noqa: E731
                            for name, entry in json.loads(text)["summary"].items()}
    assert summary(two) == summary(one)


def descendants(pid: int) -> set[int]:
    found, frontier = set(), [pid]
    while frontier:
        parent = frontier.pop()
        for task in Path(f"/proc/{parent}/task").iterdir():
            children = (task / "children").read_text().split()
            found.update(map(int, children))
            frontier.extend(map(int, children))
    return found


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except FileNotFoundError:
        return False
    return state != "Z"


def terminal_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


def evaluate_command(model, out: Path) -> list[str]:
    return list(map(str, [sys.executable, "-m", "plan_kg", "evaluate", "--dataset", "robothow", "--data",
                          DATA / "robothow", "--planner", "plan", "--model", model, "--jobs", "2", "--out", out,
                          *FAST]))


def stop_after_the_first_plan(command: list[str], out: Path, stop) -> tuple[subprocess.Popen, str, set[int]]:
    """Starts ``command``, calls ``stop(pid)`` once a plan is written, and gives back the process, its
    stderr and its workers' PIDs."""
    # Its own process group, as a terminal's job: Ctrl-C sends SIGINT to the whole group, workers included.
    # And SIGINT as a terminal's job has it, whatever this process has: a test run started in the background
    # by a shell without job control ignores SIGINT, and its children would inherit that.
    run = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                           start_new_session=True, preexec_fn=terminal_sigint)
    try:
        deadline = time.monotonic() + 240
        while not (out / "plans.jsonl").exists() or not (out / "plans.jsonl").read_text(encoding="utf-8"):
            assert run.poll() is None and time.monotonic() < deadline, run.communicate()
            time.sleep(0.2)
        workers = descendants(run.pid)
        assert len(workers) >= 2  # two workers and multiprocessing's resource tracker
        stop(run.pid)
        _, err = run.communicate(timeout=60)
    finally:
        if run.poll() is None:
            os.killpg(run.pid, signal.SIGKILL)
    deadline = time.monotonic() + 10
    while any(alive(pid) for pid in workers) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(alive(pid) for pid in workers)
    return run, err, workers


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="reads the process tree from /proc")
def test_ctrl_c_stops_every_worker_and_a_rerun_resumes(tiny_model, small_plans, tmp_path):
    out = tmp_path / "out"
    command = evaluate_command(tiny_model, out)
    run, err, _ = stop_after_the_first_plan(command, out, lambda pid: os.killpg(pid, signal.SIGINT))
    assert run.returncode == 130 and err.strip().splitlines()[-1] == "Error: interrupted", err
    finished = plans_of(out)
    assert 1 <= len(finished) < 8  # the tests' RobotHow has 8 tasks
    # A rerun plans only what is missing: a mark on a finished plan survives it.
    first = next(iter(finished))
    lines = [json.dumps({**record, "steps": ["a mark"]} if key == first else record)
             for key, record in finished.items()]
    (out / "plans.jsonl").write_text("\n".join(lines) + "\n", encoding="utf-8")
    rerun = subprocess.run(command + ["--json"], capture_output=True, text=True, timeout=600)
    assert rerun.returncode == 0, rerun.stderr
    resumed = plans_of(out)
    assert len(resumed) == 8 and resumed[first]["steps"] == ["a mark"]
    assert json.loads(rerun.stdout)["summary"]["plan"]["tasks"] == 8


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="reads the process tree from /proc")
def test_sigterm_to_evaluate_alone_stops_its_workers_too(tiny_model, small_plans, tmp_path):
    # `kill PID` reaches the parent only. Before, it died at once (exit -15) and left each worker planning its
    # current task, for nothing, until it found its pipe closed.
    out = tmp_path / "out"
    run, err, _ = stop_after_the_first_plan(evaluate_command(tiny_model, out), out,
                                            lambda pid: os.kill(pid, signal.SIGTERM))
    assert run.returncode == 128 + signal.SIGTERM and "Traceback" not in err, err
    assert 1 <= len(plans_of(out)) < 8  # what was planned is kept, each record whole


def test_a_planner_that_cannot_be_built_in_the_workers_is_one_error_line(cli, tmp_path):
    code, out, err = cli("evaluate", "--dataset", "robothow", "--data", DATA / "robothow", "--planner", "plan",
                         "--backend", "no-such-backend", "--jobs", "2", "--limit", "2", "--out", tmp_path / "out",
                         *FAST)
    assert code == 1 and out == ""
    assert err.startswith("Error: ") and "no-such-backend" in err and err.count("\n") == 1
    assert (tmp_path / "out" / "plans.jsonl").read_text(encoding="utf-8") == ""
