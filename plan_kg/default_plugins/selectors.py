"""The built-in step selectors: score (the model chooses among admissible steps) and generate (the paper's).

Each is registered as its class: ``factory(options)`` makes one, ``factory.options`` is its options class."""

from plan_kg.hookspecs import hookimpl
from plan_kg.selectors import GenerateSelector, ScoreSelector


@hookimpl
def register_step_selectors(register):
    register("score", ScoreSelector)
    register("generate", GenerateSelector)
