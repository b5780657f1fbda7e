"""The request queue of ``plan-kg serve``: requests wait, at most ``queue_limit`` of them, for a fixed number of
planner worker processes (``plan_kg.workers.start``), each of which loads the models once.

One thread drives each worker: it takes the next waiting job, sends it down the worker's pipe and waits for the
reply. A full queue refuses a job at once (``Full``, the server's 503), a job cancelled while it waits (its
client went away) leaves the queue at once, and a job cancelled while it runs is finished and its result
dropped: stopping a worker mid-plan would cost a reload of the models. A worker that dies fails only the job it
held (``WorkerLost``) and is started again. What a worker reports of a job before its answer
(``plan_kg.workers.report``) is kept on the job, in order, for its client to take as it comes (``Job.take``).
"""

import collections
import logging
import math
import threading
import time
from collections.abc import Callable
from concurrent.futures import Future
from dataclasses import dataclass, field
from multiprocessing.connection import Connection
from multiprocessing.process import BaseProcess

from plan_kg import workers
from plan_kg.errors import PlanKGError
from plan_kg.serve.worker import PING

log = logging.getLogger("plan_kg")

RESTART_PAUSE = 5.0  # seconds between attempts to start a worker again whose models failed to load


class Full(Exception):
    """No room in the queue; ``retry_after`` is an estimate, in seconds, of when there will be."""

    def __init__(self, message: str, retry_after: int):
        super().__init__(message)
        self.retry_after = retry_after


class WorkerLost(Exception):
    """The worker process holding the job died; it is being started again."""


@dataclass(eq=False)
class Job:
    item: tuple
    future: Future = field(default_factory=Future)
    queued_at: float = field(default_factory=time.monotonic)
    started_at: float | None = None
    cancelled: bool = False
    # What the worker reported of the job so far, not yet taken; ``listener()`` is called (in the pool's thread)
    # as each comes, and all of them come before the future's result.
    reported: collections.deque = field(default_factory=collections.deque)
    listener: Callable[[], None] | None = None

    def progress(self, data) -> None:
        self.reported.append(data)
        if self.listener is not None:
            self.listener()

    def take(self) -> list:
        """What the worker reported since the last call, oldest first."""
        taken = []
        while self.reported:
            taken.append(self.reported.popleft())
        return taken


@dataclass(eq=False)
class Slot:
    channel: Connection
    process: BaseProcess
    job: Job | None = None


class Pool:
    def __init__(self, size: int, queue_limit: int, setup, args: tuple, work):
        if size < 1 or queue_limit < 0:
            raise PlanKGError("--workers must be at least 1 and --queue at least 0")
        self.size, self.queue_limit = size, queue_limit
        self.setup, self.args, self.work = setup, args, work
        self.slots: list[Slot] = []
        self.waiting: collections.deque[Job] = collections.deque()
        self.condition = threading.Condition()
        self.closing = False
        self.threads: list[threading.Thread] = []
        self.seconds = 10.0  # a running mean of a job's time, for Retry-After
        self.done = 0
        self.about: dict = {}  # what the workers loaded, from the first one's answer to PING

    def start(self) -> None:
        """Start the workers, all loading at once, and return when every one has loaded its models; a worker
        that cannot is a PlanKGError with its message (the others are stopped)."""
        started = workers.start(self.size, self.setup, self.args, self.work)
        self.slots = [Slot(channel, process) for channel, process in started.items()]
        try:
            for slot in self.slots:
                self.about = self._ping(slot)
        except BaseException:
            self.close()
            raise
        for slot in self.slots:
            thread = threading.Thread(target=self._drive, args=(slot,), name=f"worker-{slot.process.pid}",
                                      daemon=True)
            thread.start()
            self.threads.append(thread)

    def _ping(self, slot: Slot) -> dict:
        # The first item a worker gets waits for its setup: the reply says the models are loaded, or why not.
        try:
            slot.channel.send(PING)
            result, error = workers.receive(slot.channel)
        except (EOFError, OSError):
            slot.process.join(5)
            raise PlanKGError(f"a planner worker died while loading (exit code {slot.process.exitcode})") from None
        if error is not None:
            raise PlanKGError(error)
        if "error" in result:
            raise PlanKGError(result["error"])
        return result["ok"]

    def submit(self, item: tuple) -> Job:
        """Queue ``item``; ``Full`` at once when the queue is full (or no worker is running)."""
        with self.condition:
            if self.closing:
                raise Full("the server is stopping", 5)
            if not any(slot.process.is_alive() for slot in self.slots):
                raise Full("no planner worker is running: one is being started again", math.ceil(RESTART_PAUSE))
            idle = sum(slot.job is None and slot.process.is_alive() for slot in self.slots)
            if len(self.waiting) >= self.queue_limit + idle:  # idle workers take the first waiting jobs
                raise Full(f"the queue is full ({self.queue_limit} waiting, {self.size} planning)",
                           self._retry_after())
            job = Job(item)
            self.waiting.append(job)
            self.condition.notify()
            return job

    def _retry_after(self) -> int:
        # When the first waiting job will have started, roughly: each worker takes one job per mean duration.
        return max(1, math.ceil(self.seconds * (len(self.waiting) + 1) / self.size))

    def position(self, job: Job) -> int:
        """How many jobs wait before ``job`` (0: next), or -1 once it has started."""
        with self.condition:
            try:
                return self.waiting.index(job)
            except ValueError:
                return -1

    def cancel(self, job: Job) -> None:
        """The client of ``job`` went away: free its place in the queue, or drop its result when it comes."""
        with self.condition:
            job.cancelled = True
            if job in self.waiting:
                self.waiting.remove(job)
                job.future.cancel()

    def status(self) -> dict:
        with self.condition:
            return {
                "workers": self.size,
                "alive": sum(slot.process.is_alive() for slot in self.slots),
                "busy": sum(slot.job is not None for slot in self.slots),
                "queued": len(self.waiting),
                "queue_limit": self.queue_limit,
                "pids": [slot.process.pid for slot in self.slots],
                "done": self.done,
                "mean_seconds": round(self.seconds, 2),
            }

    def _next(self, slot: Slot) -> Job | None:
        with self.condition:
            while not self.waiting and not self.closing:
                self.condition.wait()
            if self.closing:
                return None
            job = self.waiting.popleft()
            job.started_at = time.monotonic()
            slot.job = job
            return job

    def _drive(self, slot: Slot) -> None:
        while (job := self._next(slot)) is not None:
            try:
                slot.channel.send(job.item)
                result, error = workers.receive(slot.channel, job.progress)
            except (EOFError, OSError):
                result, error = None, "lost"
            with self.condition:
                slot.job = None
                if error is None:
                    self.done += 1
                    assert job.started_at is not None
                    self.seconds += (time.monotonic() - job.started_at - self.seconds) / min(self.done, 10)
            if error is None:
                job.future.set_result(result)
                continue
            if self.closing:
                job.future.set_exception(WorkerLost("the server is stopping"))
                return
            # The worker died (killed, out of memory, a crash in native code): fail its job alone, start anew.
            slot.process.join(5)
            code = slot.process.exitcode
            log.error("planner worker %d died (exit code %s) during a request; starting another", slot.process.pid,
                      code)
            job.future.set_exception(WorkerLost(f"the planner worker died (exit code {code}) during this request; "
                                                "another is being started: try again"))
            self._restart(slot)

    def _restart(self, slot: Slot) -> None:
        while not self.closing:
            workers.stop({slot.channel: slot.process})
            (channel, process), = workers.start(1, self.setup, self.args, self.work).items()
            with self.condition:
                slot.channel, slot.process = channel, process
            try:
                self._ping(slot)
                log.warning("planner worker %d started in place of the one that died", process.pid)
                return
            except PlanKGError as error:
                log.error("a planner worker failed to start again: %s", error)
                time.sleep(RESTART_PAUSE)

    def close(self) -> None:
        """Refuse new jobs, fail the waiting ones, stop the workers."""
        with self.condition:
            self.closing = True
            waiting, self.waiting = list(self.waiting), collections.deque()
            self.condition.notify_all()
        for job in waiting:
            job.future.set_exception(WorkerLost("the server is stopping"))
        workers.stop({slot.channel: slot.process for slot in self.slots})
        for thread in self.threads:
            thread.join(workers.STOP_SECONDS)
