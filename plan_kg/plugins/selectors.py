"""The built-in step selectors: score (the model chooses among admissible steps) and generate (the paper's)."""

from plan_kg.hookspecs import hookimpl
from plan_kg.selection import GenerateSelector, ScoreSelector


def generate(**settings):
    """Greedy free text translated to the nearest admissible steps; no settings of its own."""
    return GenerateSelector()


def score(repeat_penalty: float = 1.0, length_stop: bool = True, width: int = 8, hints_in_prompt: bool = False,
          hint_bonus: float = 0.0, **settings):
    """Mean token log-probability of each shortlisted admissible step, less the repeat penalty."""
    return ScoreSelector(repeat_penalty=repeat_penalty, length_stop=length_stop, width=width,
                         hints_in_prompt=hints_in_prompt, hint_bonus=hint_bonus)


@hookimpl
def register_step_selectors(register):
    register("score", score)
    register("generate", generate)
