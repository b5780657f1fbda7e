"""Stage ``execution``: with ``execute`` only, the simulator joins the step loop. Each step the selector ranks
must run in VirtualHome's evolving graph (``plan_kg.execution``) before it is accepted, and one that fails gives
way to the next candidate; the environment is the caller's (evaluation prepares each task's) or the bare
``scene``. See docs/execution.md.
"""

from dataclasses import dataclass

from plan_kg.options import Options, option
from plan_kg.state import Parts, PlanState


@dataclass(frozen=True)
class Settings(Options):
    execute: bool = option(False, "Run each step in VirtualHome's simulator before accepting it.")
    scene: str | None = option(None, "The scene of --execute when no task environment is given "
                               "(default TrimmedTestScene1).")


def run(state: PlanState, settings, parts: Parts) -> None:
    s: Settings = settings.execution
    if not s.execute:
        return
    from plan_kg.execution import prepare
    from plan_kg.execution.checker import StepChecker

    environment = state.environment or prepare(scene=s.scene, scenes=parts.scenes)
    state.checker = checker = StepChecker(environment, done=parts.domain.done, held=held_by_neighbours(state))
    given = state.accept
    state.accept = checker if given is None else (lambda step, steps: given(step, steps) and checker(step, steps))


def held_by_neighbours(state: PlanState) -> dict[str, list[str]]:
    """What the retrieved programs and the voters hold for each action (a rag to wipe with): the programs of the
    tasks nearest this one, which evaluation has already kept the task under test out of."""
    from plan_kg.execution.checker import held_while

    return held_while([*(state.programs or []), *(state.voters or [])])
