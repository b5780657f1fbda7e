"""What a planner worker process of ``plan-kg serve`` does: load the planner once, then answer one request at a
time (``plan_kg.workers`` runs it; ``plan_kg.serve.pool`` feeds it).

A reply is ``{"ok": value}``, or ``{"error": message, "status": code}``: a request's failure is answered, never
raised, so the worker (and the models it holds) outlives every request. A plan to stream reports its stages'
events as the planner makes them (``plan_kg.workers.report``), ahead of the reply.
"""

import logging
import os
import traceback

from plan_kg import workers
from plan_kg.errors import PlanKGError
from plan_kg.loading import set_threads
from plan_kg.serve import library

log = logging.getLogger("plan_kg")

PING = ("ping", None)


class Planners:
    """The worker's planners, one per domain: the server's own built at start, another domain's on its first
    request (sharing the loaded models: backends and translators load once per process)."""

    def __init__(self, options: dict, generation: bool = True):
        self.options, self.generation = options, generation
        self.default = options.get("domain")
        first = library.build_planner(options, generation=generation)
        self.by_domain = {self.default: first}
        if self.default is None:  # the default domain, named
            self.by_domain[first.domain.name] = first

    def get(self, domain: str | None):
        domain = domain or self.default
        if domain not in self.by_domain:
            self.by_domain[domain] = library.build_planner(self.options, domain, self.generation)
        return self.by_domain[domain]

    def close(self) -> None:
        for planner in set(self.by_domain.values()):
            library.close(planner)


def setup(options: dict) -> Planners:
    set_threads(1)  # one thread a worker, where no backend option says otherwise: the workers share the cores
    return Planners(options)


def work(planners: Planners, item: tuple) -> dict:
    kind, request = item
    try:
        if kind == "ping":  # the first item: its answer says that the models are loaded, and which
            return {"ok": {"pid": os.getpid(), **library.describe(planners.get(None))}}
        if kind == "plan":
            planner = library.for_request(planners.get(request.get("domain")), request.get("settings") or {},
                                          request.get("preset"), request.get("ablation"), request.get("seed"))
            send = (lambda event, data: workers.report((event, data))) if request.get("stream") else None
            return {"ok": {"plan": library.plan_json(planner, request["task"], send)}}
        return {"error": f"unknown work {kind!r}", "status": 500}
    except PlanKGError as error:  # the request's own fault: a setting out of range, an unknown scene
        return {"error": " ".join(str(error).split()), "status": 400}
    except Exception as error:  # a fault of the planner on this request: reported, and the worker goes on
        log.error("a request failed in worker %d: %s", os.getpid(), traceback.format_exc())
        return {"error": " ".join(f"{type(error).__name__}: {error}".split()), "status": 500}
