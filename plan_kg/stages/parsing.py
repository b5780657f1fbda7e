"""Stage ``parsing``: the task's condition (``plan_kg.conditions``: a place, a required step, a composite goal), and
the entity set T_E of the task without it (``plan_kg.parsing``): the whole task, its verb phrases, noun phrases
and nouns, from the part-of-speech tagger. It has no settings."""

from plan_kg import parsing
from plan_kg.conditions import parse
from plan_kg.state import Parts, PlanState


def run(state: PlanState, settings, parts: Parts) -> None:
    if state.condition is None:
        state.condition = parse(state.task, parts.domain.rooms)
    state.entities = parsing.entities(state.condition.base)
