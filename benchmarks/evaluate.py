"""How long an evaluation takes, part by part, and the reference figures that need no language model.

    python benchmarks/evaluate.py                       # metrics throughput + nearest-task / second-human
    python benchmarks/evaluate.py --planner plan --planner vanilla --planner llmap --limit 5

Metrics: each metric scores the 101 (nearest-task program, reference) pairs of the shared RobotHow tasks in one
batched call, after a warm-up call that loads its model; pairs/s is what an evaluation spends scoring.
Reference figures: nearest-task and second-human on all 101 RobotHow tasks; expect S-BLEU 0.212 / ROUGE-1 F1
0.458 and 0.274 / 0.549. Planners: ``plan-kg evaluate`` into a scratch folder, seconds per task for each. The
machine is shared and noisy: compare figures within one run.
"""

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from plan_kg import baselines, plugins  # noqa: E402
from plan_kg.evaluation import Options, evaluate  # noqa: E402
from plan_kg.metrics import METRICS  # noqa: E402


def metric_speed() -> None:
    data = plugins.dataset("robothow")
    tasks = data.tasks()
    pool = baselines.Pool(data.programs(), plugins.translator())
    predictions = [baselines.nearest_task(example, pool)["steps"] for example in tasks]
    references = [example.steps for example in tasks]
    for name, metric in METRICS.items():
        started = time.perf_counter()
        metric(predictions[:1], references[:1])
        warm = time.perf_counter() - started
        started = time.perf_counter()
        scores = metric(predictions, references)
        seconds = time.perf_counter() - started
        valid = [s for s in scores if s == s]
        print(f"{name:18s} load {warm:5.1f} s  {len(tasks) / seconds:7.1f} pairs/s  mean {sum(valid) / len(valid):.3f}")


def planners(names: list[str], limit: int | None, dataset: str) -> None:
    with tempfile.TemporaryDirectory() as out:
        started = time.perf_counter()
        result = evaluate(Options(dataset=dataset, out=Path(out), planners=names, limit=limit))
        print(f"\n{dataset}, {result['tasks']} tasks, {time.perf_counter() - started:.0f} s in all")
        for name, entry in result["summary"].items():
            per_task = entry["seconds"] / max(entry["tasks"] + entry["errors"], 1)
            print(f"{name:14s} {per_task:7.2f} s/task  sbleu {entry['sbleu']:.3f}  rouge1_f1 {entry['rouge1_f1']:.3f}"
                  f"  steps {entry['steps_mean']:.1f}  errors {entry['errors']}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--planner", action="append", help="planners to time (default: the two references)")
    parser.add_argument("--limit", type=int, help="first N tasks (default: all)")
    parser.add_argument("--dataset", default="robothow")
    parser.add_argument("--no-metrics", action="store_true", help="skip the metrics throughput")
    args = parser.parse_args()
    if not args.no_metrics:
        metric_speed()
    planners(args.planner or ["nearest-task", "second-human"], args.limit, args.dataset)


if __name__ == "__main__":
    main()
