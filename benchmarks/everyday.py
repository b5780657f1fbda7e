"""Plan the everyday tasks of a file like benchmarks/everyday.json and check each plan against the steps a person
expects (issue 23, lever 9): a plan passes when it holds a step of every group of ``all`` and no step of ``none``.

    python benchmarks/everyday.py                                  # the shipped set, the default planner
    python benchmarks/everyday.py --tasks held-back.json -o knowledge false --json

Prints a table (or ``--json``): each task's plan, whether it passed and which group it missed, the pass rate, and
the median plan time with the torch threads it ran on. ``-o KEY VALUE`` sets a planner setting, as on ``plan-kg plan``.
"""

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import torch

from plan_kg import get_planner

HERE = Path(__file__).resolve().parent


def check(steps: list[str], expected: dict) -> list[str]:
    """What the plan misses: each group of ``all`` it holds no step of, each step of ``none`` it holds."""
    held = set(steps)
    missed = [" | ".join(group) for group in expected["all"] if not held & set(group)]
    return missed + [f"not {step}" for step in expected.get("none", []) if step in held]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tasks", type=Path, default=HERE / "everyday.json")
    parser.add_argument("-o", "--option", nargs=2, action="append", default=[], metavar=("KEY", "VALUE"))
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()

    tasks = json.loads(args.tasks.read_text(encoding="utf-8"))["tasks"]
    planner = get_planner(seed=0, **dict(args.option))
    rows = []
    for expected in tasks:
        started = time.perf_counter()
        plan = planner.plan(expected["task"])
        missed = check(plan.steps, expected)
        rows.append({"task": expected["task"], "steps": plan.steps, "passed": not missed, "missed": missed,
                     "seconds": round(time.perf_counter() - started, 2)})
        print(f"{'pass' if not missed else 'FAIL'} {expected['task']}: {'; '.join(plan.steps)}", file=sys.stderr)
    report = {"tasks": len(rows), "passed": sum(r["passed"] for r in rows),
              "pass_rate": sum(r["passed"] for r in rows) / len(rows),
              "median_seconds": statistics.median(r["seconds"] for r in rows), "threads": torch.get_num_threads(),
              "plans": rows}
    if args.json:
        print(json.dumps(report, indent=2))
        return
    print("| task | passed | missed | plan |\n|---|---|---|---|")
    for row in rows:
        print(f"| {row['task']} | {'yes' if row['passed'] else 'no'} | {'; '.join(row['missed'])} | "
              f"{'; '.join(row['steps'])} |")
    print(f"\n{report['passed']} of {report['tasks']} pass ({report['pass_rate']:.0%}); "
          f"median {report['median_seconds']:.1f} s a plan on {report['threads']} torch thread(s)")


if __name__ == "__main__":
    main()
