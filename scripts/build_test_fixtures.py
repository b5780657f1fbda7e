"""Build tests/data/: the small fixtures the test suite needs in a bare clone, cut from ../shared/data.

Each file keeps the layout of its source, so the same readers run on it. Sources and licences are in
tests/data/README.md. Run from the repository root: python scripts/build_test_fixtures.py
"""

import json
import shutil
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SHARED = ROOT.parent / "shared" / "data"
TARGET = ROOT / "tests" / "data"
TASKS = 8  # tasks of each dataset kept as a mini folder in the release layout


def read(path: str):
    return json.loads((SHARED / path).read_text(encoding="utf-8"))


def write(path: str, rows) -> None:
    (TARGET / path).parent.mkdir(parents=True, exist_ok=True)
    (TARGET / path).write_text(json.dumps(rows, ensure_ascii=False, indent=0) + "\n", encoding="utf-8")


def title(program: str) -> str:
    return program.partition("\n")[0]


def steps_of(programs: list[str]) -> list[str]:
    return [line.partition(": ")[2].strip() for p in programs for line in p.splitlines()[1:]]


# RobotHow: the first tasks, the first two different human programs of every task in the pool, and every
# step they use as the admissible set.
tasks = read("robothow/tasks.json")[:TASKS]
programs, kept = [], {}
for program in dict.fromkeys(read("robothow/programs.json")):
    if kept.setdefault(title(program), 0) < 2:
        kept[title(program)] += 1
        programs.append(program)
write("robothow/tasks.json", tasks)
write("robothow/programs.json", programs)
actions = read("robothow/actions.json")
used = {step.lower() for step in steps_of(tasks + programs)}
write("robothow/actions.json", [a for a in actions if a.lower().replace("_", " ") in used or a == "Done"])
for setting in ("initial_configuration", "intermediate_step", "final_goal"):
    write(f"robothow/counterfactual/{setting}.json", read(f"robothow/counterfactual/{setting}.json")[:3])
shutil.copy(SHARED / "robothow/chain_of_thought_exemplars.json", TARGET / "robothow")

# WikiHow: the same cut; its steps file is the steps of the kept tasks.
tasks = read("wikihow/tasks.json")[:TASKS]
write("wikihow/tasks.json", tasks)
used = {step.lower().rstrip(",").rstrip(".") for step in steps_of(tasks)}
write("wikihow/steps.json", [s for s in read("wikihow/steps.json") if s.rstrip(",").rstrip(".") in used])
write("wikihow/counterfactual/intermediate_step.json", read("wikihow/counterfactual/intermediate_step.json")[:3])
shutil.copy(SHARED / "wikihow/chain_of_thought_exemplars.json", TARGET / "wikihow")

# ConceptNet: the official-format sample whole (764 rows), and the ConceptNet-100K triples about a few
# household things (their heads start with these words, or their tails are these), a graph of every relation.
(TARGET / "conceptnet").mkdir(exist_ok=True)
shutil.copy(SHARED / "conceptnet/assertions-sample.csv", TARGET / "conceptnet")
lines = (SHARED / "conceptnet/cn100k.tsv").read_text(encoding="utf-8").splitlines(keepends=True)
household = [
    line for line in lines
    if line.split("\t")[1].startswith(("tv", "television", "kitchen", "cup", "remote"))
    or line.split("\t")[2].strip() in ("television", "kitchen")
]
(TARGET / "conceptnet/cn100k-household.tsv").write_text("".join(household), encoding="utf-8")

# The broken and hostile inputs, every one of them.
shutil.copytree(SHARED / "bad-inputs", TARGET / "bad-inputs", dirs_exist_ok=True)
for path in TARGET.rglob("*"):
    path.chmod(0o644 if path.is_file() else 0o755)
print(f"wrote {sum(1 for p in TARGET.rglob('*') if p.is_file())} files under {TARGET.relative_to(ROOT)}")
