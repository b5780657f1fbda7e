"""Every call ``plan-kg serve`` makes into plan-kg's library, one small function each.

The server, its workers and its client reach the planner, the store, the simulator and the plugin host only
through these functions, so a change inside the planner (its stages, its settings, its plugin host) is a change
here alone. They use the planner's public pieces: ``plugins.get_planner``, ``Planner.with_settings``,
``Planner.plan``'s ``observe``, ``Settings.flat``, the settings' declarations, ``Plan.to_dict`` and the typed
``PlanState``. Names in, plain JSON-able data out.
"""

import copy
import typing
from collections.abc import Callable
from dataclasses import asdict, fields
from typing import Any

from plan_kg.errors import PlanKGError
from plan_kg.parsing import MAX_TASK_CHARS  # noqa: F401  (the server states it among its limits)

# Server-side bounds on per-request settings, on top of the planner's own checks: one request must not be able
# to ask for an hour of work (a million steps, every edge of the graph).
SETTING_LIMITS = {"max_steps": 50, "top_k": 100, "concept_ratio": 20, "retrieve": 20, "voters": 20, "width": 64,
                  "objects": 20}
# The arguments of ``get_planner`` that choose what loads; every other key of the server's options is a setting.
LOADING = ("backend", "model", "translator", "translator_model", "domain", "steps_file", "store", "store_options",
           "seed", "backend_options", "preset")


UNIONS = (typing.Union, type(int | None))  # Optional[X], and X | None


def check_options(options: dict) -> None:
    """The server's options (``get_planner``'s keyword arguments) checked before anything loads: every setting
    by its declaration, every backend option by its backend's; a PlanKGError names the first that is wrong."""
    from plan_kg import config, plugins
    from plan_kg.settings import Settings

    settings = {key: value for key, value in options.items() if key not in LOADING}
    Settings.resolve(plugins.step_selectors(), options.get("preset"), **settings)
    plugins.backend_options(config.setting("plan", "backend", options.get("backend")), options.get("backend_options"))


def build_planner(options: dict, domain: str | None = None, generation: bool = True):
    """A Planner made from names and options, as ``plan-kg plan`` makes one (``options`` are ``get_planner``'s
    keyword arguments); ``domain`` replaces the options' domain, and then the options' steps file is left out (it
    belongs to the server's own domain). ``generation=False``: the knowledge stages alone (no language model).
    Backends and translators load once per process, so a second planner shares the first one's models."""
    from plan_kg import plugins

    if domain is not None and domain != options.get("domain"):
        options = {**options, "domain": domain, "steps_file": None}
    return plugins.get_planner(**options, generation=generation)


def setting_types() -> dict[str, tuple[type, ...]]:
    """The planner's settings a request may change (every stage's, every step selector's options), with the JSON
    types each takes, read from the type hints of their declarations."""
    from plan_kg import plugins
    from plan_kg.settings import STAGE_SETTINGS

    kinds = [*STAGE_SETTINGS.values(), *(factory.options for factory in plugins.step_selectors().values())]
    types: dict[str, set[type]] = {}
    for kind in kinds:
        hints = typing.get_type_hints(kind)
        for item in fields(kind):
            types.setdefault(item.name, set()).update(json_types(hints[item.name]))
    order = (bool, int, float, str, type(None))
    return {name: tuple(kind for kind in order if kind in found) for name, found in types.items()}


def json_types(hint: Any) -> set[type]:
    """The JSON values a setting of type ``hint`` takes: a float takes an integer too, an optional one null."""
    found: set[type] = set()
    for kind in typing.get_args(hint) if typing.get_origin(hint) in UNIONS else (hint,):
        found.update({float: {int, float}}.get(kind, {kind}))
    return found


def describe(planner) -> dict:
    """What a planner loaded and the settings it plans with, for the server's health."""
    backend = planner.backend
    return {"backend": backend.name, "model": getattr(backend, "model_name", None) or getattr(backend, "model", None),
            "translator": planner.translator.name, "domain": planner.domain.name, "seed": planner.seed,
            "settings": planner.settings.flat()}


def resolved_settings(preset: str | None, given: dict) -> dict:
    """Every setting as ``plan-kg plan`` resolves it from its options (None: not given), the preset, config.toml
    and the defaults: what its client sends a server, so that the server's defaults do not count."""
    from plan_kg import plugins
    from plan_kg.settings import Settings

    return Settings.resolve(plugins.step_selectors(), preset, **given).flat()


def presets() -> list[str]:
    from plan_kg.settings import PRESETS

    return sorted(PRESETS)


def ablations() -> list[str]:
    from plan_kg.settings import ABLATIONS

    return list(ABLATIONS)


def for_request(planner, settings: dict, preset: str | None = None, ablation: list[str] | None = None,
                seed: int | None = None):
    """``planner`` with a request's settings: the preset's first, then the ablations', then ``settings`` (as
    ``plan --preset P --ablation A --hops 2`` orders them), checked by the planner's own rules; ``seed`` replaces
    the sampling seed. Where nothing changes it is ``planner`` itself, which keeps its pool's embeddings."""
    from plan_kg.settings import ABLATIONS, PRESETS

    changes = {**(PRESETS[preset] if preset else {}),
               **{key: value for name in ablation or [] for key, value in ABLATIONS[name].items()}, **settings}
    current = planner.settings.flat()
    changes = {key: value for key, value in changes.items() if key not in current or current[key] != value}
    if changes:
        planner = planner.with_settings(**changes)
    if seed is not None and seed != planner.seed:
        planner = copy.copy(planner)  # the same models, settings and pool
        planner.seed = seed
    return planner


Send = Callable[[str, dict], None]


def plan_json(planner, task: str, send: Send | None = None) -> dict:
    """The plan of ``task`` as ``plan-kg plan --json`` prints it; ``send(event, data)`` is told of each stage's
    result as the planner makes it (``Events``)."""
    return planner.plan(task, observe=Events(planner, send) if send else None).to_dict()


class Events:
    """The planner's ``observe``: the stream's events of one plan, sent as the stages finish. ``subgraph`` once the
    knowledge is made (the kept edges, P_G, P^_G and which edge gave which hint), a ``step`` for each record of
    the step loop as it is taken (and the record of why it stopped), ``consensus`` where it ran. A composite
    task's parts are planned in turn: each part's events say which (``part``, from 0)."""

    def __init__(self, planner, send: Send):
        self.planner, self.send = planner, send
        self.part, self.sent = -1, 0

    def __call__(self, event: str, state) -> None:
        if event == "parsing":  # a plan, or a part of a composite task's, begins
            self.part, self.sent = self.part + 1, 0
        elif event == "knowledge_translation":
            self.send("subgraph", {"part": self.part, "task": state.task, **knowledge(self.planner, state)})
        elif event in ("step", "selection") and state.written is not None:
            records = state.written.records
            for number in range(self.sent, len(records)):  # an opening step has a record and no "step" event
                self.send("step", {"part": self.part, "number": number + 1, **asdict(records[number])})
            self.sent = len(records)
        elif event == "consensus" and state.consensus is not None:
            self.send("consensus", {"part": self.part, **asdict(state.consensus)})


def knowledge(planner, state) -> dict:
    """The subgraph event: what the knowledge stages made of the task, with the links of each kept edge."""
    return {"entities": state.entities, "concepts": state.concepts, "seeds": state.seeds,
            "subgraph_edges": len(state.subgraph), "edges": [edge.to_dict() for edge in state.edges],
            "procedural_prompt": state.procedural, "admissible_prompt": state.hints, "room": state.room,
            "skipped_relations": state.skipped_relations, "links": edge_hints(planner, state),
            "hops": planner.settings.flat()["hops"]}


def edge_hints(planner, state) -> list[dict]:
    """For each kept edge (in order): the procedural sentences its relation operator makes of the edge itself (an
    operator that recurses reaches kept edges, which have their own entry), and the hints of P^_G those became,
    for the page's picture of which edge gave which hint. The planner keeps P_G as one list, not by edge: this
    runs each edge's operator again, as the knowledge_translation stage does."""
    settings = planner.settings.flat()
    symbolic, translated = settings["symbolic"], settings["knowledge_translation"]
    hints = set(state.hints)
    admissible = planner.admissible()
    links = []
    for kept in state.edges:
        edge = kept.edge
        if symbolic:
            operator = planner.operators.get(edge.relation)
            sentences = [s.strip() for s in (operator(edge, lambda concept: []) if operator else []) if s.strip()]
        else:
            sentences = [edge.tail]
        became = sentences
        if sentences and symbolic and translated and admissible is not None:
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


def quiet_threads() -> None:
    """One torch thread in the server process: its quick requests leave the cores to the planner workers."""
    from plan_kg.loading import set_threads

    set_threads(1)


def subgraph(planner, task: str) -> dict:
    """What the planner retrieves for ``task`` (its stages up to adaption), as ``plan-kg subgraph --json`` prints
    it; ``planner`` needs no language model (``build_planner(..., generation=False)``)."""
    from plan_kg.cli.kg import retrieved

    return retrieved(planner, task)


def close(planner) -> None:
    planner.store.close()


def execute(steps: list[str], scene: str | None = None) -> dict:
    """The simulator's verdict on each step, as ``plan-kg execute --json`` prints it; a step that is no
    VirtualHome script line is a PlanKGError naming it."""
    from plan_kg import plugins
    from plan_kg.execution import ConversionError, prepare, to_script
    from plan_kg.execution import execute as run

    for number, step in enumerate(steps, 1):
        try:
            to_script(step)
        except ConversionError as error:
            raise PlanKGError(f"step {number}: {error}") from None
    environment = prepare(None, scene, scenes=plugins.scene)
    result = run(steps, environment)
    return {**result.to_dict(), "scene": environment.scene, "added": environment.added,
            "presumed": environment.presumed}


def plugin_listing() -> list[dict[str, Any]]:
    """Every plugin, as ``plan-kg plugins --json`` lists them."""
    from plan_kg import plugins

    return plugins.listing()


def option_listing() -> dict[str, Any]:
    """Every setting and option with its type, default and help, and the ablations and presets, as ``plan-kg
    options --json`` lists them."""
    from plan_kg.cli.options import listing

    return listing()


def plan_from_dict(data: dict):
    """A Plan from its JSON (a server's answer), for the printing of ``plan-kg plan``: its ``to_dict()`` and
    ``trace`` are the JSON as it came, its ``state`` the typed fields the table and ``--explain`` read."""
    from plan_kg.planner import Plan

    class Answered(Plan):
        @property
        def trace(self) -> dict[str, Any]:
            return data["trace"]

        def to_dict(self) -> dict[str, Any]:
            return data

    state = state_from_trace(data["task"], data["trace"])
    state.timings = data["timings"]
    return Answered(data["task"], data["domain"], data["steps"], state, data["trace"]["settings"])


def state_from_trace(task: str, trace: dict, given=None):
    """The PlanState a trace was made from, as far as the trace holds it: the exemplars are their tasks alone
    there, the simulator's run its records, and the subgraph's edges a count (``subgraph_edges``): ``subgraph``
    is left empty (``with_subgraph`` fills it). A part's trace says neither its task nor, where it has none, its
    condition: both are its part of the whole task's condition (``given``)."""
    from plan_kg import parsing
    from plan_kg.conditions import Condition
    from plan_kg.datasets import Example
    from plan_kg.kg.edges import Edge
    from plan_kg.knowledge import AdaptedEdge
    from plan_kg.state import Consensus, PlanState
    from plan_kg.steps import StepLoopResult, StepRecord

    def condition(found: dict | None) -> Condition | None:
        if found is None:
            return None
        return Condition(found["task"], found["base"], found["place"], found["required"],
                         tuple(condition(part) for part in found["parts"]))  # type: ignore[misc]

    written = None
    if trace["steps"] or trace["stop_reason"]:
        records = [StepRecord(**record) for record in trace["steps"]]
        written = StepLoopResult([r.step for r in records if r.step], records, trace["stop_reason"])
    edges = [AdaptedEdge(Edge(e["head"], e["relation"], e["tail"], e["weight"], e["hop"], e["seed"]), e["cosine"],
                         e["adapted"]) for e in trace["edges"]]
    found = condition(trace["condition"]) or given
    parts = found.parts if found is not None else ()
    state = PlanState(task, condition=found, entities=trace["entities"],
                      concepts=trace["concepts"], seeds=trace["seeds"], edges=edges,
                      skipped_relations=trace["skipped_relations"], procedural=trace["procedural_prompt"],
                      hints=trace["admissible_prompt"], objects=trace["objects"], object_steps=trace["object_steps"],
                      goals=trace["goals"], required=trace["required"], room=trace["room"],
                      room_votes=trace["room_votes"], written=written, notes=trace["notes"],
                      programs=[Example(name, name, []) for name in trace["exemplars"]],
                      consensus=Consensus(**trace["consensus"]) if trace["consensus"] else None,
                      parts=[state_from_trace(parsing.normalize_task(part.task), part_trace, part)
                             for part, part_trace in zip(parts, trace.get("parts", []), strict=True)])
    if "execution" in trace:
        state.checker = Recorded(trace["execution"])  # type: ignore[assignment]
    return state


def with_subgraph(state, retrieved: dict) -> None:
    """Fill ``state.subgraph`` with the edges of ``retrieved`` (what ``subgraph`` gives of its task)."""
    from plan_kg.kg.edges import Edge

    state.subgraph = [Edge(e["head"], e["relation"], e["tail"], e["weight"], e["hop"], e["seed"])
                      for e in retrieved["edges"]]


class Recorded:
    """A simulator's run as the trace recorded it: what the plan command's table reads of a step checker."""

    seconds = 0.0

    def __init__(self, records: list[dict]):
        self.records = records

    def trace(self, plan_length: int) -> list[dict]:
        return self.records
