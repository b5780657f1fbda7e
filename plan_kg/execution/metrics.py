"""Executability metrics, one score per task, each plan run in its task's environment (prepared from the
task's reference program, ``plan_kg.execution.environment``):

- ``executable``: 1 if every step of the plan runs, else 0 (an empty plan does nothing: 0); its mean is the
  share of plans that run to the end (Huang et al. 2022's "executability").
- ``executed_steps``: the share of the plan's steps run before the first failure (0 for an empty plan).
- ``conversion_failure``, ``grounding_failure``, ``precondition_failure``: 1 if the plan's first failure is
  of that kind (a step no script line reads; an object the environment lacks; a precondition the simulator
  refuses), else 0. With ``executable`` and the empty plans they add up to 1.
- ``lcs``: the longest common subsequence of the plan and the reference, in steps, over the longer of the
  two (Huang et al.'s LCS); steps compare as script lines where they convert (``go to x`` = ``walk to x``),
  else as lower-case text with underscores read as spaces.
"""

from functools import lru_cache

from plan_kg.execution.environment import Environment, prepare
from plan_kg.execution.run import CONVERSION, GROUNDING, PRECONDITION, Execution, execute
from plan_kg.execution.script import ConversionError, to_script


@lru_cache(maxsize=256)
def task_environment(reference: tuple[str, ...]) -> Environment:
    """The environment of the task whose reference program is ``reference`` (built once per process)."""
    return prepare(list(reference))


@lru_cache(maxsize=4096)
def _run(plan: tuple[str, ...], reference: tuple[str, ...]) -> Execution:
    # The three metrics of one evaluation ask for the same runs.
    return execute(list(plan), task_environment(reference))


def executable(predictions: list[list[str]], references: list[list[str]]) -> list[float]:
    return [float(_run(tuple(p), tuple(r)).executable) for p, r in zip(predictions, references, strict=True)]


def executed_steps(predictions: list[list[str]], references: list[list[str]]) -> list[float]:
    return [_run(tuple(p), tuple(r)).executed_share for p, r in zip(predictions, references, strict=True)]


def _failure(kind: str):
    def metric(predictions: list[list[str]], references: list[list[str]]) -> list[float]:
        failures = [_run(tuple(p), tuple(r)).failure for p, r in zip(predictions, references, strict=True)]
        return [float(failure is not None and failure.status == kind) for failure in failures]

    metric.__name__ = f"{kind}_failure"
    return metric


def _key(step: str) -> str:
    try:
        return to_script(step).line()
    except ConversionError:
        return " ".join(step.lower().replace("_", " ").split())


def _lcs_length(a: list[str], b: list[str]) -> int:
    previous = [0] * (len(b) + 1)
    for x in a:
        current = [0]
        for j, y in enumerate(b, 1):
            current.append(previous[j - 1] + 1 if x == y else max(previous[j], current[j - 1]))
        previous = current
    return previous[-1]


def lcs(predictions: list[list[str]], references: list[list[str]]) -> list[float]:
    scores = []
    for prediction, reference in zip(predictions, references, strict=True):
        a, b = [_key(s) for s in prediction], [_key(s) for s in reference]
        scores.append(_lcs_length(a, b) / max(len(a), len(b)) if a or b else 0.0)
    return scores


METRICS = {"executable": executable, "executed_steps": executed_steps, "lcs": lcs,
           **{f"{kind}_failure": _failure(kind) for kind in (CONVERSION, GROUNDING, PRECONDITION)}}
