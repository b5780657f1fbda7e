"""The plan state: what each stage reads and fills in (its fields are the plan's trace), and the parts a stage
works with (``Parts``: the planner's backend, translator, store, domain, step selector, ...).

A stage is ``run(state, settings, parts)`` in ``plan_kg.stages``; ``Planner.plan`` runs them in order over one
``PlanState``. ``PlanState.trace()`` is the JSON form that ``plan --json`` prints and evaluation records.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

from plan_kg.conditions import Condition
from plan_kg.datasets import Example
from plan_kg.kg.edges import Edge
from plan_kg.knowledge import AdaptedEdge

if TYPE_CHECKING:
    from plan_kg.domains import Domain
    from plan_kg.execution.checker import StepChecker
    from plan_kg.objects import DomainObjects
    from plan_kg.protocols import Admissible, Backend, GraphStore, RelationOperator, StepSelector, Translator
    from plan_kg.retrieval import Pool
    from plan_kg.steps import StepLoopResult

Accept = Callable[[str, list[str]], bool]  # may refuse a step (an executor): the selector's next one is taken
# ``retriever(text, k, by, pick, about, weight)``: the programs of the k pool tasks most similar to ``text`` (and the
# graph's words ``about`` it, at ``weight``), most similar last (evaluation's leaves the task under test out); the
# arguments as ``plan_kg.retrieval.Pool.nearest`` takes them.
Retriever = Callable[[str, int, str, str, str, float], list[Example]]


@dataclass
class Consensus:
    """The consensus stage's choice among the model's plan and the retrieved programs."""

    candidates: list[str]  # "model", then the programs' tasks
    agreement: list[float]  # each candidate's mean ROUGE-1 F1 with the other candidates and the voters
    voters: list[str]
    chosen: str
    model_steps: list[str]


@dataclass
class PlanState:
    """One task on its way through the stages; each field is filled by the stage named beside it."""

    task: str
    # Given by the caller, or filled by the stages: evaluation passes the pool without the task under test.
    programs: list[Example] | None = None  # exemplar_retrieval: the retrieved programs, most similar last
    voters: list[Example] | None = None  # exemplar_retrieval: the consensus's voters (not in the prompt)
    about: str = ""  # exemplar_retrieval: the graph's words for the task, in the retrieval query beside its name
    exemplar: str | None = None  # exemplar_retrieval: the exemplar text of the prompt
    accept: Accept | None = None  # execution: the caller's check of a step, and the simulator's
    environment: Any = None  # execution: a plan_kg.execution.Environment (default: the bare scene)
    observe: Callable[[str, PlanState], None] | None = None  # told after each stage and each step
    retriever: Retriever | None = None  # exemplar_retrieval: where programs come from (default: the domain's pool)
    condition: Condition | None = None  # parsing: the place, required step or goals the task carries
    entities: list[str] = field(default_factory=list)  # parsing: of the task without its condition
    concepts: dict[str, str | None] = field(default_factory=dict)  # subgraph: entity -> stored concept
    seeds: list[str] = field(default_factory=list)  # subgraph
    subgraph: list[Edge] = field(default_factory=list)  # subgraph: every edge the store returned
    edges: list[AdaptedEdge] = field(default_factory=list)  # adaption: the kept edges, best first
    room: str | None = None  # grounding: the domain room the task's objects stand in
    room_votes: dict[str, float] = field(default_factory=dict)  # grounding: each room's share of them
    procedural: list[str] = field(default_factory=list)  # knowledge_translation: P_G
    skipped_relations: dict[str, int] = field(default_factory=dict)  # knowledge_translation: edges with no operator
    hints: list[str] = field(default_factory=list)  # knowledge_translation: P^_G, the admissible hints
    first: dict[str, list[str]] = field(default_factory=dict)  # knowledge_translation: step -> the steps before it
    last: list[str] = field(default_factory=list)  # knowledge_translation: the steps that end the task
    named: list[str] = field(default_factory=list)  # grounding: the domain objects the task's own words name
    objects: list[str] = field(default_factory=list)  # grounding: the task's objects, as the domain names them
    tools: list[str] = field(default_factory=list)  # grounding: what the graph says does the task, held in hand
    object_steps: list[str] = field(default_factory=list)  # grounding: their steps, candidates every step
    goals: list[str] = field(default_factory=list)  # grounding: the steps that achieve the task
    required: str | None = None  # grounding: the condition's required step, as an admissible step
    checker: StepChecker | None = None  # execution
    written: StepLoopResult | None = None  # selection: the model's plan and each step's candidates
    steps: list[str] = field(default_factory=list)  # selection, then consensus: the plan
    consensus: Consensus | None = None  # consensus
    parts: list[PlanState] = field(default_factory=list)  # a composite goal's parts, each planned on its own
    notes: list[str] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)

    @property
    def base(self) -> str:
        """The task without its condition: what retrieval and the knowledge are about."""
        return self.condition.base if self.condition else self.task

    def tell(self, event: str) -> None:
        if self.observe is not None:
            self.observe(event, self)

    def trace(self, settings: dict[str, Any]) -> dict[str, Any]:
        """The plan's trace as JSON (the keys of ``plan --json``), with the ``settings`` it was planned with."""
        written = self.written
        trace = {
            "condition": self.condition.to_dict() if self.condition else None,
            "entities": self.entities,
            "concepts": self.concepts,
            "seeds": self.seeds,
            "subgraph_edges": len(self.subgraph),
            "edges": [edge.to_dict() for edge in self.edges],
            "skipped_relations": self.skipped_relations,
            "procedural_prompt": self.procedural,
            "admissible_prompt": self.hints,
            "first": self.first,
            "last": self.last,
            "named": self.named,
            "objects": self.objects,
            "tools": self.tools,
            "object_steps": self.object_steps,
            "goals": self.goals,
            "required": self.required,
            "room": self.room,
            "room_votes": self.room_votes,
            "exemplars": [program.task for program in self.programs or []],
            "about": self.about,
            "steps": written.trace() if written else [],
            "stop_reason": written.stop_reason if written else None,
            "consensus": asdict(self.consensus) if self.consensus else None,
            "settings": settings,
            "notes": self.notes,
        }
        if self.checker is not None:
            trace["execution"] = self.checker.trace(len(written.steps) if written else 0)
        if self.parts:
            trace["parts"] = [part.trace(settings) for part in self.parts]
        return trace


class Parts(Protocol):
    """What the stages work with: the planner's objects (``plan_kg.planner.Planner`` is one)."""

    backend: Backend | None  # None: a planner for the knowledge stages alone (``plan-kg subgraph``)
    translator: Translator
    store: GraphStore
    domain: Domain
    selector: StepSelector
    operators: dict[str, RelationOperator]
    scenes: Callable[[str], dict]  # a scene graph by name, for --execute
    seed: int | None

    def admissible(self) -> Admissible | None: ...

    def pool(self) -> Pool: ...

    def objects(self) -> DomainObjects: ...
