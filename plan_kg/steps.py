"""Stages 3 to 5: aggregate the prompt, choose the next step, stop.

The prompt at step i is [exemplar; task; knowledge hints; steps so far]. A step selector
(``plan_kg.selectors``) ranks admissible steps for the next line; the best one that the caller accepts goes
back into the prompt, so the model continues from what the domain can do. The loop stops at ``max_steps``,
when the selector says so (its best match below the threshold, nothing written, the target length), when
the domain's final step ("Done") is chosen, or when the plan starts to go round in a loop: the new step
would repeat the last block of steps (A, B, A, B; the repeat is dropped), or come a third time. A greedy
model that has gone round once goes round until ``max_steps``. With ``skip_loops`` (the planner's default) a
step that would go round gives way to the next ranked one instead, and the plan stops on a loop only when
every ranked step would go round. With ``skip_undo`` a step that undoes the one just taken (``undoes``: "switch
off tv" right after "switch on tv") or a goal step of the task (``undoes_goal``: "take off shoes" for "Put on my
shoes"; where the task says which way it switches, any thing switched the other way) gives way to the next ranked
one too. In a domain whose programs name each step once (``distinct``: WikiHow), a step already in the plan ends
it.
"""

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

from plan_kg.protocols import Admissible, Backend, Scored, StepSelector
from plan_kg.selectors import GenerateSelector, StepContext, build_prompt

__all__ = ["StepLoopResult", "StepRecord", "build_prompt", "repeated_block", "undoes_goal", "write_plan"]

SHORTLIST_SHOWN = 8  # candidates kept in each step's trace
# Actions and the actions that undo them, on the same object, as RobotHow names them. One undone at once leaves the
# plan where it was: a step of the plan that does nothing.
REVERSES = (("switch on", "switch off"), ("open", "close"), ("plug in", "plug out"), ("put on", "take off"),
            ("grab", "put back"))
# No RobotHow program of a task to switch a thing on switches another thing off (4 of its 256 switch the same thing
# off), and none of a task to switch off exists: where the task says which way ("turn off the lights"), a thing
# switched the other way undoes it, whatever the thing.
SWITCHES = ("switch on", "switch off")


def repeated_block(steps: list[str]) -> int:
    """The length k of a block that ``steps`` ends with twice in a row, or 0."""
    for k in range(1, len(steps) // 2 + 1):
        if steps[-k:] == steps[-2 * k : -k]:
            return k
    return 0


def goes_round(steps: list[str], step: str) -> bool:
    """Whether ``step`` after ``steps`` goes round: it repeats the last block of steps, or comes a third time
    (going round a longer loop)."""
    return bool(repeated_block(steps + [step])) or steps.count(step) >= 2


def undoes(previous: str, step: str) -> bool:
    """Whether ``step`` reverses ``previous`` on the same object ("switch off tv" after "switch on tv")."""
    for action, reverse in REVERSES:
        for done, undo in ((action, reverse), (reverse, action)):
            if previous.startswith(done + " ") and step == undo + previous[len(done):]:
                return True
    return False


def undoes_goal(goal: str, step: str, task: str) -> bool:
    """Whether ``step`` undoes a goal step of ``task``: reverses it on its object, or, where the task says which way
    it switches, switches anything the other way ("switch on floor_lamp" for "Turn off the lights")."""
    on, off = SWITCHES
    said = set(task.lower().split())
    return undoes(goal, step) or any(goal.startswith(done + " ") and step.startswith(undo + " ") and way in said
                                     for done, undo, way in ((on, off, "on"), (off, on, "off")))


def repair(step: str, steps: list[str], accept: Callable, repairs: Callable, depth: int = 3) -> str | None:
    """The first step that ``repairs(step)`` asks for and ``accept`` takes, or that one of those asks for in turn
    (``depth`` deep: "switch on tv" asks for "find tv", which a sitting character must stand up for; "put pot on
    stove" asks for "grab pot", which asks for opening the cabinet it is in, which asks for finding the cabinet)."""
    for fix in repairs(step):
        if goes_round(steps, fix):
            continue
        if accept(fix, steps):
            return fix
        deeper = repair(fix, steps, accept, repairs, depth - 1) if depth > 1 else None
        if deeper is not None:
            return deeper
    return None


@dataclass
class StepRecord:
    """One turn of the loop: the model's own line (where the selector wrote one), the step taken, its score, and
    the best candidates with the parts of their scores."""

    generated: str | None
    step: str | None
    score: float | None
    candidates: list[dict]


@dataclass
class StepLoopResult:
    steps: list[str] = field(default_factory=list)
    records: list[StepRecord] = field(default_factory=list)
    stop_reason: str = "max_steps"
    seconds: float = 0.0  # in the selector (the model), not in ``accept``

    def trace(self) -> list[dict]:
        return [asdict(record) for record in self.records]


def write_plan(
    task: str,
    backend: Backend,
    admissible: Admissible | None,
    knowledge: list[str],
    *,
    exemplar: str | None = None,
    programs: list | None = None,
    selector: StepSelector | None = None,
    max_steps: int = 20,
    threshold: float = 0.7,
    seed: int | None = 0,
    done: str = "Done",
    accept: Callable[[str, list[str]], bool] | None = None,
    skip_loops: bool = False,
    skip_undo: bool = False,
    distinct: bool = False,
    object_steps: list[str] | None = None,
    goals: list[str] | None = None,
    first: dict[str, list[str]] | None = None,
    last: list[str] | None = None,
    opening: list[str] | None = None,
    repairs: Callable[[str], list[str]] | None = None,
    on_step: Callable[[StepLoopResult], None] | None = None,
) -> StepLoopResult:
    """Write a plan step by step; ``admissible=None`` keeps the generated text (an open domain).

    ``selector`` defaults to the paper's (generate and translate). ``accept(step, steps)`` may refuse a
    ranked step (an executor that cannot carry it out); the next one is taken, and the plan stops when the
    selector's whole ranking is refused. ``skip_loops``: a ranked step that would go round is passed over;
    ``skip_undo``: so is one that undoes the step before it or one of ``goals``. ``distinct``: the chosen step, if
    already in the plan, ends it. ``object_steps``, ``goals``, ``first`` and ``last`` (the grounded knowledge, the
    steps the graph puts before a step, and those it ends with) are the selector's to use. The plan starts with the
    ``opening`` steps (a place the task names), each that ``accept`` takes. Where ``accept`` refuses the best step,
    ``repairs(step)`` may name what its failed precondition asks for first (stand up, find its object, open it, turn
    to it): the first of those that ``accept`` takes is this turn's step (the next turn may then take the refused
    one), and ``context.repaired`` counts it (the score selector's length stop leaves such steps out); if none is
    taken, the next ranked step is. ``on_step(written)`` is told of each step taken.
    """
    selector = selector or GenerateSelector()
    context = StepContext(task, backend, admissible, knowledge, exemplar, list(programs or []), done, threshold, seed,
                          list(object_steps or []), list(goals or []), dict(first or {}),
                          list(last or []))
    written = StepLoopResult()
    for step in opening or []:
        if accept is None or accept(step, written.steps):
            written.steps.append(step)
            written.records.append(StepRecord(None, step, None, [{"step": step, "score": 0.0, "source": "condition"}]))
    while len(written.steps) < max_steps:
        started = time.perf_counter()
        choice = selector.choose(context, written.steps)
        written.seconds += time.perf_counter() - started
        best = choice.ranked[0] if choice.ranked else None
        shown = [{"step": c.step, "score": c.score, **c.parts} for c in choice.ranked[:SHORTLIST_SHOWN]]
        record = StepRecord(choice.generated, best.step if best else None, best.score if best else None, shown)
        written.records.append(record)
        if choice.stop or best is None:
            written.stop_reason = choice.stop or "empty"
            break
        ranked = choice.ranked
        if skip_undo:  # a step that undoes the last one, or what the task is for, gives way to the next candidate
            ranked = [c for c in ranked if not any(undoes(step, c.step) for step in written.steps[-1:])
                      and not any(undoes_goal(goal, c.step, task) for goal in context.goals)] or ranked
        if skip_loops:  # a step that would go round gives way to the next candidate
            ranked = [c for c in ranked if not goes_round(written.steps, c.step)]
            if not ranked:
                written.stop_reason = "repeat"
                break
        best = ranked[0]
        record.step, record.score = best.step, best.score
        if accept is not None:
            best = ranked[0] if accept(ranked[0].step, written.steps) else None
            fix = repair(ranked[0].step, written.steps, accept, repairs) if best is None and repairs else None
            if fix is not None:  # this turn takes what the refused step asks for first; the next turn may take it
                best = Scored(fix, ranked[0].score, {"source": "repair"})
                context.repaired += 1
            elif best is None:
                best = next((c for c in ranked[1:] if accept(c.step, written.steps)), None)
            if best is None:
                written.stop_reason = "refused"
                break
            record.step, record.score = best.step, best.score
        step = best.step
        if step.lower() == done.lower() or (choice.generated or "").lower() == done.lower():
            written.stop_reason = "done"
            break
        if goes_round(written.steps, step) or (distinct and step in written.steps):
            looped = repeated_block(written.steps + [step])
            if looped:  # the last `looped` steps came round again: keep one copy (the new step is not added)
                del written.steps[len(written.steps) + 1 - looped :]
            written.stop_reason = "repeat"
            break
        written.steps.append(step)
        if on_step is not None:
            on_step(written)
    return written
