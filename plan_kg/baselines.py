"""The baselines PLAN is measured against, and two references that need no language model.

- ``vanilla``: the task alone as the prompt, the same step loop and admissible translation as PLAN;
- ``chain``: the dataset's hand-written chain-of-thought exemplars (task, reasons, program) before the task;
- ``llmap``: Huang et al. 2022, "Language Models as Zero-Shot Planners": one exemplar retrieved from the
  dataset's programs by task similarity, several samples per step, each translated and scored by
  similarity + beta x mean log-probability, a penalty for repeating the previous step, and its stop rule;
- ``nearest-task``: no LM at all, the program of the most similar other task of the pool: a planner below
  it is not yet planning; ``nearest-program`` the same, with the task compared with each program's text
  (the retrieval of ``retrieve_by = "program"``);
- ``second-human``: another human program of the same task, where the pool has one: the ceiling.

The pool never offers the task under test (nor, for a counterfactual variant, the tasks it was made from).
"""

from dataclasses import dataclass

from plan_kg import config
from plan_kg.datasets import ChainExemplar, Example, format_program
from plan_kg.errors import PlanKGError
from plan_kg.generation import GenerationOptions
from plan_kg.protocols import Admissible
from plan_kg.retrieval import Pool
from plan_kg.selectors import MAX_NEW_TOKENS, build_prompt
from plan_kg.steps import write_plan


@dataclass(frozen=True)
class LLMaPSettings:
    """Huang et al.'s published values; ``[llmap]`` in config.toml overrides them."""

    samples: int = 10
    temperature: float = 0.6
    top_p: float = 0.9
    beta: float = 0.3
    repeat_penalty: float = 0.5
    cutoff: float = 0.8  # stop when the best sample's score falls below it
    empty_fraction: float = 0.5  # ... or when this most likely fraction of the samples is all empty

    @classmethod
    def resolve(cls) -> "LLMaPSettings":
        return cls(**{name: config.setting("llmap", name, None, value) for name, value in vars(cls()).items()})


def vanilla(example: Example, backend, admissible: Admissible, *, done="Done", seed=0, **limits) -> dict:
    written = write_plan(example.task, backend, admissible, [], exemplar=None, done=done, seed=seed, **limits)
    return {"steps": written.steps, "trace": {"steps": written.trace(), "stop_reason": written.stop_reason}}


def chain_prompt(exemplars: list[ChainExemplar]) -> str:
    blocks = []
    for exemplar in exemplars:
        program = format_program(exemplar.task, exemplar.steps)
        task_line, _, steps = program.partition("\n")
        blocks.append(f"{task_line}\nReasoning: {exemplar.chain}\n{steps}" if exemplar.chain else program)
    return "\n\n".join(blocks)


def chain(example: Example, backend, admissible, exemplars: list[ChainExemplar], *, done="Done", seed=0,
          **limits) -> dict:
    written = write_plan(example.task, backend, admissible, [], exemplar=chain_prompt(exemplars), done=done,
                         seed=seed, **limits)
    return {"steps": written.steps, "trace": {"exemplars": [e.task for e in exemplars], "steps": written.trace(),
                                              "stop_reason": written.stop_reason}}


def llmap(example: Example, backend, admissible: Admissible | None, exemplar: Example | None, *,
          settings: LLMaPSettings | None = None, max_steps: int = 20, done: str = "Done", seed: int = 0) -> dict:
    """Huang et al.'s loop: sample, translate, score, keep the best; stop below the cutoff."""
    if admissible is None:
        raise PlanKGError("llmap needs a domain with admissible steps")
    s = settings or LLMaPSettings.resolve()
    prompt_exemplar = format_program(exemplar.task, exemplar.steps) if exemplar else None
    steps: list[str] = []
    trace: list[dict] = []
    stop_reason = "max_steps"
    while len(steps) < max_steps:
        options = GenerationOptions(n=s.samples, max_new_tokens=MAX_NEW_TOKENS, temperature=s.temperature,
                                    top_p=s.top_p, stop=("\n",), seed=seed + len(steps))
        candidates = backend.generate([build_prompt(example.task, steps, [], prompt_exemplar)], options)[0]
        texts = [" ".join(c.text.split()) for c in candidates]
        logprobs = [c.logprob if c.logprob is not None else 0.0 for c in candidates]
        likely = sorted(range(len(texts)), key=lambda i: logprobs[i], reverse=True)
        if all(not texts[i] for i in likely[: max(1, int(s.empty_fraction * len(texts)))]):
            stop_reason = "empty"
            break
        kept = [i for i in range(len(texts)) if texts[i]]
        scored: list[dict] = []
        for i, match in zip(kept, admissible.match([texts[i] for i in kept]), strict=True):
            score = match.score + s.beta * logprobs[i]
            if steps and match.step == steps[-1]:
                score -= s.repeat_penalty
            scored.append({"generated": texts[i], "step": match.step, "similarity": match.score,
                           "logprob": logprobs[i], "score": score})
        best = max(scored, key=lambda item: item["score"])
        trace.append({"best": best, "samples": len(texts), "empty": len(texts) - len(kept)})
        if best["score"] < s.cutoff:
            stop_reason = "below_cutoff"
            break
        if best["step"].lower() == done.lower():
            stop_reason = "done"
            break
        steps.append(best["step"])
    return {"steps": steps, "trace": {"exemplar": exemplar.task if exemplar else None, "steps": trace,
                                      "stop_reason": stop_reason}}


def nearest_task(example: Example, pool: Pool, by: str = "task") -> dict:
    found = pool.nearest(example, by=by)
    if not found:
        raise PlanKGError(f"the pool holds no other task than {example.task!r}")
    nearest = found[0]
    return {"steps": list(nearest.steps), "trace": {"nearest_task": nearest.task, "program": nearest.id}}


def second_human(example: Example, pool: Pool) -> dict:
    steps = pool.second_human(example)
    return {"steps": steps, "trace": {} if steps is not None else {"note": "no second human program"}}
