"""The interface of each plugin kind: what stage code is annotated with and what a plugin must provide.

A plugin need not subclass anything: these are structural (``typing.Protocol``), checked by the type
checker, not at run time. ``plan_kg.plugins`` is the one place that turns a name into one of these.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

from plan_kg.generation import Backend
from plan_kg.kg.store import GraphStore

if TYPE_CHECKING:
    import numpy as np

    from plan_kg.datasets import ChainExemplar, Example
    from plan_kg.kg.edges import Edge

__all__ = [
    "Admissible",
    "Backend",
    "Choice",
    "Dataset",
    "GraphStore",
    "Match",
    "Metric",
    "PlannerFactory",
    "RelationOperator",
    "SceneFactory",
    "Scored",
    "ScoringBackend",
    "StepContext",
    "StepSelector",
    "Translator",
]


class ScoringBackend(Backend, Protocol):
    """A backend that also scores given continuations (the ``score`` step selector needs one)."""

    def vocabulary(self, texts: Sequence[str]) -> Any: ...

    def score(self, prompt: str, continuations: Sequence[str], vocabulary: Any = None,
              first_only: bool = False) -> list[list[float]]: ...


@dataclass(frozen=True)
class Match:
    """A text's admissible step and their cosine."""

    step: str
    score: float


class Translator(Protocol):
    """An embedding model: one L2-normalized row per text."""

    name: str
    model_id: str  # names the exact model; part of the embedding cache's key

    def embed(self, texts: Sequence[str], progress: bool = False) -> np.ndarray: ...


class Admissible(Protocol):
    """An admissible step set with its embeddings (``plan_kg.translate.AdmissibleSteps``)."""

    steps: list[str]
    vectors: np.ndarray  # one L2-normalized row per step
    translator: Translator

    def match(self, texts: Sequence[str]) -> list[Match]: ...

    def nearest(self, text: str, k: int) -> list[Match]: ...


@dataclass
class StepContext:
    """What a selector knows about the plan being written; ``programs`` are retrieved, most similar last."""

    task: str
    backend: Backend
    admissible: Admissible | None
    knowledge: list[str]
    exemplar: str | None = None
    programs: list = field(default_factory=list)  # plan_kg.datasets.Example
    done: str = "Done"
    threshold: float = 0.7
    seed: int | None = 0
    objects: list[str] = field(default_factory=list)  # the steps of the task's objects (plan_kg.stages.grounding)
    goals: list[str] = field(default_factory=list)  # the steps that achieve the task
    first: dict[str, list[str]] = field(default_factory=dict)  # step -> the steps the graph puts before it
    last: list[str] = field(default_factory=list)  # the steps the graph says end the task
    memo: dict = field(default_factory=dict)  # a selector's per-plan state (its shortlist)
    repaired: int = 0  # steps the step loop took for what a refused step asked for (the simulator's repairs)


@dataclass(frozen=True)
class Scored:
    step: str
    score: float
    parts: dict  # what the score is made of, for --explain


@dataclass
class Choice:
    ranked: list[Scored]  # best first; empty when the selector stops the plan
    generated: str | None = None  # the model's own line, where the selector wrote one
    stop: str | None = None  # why the plan ends here, when it does


class StepSelector(Protocol):
    """How the step loop picks each next step (see ``plan_kg.selectors``)."""

    def choose(self, context: StepContext, steps: list[str]) -> Choice: ...


class Dataset(Protocol):
    """Evaluation tasks and their admissible steps (``plan_kg.datasets.Dataset`` is the built-in one)."""

    name: str
    data_dir: Path

    def tasks(self, setting: str = "original") -> list[Example]: ...

    def programs(self) -> list[Example]: ...

    def admissible_steps(self) -> list[str]: ...

    def chain_exemplars(self) -> list[ChainExemplar]: ...


# ``operator(edge, walk)``: the procedural sentences of one edge; ``walk(concept)`` those below ``concept``.
RelationOperator = Callable[["Edge", Callable[[str], list[str]]], list[str]]
# ``metric(predictions, references)`` (or with ``tasks=``): one score per task.
Metric = Callable[..., list[float]]
# ``factory()``: a VirtualHome environment graph, ``{"nodes": [...], "edges": [...]}``.
SceneFactory = Callable[[], dict]
# ``factory(context)``: a function planning one evaluation task (see ``plan_kg.planners``).
PlannerFactory = Callable[[Any], Callable[["Example"], dict]]
