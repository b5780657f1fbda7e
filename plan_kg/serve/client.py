"""How ``plan-kg plan`` uses a running ``plan-kg serve``: with the standard library alone, so that its own start-up
stays a fraction of a second (no torch, no transformers; a test looks at ``sys.modules``).

The server is the one ``--server URL`` or ``PLAN_KG_SERVER`` names, which must answer, or else the default
address, used when a plan-kg server answers there and passed over when nothing listens. Options that choose
models or files (``--model``, ``--db``, a domain's file ...) cannot travel: the server plans with its own.
"""

import json
import urllib.error
import urllib.request
from pathlib import Path

from plan_kg.errors import PlanKGError
from plan_kg.serve import API, DEFAULT_HOST, DEFAULT_PORT, SERVER_ENV, TOKEN_ENV


class NeedsToken(PlanKGError):
    pass


PROBE_SECONDS = 1.0  # the default address: how long a look for a server there may take
PLAN_SECONDS = 900.0  # how long a plan's answer may keep the connection silent (a long queue, a long plan)


def server_url(given: str | None, no_server: bool) -> tuple[str | None, bool]:
    """The server to try, and whether the user named it (then it must answer). ``PLAN_KG_SERVER=""`` means
    none, as ``--no-server`` does (the test suite sets it, so that a server running beside it goes unused)."""
    import os

    from plan_kg import config

    if no_server:
        return None, False
    if given:
        return given.rstrip("/"), True
    if os.environ.get(SERVER_ENV) == "":
        return None, False
    return f"http://{DEFAULT_HOST}:{config.setting('serve', 'port', None, DEFAULT_PORT)}", False


def looks_like_file(domain: str | None) -> bool:
    # As plan_kg.plugins.domain tells a name from a file: a file stays with the command that names it.
    if not domain:
        return False
    return Path(domain).suffix.lower() in (".json", ".txt") or "/" in domain or Path(domain).exists()


def plan_on_server(server: str | None, no_server: bool, task: str, *, domain: str | None, settings: dict,
                   seed: int | None, preset: str | None, local_only: dict, explain: bool = False):
    """The Plan a server made of ``task``, or None: plan here (no server, or options only this process can
    use). ``settings`` are the ones given (its options, ``--ablation``, ``-o``), by name; ``local_only`` maps each
    option that cannot travel to its value (unset: None, False or empty).

    Every setting is sent as this command resolves it (its options, the preset, config.toml, the defaults), so
    the server's own defaults do not change the plan: it is the one this command makes, with the server's
    models (named on stderr). With ``explain``, the subgraph of the task (or of each part of a composite one)
    comes too, from ``/v1/subgraph`` with the plan's settings: the plan's trace holds the subgraph's size alone."""
    url, named = server_url(server, no_server)
    if url is None:
        return None
    from plan_kg import config

    domain = config.setting("plan", "domain", domain)  # as get_planner reads it, so config.toml's counts here
    kept = [name for name, value in local_only.items() if value] + (["--domain FILE"] if looks_like_file(domain)
                                                                     else [])
    if kept:
        if named:
            raise PlanKGError(f"{', '.join(kept)} cannot be sent to a server, which plans with its own models and "
                              "files: leave it out, or plan here with --no-server")
        return None
    health = serving(url, named)
    if health is None:
        return None
    from plan_kg.cli.output import err_console
    from plan_kg.serve.library import plan_from_dict, resolved_settings, with_subgraph

    body = {"task": task, "domain": domain, "seed": seed, "settings": resolved_settings(preset, settings)}
    err_console.print(f"Planning on the server at {url} ({health.get('backend')} {health.get('model')}) ...")
    with err_console.status("planning", spinner="dots"):
        plan = plan_from_dict(call(url, "/plan", body, PLAN_SECONDS))
        for state in (plan.state.parts or [plan.state]) if explain else []:
            with_subgraph(state, call(url, "/subgraph", {"task": state.task, "domain": domain,
                                                         "settings": body["settings"]}, PLAN_SECONDS))
    return plan


def serving(url: str, named: bool) -> dict | None:
    """The health of the plan-kg server at ``url``; None where none answers and none was named."""
    try:
        health = call(url, "/health", None, PROBE_SECONDS if not named else 30)
    except NeedsToken:
        raise  # a plan-kg server that wants a token: say so rather than plan here behind its back
    except PlanKGError:
        if named:
            raise
        return None
    if isinstance(health, dict) and "pool" in health:
        return health
    if named:
        raise PlanKGError(f"no plan-kg server answers at {url}: something else does")
    return None


def call(url: str, path: str, body: dict | None, timeout: float):
    """GET (no body) or POST JSON to ``url/v1/path``: the answer's JSON, or a PlanKGError with the server's
    one-line message."""
    import os

    headers = {"Accept": "application/json"}
    token = os.environ.get(TOKEN_ENV)
    if token:
        headers["Authorization"] = f"Bearer {token}"
    data = None
    if body is not None:
        data = json.dumps(body).encode("utf-8")
        headers["Content-Type"] = "application/json"
    request = urllib.request.Request(url + API + path, data=data, headers=headers)
    try:
        with urllib.request.urlopen(request, timeout=timeout) as response:
            return json.loads(response.read())
    except urllib.error.HTTPError as error:
        if error.code == 401:
            raise NeedsToken(f"the server at {url} needs its token: set {TOKEN_ENV}, or plan here with --no-server") \
                from None
        raise PlanKGError(refusal(url, error)) from None
    except (urllib.error.URLError, OSError, ValueError) as error:
        reason = getattr(error, "reason", error)
        raise PlanKGError(f"no plan-kg server answers at {url} ({reason}): start one with plan-kg serve, or plan "
                          "here with --no-server") from None


def refusal(url: str, error: urllib.error.HTTPError) -> str:
    try:
        message = json.loads(error.read()).get("error") or error.reason
    except (ValueError, AttributeError, OSError):
        message = error.reason
    if error.code == 503:
        wait = error.headers.get("Retry-After", "a few")
        return f"the server at {url} is busy ({message}): try again in {wait} s, or plan here with --no-server"
    return f"the server at {url} refused the task: {message}"
