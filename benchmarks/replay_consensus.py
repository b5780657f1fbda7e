"""Replay the consensus stage of an evaluation's plans with other settings: what a setting of the stage after the
step loop (the consensus and what it puts into the plan: goal steps, the task's objects and tools) would have
planned, in minutes where a rerun takes an hour, and exactly (issue 23's levers were measured so).

    python benchmarks/replay_consensus.py RUN [-o KEY VALUE ...] [--planner plan] [--json]

RUN is an evaluation's ``--out`` folder. For each of the planner's plans, the knowledge stages and the retrieval run
again as the evaluation ran them (the pool without the task under test, its ``--unseen`` setting), the step loop's
plan is read from the record (``trace.consensus.model_steps``), and the consensus stage runs with the settings
changed by ``-o``. With no ``-o`` every replayed plan must be the recorded one: the table says how many are. Plans
whose step loop ran an executor, or made of parts ("A and B"), are not replayed. The changed plans are scored with
the run's own metrics, the rest keep their recorded scores. This reads the references only to score the plans.
"""

import argparse
import json
import math
import sys
from pathlib import Path

from plan_kg import parsing, plugins
from plan_kg.conditions import parse
from plan_kg.errors import PlanKGError
from plan_kg.evaluation import EvaluationContext, Options, call, select_tasks
from plan_kg.settings import ABLATIONS
from plan_kg.stages import STAGES
from plan_kg.stages import consensus as consensus_stage
from plan_kg.state import PlanState

BEFORE_THE_STEP_LOOP = STAGES[: [name for name, _ in STAGES].index("execution")]
LOWER_IS_BETTER = ("wmd",)


def replay(run: Path, planner_name: str, changes: dict) -> list[dict]:
    """Each replayable plan of ``planner_name`` in ``run``: its record and the replayed steps."""
    try:
        meta = json.loads((run / "run.json").read_text(encoding="utf-8"))
        records = [json.loads(line) for line in (run / "plans.jsonl").read_text(encoding="utf-8").splitlines()]
    except (OSError, json.JSONDecodeError) as error:
        raise PlanKGError(f"{run} is no evaluation's --out folder: {error}") from None
    if planner_name != "plan" and planner_name.removeprefix("plan-") not in ABLATIONS:
        raise PlanKGError(f"only plan and its ablations can be replayed, not {planner_name!r}")
    settings = {**meta.get("settings", {}), **ABLATIONS.get(planner_name.removeprefix("plan-"), {})}
    dataset = plugins.dataset(meta["dataset"], Path(meta["data_dir"]))
    options = Options(dataset=meta["dataset"], out=run, data_dir=Path(meta["data_dir"]), unseen=meta.get("unseen"))
    context = EvaluationContext(dataset, options)
    domain = context.domain()
    planner = plugins.get_planner(domain=domain, seed=meta.get("seed", 0), generation=False, **settings)
    if changes:  # as -o gives them, text: each setting reads its own type
        planner = planner.with_settings(**changes)
    examples = {e.id: e for e in select_tasks(dataset, meta["setting"], meta.get("seed", 0),
                                              meta.get("constructed", False))}
    replayed = []
    for record in records:
        consensus = (record.get("trace") or {}).get("consensus")
        if record["planner"] != planner_name or record.get("error") or record["id"] not in examples or not consensus:
            continue
        example = examples[record["id"]]
        task = parsing.normalize_task(example.task)
        condition = parse(task, domain.rooms)
        if condition.parts or record["trace"]["settings"].get("execute"):
            continue
        state = PlanState(task, condition=condition, retriever=context.retriever(example))
        for _, stage in BEFORE_THE_STEP_LOOP:
            stage.run(state, planner.settings, planner)
        state.steps = list(consensus["model_steps"])
        consensus_stage.run(state, planner.settings, planner)
        replayed.append({"record": record, "steps": state.steps})
    return replayed


def scored(replayed: list[dict], domain: str) -> dict:
    """Each metric's mean before and after, and per metric how many changed plans are better and worse."""
    names = list(replayed[0]["record"]["metrics"]) if replayed else []
    changed = [row for row in replayed if row["steps"] != row["record"]["steps"]]
    new = {id(row): dict(row["record"]["metrics"]) for row in replayed}
    for name in names:
        if changed:
            values = call(plugins.metric(name), [row["steps"] for row in changed],
                          [row["record"]["reference"] for row in changed], [row["record"]["task"] for row in changed],
                          domain)
            for row, score in zip(changed, values, strict=True):
                new[id(row)][name] = score

    def mean(values):
        values = [v for v in values if v is not None and not math.isnan(v)]
        return sum(values) / len(values) if values else None

    table = {}
    for name in names:
        sign = -1 if name in LOWER_IS_BETTER else 1
        gains = [sign * (new[id(row)][name] - row["record"]["metrics"][name]) for row in changed]
        table[name] = {"recorded": mean([row["record"]["metrics"][name] for row in replayed]),
                       "replayed": mean([new[id(row)][name] for row in replayed]),
                       "better": sum(g > 1e-9 for g in gains), "worse": sum(g < -1e-9 for g in gains)}
    return {"plans": len(replayed), "changed": len(changed), "metrics": table,
            "changed_tasks": [row["record"]["task"] for row in changed]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run", type=Path)
    parser.add_argument("-o", "--option", nargs=2, action="append", default=[], metavar=("KEY", "VALUE"))
    parser.add_argument("--planner", default="plan")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    changes = dict(args.option)
    try:
        replayed = replay(args.run, args.planner, changes)
        result = scored(replayed, json.loads((args.run / "run.json").read_text(encoding="utf-8"))["dataset"])
    except PlanKGError as error:
        sys.exit(f"replay_consensus: {error}")
    if args.json:
        print(json.dumps(result, indent=2))
        return
    what = ", ".join(f"{key} {text}" for key, text in args.option) or "no change"
    print(f"{args.planner} in {args.run}, {what}: {result['plans']} plans replayed, {result['changed']} changed\n")
    print("| metric | recorded | replayed | changed plans better / worse |\n|---|---|---|---|")
    for name, row in result["metrics"].items():
        print(f"| {name} | {row['recorded']:.4f} | {row['replayed']:.4f} | {row['better']} / {row['worse']} |")
    for task in result["changed_tasks"]:
        print(f"- changed: {parsing.one_line(task)}")


if __name__ == "__main__":
    main()
