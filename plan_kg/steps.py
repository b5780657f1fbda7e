"""Stages 3 to 5: aggregate the prompt, choose the next step, stop.

The prompt at step i is [exemplar; task; knowledge hints; steps so far]. A step selector
(``plan_kg.selection``) ranks admissible steps for the next line; the best one that the caller accepts goes
back into the prompt, so the model continues from what the domain can do. The loop stops at ``max_steps``,
when the selector says so (its best match below the threshold, nothing written, the target length), when
the domain's final step ("Done") is chosen, or when the plan starts to go round in a loop: the new step
would repeat the last block of steps (A, B, A, B; the repeat is dropped), or come a third time. A greedy
model that has gone round once goes round until ``max_steps``.
"""

import time
from collections.abc import Callable
from dataclasses import dataclass, field

from plan_kg.protocols import Admissible, Backend, StepSelector
from plan_kg.selection import GenerateSelector, StepContext, build_prompt

__all__ = ["StepLoopResult", "build_prompt", "repeated_block", "write_plan"]

SHORTLIST_SHOWN = 8  # candidates kept in each step's trace


def repeated_block(steps: list[str]) -> int:
    """The length k of a block that ``steps`` ends with twice in a row, or 0."""
    for k in range(1, len(steps) // 2 + 1):
        if steps[-k:] == steps[-2 * k : -k]:
            return k
    return 0


@dataclass
class StepLoopResult:
    steps: list[str]
    trace: list[dict]
    stop_reason: str
    timings: dict = field(default_factory=lambda: {"selection": 0.0})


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
) -> StepLoopResult:
    """Write a plan step by step; ``admissible=None`` keeps the generated text (an open domain).

    ``selector`` defaults to the paper's (generate and translate). ``accept(step, steps)`` may refuse a
    ranked step (an executor that cannot carry it out); the next one is taken, and the plan stops when the
    selector's whole ranking is refused.
    """
    selector = selector or GenerateSelector()
    context = StepContext(task, backend, admissible, knowledge, exemplar, list(programs or []), done, threshold, seed)
    written = StepLoopResult([], [], "max_steps")
    while len(written.steps) < max_steps:
        started = time.perf_counter()
        choice = selector.choose(context, written.steps)
        written.timings["selection"] += time.perf_counter() - started
        best = choice.ranked[0] if choice.ranked else None
        shown = [{"step": c.step, "score": c.score, **c.parts} for c in choice.ranked[:SHORTLIST_SHOWN]]
        record = {"generated": choice.generated, "step": best.step if best else None,
                  "score": best.score if best else None, "candidates": shown}
        written.trace.append(record)
        if choice.stop or best is None:
            written.stop_reason = choice.stop or "empty"
            break
        if accept is not None:
            best = next((c for c in choice.ranked if accept(c.step, written.steps)), None)
            if best is None:
                written.stop_reason = "refused"
                break
            record.update(step=best.step, score=best.score)
        step = best.step
        if step.lower() == done.lower() or (choice.generated or "").lower() == done.lower():
            written.stop_reason = "done"
            break
        looped = repeated_block(written.steps + [step])
        if looped:  # the last `looped` steps came round again: keep one copy (the new step is not added)
            del written.steps[len(written.steps) + 1 - looped :]
        if looped or written.steps.count(step) >= 2:  # or a third time: going round a longer loop
            written.stop_reason = "repeat"
            break
        written.steps.append(step)
    return written
