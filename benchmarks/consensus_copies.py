"""Where the consensus replaced the model's plan with a retrieved program, would keeping the model's plan have been
better? Reads an evaluation's records (``plan-kg evaluate ... --out RUN``) and scores, against each reference, the
model's own plan (``trace.consensus.model_steps``) and the plan that was kept, for two rules that would have kept
the model's plan (issue 23, lever 5):

- a similarity floor: the chosen program's task name is less than FLOOR similar to the task (the translator's
  cosine), so retrieval was "far";
- the task's own objects: the chosen program names fewer of the objects of the task's own words than the
  model's plan does.

    python benchmarks/consensus_copies.py runs/u08 [--planner plan] [--json]

The change is the mean ROUGE-1 F1 over all the run's plans of that planner, had the rule kept the model's plan
(the consensus stage's later steps, a goal or required step put in, left as they were). This reads the references:
it measures a rule on an evaluation's output, it plans nothing.
"""

import argparse
import json
from pathlib import Path

from plan_kg import get_planner
from plan_kg.metrics import rouge1_f1
from plan_kg.stages.grounding import own_objects

FLOORS = (0.4, 0.5, 0.6, 0.7, 0.8)


def copies_of(records: list[dict], planner) -> list[dict]:
    """Each plan the consensus took from a retrieved program: the chosen task, its name's cosine to the task, the
    ROUGE-1 of the model's own plan and of the kept plan, and whether the kept plan names fewer of the task's own
    objects than the model's."""
    vocabulary, found = planner.objects(), []
    for record in records:
        trace = record["trace"]
        consensus = trace.get("consensus") or {}
        chosen, exemplars = consensus.get("chosen", "model"), trace.get("exemplars") or []
        if chosen == "model" or chosen not in exemplars:
            continue
        vectors = planner.translator.embed([record["task"], chosen])
        own = set(own_objects(record["task"], trace.get("entities") or [], planner))

        def named(steps: list[str], own: set[str] = own) -> int:
            return len({vocabulary.object_of_step(step) for step in steps} & own)

        model_steps = consensus["model_steps"]
        model, kept = rouge1_f1([model_steps, record["steps"]], [record["reference"]] * 2)
        found.append({"task": record["task"], "chosen": chosen, "cosine": float(vectors[1] @ vectors[0]),
                      "model": model, "kept": kept, "fewer_own_objects": named(record["steps"]) < named(model_steps)})
    return found


def rules(copies: list[dict], plans: int) -> list[dict]:
    """What keeping the model's plan would have done, for each rule: plans reached, better, worse, and the change
    of the mean ROUGE-1 over all ``plans``."""

    def rule(name: str, applies) -> dict:
        reached = [copy for copy in copies if applies(copy)]
        change = sum(copy["model"] - copy["kept"] for copy in reached) / max(1, plans)
        return {"rule": name, "plans": len(reached), "better": sum(c["model"] > c["kept"] for c in reached),
                "worse": sum(c["model"] < c["kept"] for c in reached), "rouge1_change": round(change, 4)}

    return [*(rule(f"name cosine below {floor}", lambda c, floor=floor: c["cosine"] < floor) for floor in FLOORS),
            rule("fewer of the task's own objects", lambda c: c["fewer_own_objects"])]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run", type=Path, help="an evaluation's --out folder")
    parser.add_argument("--planner", default="plan")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()

    if not (args.run / "plans.jsonl").is_file():
        parser.error(f"{args.run} holds no plans.jsonl: give an evaluation's --out folder")
    records = [r for r in map(json.loads, (args.run / "plans.jsonl").open(encoding="utf-8"))
               if r["planner"] == args.planner and not r.get("error")]
    copies = copies_of(records, get_planner(seed=0, generation=False))
    report = {"plans": len(records), "replaced": len(copies), "rules": rules(copies, len(records)), "copies": copies}
    if args.json:
        print(json.dumps(report, indent=2))
        return
    print(f"{len(copies)} of {len(records)} plans are a retrieved program the consensus chose\n")
    print("| task | chosen program | name cosine | ROUGE-1 model's plan | ROUGE-1 kept |")
    print("|---|---|---|---|---|")
    for c in sorted(copies, key=lambda c: c["cosine"]):
        print(f"| {c['task']} | {c['chosen']} | {c['cosine']:.2f} | {c['model']:.3f} | {c['kept']:.3f} |")
    print("\n| keep the model's plan where | plans | better | worse | ROUGE-1 change (all plans) |")
    print("|---|---|---|---|---|")
    for row in report["rules"]:
        print(f"| {row['rule']} | {row['plans']} | {row['better']} | {row['worse']} | {row['rouge1_change']:+.4f} |")


if __name__ == "__main__":
    main()
