"""Plan the same everyday tasks on one and on two torch threads, taking turns in one process, and compare the times
and the plans: what ``plan_kg.loading.set_threads`` chooses between.

    python benchmarks/threads.py                    # a quiet machine
    python -c "while True: pass" & python benchmarks/threads.py; kill %1   # one core kept busy by another process

Prints a table (or ``--json``): for each thread count, the median and total seconds a plan, and how many plans are
the same on both.
"""

import argparse
import json
import statistics
import time
from pathlib import Path

import torch

from plan_kg import get_planner

HERE = Path(__file__).resolve().parent


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tasks", type=int, default=6, help="the first N tasks of benchmarks/everyday.json")
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()

    tasks = [t["task"] for t in json.loads((HERE / "everyday.json").read_text(encoding="utf-8"))["tasks"]]
    tasks = tasks[: args.tasks]
    planner = get_planner(seed=0)
    planner.plan("Wash the dishes")  # first-call costs (the tagger, kernels) are no plan's
    seconds: dict[int, list[float]] = {1: [], 2: []}
    plans: dict[int, dict[str, list[str]]] = {1: {}, 2: {}}
    for _ in range(args.rounds):
        for threads in (1, 2):
            torch.set_num_threads(threads)
            for task in tasks:
                started = time.perf_counter()
                plans[threads][task] = planner.plan(task).steps
                seconds[threads].append(time.perf_counter() - started)
    same = sum(plans[1][task] == plans[2][task] for task in tasks)
    report = {str(n): {"median_seconds": round(statistics.median(times), 2), "total_seconds": round(sum(times), 1)}
              for n, times in seconds.items()}
    report["ratio"] = round(sum(seconds[2]) / sum(seconds[1]), 2)
    report["same_plans"] = same
    if args.json:
        print(json.dumps(report, indent=2))
        return
    print("| threads | median s a plan | total s |\n|---|---|---|")
    for n in (1, 2):
        print(f"| {n} | {report[str(n)]['median_seconds']} | {report[str(n)]['total_seconds']} |")
    print(f"\ntwo threads take {report['ratio']} times as long as one; {same} of {len(tasks)} plans the same")


if __name__ == "__main__":
    main()
