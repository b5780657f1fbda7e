"""Stage ``consensus``: of the model's plan and the retrieved programs (as admissible steps), the plan is the one
with the highest mean ROUGE-1 F1 against the other candidates and the voters (``plan_kg.consensus``), the
model's winning a tie. A plan an executor checked step by step is kept as it is.
"""

from dataclasses import dataclass

from plan_kg.consensus import agreement, most_agreed
from plan_kg.datasets import Example
from plan_kg.errors import PlanKGError
from plan_kg.options import Options, option
from plan_kg.selectors import admissible_program
from plan_kg.state import Consensus, Parts, PlanState


@dataclass(frozen=True)
class Settings(Options):
    consensus: bool = option(True, "Of the model's plan and the retrieved programs, keep the one that agrees "
                             "most with the rest.", experiment=True)
    voters: int = option(5, "Programs nearest the task by their text that vote in the consensus (those not in "
                         "the prompt).")
    keep_objects: bool = option(True, "A retrieved program that names none of the task's objects cannot replace a "
                                "plan that names one.", experiment=True)

    def check(self) -> None:
        if self.voters < 0:
            raise PlanKGError("voters must be 0 or more")

    @property
    def voting(self) -> int:
        """How many voters to retrieve: only the consensus hears them."""
        return self.voters if self.consensus else 0


def run(state: PlanState, settings, parts: Parts) -> None:
    s: Settings = settings.consensus
    admissible = parts.admissible()
    if not (s.consensus and state.programs and admissible is not None and state.accept is None):
        return
    max_steps, threshold = settings.selection.max_steps, settings.selection.threshold

    def as_steps(program: Example) -> list[str]:
        return admissible_program(program, admissible, threshold)[:max_steps]

    model = state.steps
    candidates = [model] + [as_steps(program) for program in state.programs]
    scores = agreement(candidates, [as_steps(voter) for voter in state.voters or []])
    eligible = list(range(len(candidates)))
    if s.keep_objects and state.objects:
        objects, vocabulary = set(state.objects), parts.objects()

        def names_one(steps: list[str]) -> bool:
            return any(vocabulary.object_of_step(step) in objects for step in steps)

        if names_one(model):
            eligible = [i for i in eligible if i == 0 or names_one(candidates[i])]
    chosen = eligible[most_agreed([scores[i] for i in eligible])]
    state.steps = candidates[chosen]
    state.consensus = Consensus(["model"] + [p.task for p in state.programs], scores,
                                [voter.task for voter in state.voters or []],
                                "model" if chosen == 0 else state.programs[chosen - 1].task, model)
