"""The built-in metrics: sbleu, rouge1_f1, bertscore_f1, wmd, wmd_paper_compat (see plan_kg.metrics) and
executable, executed_steps, lcs (see plan_kg.execution.metrics)."""

from plan_kg.execution.metrics import METRICS as EXECUTION_METRICS
from plan_kg.hookspecs import hookimpl
from plan_kg.metrics import METRICS


@hookimpl
def register_metrics(register):
    for name, metric in {**METRICS, **EXECUTION_METRICS}.items():
        register(name, metric)
