"""The built-in metrics: sbleu, rouge1_f1, bertscore_f1, wmd, wmd_paper_compat (see plan_kg.metrics),
executable, executed_steps, lcs (see plan_kg.execution.metrics) and condition_met (plan_kg.condition_metric)."""

from functools import lru_cache

from plan_kg.execution.metrics import METRICS as EXECUTION_METRICS
from plan_kg.hookspecs import hookimpl
from plan_kg.metrics import METRICS


@lru_cache(maxsize=4)
def condition_judge(domain: str):
    """The judge of ``domain``'s conditions, built once: a domain with rooms and admissible steps (RobotHow) is
    judged in its steps, any other (WikiHow, whose steps plan-kg does not ship) as free text. The translator is
    always the packaged all-MiniLM-L6-v2, so the metric does not change with the planner's configuration."""
    from plan_kg import plugins
    from plan_kg.condition_metric import ConditionJudge
    from plan_kg.errors import PlanKGError
    from plan_kg.translate import AdmissibleSteps

    translator = plugins.translator("sentence-transformers")
    try:
        found = plugins.domain(domain)
    except PlanKGError:  # a domain that needs a steps file (wikihow): free text
        return ConditionJudge(translator)
    if not (found.rooms and found.steps):
        return ConditionJudge(translator)
    return ConditionJudge(translator, found.rooms, AdmissibleSteps(found.steps, translator), found.programs)


def condition_met(predictions, references, tasks=None, domain="robothow"):
    """1.0 where a plan satisfies its task's condition, 0.0 where not, None where the task has none."""
    if tasks is None:
        return [None] * len(predictions)
    return condition_judge(domain).score(predictions, tasks)


@hookimpl
def register_metrics(register):
    for name, metric in {**METRICS, **EXECUTION_METRICS, "condition_met": condition_met}.items():
        register(name, metric)
