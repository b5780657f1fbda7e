"""The everyday task set (benchmarks/everyday.json) and its check: every step it names is admissible, and the
check passes and fails the plans it should."""

import importlib.util
import json
from pathlib import Path

from plan_kg import plugins

ROOT = Path(__file__).resolve().parent.parent
spec = importlib.util.spec_from_file_location("everyday", ROOT / "benchmarks" / "everyday.py")
everyday = importlib.util.module_from_spec(spec)
spec.loader.exec_module(everyday)


def test_every_step_the_set_names_is_a_robothow_action():
    steps = set(plugins.domain("robothow").steps)
    tasks = json.loads((ROOT / "benchmarks" / "everyday.json").read_text(encoding="utf-8"))["tasks"]
    assert len(tasks) >= 20
    named = [step for task in tasks for group in task["all"] for step in group] + \
        [step for task in tasks for step in task["none"]]
    assert [step for step in named if step not in steps] == []
    # None of them is a task of the pool the planner retrieves from.
    pool = {program.task.lower() for program in plugins.domain("robothow").programs}
    assert [task["task"] for task in tasks if task["task"].lower() in pool] == []


def test_the_check_names_what_a_plan_misses():
    expected = {"all": [["find iron", "grab iron"], ["find shirt"]], "none": ["switch off iron"]}
    assert everyday.check(["walk to bedroom", "grab iron", "find shirt"], expected) == []
    missed = everyday.check(["find shirt", "switch off iron"], expected)
    assert missed == ["find iron | grab iron", "not switch off iron"]
