"""Time per plan, split by stage, for the default planner, the paper preset and an LLMaP-style loop, in one run.

    python benchmarks/planner.py --tasks 20 --paper-tasks 5 --llmap-tasks 5 [--data ../shared/data/robothow]

Prints a table (and --json) of median seconds per plan: parsing, retrieval, adaption, knowledge
translation, exemplar retrieval, step selection. Each task gets the programs of the most similar other
tasks, as in the evaluation.
"""

import argparse
import json
import statistics
import time
from pathlib import Path

from plan_kg import get_planner
from plan_kg.baselines import LLMaPSettings, Pool, llmap
from plan_kg.datasets import Dataset, format_program
from plan_kg.stages import STAGE_NAMES

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "robothow"
# Every stage but the simulator's (these plans run without --execute).
STAGES = [name for name in STAGE_NAMES if name != "execution"]


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--tasks", type=int, default=20)
    parser.add_argument("--paper-tasks", type=int, default=5)
    parser.add_argument("--llmap-tasks", type=int, default=5)
    parser.add_argument("--data", type=Path, default=DATA, help="the RobotHow folder, PLAN release layout")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()

    dataset = Dataset("robothow", args.data)
    examples = dataset.tasks()[: args.tasks]
    planner = get_planner(seed=0)
    planner.plan("Warm up")  # first-call costs (tagger load, kernels) are not per-plan costs

    pool = Pool(dataset.programs(), planner.translator)
    plan_runs = []
    retrieve = planner.settings.exemplar_retrieval.retrieve
    for example in examples:
        plan = planner.plan(example.task, programs=pool.nearest(example, retrieve)[::-1])
        plan_runs.append({**plan.timings, "steps": len(plan.state.written.records)})
    paper = planner.with_settings(selector="generate", retrieve=0)
    paper_runs = []
    for example in examples[: args.paper_tasks]:
        nearest = pool.nearest(example)[0]
        plan = paper.plan(example.task, exemplar=format_program(nearest.task, nearest.steps))
        paper_runs.append(plan.timings["total"])

    settings = LLMaPSettings.resolve()
    llmap_runs = []
    for example in examples[: args.llmap_tasks]:
        started = time.perf_counter()
        result = llmap(example, planner.backend, planner.admissible(), pool.nearest(example)[0], settings=settings)
        llmap_runs.append({"total": time.perf_counter() - started, "steps": len(result["trace"]["steps"])})

    median = {stage: statistics.median(run[stage] for run in plan_runs) for stage in [*STAGES, "total"]}
    report = {
        "plan_tasks": len(plan_runs),
        "plan_median_seconds": median,
        "plan_median_steps_chosen": statistics.median(run["steps"] for run in plan_runs),
        "paper_tasks": len(paper_runs),
        "paper_median_seconds": statistics.median(paper_runs) if paper_runs else None,
        "llmap_tasks": len(llmap_runs),
        "llmap_median_seconds": statistics.median(run["total"] for run in llmap_runs) if llmap_runs else None,
        "llmap_median_steps": statistics.median(run["steps"] for run in llmap_runs) if llmap_runs else None,
    }
    if args.json:
        print(json.dumps(report, indent=2))
        return
    print(f"plan, median over {len(plan_runs)} RobotHow tasks ({report['plan_median_steps_chosen']} steps):")
    for stage in [*STAGES, "total"]:
        print(f"  {stage:<22} {median[stage]:8.3f} s")
    if paper_runs:
        print(f"plan-paper, median over {len(paper_runs)} tasks: {report['paper_median_seconds']:.1f} s per plan")
    if llmap_runs:
        print(
            f"LLMaP (10 samples a step), median over {len(llmap_runs)} tasks: "
            f"{report['llmap_median_seconds']:.1f} s per plan ({report['llmap_median_steps']} steps)"
        )


if __name__ == "__main__":
    main()
