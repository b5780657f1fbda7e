"""``plan_kg.serve.pool``, the queue in front of the planner workers, with real worker processes doing cheap
work instead of planning (the work functions below): a full queue refuses at once, a cancelled job frees its
place, a worker that dies fails its own job alone and is replaced, a worker that cannot load is an error at
start. The server's own tests (test_serve.py) do the same through HTTP with the real model."""

import os
import time

import pytest

from plan_kg import workers as worker_processes
from plan_kg.errors import PlanKGError
from plan_kg.serve.pool import Full, Pool, WorkerLost

SECONDS = 30  # the most any one wait below may take, on a loaded machine


def ready(state):
    return state


def refuse(state):
    raise PlanKGError(f"cannot load {state}")


def work(state, item):
    kind, value = item
    if kind == "ping":
        return {"ok": {"pid": os.getpid(), "state": state}}
    if kind == "sleep":
        time.sleep(value)
        return {"ok": os.getpid()}
    if kind == "die":
        os._exit(3)
    if kind == "report":  # tells of its work as it goes, then answers
        for number in range(value):
            worker_processes.report(("step", number))
            time.sleep(0.2)
        return {"ok": value}
    return {"error": "unknown", "status": 500}


@pytest.fixture
def pool():
    made = []

    def make(size=1, queue=1, setup=ready, state="loaded"):
        created = Pool(size, queue, setup, (state,), work)
        made.append(created)
        created.start()
        return created

    yield make
    for created in made:
        created.close()


def wait_until(condition, seconds=SECONDS):
    deadline = time.monotonic() + seconds
    while not condition():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.05)


def test_a_full_queue_refuses_at_once_and_says_when_to_come_back(pool):
    workers = pool(size=1, queue=1)
    assert workers.about["state"] == "loaded"  # what the worker's answer to the first item said
    running = workers.submit(("sleep", 3))
    wait_until(lambda: workers.status()["busy"] == 1)
    waiting = workers.submit(("sleep", 0))
    started = time.monotonic()
    with pytest.raises(Full) as refused:
        workers.submit(("sleep", 0))
    assert time.monotonic() - started < 0.5
    assert refused.value.retry_after >= 1 and "queue is full" in str(refused.value)
    assert running.future.result(SECONDS)["ok"] == workers.status()["pids"][0]
    assert waiting.future.result(SECONDS)["ok"] == workers.status()["pids"][0]
    status = workers.status()
    assert (status["alive"], status["busy"], status["queued"], status["done"]) == (1, 0, 0, 2)


def test_a_cancelled_job_leaves_the_queue_and_a_running_one_is_finished(pool):
    workers = pool(size=1, queue=2)
    running = workers.submit(("sleep", 2))
    wait_until(lambda: workers.status()["busy"] == 1)
    first, second = workers.submit(("sleep", 0)), workers.submit(("sleep", 0))
    assert workers.position(first) == 0 and workers.position(second) == 1
    workers.cancel(first)
    assert workers.status()["queued"] == 1 and workers.position(second) == 0
    assert first.future.cancelled()
    workers.submit(("sleep", 0))  # the freed place is taken
    workers.cancel(running)  # started: it runs to its end, its result for nobody
    assert running.future.result(SECONDS)["ok"]
    assert second.future.result(SECONDS)["ok"]


def test_a_worker_that_dies_fails_its_own_job_and_is_replaced(pool):
    workers = pool(size=2, queue=4)
    before = set(workers.status()["pids"])
    doomed = workers.submit(("die", None))
    with pytest.raises(WorkerLost, match="died"):
        doomed.future.result(SECONDS)
    wait_until(lambda: workers.status()["alive"] == 2 and set(workers.status()["pids"]) != before)
    assert len(set(workers.status()["pids"]) & before) == 1  # the other one kept going
    results = [workers.submit(("sleep", 0)) for _ in range(3)]
    assert all(job.future.result(SECONDS)["ok"] in workers.status()["pids"] for job in results)


def test_a_worker_that_cannot_load_stops_the_start_with_its_message(pool):
    with pytest.raises(PlanKGError, match="cannot load the model"):
        pool(size=2, setup=refuse, state="the model")


def test_a_closed_pool_refuses_and_fails_what_waited(pool):
    workers = pool(size=1, queue=2)
    workers.submit(("sleep", 2))
    wait_until(lambda: workers.status()["busy"] == 1)
    waiting = workers.submit(("sleep", 0))
    workers.close()
    with pytest.raises(WorkerLost):
        waiting.future.result(SECONDS)
    with pytest.raises(Full, match="stopping"):
        workers.submit(("sleep", 0))
    assert workers.status()["alive"] == 0


def test_what_a_worker_reports_comes_as_it_is_made_and_before_the_answer(pool):
    workers = pool(size=1, queue=1)
    heard: list = []
    job = workers.submit(("report", 4))
    job.listener = lambda: heard.append(time.monotonic())
    wait_until(lambda: len(heard) >= 1)
    assert not job.future.done()  # the first report came while the work went on
    assert job.future.result(SECONDS) == {"ok": 4}
    assert job.take() == [("step", number) for number in range(4)] and job.take() == []
    assert len(heard) >= 3 and heard[-1] - heard[0] >= 0.3  # (the first may come before the listener is set)


def test_a_batch_run_drops_what_workers_report():
    results: dict = {}
    worker_processes.run(2, ready, ("loaded",), work, [("report", 2), ("sleep", 0), ("report", 1)],
                         lambda index, result: results.update({index: result}))
    assert results[0] == {"ok": 2} and results[2] == {"ok": 1} and set(results) == {0, 1, 2}
