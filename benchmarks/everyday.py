"""Plan the everyday tasks of a file like benchmarks/everyday.json and check each plan against the steps a person
expects (issue 23, lever 9): a plan passes when it holds a step of every group of ``all`` and no step of ``none``.

    python benchmarks/everyday.py                                  # the shipped set, the default planner
    python benchmarks/everyday.py --tasks held-back.json -o knowledge false --json

Prints a table (or ``--json``): each task's plan, whether it passed and which group it missed, the pass rate, and
the median plan time with the torch threads it ran on. ``-o KEY VALUE`` sets a planner setting, as on ``plan-kg plan``.
A file that is no such set stops the run with a one-line error; a task the planner refuses fails, and the rest run.
"""

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import torch

from plan_kg import get_planner
from plan_kg.errors import PlanKGError
from plan_kg.parsing import one_line

HERE = Path(__file__).resolve().parent
TASK_FORMAT = '{"task": TEXT, "all": [[STEP, ...], ...], "none": [STEP, ...]}'


def read_tasks(path: Path) -> list[dict]:
    """The tasks of a set file; a file that is no such set stops the run with a one-line error."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise SystemExit(f"everyday: cannot read {path}: {error}") from None
    tasks = data.get("tasks") if isinstance(data, dict) else None
    if not isinstance(tasks, list) or not tasks:
        raise SystemExit(f'everyday: {path} holds no list of tasks; the format is {{"tasks": [{TASK_FORMAT}, ...]}}')
    for number, task in enumerate(tasks, 1):
        if not is_task(task):
            raise SystemExit(f"everyday: task {number} of {path} is not {TASK_FORMAT} with no empty group")
    return tasks


def is_task(task) -> bool:
    if not isinstance(task, dict) or not isinstance(task.get("task"), str):
        return False
    groups = task.get("all")
    # An empty group could never pass.
    return (isinstance(groups, list) and bool(groups) and all(is_steps(group) and group for group in groups)
            and is_steps(task.get("none", [])))


def is_steps(value) -> bool:
    return isinstance(value, list) and all(isinstance(step, str) for step in value)


def cell(text: str) -> str:
    """Text as one cell of a Markdown table: one line, no control characters, no bare column bar."""
    return one_line(text).replace("|", "\\|")


def check(steps: list[str], expected: dict) -> list[str]:
    """What the plan misses: each group of ``all`` it holds no step of, each step of ``none`` it holds."""
    held = set(steps)
    missed = [" | ".join(group) for group in expected["all"] if not held & set(group)]
    return missed + [f"not {step}" for step in expected.get("none", []) if step in held]


def plan_row(planner, expected: dict) -> dict:
    """One task planned and checked; a task the planner refuses ("", a NUL byte) fails, and the others still run."""
    started = time.perf_counter()
    try:
        steps = planner.plan(expected["task"]).steps
        missed = check(steps, expected)
    except PlanKGError as error:
        steps, missed = [], [f"refused: {error}"]
    return {"task": expected["task"], "steps": steps, "passed": not missed, "missed": missed,
            "seconds": round(time.perf_counter() - started, 2)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tasks", type=Path, default=HERE / "everyday.json")
    parser.add_argument("-o", "--option", nargs=2, action="append", default=[], metavar=("KEY", "VALUE"))
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()

    tasks = read_tasks(args.tasks)
    try:
        planner = get_planner(seed=0, **dict(args.option))
    except PlanKGError as error:
        raise SystemExit(f"everyday: {error}") from None
    rows = []
    for expected in tasks:
        row = plan_row(planner, expected)
        rows.append(row)
        print(f"{'pass' if row['passed'] else 'FAIL'} {expected['task']!r}: {'; '.join(row['steps'] or row['missed'])}",
              file=sys.stderr)
    report = {"tasks": len(rows), "passed": sum(r["passed"] for r in rows),
              "pass_rate": sum(r["passed"] for r in rows) / len(rows),
              "median_seconds": statistics.median(r["seconds"] for r in rows), "threads": torch.get_num_threads(),
              "plans": rows}
    if args.json:
        print(json.dumps(report, indent=2))
        return
    print("| task | passed | missed | plan |\n|---|---|---|---|")
    for row in rows:
        print(f"| {cell(row['task'])} | {'yes' if row['passed'] else 'no'} | {cell('; '.join(row['missed']))} | "
              f"{cell('; '.join(row['steps']))} |")
    print(f"\n{report['passed']} of {report['tasks']} pass ({report['pass_rate']:.0%}); "
          f"median {report['median_seconds']:.1f} s a plan on {report['threads']} torch thread(s)")


if __name__ == "__main__":
    main()
