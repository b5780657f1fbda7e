"""The planner's settings: each stage's own (``plan_kg.stages.<stage>.Settings``) and the chosen step selector's
options, read from one flat namespace of names.

A name is set, in this order of precedence, by the caller (the command line's options, ``-o KEY VALUE``, Python
keywords), a preset, ``[plan]`` in config.toml, and the declaration's default. ``plan-kg options`` lists them
all. An ablation is a named set of changes to them (``evaluate --ablation NAME`` runs planner ``plan-NAME``).
"""

from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

from plan_kg import config, stages
from plan_kg.errors import PlanKGError
from plan_kg.options import Options

# The stages that have settings, by the name of their field in ``Settings``.
STAGE_SETTINGS: dict[str, type[Options]] = {name: module.Settings for name, module in stages.STAGES
                                            if hasattr(module, "Settings")}

# The paper's PLAN as this project first implemented it (the README's earlier tables).
PRESETS: dict[str, dict[str, Any]] = {
    "paper": {"selector": "generate", "retrieve": 0, "domain_hints": False, "skip_loops": False, "skip_undo": False,
              "stop_on_repeat": False, "consensus": False, "voters": 0},
}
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
    "no-skip-undo": {"skip_undo": False},
    "no-hint-order": {"hint_order": False},
    "no-stop-on-repeat": {"stop_on_repeat": False},
    "no-consensus": {"consensus": False},
    "no-voters": {"voters": 0},
    "retrieve-by-program": {"retrieve_by": "program"},  # not an ablation: the other retrieval, measured
    "no-task-objects": {"objects": 0},
    "no-goal-steps": {"goal_steps": False},
    "no-graph-goals": {"graph_goals": False},
    "object-consensus": {"keep_objects": True},  # not an ablation: the consensus rule measured, not kept
    "no-goal-in-plan": {"goal_in_plan": False},
    "no-objects-in-plan": {"objects_in_plan": False},
    "no-topic": {"topic_weight": 0.0},
    "name-retrieval": {"graph_query": 0.0},
    "no-repair": {"repair": False},
    "medoid": {"representative": "medoid"},  # not an ablation: the other program of each task, measured
}

SelectorClasses = Mapping[str, Any]  # selector name -> its class, whose ``options`` is its Options class


@dataclass(frozen=True)
class Settings:
    """Every setting of a planner, by stage; ``selector`` holds the chosen step selector's own options."""

    subgraph: stages.subgraph.Settings = stages.subgraph.Settings()
    adaption: stages.adaption.Settings = stages.adaption.Settings()
    grounding: stages.grounding.Settings = stages.grounding.Settings()
    knowledge_translation: stages.knowledge_translation.Settings = stages.knowledge_translation.Settings()
    exemplar_retrieval: stages.exemplar_retrieval.Settings = stages.exemplar_retrieval.Settings()
    execution: stages.execution.Settings = stages.execution.Settings()
    selection: stages.selection.Settings = stages.selection.Settings()
    consensus: stages.consensus.Settings = stages.consensus.Settings()
    selector: Options = Options()

    @classmethod
    def resolve(cls, selectors: SelectorClasses, preset: str | None = None, **given) -> "Settings":
        """The settings ``given`` (None: not given) over the preset's, config.toml's ``[plan]`` and the defaults."""
        preset = config.setting("plan", "preset", preset)
        if preset is not None and preset not in PRESETS:
            raise PlanKGError(f"unknown preset {preset!r}; choose from: {', '.join(PRESETS)}")
        given = {**(PRESETS[preset] if preset else {}), **{k: v for k, v in given.items() if v is not None}}
        configured = config.load_config().get("plan", {})

        def values(kind: type[Options]) -> dict[str, Any]:
            return {name: given[name] if name in given else configured[name]
                    for name in kind.names() if name in given or name in configured}

        return cls.build(selectors, given, values)

    @classmethod
    def build(cls, selectors: SelectorClasses, given: Mapping[str, Any], values) -> "Settings":
        stages = {name: kind.parse(f"stage {name!r}", values(kind)) for name, kind in STAGE_SETTINGS.items()}
        chosen = stages["selection"].selector  # type: ignore[attr-defined]
        if chosen not in selectors:
            raise PlanKGError(f"unknown step selector {chosen!r}; choose from: {', '.join(sorted(selectors))}")
        options_class = selectors[chosen].options
        known = {name for kind in [*STAGE_SETTINGS.values(), options_class] for name in kind.names()}
        unknown = sorted(set(given) - known)
        if unknown:
            raise PlanKGError(f"unknown planner setting {unknown[0]!r}; the settings: {', '.join(sorted(known))} "
                              "(plan-kg options lists them)")
        selector = options_class.parse(f"step selector {chosen!r}", values(options_class))
        return cls(**stages, selector=selector)  # type: ignore[arg-type]

    def changed(self, selectors: SelectorClasses, **changes) -> "Settings":
        """These settings with ``changes``; a change of selector starts its options from their defaults."""
        current = self.flat()
        if changes.get("selector", current["selector"]) != current["selector"]:
            for name in self.selector.names():
                current.pop(name)
        merged = {**current, **changes}
        return self.build(selectors, changes, lambda kind: {n: merged[n] for n in kind.names() if n in merged})

    def flat(self) -> dict[str, Any]:
        """Every setting by name (the plan's trace records them so)."""
        found: dict[str, Any] = {}
        for part in fields(self):
            found.update(getattr(self, part.name).to_dict())
        return found
