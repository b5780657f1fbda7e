"""Stage ``parsing``: the task's entity set T_E (``plan_kg.parsing``): the whole task, its verb phrases, noun
phrases and nouns, from the part-of-speech tagger. It has no settings."""

from plan_kg import parsing
from plan_kg.state import Parts, PlanState


def run(state: PlanState, settings, parts: Parts) -> None:
    state.entities = parsing.entities(state.task)
