"""Stage ``selection``: the step loop (``plan_kg.steps``). The prompt at step i is [exemplars; task; steps so
far]; a step selector (a plugin, ``plan_kg.selectors``) ranks admissible steps for the next line: ``score`` (the
default) has the model choose among the retrieved programs' steps and the hints, ``generate`` (the paper's)
lets it write the line and translates it. The loop stops at ``max_steps``, when the selector says so, at "Done",
or when the plan starts to go round a loop.
"""

from dataclasses import dataclass

from plan_kg.errors import PlanKGError
from plan_kg.options import Options, option
from plan_kg.state import Parts, PlanState
from plan_kg.steps import StepLoopResult, write_plan


@dataclass(frozen=True)
class Settings(Options):
    selector: str = option("score", "The step selector: score (choose among admissible steps) or generate "
                           "(the paper's: free text, translated), or a plugin's.")
    max_steps: int = option(20, "Most steps in a plan.")
    threshold: float = option(0.7, "Least cosine of a text to its admissible step: a hint or a program step below "
                              "it is left out, and the generate selector stops below it.")
    skip_loops: bool = option(True, "A step that would go round a loop gives way to the next candidate.",
                              experiment=True)
    skip_undo: bool = option(True, "A step that undoes the one before it (switch off what was just switched on) or a "
                             "goal step of the task gives way to the next candidate.", experiment=True)
    stop_on_repeat: bool = option(True, "In a domain of distinct steps (WikiHow), a step already in the plan "
                                  "ends it.", experiment=True)
    repair: bool = option(True, "With --execute, a step the simulator refuses for a precondition first gets the step "
                          "it asks for (stand up, find its object, open it, turn to it).", experiment=True)

    def check(self) -> None:
        if self.max_steps < 1:
            raise PlanKGError("max_steps must be at least 1")


def run(state: PlanState, settings, parts: Parts) -> None:
    s: Settings = settings.selection
    if parts.backend is None:
        raise PlanKGError("this planner has no generation backend: it runs the knowledge stages alone")

    place = state.condition.place if state.condition else None  # a place the task names: the plan goes there first

    def on_step(written: StepLoopResult) -> None:
        state.written, state.steps = written, written.steps
        state.tell("step")

    state.written = write_plan(
        state.task,
        parts.backend,
        parts.admissible(),
        state.hints,
        exemplar=state.exemplar,
        programs=state.programs,
        selector=parts.selector,
        max_steps=s.max_steps,
        threshold=s.threshold,
        seed=parts.seed,
        done=parts.domain.done,
        accept=state.accept,
        skip_loops=s.skip_loops,
        skip_undo=s.skip_undo,
        distinct=s.stop_on_repeat and parts.domain.distinct_steps,
        object_steps=state.object_steps,
        goals=state.goals,
        first=state.first,
        last=state.last,
        opening=[f"walk to {place}"] if place else None,
        repairs=repairs(state, parts) if state.checker is not None and s.repair else None,
        on_step=on_step,
    )
    state.steps = list(state.written.steps)


def repairs(state: PlanState, parts: Parts):
    """The simulator's repairs of a refused step (``StepChecker.repairs``) that are the domain's own steps."""
    checker, admissible = state.checker, parts.admissible()
    assert checker is not None and admissible is not None
    steps = set(admissible.steps)
    return lambda step: [fix for fix in checker.repairs(step) if fix in steps]
