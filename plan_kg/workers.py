"""Work items in N worker processes, the results back in this process as each finishes (``evaluate --jobs``).

Each worker is a fresh process ("spawn": it inherits no loaded model, thread pool or database connection from
this one), sets itself up once (``setup(*args)``, e.g. loading a model) and is then sent one item at a time,
the next whenever it is free, so a slow item never holds up the others. Processes rather than threads for every
backend: a local model plans in parallel only so, and with an HTTP backend N workers keep N requests in
flight without asking any plugin (store, translator, backend) to be thread-safe.

A worker may tell of an item before its answer: ``report(data)`` inside ``work`` sends a ``Progress``, which
``receive`` hands to its caller's callback (``plan-kg serve`` streams a plan's stages and steps so); ``run``
drops such messages.

Workers ignore SIGINT: Ctrl-C reaches the whole process group, and this process alone decides what it means.
Whatever ends the run here (Ctrl-C, SIGTERM, an error, a worker that died) terminates every worker before
``run`` returns or raises: SIGTERM reaches this process alone (``kill PID``), and would otherwise end it at
once and leave the workers planning on.
"""

import contextlib
import multiprocessing
import signal
import threading
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from multiprocessing.connection import Connection, wait
from multiprocessing.process import BaseProcess
from typing import Any

from plan_kg.errors import PlanKGError

STOP_SECONDS = 10  # how long a worker told to stop may take before it is killed

_channel: Connection | None = None  # in a worker process: its end of the pipe, for ``report``


@dataclass(frozen=True)
class Progress:
    """A message a worker sends about the item it works on, ahead of the item's answer."""

    data: Any


def report(data: Any) -> None:
    """From inside ``work`` in a worker process: send ``data`` (picklable) to the caller now, ahead of the item's
    answer. Outside a worker it does nothing."""
    if _channel is not None:
        _channel.send(Progress(data))


def receive(channel: Connection, on_progress: Callable[[Any], None] | None = None) -> tuple[Any, str | None]:
    """The answer of the item a worker works on, ``(result, None)`` or ``(None, error message)``; the progress it
    reports on the way goes to ``on_progress`` as it comes (dropped where None). EOFError: the worker died."""
    while isinstance(message := channel.recv(), Progress):
        if on_progress is not None:
            on_progress(message.data)
    return message


def _stop(_signal, _frame):
    # SIGTERM ends a worker, or the run, as an exit, not a kill: exit handlers and ``finally`` blocks run, and
    # the locks its libraries made (tqdm's, torch's) are released rather than reported as leaked.
    raise SystemExit(128 + signal.SIGTERM)


def _worker(setup: Callable, args: tuple, work: Callable, channel) -> None:
    global _channel
    _channel = channel
    signal.signal(signal.SIGTERM, _stop)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if hasattr(signal, "pthread_sigmask"):  # blocked by the parent until now
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM})
    try:
        state = setup(*args)
        while (item := channel.recv()) is not None:
            channel.send((work(state, item), None))
    except Exception as error:  # sent as a message: any exception travels so, whether it pickles or not
        channel.send((None, str(error) if isinstance(error, PlanKGError) else f"{type(error).__name__}: {error}"))


def run(jobs: int, setup: Callable, args: tuple, work: Callable, items: Sequence,
        on_result: Callable[[int, Any], None]) -> None:
    """``on_result(i, work(state, items[i]))`` for every item, ``state = setup(*args)`` once in each of ``jobs``
    worker processes. ``setup`` and ``work`` must be module-level functions and ``args`` and the items
    picklable. An exception that ``work`` lets out stops the run as a PlanKGError with its message."""
    # A pipe each, the next item sent to whichever worker is free: no shared queue that a terminated worker
    # could leave locked, and a worker that dies shows as its pipe's end.
    workers: dict[Connection, BaseProcess] = {}
    busy: dict = {}
    upcoming = iter(range(len(items)))
    # Signal handlers can only be set from the main thread; a run started from another thread keeps them.
    handles_sigterm = threading.current_thread() is threading.main_thread()
    if handles_sigterm:
        previous_sigterm = signal.signal(signal.SIGTERM, _stop)
    try:
        workers.update(start(min(jobs, len(items)), setup, args, work))
        for channel in workers:
            index = next(upcoming)
            channel.send(items[index])
            busy[channel] = index
        while busy:
            for channel in wait(list(busy)):  # type: ignore[assignment]  # wait() gives back what it is given
                try:
                    message = channel.recv()
                except EOFError:
                    workers[channel].join(5)
                    code = workers[channel].exitcode
                    raise PlanKGError(f"a worker process died (exit code {code}) before its work was done") from None
                if isinstance(message, Progress):  # nobody here asked for it
                    continue
                result, error = message
                if error is not None:
                    raise PlanKGError(error)
                on_result(busy.pop(channel), result)
                following = next(upcoming, None)
                channel.send(None if following is None else items[following])
                if following is not None:
                    busy[channel] = following
    finally:
        stop(workers)
        if handles_sigterm:
            signal.signal(signal.SIGTERM, previous_sigterm)


def start(jobs: int, setup: Callable, args: tuple, work: Callable) -> dict[Connection, BaseProcess]:
    """``jobs`` worker processes, each running ``state = setup(*args)`` and then ``work(state, item)`` for every
    item sent down its pipe, answering ``(result, None)`` (after any ``Progress`` it reports: read the answer with
    ``receive``) or, once, ``(None, error message)`` before it ends: ``{pipe: process}``. ``run`` uses them for a
    batch, ``plan-kg serve`` (``plan_kg.serve.pool``) for requests. May be called from any thread; ``stop`` ends
    them."""
    context = multiprocessing.get_context("spawn")
    started: dict[Connection, BaseProcess] = {}
    # Started with SIGINT and SIGTERM blocked, which they inherit, so that a Ctrl-C while a worker is still
    # importing cannot kill it with a traceback before it has set SIGINT aside, and a SIGTERM to stop it waits
    # until its handler is set. This process acts on a signal that came meanwhile once all have started, not
    # in the middle of starting one (which would leave it failing to read what it was sent, with a traceback);
    # blocking is not enough here, since a library's own threads (OpenBLAS's) take the signal for it. The
    # workers already started are stopped whatever ends the start.
    blocked = hasattr(signal, "pthread_sigmask")
    try:
        with _signals_held():
            if blocked:
                previous = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
            try:
                for _ in range(jobs):
                    channel, far_end = context.Pipe()
                    worker = context.Process(target=_worker, args=(setup, args, work, far_end), daemon=True)
                    worker.start()
                    far_end.close()
                    started[channel] = worker
            finally:
                if blocked:
                    signal.pthread_sigmask(signal.SIG_SETMASK, previous)
    except BaseException:
        stop(started)
        raise
    return started


@contextlib.contextmanager
def _signals_held() -> Iterator[None]:
    """SIGINT and SIGTERM noted rather than acted on inside the block, and acted on as it ends (handlers can be
    changed in the main thread alone; a signal is acted on there, so another thread needs no holding)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []
    previous = {sig: signal.signal(sig, lambda number, _frame: caught.append(number))
                for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler if handler is not None else signal.SIG_DFL)
        for number in dict.fromkeys(caught):
            signal.raise_signal(number)


def stop(workers: dict[Connection, BaseProcess]) -> None:
    """Terminate the workers of ``start`` (SIGTERM, then SIGKILL after ``STOP_SECONDS``) and close their pipes."""
    for worker in workers.values():
        if worker.is_alive():
            worker.terminate()
    for channel, worker in workers.items():
        worker.join(STOP_SECONDS)
        if worker.is_alive():  # stuck where Python cannot raise (inside a long native call)
            worker.kill()
            worker.join()
        channel.close()
