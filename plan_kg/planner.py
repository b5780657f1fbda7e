"""The PLAN planner: one task through the stages of ``STAGES``, with a trace a reader can follow.

``STAGES`` names them in order, for the plan's timings, ``plan --explain`` and docs/architecture.md (a section
each, a test checks): the entities (``parsing``) mapped to concepts and expanded into a subgraph by the store;
edge-wise adaption (``knowledge``); symbolic structuring (``symbolic``) into P_G, translated into admissible
steps P^_G (``translate``); the exemplars (``retrieval``); with ``execute``, the simulator; the step loop
(``steps``): prompt aggregation, the choice of each step by a step selector (``selection``), the stop rule.

The default configuration retrieves the ``retrieve`` most similar programs of the domain's pool as the
exemplars (``retrieval``) and lets the model choose each step among a shortlist of admissible steps
(selector ``score``); ``preset="paper"`` is the paper's method as first implemented here: the domain's
hand-written exemplar, free generation translated to the nearest admissible step (selector ``generate``).
"""

import copy
import threading
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, fields, replace
from functools import lru_cache
from typing import Any

from plan_kg import config, parsing, plugins
from plan_kg.consensus import agreement, most_agreed
from plan_kg.datasets import Example
from plan_kg.domains import Domain
from plan_kg.errors import PlanKGError
from plan_kg.knowledge import (
    HOUSEHOLD_RELATIONS,
    RETRIEVAL_WIDTH,
    actionable,
    adapt,
    by_weight,
    concept_budget,
    room_of,
    select,
    task_room,
)
from plan_kg.retrieval import Pool, check_retrieve_by
from plan_kg.selection import admissible_program, display, programs_prompt
from plan_kg.steps import write_plan
from plan_kg.symbolic import structure
from plan_kg.translate import AdmissibleSteps

# The stages of a plan, in order: (name in the timings and the docs, the modules that do it).
STAGES: tuple[tuple[str, str], ...] = (
    ("parsing", "parsing"),
    ("retrieval", "kg"),
    ("adaption", "knowledge"),
    ("knowledge_translation", "symbolic, translate"),
    ("exemplar_retrieval", "retrieval"),
    ("execution", "execution"),
    ("selection", "steps, selection"),
)
STAGE_NAMES = tuple(name for name, _ in STAGES)


@dataclass
class Settings:
    """The paper's hyperparameters (Lu et al. 2023) and the ablation switches; ``[plan]`` in config.toml."""

    hops: int = 3
    top_k: int = 10  # edges kept after adaption
    max_steps: int = 20
    threshold: float = 0.7
    concept_ratio: int = 3
    cosine_threshold: float = 0.4
    edge_threshold: float = 0.6
    adaption: bool = True
    symbolic: bool = True
    knowledge_translation: bool = True
    # Beyond the paper (docs/results.md measures each):
    knowledge: bool = True  # the knowledge prompt at all (hints in the prompt and among the candidates)
    domain_hints: bool = True  # only hints the domain can act on; the room the graph places the task in
    selector: str = "score"  # a step selector plugin: score (choose among admissible steps) or generate
    retrieve: int = 3  # programs retrieved from the domain's pool as exemplars; 0: its hand-written one
    retrieve_by: str = "task"  # what the task is compared with: the pool's task names, or their programs' text
    repeat_penalty: float = 1.0  # score: subtracted once per earlier use of a step
    length_stop: bool = True  # score: stop at the median length of the retrieved programs
    width: int = 8  # score: candidates scored in full each step (the likeliest first words)
    hints_in_prompt: bool = False  # score: the hints as a "Hints:" line too, not only as candidates
    hint_bonus: float = 1.0  # score: added to a hint's score (a prior for knowledge over the programs)
    skip_loops: bool = True  # a step that would go round a loop gives way to the next candidate
    stop_on_repeat: bool = True  # in a domain of distinct steps (WikiHow), a step already in the plan ends it
    consensus: bool = True  # of the model's plan and the retrieved programs, the one agreeing most with the rest
    voters: int = 5  # consensus: the programs nearest the task by their text also vote (those not in the prompt)
    # Planning with the simulator (docs/execution.md): each chosen step runs in VirtualHome's evolving graph
    # before it is accepted, and one that fails gives way to the selector's next candidate.
    execute: bool = False
    scene: str | None = None  # the scene of --execute when no task environment is given (TrimmedTestScene1)

    @classmethod
    def resolve(cls, preset: str | None = None, **given) -> "Settings":
        unknown = set(given) - {f.name for f in fields(cls)}
        if unknown:
            raise TypeError(f"unknown planner settings: {', '.join(sorted(unknown))}")
        preset = config.setting("plan", "preset", preset)
        if preset is not None and preset not in PRESETS:
            raise PlanKGError(f"unknown preset {preset!r}; choose from: {', '.join(PRESETS)}")
        # Given options win, then the preset, then config.toml, then the defaults.
        given = {**(PRESETS[preset] if preset else {}), **{k: v for k, v in given.items() if v is not None}}
        settings = cls(**{f.name: config.setting("plan", f.name, given.get(f.name), f.default) for f in fields(cls)})
        if not 1 <= settings.hops <= 3:
            raise PlanKGError("hops must be 1, 2 or 3")
        if settings.max_steps < 1 or settings.top_k < 1 or settings.concept_ratio < 1:
            raise PlanKGError("max_steps, top_k and concept_ratio must be at least 1")
        if settings.retrieve < 0 or settings.voters < 0:
            raise PlanKGError("retrieve and voters must be 0 or more")
        check_retrieve_by(settings.retrieve_by)  # before any model is loaded
        return settings

    @property
    def voting(self) -> int:
        """How many voters to retrieve: only the consensus hears them."""
        return self.voters if self.consensus else 0


# The paper's PLAN as this project first implemented it (the README's earlier tables).
PRESETS = {"paper": {"selector": "generate", "retrieve": 0, "domain_hints": False, "skip_loops": False,
                     "stop_on_repeat": False, "consensus": False, "voters": 0}}
# The ablations: settings changed from PLAN's (``evaluate --ablation NAME`` runs the planner plan-NAME).
ABLATIONS: dict[str, dict[str, Any]] = {
    "no-adaption": {"adaption": False},
    "no-symbolic": {"symbolic": False},
    "no-knowledge-translation": {"knowledge_translation": False},
    "no-knowledge": {"knowledge": False},
    "generate": {"selector": "generate"},
    "no-length-stop": {"length_stop": False},
    "no-repeat-penalty": {"repeat_penalty": 0.0},
    "hints-in-prompt": {"hints_in_prompt": True},
    "no-domain-knowledge": {"domain_hints": False, "hint_bonus": 0.0},
    "no-skip-loops": {"skip_loops": False},
    "no-stop-on-repeat": {"stop_on_repeat": False},
    "no-consensus": {"consensus": False},
    "no-voters": {"voters": 0},
    "retrieve-by-program": {"retrieve_by": "program"},  # not an ablation: the other retrieval, measured
}


@dataclass
class Plan:
    task: str
    domain: str
    steps: list[str]
    trace: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return asdict(self)


def in_background(work: Callable[[], object]) -> Callable[[], object]:
    """Start ``work`` in a thread; the returned call waits for its result or raises its error.

    A daemon thread, so that Ctrl-C during loading ends the process instead of waiting for the work."""
    outcome: dict = {}

    def run() -> None:
        try:
            outcome["result"] = work()
        except BaseException as error:  # re-raised in the caller's thread
            outcome["error"] = error

    thread = threading.Thread(target=run, daemon=True)
    thread.start()

    def result():
        thread.join()
        if "error" in outcome:
            raise outcome["error"]
        return outcome["result"]

    return result


@lru_cache(maxsize=4)
def _admissible(domain: Domain, translator_name: str | None, translator_model: str | None) -> AdmissibleSteps:
    # Keyed on the frozen Domain, so a second plan in the same process reuses the embedded step set.
    return AdmissibleSteps(domain.steps or (), plugins.translator(translator_name, translator_model))


def opening_in(program: Example, room: str, rooms: tuple[str, ...]) -> Example:
    """``program`` opening with a walk to ``room`` where it opens with a walk to another room: the graph says
    where the task happens, the retrieved program how it goes."""
    first = program.steps[0] if program.steps else ""
    if first.lower().startswith("walk to ") and room_of(first[len("walk to "):], rooms) not in (None, room):
        return replace(program, steps=[display(f"walk to {room}"), *program.steps[1:]])
    return program


class Planner:
    def __init__(
        self,
        backend: str | None = None,
        model: str | None = None,
        translator: str | None = None,
        translator_model: str | None = None,
        domain: str | None = None,
        steps_file: str | None = None,
        store: str | None = None,
        store_options: dict | None = None,
        seed: int | None = 0,
        exemplar: bool = True,
        backend_options: dict | None = None,
        preset: str | None = None,
        **settings,
    ):
        self.settings = Settings.resolve(preset, **settings)
        self.seed = seed
        parsing.check_tagger()
        # Names are checked before any model loads, so a typo fails in a second, not after a minute.
        backend_name = config.setting("plan", "backend", backend)
        backend_factory = plugins.backend_factory(backend_name)
        backend_options = plugins.backend_options(backend_name, backend_options)
        self.translator_name = config.setting("plan", "translator", translator, plugins.DEFAULT_TRANSLATOR)
        plugins.check_translator(self.translator_name)
        self.translator_model = config.setting("plan", "translator_model", translator_model)
        self.domain = plugins.domain(config.setting("plan", "domain", domain, "robothow"), steps_file)
        self.exemplar = self.domain.exemplar if exemplar else None
        self.store = plugins.store(store, **(store_options or {}))
        self.translator = plugins.translator(self.translator_name, self.translator_model)
        # The domain's steps are embedded (first run) or read from the cache while the language model loads.
        # Only this overlaps, after one embedding here has done the translator's own lazy imports: importing
        # transformers from two threads at once can fail in its lazy module.
        self.translator.embed(["warm up"])
        admissible = in_background(self.admissible)
        self.backend = backend_factory(model=config.setting("plan", "model", model), **backend_options)
        admissible()
        self.operators = plugins.relation_operators()
        self.notes: list[str] = []
        scores = hasattr(self.backend, "score")
        if settings.get("selector") is None and self.settings.selector == "score" and not scores:
            # An API backend gives no scores of given text: its default is the paper's selector.
            self.settings = replace(self.settings, selector="generate")
            self.notes.append(f"the {self.backend.name!r} backend cannot score steps: the generate selector wrote them")
        self.selector = plugins.step_selector(self.settings.selector, **asdict(self.settings))
        self._pool: Pool | None = None

    def with_settings(self, **changes) -> "Planner":
        """A planner sharing this one's models and store, with some settings changed (ablations, presets)."""
        other = copy.copy(self)
        other.settings = replace(self.settings, **changes)
        other.selector = plugins.step_selector(other.settings.selector, **asdict(other.settings))
        return other

    def retrieve(self, task: str, k: int, by: str | None = None) -> list[Example]:
        """The programs of the ``k`` pool tasks most similar to ``task``, most similar last."""
        if self._pool is None:
            self._pool = Pool(list(self.domain.programs), self.translator)
        by = by or self.settings.retrieve_by
        return self._pool.nearest(Example("task", task, []), k, exclude_own=False, by=by)[::-1]

    def admissible(self) -> AdmissibleSteps | None:
        if self.domain.steps is None:
            return None
        return _admissible(self.domain, self.translator_name, self.translator_model)

    def plan(self, task: str, exemplar: str | None = None, programs: list[Example] | None = None,
             voters: list[Example] | None = None, accept=None, environment=None) -> Plan:
        """Plan ``task``. ``programs`` (most similar last) and the consensus's ``voters`` replace the ones
        retrieved from the domain's pool, as evaluation does to keep the task under test out; ``exemplar`` (a
        program in the prompt format) replaces the exemplar text made from them (the paper preset: the
        domain's one-shot example).
        ``accept(step, steps)`` may refuse a step (an executor): the selector's next candidate is taken. With
        ``execute``, a step must also run in ``environment`` (a ``plan_kg.execution.Environment``; default the
        bare scene), as evaluation does in each task's prepared environment."""
        s = self.settings
        timings: dict[str, float] = {}
        clock = time.perf_counter()

        def lap(name: str) -> None:
            assert name in STAGE_NAMES, name  # a new stage goes into STAGES and docs/architecture.md
            nonlocal clock
            now = time.perf_counter()
            timings[name] = timings.get(name, 0.0) + now - clock
            clock = now

        task = parsing.normalize_task(task)
        entities = parsing.entities(task)
        lap("parsing")

        concepts = self.store.find_concepts(entities) if s.knowledge else {}
        seeds = list(dict.fromkeys(c for c in concepts.values() if c))
        edges = []
        if seeds:
            edges = self.store.subgraph(seeds, relations=HOUSEHOLD_RELATIONS, hops=s.hops, top_k=RETRIEVAL_WIDTH)
        lap("retrieval")

        if s.adaption:
            ranked = adapt(task, edges, self.translator, s.cosine_threshold, s.edge_threshold)
        else:
            ranked = by_weight(edges)
        rooms = self.domain.rooms if s.domain_hints else ()
        if s.domain_hints:
            ranked = [a for a in ranked if actionable(a.edge, rooms)]
        kept = select(ranked, s.top_k, concept_budget(task, s.concept_ratio))
        room: str | None = None
        votes: dict = {}
        if rooms and seeds:
            places = self.store.subgraph(seeds, relations=["AtLocation"], hops=1, top_k=4 * RETRIEVAL_WIDTH)
            room, votes = task_room(places, seeds, rooms)
        lap("adaption")

        admissible = self.admissible()
        skipped = {}
        if s.symbolic:
            structured = structure([a.edge for a in kept], self.operators)
            procedural, skipped = structured.sentences, dict(structured.skipped)
        else:
            procedural = list(dict.fromkeys(a.edge.tail for a in kept))  # raw concept nodes
        translated = procedural
        if s.symbolic and s.knowledge_translation and admissible is not None and procedural:
            matches = admissible.match(procedural)
            if s.domain_hints:  # a hint whose nearest step is far from it is not that step
                matches = [m for m in matches if m.score >= s.threshold]
            translated = list(dict.fromkeys(m.step for m in matches))
        walk = f"walk to {room}" if room else None
        if walk and (admissible is None or walk in admissible.steps):
            translated = [walk] + [hint for hint in translated if hint != walk]  # the opening walk first
        lap("knowledge_translation")

        if programs is None:
            programs = self.retrieve(task, s.retrieve) if s.retrieve and self.domain.programs else []
        if voters is None:
            voters = self.retrieve(task, s.voting, by="program") if s.voting and self.domain.programs else []
        in_prompt = {program.task for program in programs}
        voters = [voter for voter in voters if voter.task not in in_prompt]
        if room:
            programs = [opening_in(program, room, rooms) for program in programs]
            voters = [opening_in(voter, room, rooms) for voter in voters]
        if exemplar is None:
            exemplar = programs_prompt(programs) if programs else self.exemplar
        lap("exemplar_retrieval")

        checker = None
        if s.execute:
            from plan_kg.execution import prepare
            from plan_kg.execution.checker import StepChecker

            checker = StepChecker(environment or prepare(scene=s.scene), done=self.domain.done)
            given = accept
            accept = checker if given is None else (lambda step, steps: given(step, steps) and checker(step, steps))
            lap("execution")
        written = write_plan(
            task,
            self.backend,
            admissible,
            translated,
            exemplar=exemplar,
            programs=programs,
            selector=self.selector,
            max_steps=s.max_steps,
            threshold=s.threshold,
            seed=self.seed,
            done=self.domain.done,
            accept=accept,
            skip_loops=s.skip_loops,
            distinct=s.stop_on_repeat and self.domain.distinct_steps,
        )
        timings.update(written.timings)
        steps, consensus = written.steps, None
        if s.consensus and programs and admissible is not None and accept is None:
            # A plan an executor checked step by step is kept as it is.
            started = time.perf_counter()

            def as_steps(program: Example) -> list[str]:
                return admissible_program(program, admissible, s.threshold)[: s.max_steps]

            candidates = [steps] + [as_steps(program) for program in programs]
            scores = agreement(candidates, [as_steps(voter) for voter in voters])
            chosen = most_agreed(scores)
            steps = candidates[chosen]
            consensus = {"candidates": ["model"] + [p.task for p in programs], "agreement": scores,
                         "voters": [voter.task for voter in voters],
                         "chosen": "model" if chosen == 0 else programs[chosen - 1].task,
                         "model_steps": written.steps}
            timings["selection"] += time.perf_counter() - started
        if checker is not None:
            timings["execution"] += checker.seconds  # the simulator's time, outside the selector's
        timings["total"] = sum(timings.values())
        notes = list(self.notes)
        if s.knowledge and not seeds:
            notes.append("no known concept in the task: planned with the language model alone")
        trace = {
            "entities": entities,
            "concepts": concepts,
            "seeds": seeds,
            "subgraph_edges": len(edges),
            "edges": [a.to_dict() for a in kept],
            "skipped_relations": skipped,
            "procedural_prompt": procedural,
            "admissible_prompt": translated,
            "room": room,
            "room_votes": votes,
            "exemplars": [p.task for p in programs],
            "steps": written.trace,
            "stop_reason": written.stop_reason,
            "consensus": consensus,
            "settings": asdict(s),
            "notes": notes,
        }
        if checker is not None:
            trace["execution"] = checker.trace(len(written.steps))
        return Plan(task, self.domain.name, steps, trace, timings)
