"""The PLAN planner: one task through the stages of ``plan_kg.stages.STAGES`` over one ``PlanState``.

A ``Planner`` is built from objects (a backend, a translator, a store, a domain, the step selectors, the relation
operators); ``plan_kg.plugins.get_planner`` builds one from plugin names. Each stage is a module of
``plan_kg.stages`` with ``run(state, settings, planner)``; docs/architecture.md has a section for each.

The default configuration retrieves the ``retrieve`` most similar programs of the domain's pool as the
exemplars and lets the model choose each step among a shortlist of admissible steps (selector ``score``);
``preset="paper"`` is the paper's method as first implemented here: the domain's hand-written exemplar, free
generation translated to the nearest admissible step (selector ``generate``).
"""

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from plan_kg import parsing
from plan_kg.conditions import Condition, parse, room_named
from plan_kg.datasets import Example
from plan_kg.domains import Domain
from plan_kg.execution.scenes import Scenes, shipped_scene
from plan_kg.objects import DomainObjects
from plan_kg.protocols import Backend, GraphStore, RelationOperator, Translator
from plan_kg.retrieval import Pool
from plan_kg.settings import SelectorClasses, Settings
from plan_kg.stages import STAGES
from plan_kg.state import Accept, PlanState, Retriever
from plan_kg.translate import AdmissibleSteps


@dataclass
class Plan:
    task: str
    domain: str
    steps: list[str]
    state: PlanState = field(repr=False)
    settings: dict[str, Any] = field(repr=False)  # every setting by name

    @property
    def timings(self) -> dict[str, float]:
        return self.state.timings

    @property
    def trace(self) -> dict[str, Any]:
        return self.state.trace(self.settings)

    def to_dict(self) -> dict[str, Any]:
        """What ``plan --json`` prints."""
        return {"task": self.task, "domain": self.domain, "steps": self.steps, "trace": self.trace,
                "timings": self.timings}


_admissible: dict[tuple[Domain, str, str], AdmissibleSteps] = {}
_objects: dict[tuple[Domain, str, str], DomainObjects] = {}


def admissible_steps(domain: Domain, translator: Translator) -> AdmissibleSteps:
    """The domain's steps embedded by ``translator``, once per process (a second planner reuses them)."""
    key = (domain, translator.name, translator.model_id)
    if key not in _admissible:
        _admissible[key] = AdmissibleSteps(domain.steps or (), translator)
    return _admissible[key]


def domain_objects(domain: Domain, translator: Translator) -> DomainObjects:
    key = (domain, translator.name, translator.model_id)
    if key not in _objects:
        _objects[key] = DomainObjects(domain.steps or (), domain.programs, translator)
    return _objects[key]


class Planner:
    def __init__(self, backend: Backend | None, translator: Translator, store: GraphStore, domain: Domain,
                 selectors: SelectorClasses, operators: Mapping[str, RelationOperator], *,
                 settings: Settings | None = None, seed: int | None = 0, scenes: Scenes = shipped_scene,
                 notes: tuple[str, ...] = ()):
        """``backend`` None: a planner for the knowledge stages alone (``run(task, until="grounding")``).
        ``selectors`` maps each step selector's name to its class (``settings.selection.selector`` picks one);
        ``scenes`` gives a scene graph by name for ``execute``; ``notes`` go into every plan's trace."""
        self.backend = backend
        self.translator = translator
        self.store = store
        self.domain = domain
        self.selectors = selectors
        self.operators = dict(operators)
        self.settings = settings or Settings.resolve(selectors)
        self.seed = seed
        self.scenes = scenes
        self.notes = notes
        self.selector = selectors[self.settings.selection.selector](self.settings.selector)
        self._pool: Pool | None = None

    def with_settings(self, **changes) -> "Planner":
        """A planner sharing this one's models and store, with some settings changed (ablations, presets)."""
        other = Planner(self.backend, self.translator, self.store, self.domain, self.selectors, self.operators,
                        settings=self.settings.changed(self.selectors, **changes), seed=self.seed,
                        scenes=self.scenes, notes=self.notes)
        other._pool = self.pool()  # the same pool, with its embeddings
        return other

    def admissible(self) -> AdmissibleSteps | None:
        return None if self.domain.steps is None else admissible_steps(self.domain, self.translator)

    def pool(self) -> Pool:
        """The domain's exemplar pool, with its embeddings made on first use."""
        if self._pool is None:
            self._pool = Pool(list(self.domain.programs), self.translator)
        return self._pool

    def objects(self) -> DomainObjects:
        """The objects of the domain's steps, read once per process."""
        return domain_objects(self.domain, self.translator)

    def plan(self, task: str, *, programs: list[Example] | None = None, voters: list[Example] | None = None,
             exemplar: str | None = None, accept: Accept | None = None, environment=None,
             retriever: Retriever | None = None, observe: Callable[[str, PlanState], None] | None = None) -> Plan:
        """Plan ``task``. ``retriever(text, k, by, pick, about, weight)`` gives the programs of the pool tasks nearest
        a text, with the graph's words ``about`` it at ``weight`` (default: the domain's pool; evaluation's leaves the
        task under test out); ``programs`` (most similar last) and the consensus's ``voters`` fix them instead;
        ``exemplar`` (a program in the prompt format) replaces the exemplar text made from them (the paper preset:
        the domain's one-shot example). ``accept(step, steps)``
        may refuse a step (an executor): the selector's next candidate is taken. With ``execute``, a step must
        also run in ``environment`` (a ``plan_kg.execution.Environment``; default the bare scene).
        ``observe(event, state)`` is told after each stage (its name) and each step ("step"). A composite goal
        ("A and B") is planned part by part, each with its own retrieval and knowledge, and the parts joined."""
        given = dict(programs=programs, voters=voters, exemplar=exemplar, accept=accept, environment=environment,
                     retriever=retriever, observe=observe)
        task = parsing.normalize_task(task)
        condition = parse(task, self.domain.rooms)
        if not condition.parts:
            state = self.run(task, condition=condition, **given)
        else:
            state = joined(task, condition, [self.run(part.task, condition=part, **given) for part in condition.parts],
                           self.domain.rooms)
        return Plan(state.task, self.domain.name, state.steps, state, self.settings.flat())

    def run(self, task: str, until: str | None = None, **given) -> PlanState:
        """The stages over ``task`` up to and including ``until`` (default: all); ``given`` fills the state."""
        state = PlanState(parsing.normalize_task(task), notes=list(self.notes), **given)
        clock = time.perf_counter()
        for name, stage in STAGES:
            stage.run(state, self.settings, self)
            now = time.perf_counter()
            state.timings[name], clock = now - clock, now
            state.tell(name)
            if name == until:
                break
        if state.checker is not None:  # the simulator ran inside the step loop: its time is the execution's
            state.timings["selection"] -= state.checker.seconds
            state.timings["execution"] += state.checker.seconds
        state.timings["total"] = sum(state.timings.values())
        return state


def joined(task: str, condition: Condition, parts: list[PlanState], rooms: tuple[str, ...]) -> PlanState:
    """A composite goal's plan: its parts' plans one after the other, less a part's opening walk to the room the
    plan is in already (and any "Done" between them). The room is the last one walked to: a walk to a thing
    ("walk to oven") does not leave it."""
    steps: list[str] = []
    for part in parts:
        rest = [step for step in part.steps if step.lower() != "done"]
        walked = [room for step in steps if (room := room_walked_to(step, rooms))]
        opening = room_walked_to(rest[0], rooms) if rest else None
        if walked and opening == walked[-1]:
            rest = rest[1:]
        steps += rest
    timings = {name: sum(part.timings.get(name, 0.0) for part in parts) for name in parts[0].timings}
    notes = list(dict.fromkeys(note for part in parts for note in part.notes))
    return PlanState(task, condition=condition, parts=parts, steps=steps, notes=notes, timings=timings)


def room_walked_to(step: str, rooms: tuple[str, ...]) -> str | None:
    """The room of ``rooms`` that a "walk to ..." step goes to, if it goes to one."""
    return room_named(step[len("walk to "):], rooms) if step.startswith("walk to ") else None
