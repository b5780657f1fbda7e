"""The interface of each plugin kind: what stage code is annotated with and what a plugin must provide.

A plugin need not subclass anything: these are structural (``typing.Protocol``), checked by the type
checker, not at run time. ``plan_kg.plugins`` is the one place that turns a name into one of these.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

from plan_kg.generation import Backend
from plan_kg.kg.store import GraphStore

if TYPE_CHECKING:
    import numpy as np

    from plan_kg.datasets import ChainExemplar, Example
    from plan_kg.kg.edges import Edge
    from plan_kg.selection import Choice, StepContext
    from plan_kg.translate import Match

__all__ = [
    "Admissible",
    "Backend",
    "Dataset",
    "GraphStore",
    "Metric",
    "PlannerFactory",
    "RelationOperator",
    "SceneFactory",
    "ScoringBackend",
    "StepSelector",
    "Translator",
]


class ScoringBackend(Backend, Protocol):
    """A backend that also scores given continuations (the ``score`` step selector needs one)."""

    def vocabulary(self, texts: Sequence[str]) -> Any: ...

    def score(self, prompt: str, continuations: Sequence[str], vocabulary: Any = None,
              first_only: bool = False) -> list[list[float]]: ...


class Translator(Protocol):
    """An embedding model: one L2-normalized row per text."""

    name: str
    model_id: str  # names the exact model; part of the embedding cache's key

    def embed(self, texts: Sequence[str], progress: bool = False) -> np.ndarray: ...


class Admissible(Protocol):
    """An admissible step set with its embeddings (``plan_kg.translate.AdmissibleSteps``)."""

    steps: list[str]
    translator: Translator

    def match(self, texts: Sequence[str]) -> list[Match]: ...

    def nearest(self, text: str, k: int) -> list[Match]: ...


class StepSelector(Protocol):
    """How the step loop picks each next step (see ``plan_kg.selection``)."""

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
