"""``plan-kg serve``: the planner loaded once, behind an HTTP JSON API and a web page (docs/serve.md).

It takes every planner option of ``plan-kg plan`` (the signature of ``plan`` is read, so the two never drift
apart: the settings' own options, ``--ablation``, ``-o KEY VALUE``), plus where to listen, the token, the
workers and the queue. Nothing heavy is imported until it runs: every other command builds the same command
line.
"""

import inspect
import ipaddress
import logging
import os
import signal
import socket
from typing import Any

import typer

from plan_kg import config
from plan_kg.cli import plan as plan_command
from plan_kg.cli.output import err_console
from plan_kg.cli.settings import ablation_changes, split_options
from plan_kg.errors import PlanKGError
from plan_kg.serve import DEFAULT_HOST, DEFAULT_PORT, TOKEN_ENV

# ``plan``'s parameters that are no planner option.
NOT_PLANNER = ("task", "explain", "json_output", "server", "no_server")
# ``plan``'s options that choose what loads (``get_planner``'s own arguments) rather than a setting.
LOADING = ("backend", "model", "translator", "translator_model", "domain", "steps_file", "store", "seed", "preset")


def planner_options(values: dict[str, Any]) -> dict[str, Any]:
    """``get_planner``'s keyword arguments from ``plan``'s options, made as ``plan`` makes them: the ``-o``
    settings, the ablations over them, the settings' own options over both; ``-o`` keys that are no setting are
    the backend's; an option left out (None) leaves its setting to config.toml and the default."""
    options: dict[str, Any] = {name: values[name] for name in LOADING if values.get(name) is not None}
    if values.get("db"):
        options["store_options"] = {"db": values["db"]}
    settings, options["backend_options"] = split_options(values.get("option"))
    named = {name: value for name, value in values.items()
             if name not in (*LOADING, "db", "option", "ablation") and value is not None}
    return {**options, **settings, **ablation_changes(values.get("ablation")), **named}


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:  # a host name: it may resolve to anything
        return False


def listen_socket(host: str, port: int) -> socket.socket:
    """A socket bound to host:port, not yet listening: a port in use fails now, before any model loads, and
    clients are refused (not left waiting) until the server is ready."""
    try:
        family, kind, proto, _, address = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)[0]
        sock = socket.socket(family, kind, proto)
    except (OSError, UnicodeError) as error:
        raise PlanKGError(f"cannot listen on {host}: {getattr(error, 'strerror', None) or error}") from None
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind(address)
    except OSError as error:
        sock.close()
        raise PlanKGError(f"cannot listen on {host}:{port}: {error.strerror}") from None
    return sock


def url_of(sock: socket.socket, host: str) -> str:
    port = sock.getsockname()[1]
    return f"http://[{host.strip('[]')}]:{port}" if ":" in host else f"http://{host}:{port}"


def _stop(_signal, _frame):
    raise SystemExit(0)  # SIGTERM while the models load: stop as Ctrl-C does, workers included


def serve(**values: Any) -> None:
    """Serve plans over HTTP: a JSON API under /v1 and a web page at /, with the models loaded once."""
    host = config.setting("serve", "host", values.pop("host"), DEFAULT_HOST)
    port = config.setting("serve", "port", values.pop("port"), DEFAULT_PORT)
    workers = config.setting("serve", "workers", values.pop("workers"), 1)
    queue = config.setting("serve", "queue", values.pop("queue"), 16)
    token = values.pop("token") or os.environ.get(TOKEN_ENV) or None
    loopback = is_loopback(host)
    if not loopback and not token:
        raise PlanKGError(f"--host {host} can be reached from other machines: give a token in {TOKEN_ENV} (or "
                          "--token), which every request must then carry")
    if workers < 1 or queue < 0:
        raise PlanKGError("--workers must be at least 1 and --queue at least 0")
    options = planner_options(values)
    from plan_kg.serve import library

    library.check_options(options)  # a bad setting or backend option fails now, before any model loads
    sock = listen_socket(host, port)
    url = url_of(sock, host)
    previous = signal.signal(signal.SIGTERM, _stop)
    pool = quick = None
    try:
        import uvicorn

        from plan_kg.serve import worker
        from plan_kg.serve.app import Quick, ServerConfig, create_app
        from plan_kg.serve.pool import Pool

        pool = Pool(workers, queue, worker.setup, (options,), worker.work)
        err_console.print(f"Loading models and the knowledge graph in {workers} worker process"
                          f"{'es' if workers > 1 else ''} ...")
        quick = Quick(options)
        warm = quick.start()  # this process's own planner (no language model) loads meanwhile
        pool.start()
        warm.result()
        import importlib.metadata

        about = {**pool.about, "version": importlib.metadata.version("plan-kg")}
        about.pop("pid", None)
        app = create_app(pool, quick, ServerConfig(token=token, loopback=loopback, about=about))
        logging.getLogger("plan_kg.serve").setLevel(logging.INFO)  # one line a request

        def ready() -> None:
            # stdout, alone on its line: scripts and tests wait for it.
            print(f"plan-kg serve: {url} ({workers} worker{'s' if workers > 1 else ''}, {about['backend']} "
                  f"{about['model']}, domain {about['domain']}); Ctrl-C stops it", flush=True)

        class Server(uvicorn.Server):
            async def startup(self, sockets=None):
                await super().startup(sockets)
                if self.started:
                    ready()

        Server(uvicorn.Config(app, log_level="warning", access_log=False, lifespan="on",
                              timeout_graceful_shutdown=5)).run(sockets=[sock])
    except KeyboardInterrupt:
        pass  # Ctrl-C: the normal way to stop a server
    except SystemExit as stop:  # SIGTERM (0), or uvicorn giving up at its start (its message is above)
        if stop.code not in (0, None):
            raise PlanKGError(f"the server could not start (exit code {stop.code})") from None
    finally:
        if pool is not None:
            pool.close()
        if quick is not None:
            quick.close()
        sock.close()
        signal.signal(signal.SIGTERM, previous)
    err_console.print("plan-kg serve: stopped")


def _signature() -> None:
    """``serve``'s options: its own, then ``plan``'s planner options."""
    own = [
        inspect.Parameter("host", inspect.Parameter.KEYWORD_ONLY, annotation=str, default=typer.Option(
            None, help=f"Address to listen on (default {DEFAULT_HOST}). Another than loopback needs a token.")),
        inspect.Parameter("port", inspect.Parameter.KEYWORD_ONLY, annotation=int, default=typer.Option(
            None, min=0, max=65535, help=f"Port to listen on (default {DEFAULT_PORT}; 0: any free one).")),
        inspect.Parameter("token", inspect.Parameter.KEYWORD_ONLY, annotation=str, default=typer.Option(
            None, help=f"The token every request must carry (Authorization: Bearer TOKEN); better given in "
                       f"{TOKEN_ENV}, which other users cannot read in the process list.", show_default=False)),
        inspect.Parameter("workers", inspect.Parameter.KEYWORD_ONLY, annotation=int, default=typer.Option(
            None, help="Planner worker processes, each loading the models once (default 1).")),
        inspect.Parameter("queue", inspect.Parameter.KEYWORD_ONLY, annotation=int, default=typer.Option(
            None, help="Requests that may wait for a worker; one more gets 503 (default 16).")),
    ]
    planner = [parameter.replace(kind=inspect.Parameter.KEYWORD_ONLY)
               for name, parameter in inspect.signature(plan_command.plan).parameters.items()
               if name not in NOT_PLANNER]
    serve.__signature__ = inspect.Signature(own + planner)  # type: ignore[attr-defined]
    serve.__annotations__ = {p.name: p.annotation for p in own + planner}


_signature()
