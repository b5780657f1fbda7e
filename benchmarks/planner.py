"""Time per plan, split by stage, for PLAN and for an LLMaP-style loop with the same model, in one run.

    python benchmarks/planner.py --tasks 20 --llmap-tasks 5 [--data ../shared/data/robothow]

Prints a table (and --json) of median seconds per plan: parsing, retrieval, adaption, knowledge
translation, generation, step translation; and the share of the non-generation stages in generation time.
"""

import argparse
import json
import statistics
import time
from pathlib import Path

from plan_kg import Planner
from plan_kg.baselines import LLMaPSettings, Pool, llmap
from plan_kg.datasets import Dataset

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "robothow"
STAGES = ["parsing", "retrieval", "adaption", "knowledge_translation", "generation", "step_translation"]


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--tasks", type=int, default=20)
    parser.add_argument("--llmap-tasks", type=int, default=5)
    parser.add_argument("--data", type=Path, default=DATA, help="the RobotHow folder, PLAN release layout")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()

    dataset = Dataset("robothow", args.data)
    examples = dataset.tasks()[: args.tasks]
    planner = Planner(seed=0)
    planner.admissible()
    planner.plan("Warm up")  # first-call costs (tagger load, kernels) are not per-plan costs

    plan_runs = []
    for example in examples:
        plan = planner.plan(example.task)
        plan_runs.append({**plan.timings, "steps": len(plan.trace["steps"])})

    pool = Pool(dataset.programs(), planner.translator)
    settings = LLMaPSettings.resolve()
    llmap_runs = []
    for example in examples[: args.llmap_tasks]:
        started = time.perf_counter()
        result = llmap(example, planner.backend, planner.admissible(), pool.nearest(example)[0], settings=settings)
        llmap_runs.append({"total": time.perf_counter() - started, "steps": len(result["trace"]["steps"])})

    median = {stage: statistics.median(run[stage] for run in plan_runs) for stage in [*STAGES, "total"]}
    other = sum(median[stage] for stage in STAGES if stage != "generation")
    report = {
        "plan_tasks": len(plan_runs),
        "plan_median_seconds": median,
        "plan_median_generated_steps": statistics.median(run["steps"] for run in plan_runs),
        "non_generation_share_of_generation": other / median["generation"],
        "llmap_tasks": len(llmap_runs),
        "llmap_median_seconds": statistics.median(run["total"] for run in llmap_runs) if llmap_runs else None,
        "llmap_median_steps": statistics.median(run["steps"] for run in llmap_runs) if llmap_runs else None,
    }
    if args.json:
        print(json.dumps(report, indent=2))
        return
    print(f"PLAN, median over {len(plan_runs)} RobotHow tasks ({report['plan_median_generated_steps']} steps):")
    for stage in [*STAGES, "total"]:
        print(f"  {stage:<22} {median[stage]:8.3f} s")
    print(f"  non-generation stages = {100 * report['non_generation_share_of_generation']:.1f}% of generation")
    if llmap_runs:
        print(
            f"LLMaP (10 samples a step), median over {len(llmap_runs)} tasks: "
            f"{report['llmap_median_seconds']:.1f} s per plan ({report['llmap_median_steps']} steps)"
        )


if __name__ == "__main__":
    main()
