"""Stages 3 to 5: aggregate the prompt, generate the next step, translate it into an admissible step.

The prompt at step i is [exemplar; task; knowledge hints; steps so far]. Each generated step is mapped to
its nearest admissible step, and that admissible step (not the raw text) goes back into the prompt, so
the model continues from what the domain can do. The loop stops at ``max_steps``, when the best match
scores below ``threshold``, when the model writes the domain's final step ("Done") or nothing, or when
the plan starts to go round in a loop: the new step would repeat the last block of steps (A, B, A, B; the
repeat is dropped), or come a third time. A greedy model that has gone round once goes round until
``max_steps``.
"""

import time
from dataclasses import dataclass, field

from plan_kg.generation import GenerationOptions
from plan_kg.translate import AdmissibleSteps

MAX_NEW_TOKENS = 24  # a step is about 8 tokens; this leaves room and bounds a runaway line


def build_prompt(task: str, steps: list[str], knowledge: list[str], exemplar: str | None = None) -> str:
    lines = [f"Task: {task}"]
    if knowledge:
        lines.append("Hints: " + "; ".join(knowledge))
    lines += [f"Step {number}: {step}" for number, step in enumerate(steps, 1)]
    lines.append(f"Step {len(steps) + 1}:")
    body = "\n".join(lines)
    return f"{exemplar}\n\n{body}" if exemplar else body


def repeated_block(steps: list[str]) -> int:
    """The length k of a block that ``steps`` ends with twice in a row, or 0."""
    for k in range(1, len(steps) // 2 + 1):
        if steps[-k:] == steps[-2 * k : -k]:
            return k
    return 0


@dataclass
class Written:
    steps: list[str]
    trace: list[dict]
    stop_reason: str
    timings: dict = field(default_factory=lambda: {"generation": 0.0, "step_translation": 0.0})


def write_plan(
    task: str,
    backend,
    admissible: AdmissibleSteps | None,
    knowledge: list[str],
    *,
    exemplar: str | None = None,
    max_steps: int = 20,
    threshold: float = 0.7,
    seed: int | None = 0,
    done: str = "Done",
) -> Written:
    """Write a plan step by step; ``admissible=None`` keeps the generated text (an open domain)."""
    written = Written([], [], "max_steps")
    options = GenerationOptions(n=1, max_new_tokens=MAX_NEW_TOKENS, temperature=0.0, stop=("\n",), seed=seed)
    while len(written.steps) < max_steps:
        started = time.perf_counter()
        candidate = backend.generate([build_prompt(task, written.steps, knowledge, exemplar)], options)[0][0]
        written.timings["generation"] += time.perf_counter() - started
        # A small model sometimes copies the whole "Hints:" line; its first hint is the step it meant.
        text = " ".join(candidate.text.split(";")[0].split())
        record = {"generated": text, "logprob": candidate.logprob, "step": None, "score": None}
        written.trace.append(record)
        if not text:
            written.stop_reason = "empty"
            break
        step, score = text, None
        if admissible is not None:
            started = time.perf_counter()
            match = admissible.match([text])[0]
            written.timings["step_translation"] += time.perf_counter() - started
            step, score = match.step, match.score
        record.update(step=step, score=score)
        if score is not None and score < threshold:
            written.stop_reason = "below_threshold"
            break
        if step.lower() == done.lower() or text.lower() == done.lower():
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
