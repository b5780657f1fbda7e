"""The HTTP application of ``plan-kg serve`` (FastAPI, served by uvicorn): the JSON API under ``/v1``, its
OpenAPI schema at ``/v1/openapi.json``, and the page at ``/`` with its assets under ``/static``.

Every error is ``{"error": "one line"}`` with a 4xx where the request is at fault and a 5xx where the server
is; a message never repeats the request's input (it may be huge, or hold a secret). Planning goes to the
worker pool (``plan_kg.serve.pool``); a subgraph and a simulator run are quick and run in this process, on
one thread of their own (``Quick``: the sqlite store's connection belongs to the thread that opened it), with
a planner of the knowledge stages alone (no language model).
"""

import asyncio
import hmac
import json
import logging
import math
import time
from collections.abc import Mapping
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from importlib.resources import files
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import HTMLResponse, JSONResponse, Response, StreamingResponse
from pydantic import BaseModel, ConfigDict, Field
from starlette.exceptions import HTTPException
from starlette.staticfiles import StaticFiles

from plan_kg.errors import PlanKGError
from plan_kg.serve import API, library
from plan_kg.serve.pool import Full, Job, Pool, WorkerLost
from plan_kg.serve.worker import Planners

MAX_BODY = 256 * 1024  # bytes; a plan with its whole trace is about 20 KB
MAX_STEPS_EXECUTED = 100
MAX_STEP_CHARS = 500
MAX_QUICK = 32  # subgraph and execute requests waiting for their thread at once
DRAIN = 4 * 1024 * 1024  # bytes of a refused body read and dropped, so that its client reads the refusal
POLL = 0.25  # seconds between looks at a waiting request's client and place in the queue
LOOPBACK_NAMES = {"127.0.0.1", "localhost", "::1"}
PUBLIC = ("/", "/favicon.ico")  # with /static/...: the page and its assets hold no data, need no token
PAGE_HEADERS = {
    "Content-Security-Policy": "default-src 'self'; img-src 'self' data:; frame-ancestors 'none'",
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "no-referrer",
}


@dataclass
class ServerConfig:
    token: str | None = None
    loopback: bool = True  # bound to a loopback address: then only loopback Host headers are answered
    about: dict = field(default_factory=dict)  # what the workers loaded (backend, model, domain, settings)


class ErrorOut(BaseModel):
    error: str = Field(description="What was wrong, in one line.")


class PlanRequest(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)
    task: str = Field(description="The task, e.g. 'Watch TV' (at most 500 characters).", examples=["Watch TV"])
    domain: str | None = Field(None, description="A registered domain (GET /v1/health lists them); default: the "
                                                 "server's. Never a file: a steps file comes from the server's "
                                                 "own command line or config.")
    settings: dict[str, Any] = Field(default_factory=dict, description="Planner settings to change for this "
                                     "request, by name, e.g. {\"max_steps\": 5, \"adaption\": false}; GET "
                                     "/v1/health lists them with the server's values, GET /v1/options with their "
                                     "types and help.")
    preset: str | None = Field(None, description="A preset applied before the settings: 'paper'.")
    ablation: list[str] = Field(default_factory=list, description="Ablations (named sets of setting changes, as "
                                "plan --ablation), applied after the preset and before the settings, e.g. "
                                "[\"no-adaption\"]; GET /v1/options lists them.")
    seed: int | None = Field(None, description="Seed of sampling (PLAN decodes greedily).")


class PlanOut(BaseModel):
    """What ``plan-kg plan --json`` prints."""

    task: str
    domain: str
    steps: list[str]
    trace: dict
    timings: dict[str, float]


class SubgraphRequest(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)
    task: str = Field(examples=["Watch TV"])
    domain: str | None = Field(None, description="A registered domain; default: the server's.")
    settings: dict[str, Any] = Field(default_factory=dict, description="Planner settings, as a plan request takes "
                                     "them: those of the subgraph and adaption stages count, e.g. {\"hops\": 2, "
                                     "\"top_k\": 5}.")


class ExecuteRequest(BaseModel):
    # A plan as /v1/plan returns it is accepted as it is: what is not needed here is ignored.
    model_config = ConfigDict(extra="ignore", strict=True)
    steps: list[str] = Field(description="The plan's steps, e.g. [\"walk to living_room\", \"switch on tv\"].")
    scene: str | None = Field(None, description="A registered scene (GET /v1/plugins); default TrimmedTestScene1.")


ERRORS: dict[int | str, dict[str, Any]] = {
    code: {"model": ErrorOut, "description": text}
    for code, text in ((400, "Bad input"), (401, "Missing or wrong token"), (413, "Body too large"),
                       (415, "Body is not JSON"), (503, "Queue full or no worker: see Retry-After"))
}


log = logging.getLogger("plan_kg.serve")


def create_app(pool: Pool, quick: "Quick", config: ServerConfig):
    """The ASGI application: FastAPI's, behind the ``Guard``. ``quick`` has started (``Quick.start``); its owner
    closes it, as it closes ``pool``."""
    app = FastAPI(title="plan-kg", version=config.about.get("version", ""), docs_url=None, redoc_url=None,
                  openapi_url=f"{API}/openapi.json",
                  description="PLAN, the neuro-symbolic procedural planner, as a service. Errors are "
                              "{\"error\": \"one line\"}.")

    @app.exception_handler(PlanKGError)
    async def bad_input(request: Request, error: PlanKGError):
        return failure(400, str(error))

    @app.exception_handler(RequestValidationError)
    async def invalid(request: Request, error: RequestValidationError):
        return failure(400, validation_message(error.errors()))

    @app.exception_handler(HTTPException)
    async def http_error(request: Request, error: HTTPException):
        message = {404: f"no such path: {request.url.path[:100]}",
                   405: f"{request.method} is not allowed on {request.url.path[:100]}"}.get(error.status_code)
        return failure(error.status_code, message or str(error.detail), error.headers)

    @app.exception_handler(Exception)
    async def crashed(request: Request, error: Exception):  # a bug here: one line out, the trace in the log
        return failure(500, f"internal error: {type(error).__name__}")

    @app.get(f"{API}/health", summary="Whether the server is up, what it loaded, its queue and its limits")
    async def health() -> dict:
        status = pool.status()
        return {
            "status": "ok" if status["alive"] else "degraded",
            **config.about,
            "domains": library.domain_names(),
            "presets": library.presets(),
            "ablations": library.ablations(),
            "pool": status,
            "limits": {"body_bytes": MAX_BODY, "task_chars": library.MAX_TASK_CHARS,
                       "steps_executed": MAX_STEPS_EXECUTED, "step_chars": MAX_STEP_CHARS,
                       "settings": library.SETTING_LIMITS},
        }

    @app.get(f"{API}/plugins", summary="Every plugin, as plan-kg plugins --json lists them")
    async def plugins() -> dict:
        return {"plugins": library.plugin_listing()}

    @app.get(f"{API}/options", summary="Every setting and option, its type, default and help, and the ablations "
                                       "and presets, as plan-kg options --json lists them")
    async def options() -> dict:
        return library.option_listing()

    @app.post(f"{API}/plan", response_model=PlanOut, responses=ERRORS,
              summary="Plan a task: the same JSON as plan-kg plan --json")
    async def plan(body: PlanRequest, request: Request):
        job = submit(pool, plan_item(body, stream=False))
        try:
            reply = await finished(pool, job, request)
        except Disconnected:
            return Response(status_code=204)  # nobody reads it
        except WorkerLost as error:
            return failure(503, str(error), {"Retry-After": "5"})
        if "error" in reply:
            return failure(reply["status"], reply["error"])
        return JSONResponse(reply["ok"]["plan"], headers=job_headers(job))

    @app.post(f"{API}/plan/stream", responses=ERRORS,
              summary="Plan a task, as server-sent events: queued, started, subgraph, step (one per step), "
                      "consensus, then plan (what /v1/plan returns), or error")
    async def plan_stream(body: PlanRequest):
        job = submit(pool, plan_item(body, stream=True))
        return StreamingResponse(stream(pool, job), media_type="text/event-stream",
                                 headers={"Cache-Control": "no-store", "X-Accel-Buffering": "no"})

    @app.post(f"{API}/subgraph", responses=ERRORS,
              summary="What the planner retrieves for a task (its stages up to adaption): every edge of the "
                      "subgraph, the kept ones marked, as plan-kg subgraph --json prints it")
    async def subgraph(body: SubgraphRequest) -> dict:
        task = library.normalize_task(body.task)
        check_domain(body.domain)
        settings = check_settings(body.settings)
        return await quick.run(lambda planners: library.subgraph(
            library.for_request(planners.get(body.domain), settings), task))

    @app.post(f"{API}/execute", responses=ERRORS,
              summary="Run a plan in VirtualHome's simulator: the verdict on each step, as plan-kg execute --json")
    async def execute(body: ExecuteRequest) -> dict:
        steps = check_steps(body.steps)
        if body.scene is not None and body.scene not in library.scene_names():
            raise PlanKGError(f"unknown scene {body.scene[:100]!r}; choose from: {', '.join(library.scene_names())}")
        return await quick.run(lambda planners: library.execute(steps, body.scene))

    static = files("plan_kg.serve").joinpath("static")

    @app.get("/", include_in_schema=False)
    async def page():
        return HTMLResponse(static.joinpath("index.html").read_text(encoding="utf-8"), headers=PAGE_HEADERS)

    app.mount("/static", StaticFiles(packages=[("plan_kg.serve", "static")]), name="static")
    return Guard(app, config)


def failure(status: int, message: str, headers: Mapping[str, str] | None = None) -> JSONResponse:
    return JSONResponse({"error": " ".join(str(message).split())}, status_code=status, headers=headers)


def validation_message(errors) -> str:
    """One line for the first thing pydantic found wrong, without the input it saw."""
    first = errors[0] if errors else {}
    kind = first.get("type", "")
    where = ".".join(str(part) for part in first.get("loc", ()) if part != "body")
    if kind == "json_invalid":
        return f"the body is not valid JSON: {first.get('ctx', {}).get('error', 'decode error')}"
    if not where and kind in ("missing", "model_attributes_type"):
        return "the body must be a JSON object"
    if kind == "missing":
        return f"{where!r} is missing"
    if kind == "extra_forbidden":
        return f"unknown field {where!r}"
    return f"{where}: {first.get('msg', 'invalid')}" if where else str(first.get("msg", "invalid body"))


def check_settings(settings: dict) -> dict:
    """A request's settings by name, of the right JSON types and within this server's limits (the planner
    checks their ranges too)."""
    types = library.setting_types()
    for name, value in settings.items():
        if name not in types:
            raise PlanKGError(f"unknown setting {name[:100]!r}; choose from: {', '.join(sorted(types))}")
        allowed = types[name]
        wrong = isinstance(value, bool) != (bool in allowed) or not isinstance(value, allowed)
        if wrong or (isinstance(value, float) and not math.isfinite(value)):
            kinds = {bool: "true or false", int: "an integer", float: "a number", str: "a string", type(None): "null"}
            said = [kinds[kind] for kind in allowed if not (kind is int and float in allowed)]
            raise PlanKGError(f"setting {name!r} takes {' or '.join(said)}")
        limit = library.SETTING_LIMITS.get(name)
        if limit is not None and value is not None and value > limit:
            raise PlanKGError(f"setting {name!r} is at most {limit} on this server")
        if name == "scene" and value is not None and value not in library.scene_names():
            raise PlanKGError(f"unknown scene {value[:100]!r}; choose from: {', '.join(library.scene_names())}")
    return settings


def check_domain(domain: str | None) -> None:
    if domain is not None and domain not in library.domain_names():
        raise PlanKGError(f"unknown domain {domain[:100]!r}; choose from: {', '.join(library.domain_names())}")


def plan_item(body: PlanRequest, stream: bool) -> tuple:
    """The work item of a plan request, checked as far as this process can (the worker checks the rest)."""
    task = library.normalize_task(body.task)
    check_domain(body.domain)
    if body.preset is not None and body.preset not in library.presets():
        raise PlanKGError(f"unknown preset {body.preset[:100]!r}; choose from: {', '.join(library.presets())}")
    for name in body.ablation:
        if name not in library.ablations():
            raise PlanKGError(f"unknown ablation {name[:100]!r}; choose from: {', '.join(library.ablations())}")
    return ("plan", {"task": task, "domain": body.domain, "settings": check_settings(body.settings),
                     "preset": body.preset, "ablation": body.ablation, "seed": body.seed, "stream": stream})


def check_steps(steps: list[str]) -> list[str]:
    steps = [" ".join(step.split()) for step in steps]
    if not any(steps):
        raise PlanKGError("the plan has no steps")
    if len(steps) > MAX_STEPS_EXECUTED:
        raise PlanKGError(f"the plan has {len(steps)} steps; the most is {MAX_STEPS_EXECUTED}")
    for number, step in enumerate(steps, 1):
        if len(step) > MAX_STEP_CHARS:
            raise PlanKGError(f"step {number} is {len(step)} characters long; the most is {MAX_STEP_CHARS}")
    return [step for step in steps if step]


class Disconnected(Exception):
    pass


def submit(pool: Pool, item: tuple) -> Job:
    try:
        return pool.submit(item)
    except Full as full:
        raise HTTPException(503, str(full), headers={"Retry-After": str(full.retry_after)}) from None


async def finished(pool: Pool, job: Job, request: Request) -> dict:
    """The job's reply; a client that goes away while it waits cancels it (``Disconnected``)."""
    reply = asyncio.wrap_future(job.future)
    try:
        while True:
            done, _ = await asyncio.wait({reply}, timeout=POLL)
            if done:
                return reply.result()
            if await request.is_disconnected():
                raise Disconnected
    except (Disconnected, asyncio.CancelledError):
        pool.cancel(job)
        raise


def job_headers(job: Job) -> dict:
    now = time.monotonic()
    started = job.started_at or now
    return {"X-Queue-Seconds": f"{started - job.queued_at:.3f}", "X-Plan-Seconds": f"{now - started:.3f}"}


def event(name: str, data: Any) -> str:
    return f"event: {name}\ndata: {json.dumps(data, ensure_ascii=False)}\n\n"


async def stream(pool: Pool, job: Job):
    """The events of one plan, each as it happens: ``queued`` (again as it moves up), ``started``, then what the
    worker reports as the planner makes it (``subgraph``, a ``step`` each, ``consensus``: ``library.Events``),
    then ``plan``, or ``error``."""
    loop = asyncio.get_running_loop()
    wake = asyncio.Event()

    def listener() -> None:  # called in the pool's thread
        loop.call_soon_threadsafe(wake.set)

    job.listener = listener
    reply = asyncio.wrap_future(job.future)
    try:
        position = None
        while True:
            wake.clear()
            reported = job.take()  # before the position: a job that reported has started
            now = pool.position(job)
            if now != position:
                position = now
                yield event("started", {}) if now < 0 else event("queued", {"position": now})
            for name, data in reported:
                yield event(name, data)
            if reply.done():
                break
            woken = asyncio.ensure_future(wake.wait())
            await asyncio.wait({reply, woken}, timeout=POLL, return_when=asyncio.FIRST_COMPLETED)
            woken.cancel()
        for name, data in job.take():  # the last ones come just before the answer
            yield event(name, data)
        try:
            answer = reply.result()
        except WorkerLost as error:
            yield event("error", {"error": str(error), "status": 503})
            return
        if "error" in answer:
            yield event("error", {"error": answer["error"], "status": answer["status"]})
            return
        yield event("plan", answer["ok"]["plan"])
    finally:
        job.listener = None
        pool.cancel(job)  # a client gone before the end frees its place; after the end this changes nothing


class Quick:
    """One thread for the quick requests (subgraph, execute), holding the planners it built from the server's
    options: the knowledge stages alone, no language model (``Planners``, one per domain)."""

    def __init__(self, options: dict):
        self.options = options
        self.executor = ThreadPoolExecutor(max_workers=1, thread_name_prefix="quick")
        self.planners: Planners | None = None
        self.pending = 0
        self.closed = False

    def start(self) -> Future:
        """Build the planner and retrieve a first subgraph in the quick thread, now: ready means ready (the store
        opened, the tagger and the translator loaded before the first request, and a store that cannot open is
        the command's one-line error). The future's result says it is done."""
        return self.executor.submit(self.call, lambda planners: library.subgraph(planners.get(None), "warm up"))

    def call(self, work):
        if self.planners is None:
            library.quiet_threads()
            self.planners = Planners(self.options, generation=False)
        return work(self.planners)

    async def run(self, work):
        if self.pending >= MAX_QUICK:
            raise HTTPException(503, "too many subgraph and execute requests at once", headers={"Retry-After": "1"})
        self.pending += 1
        try:
            return await asyncio.wrap_future(self.executor.submit(self.call, work))
        finally:
            self.pending -= 1

    def close(self) -> None:
        """Close the stores, in their own thread, and stop it (once)."""
        if self.closed:
            return
        self.closed = True

        def close_store():
            if self.planners is not None:
                self.planners.close()

        self.executor.submit(close_store)
        self.executor.shutdown(wait=True)


class Guard:
    """In front of the app: the Host a loopback server answers, the token, JSON bodies only, the body limit
    (413 before the app reads a byte more than ``MAX_BODY``), and one log line a request: method, path (never
    the query string, where a careless client might put a token), status and seconds."""

    def __init__(self, app, config: ServerConfig):
        self.app, self.config = app, config

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        started, status = time.perf_counter(), 0

        async def logged(message):
            nonlocal status
            if message["type"] == "http.response.start":
                status = message["status"]
            await send(message)

        try:
            await self.guarded(scope, receive, logged)
        finally:
            log.info("%s %s %s %.3fs", scope["method"], scope["path"][:200], status or "-",
                     time.perf_counter() - started)

    async def guarded(self, scope, receive, send):
        headers = {key.decode("latin-1").lower(): value.decode("latin-1") for key, value in scope["headers"]}
        path, method = scope["path"], scope["method"]
        refusal = self.refuse(headers, path, method)
        if refusal is not None:
            return await refuse(refusal, scope, receive, send)
        if method not in ("POST", "PUT", "PATCH"):
            return await self.app(scope, receive, send)
        body = bytearray()
        while True:
            message = await receive()
            if message["type"] == "http.disconnect":
                return
            body += message.get("body", b"")
            if len(body) > MAX_BODY:
                return await refuse(too_large(), scope, receive, send, drain=bool(message.get("more_body")))
            if not message.get("more_body"):
                break
        replayed = False

        async def replay():
            nonlocal replayed
            if not replayed:
                replayed = True
                return {"type": "http.request", "body": bytes(body), "more_body": False}
            return await receive()  # after the body: the client's disconnect, if it goes

        return await self.app(scope, replay, send)

    def refuse(self, headers: dict, path: str, method: str) -> Response | None:
        if self.config.loopback:
            # A page elsewhere can make a browser send requests to 127.0.0.1 under another name (DNS rebinding):
            # a loopback server answers its loopback names alone.
            host = headers.get("host", "")
            name = host[1:].partition("]")[0] if host.startswith("[") else host.rpartition(":")[0] or host
            if name.lower() not in LOOPBACK_NAMES:
                return failure(400, "this server answers only to 127.0.0.1, localhost or [::1]")
        if self.config.token and not (path in PUBLIC or path.startswith("/static/")):
            scheme, _, given = headers.get("authorization", "").partition(" ")
            if scheme.lower() != "bearer" or not hmac.compare_digest(given.strip().encode(),
                                                                     self.config.token.encode()):
                return failure(401, "missing or wrong token: send the header Authorization: Bearer TOKEN",
                               {"WWW-Authenticate": "Bearer"})
        if method in ("POST", "PUT", "PATCH"):
            if headers.get("content-type", "").split(";")[0].strip().lower() != "application/json":
                return failure(415, "send the body as JSON, with the header Content-Type: application/json")
            length = headers.get("content-length")
            if length is not None and not length.isdigit():
                return failure(400, "bad Content-Length")
            if length is not None and int(length) > MAX_BODY:
                return too_large()
        return None


async def refuse(response: Response, scope, receive, send, drain: bool = True) -> None:
    """Send a refusal, having first read and dropped what the client still sends of its body (up to ``DRAIN``
    bytes): a server that closes a connection with unread data resets it, and the client, still sending, would
    see the reset instead of the answer. The connection is closed after."""
    dropped = 0
    try:
        while drain and dropped < DRAIN:
            message = await asyncio.wait_for(receive(), 2)
            if message["type"] != "http.request":
                return  # the client went away
            dropped += len(message.get("body", b""))
            if not message.get("more_body"):
                break
    except TimeoutError:
        pass
    response.headers["Connection"] = "close"
    await response(scope, receive, send)


def too_large() -> JSONResponse:
    return failure(413, f"the body is larger than {MAX_BODY // 1024} KB")
