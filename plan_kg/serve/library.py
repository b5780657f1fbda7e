"""Every call ``plan-kg serve`` makes into plan-kg's library, one small function each.

The server, its workers and its client reach the planner, the store, the simulator and the plugin layer only
through these functions, so a change inside the planner (its stages, its settings, its plugin host) is a change
here alone. Names in, plain JSON-able data out.
"""

from dataclasses import asdict, fields
from typing import Any

from plan_kg.errors import PlanKGError
from plan_kg.parsing import MAX_TASK_CHARS  # noqa: F401  (the server states it among its limits)

# Server-side bounds on per-request settings, on top of the planner's own checks: one request must not be able
# to ask for an hour of work (a million steps, every edge of the graph).
SETTING_LIMITS = {"max_steps": 50, "top_k": 100, "concept_ratio": 20, "retrieve": 20, "voters": 20, "width": 64}


def build_planner(options: dict, domain: str | None = None):
    """A Planner made from names and options, as ``plan-kg plan`` makes one (``options`` are its keyword
    arguments); ``domain`` replaces the options' domain, and then the options' steps file is left out (it
    belongs to the server's own domain). The domain's steps are embedded before it returns."""
    from plan_kg import Planner

    if domain is not None and domain != options.get("domain"):
        options = {**options, "domain": domain, "steps_file": None}
    planner = Planner(**options)
    planner.admissible()
    return planner


def setting_types() -> dict[str, tuple[type, ...]]:
    """The planner's settings a request may change, with the JSON types each takes."""
    from plan_kg import Settings

    types: dict[str, tuple[type, ...]] = {}
    for field in fields(Settings):
        default = field.default
        if isinstance(default, bool):
            types[field.name] = (bool,)
        elif isinstance(default, int):
            types[field.name] = (int,)
        elif isinstance(default, float):
            types[field.name] = (int, float)
        else:  # str, or None for an optional name (scene)
            types[field.name] = (str, type(None))
    return types


def describe(planner) -> dict:
    """What a planner loaded and the settings it plans with, for the server's health."""
    backend = planner.backend
    return {"backend": backend.name, "model": getattr(backend, "model_name", None) or getattr(backend, "model", None),
            "translator": planner.translator_name, "domain": planner.domain.name, "seed": planner.seed,
            "settings": asdict(planner.settings)}


def resolved_settings(preset: str | None, given: dict) -> dict:
    """Every setting as ``plan-kg plan`` resolves it from its options (None: not given), the preset,
    config.toml and the defaults: what its client sends a server, so that the server's defaults do not count."""
    from plan_kg import Settings

    try:
        return asdict(Settings.resolve(preset, **{key: value for key, value in given.items() if value is not None}))
    except TypeError as error:
        raise PlanKGError(str(error)) from None


def presets() -> list[str]:
    from plan_kg.planner import PRESETS

    return sorted(PRESETS)


def with_settings(planner, changes: dict, preset: str | None = None, seed: int | None = None):
    """``planner`` with a request's settings: the preset's first, then ``changes`` (as ``plan --preset P
    --hops 2`` resolves them), checked by the planner's own rules; ``seed`` replaces the sampling seed."""
    from plan_kg import Settings
    from plan_kg.planner import PRESETS

    changes = {**(PRESETS[preset] if preset else {}), **changes}
    if changes:
        try:
            Settings.resolve(**{**asdict(planner.settings), **changes})  # the planner's range checks
            planner = planner.with_settings(**changes)
        except TypeError as error:
            raise PlanKGError(str(error)) from None
    if seed is not None and seed != planner.seed:
        planner = planner.with_settings()
        planner.seed = seed
    return planner


def plan_json(planner, task: str) -> dict:
    """The plan of ``task`` as ``plan-kg plan --json`` prints it."""
    return planner.plan(task).to_dict()


def edge_hints(planner, plan: dict) -> list[dict]:
    """For each kept edge of a plan's trace (in order): the procedural sentences its relation operator makes of
    the edge itself (an operator that recurses reaches kept edges, which have their own entry), and the hints of
    P^_G those became, for the page's picture of which edge gave which hint."""
    from plan_kg.kg.edges import Edge

    trace = plan["trace"]
    settings = trace["settings"]
    hints = set(trace["admissible_prompt"])
    admissible = planner.admissible()
    links = []
    for record in trace["edges"]:
        edge = Edge(record["head"], record["relation"], record["tail"], record["weight"], record["hop"],
                    record["seed"])
        if settings["symbolic"]:
            operator = planner.operators.get(edge.relation)
            sentences = [s.strip() for s in (operator(edge, lambda concept: []) if operator else []) if s.strip()]
        else:
            sentences = [edge.tail]
        became = sentences
        if sentences and settings["symbolic"] and settings["knowledge_translation"] and admissible is not None:
            became = [match.step for match in admissible.match(sentences)]
        links.append({"sentences": sentences, "hints": [h for h in dict.fromkeys(became) if h in hints]})
    return links


def normalize_task(task: str) -> str:
    """The task as the planner reads it; an empty, wordless or too long task is a PlanKGError."""
    from plan_kg import parsing

    return parsing.normalize_task(task)


def domain_names() -> list[str]:
    """The domains a request may name: registered ones only, never a path on the server."""
    from plan_kg import plugins

    return plugins.names("domains")


def scene_names() -> list[str]:
    from plan_kg import plugins

    return plugins.names("scenes")


def open_store(name: str | None, db: str | None):
    """The graph store the server's options name, as ``plan-kg subgraph`` opens it."""
    from plan_kg.cli.kg import open_cli_store

    return open_cli_store(name, db)


def subgraph(store, task: str, hops: int | None = None, top_k: int | None = None) -> dict:
    """The task's entities and the household subgraph around them, as ``plan-kg subgraph --json`` prints it."""
    from plan_kg import config, parsing
    from plan_kg.knowledge import HOUSEHOLD_RELATIONS

    entities = parsing.entities(task)
    found = store.find_concepts(entities)
    seeds = list(dict.fromkeys(concept for concept in found.values() if concept))
    edges = store.subgraph(seeds, relations=list(HOUSEHOLD_RELATIONS), hops=config.setting("plan", "hops", hops, 3),
                           top_k=config.setting("plan", "top_k", top_k, 10))
    return {
        "task": task,
        "entities": entities,
        "concepts": found,
        "edges": [{"head": e.head, "relation": e.relation, "tail": e.tail, "weight": e.weight, "hop": e.hop,
                   "seed": e.seed} for e in edges],
    }


def execute(steps: list[str], scene: str | None = None) -> dict:
    """The simulator's verdict on each step, as ``plan-kg execute --json`` prints it; a step that is no
    VirtualHome script line is a PlanKGError naming it."""
    from plan_kg.execution import ConversionError, prepare, to_script
    from plan_kg.execution import execute as run

    for number, step in enumerate(steps, 1):
        try:
            to_script(step)
        except ConversionError as error:
            raise PlanKGError(f"step {number}: {error}") from None
    environment = prepare(None, scene)
    result = run(steps, environment)
    return {**result.to_dict(), "scene": environment.scene, "added": environment.added,
            "presumed": environment.presumed}


def plugin_listing() -> list[dict[str, Any]]:
    """Every plugin, as ``plan-kg plugins --json`` lists them."""
    from plan_kg import plugins

    return plugins.listing()


def plan_from_dict(data: dict):
    """A Plan from its JSON (a server's answer), for the printing of ``plan-kg plan``."""
    from plan_kg import Plan

    return Plan(**data)
