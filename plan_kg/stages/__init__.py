"""The planner's stages in order, each a module with ``run(state, settings, parts)`` over one
``plan_kg.state.PlanState``, and, where it has any, its ``Settings`` (a ``plan_kg.options.Options``).

docs/architecture.md has a section for each (a test checks it); the plan's timings use the same names.
"""

from types import ModuleType

from plan_kg.stages import (
    adaption,
    consensus,
    execution,
    exemplar_retrieval,
    grounding,
    knowledge_translation,
    parsing,
    selection,
    subgraph,
)

STAGES: tuple[tuple[str, ModuleType], ...] = (
    ("parsing", parsing),
    ("subgraph", subgraph),
    ("adaption", adaption),
    ("grounding", grounding),
    ("knowledge_translation", knowledge_translation),
    ("exemplar_retrieval", exemplar_retrieval),
    ("execution", execution),
    ("selection", selection),
    ("consensus", consensus),
)
STAGE_NAMES = tuple(name for name, _ in STAGES)
