"""The everyday task sets (benchmarks/everyday.json, everyday-2.json) and their check: every step they name is
admissible, no task is a pool task or in both sets, and the check passes and fails the plans it should."""

import importlib.util
import json
from pathlib import Path

import pytest

from plan_kg import plugins

ROOT = Path(__file__).resolve().parent.parent
spec = importlib.util.spec_from_file_location("everyday", ROOT / "benchmarks" / "everyday.py")
everyday = importlib.util.module_from_spec(spec)
spec.loader.exec_module(everyday)


def read(name: str) -> list[dict]:
    return json.loads((ROOT / "benchmarks" / name).read_text(encoding="utf-8"))["tasks"]


@pytest.mark.parametrize("name", ["everyday.json", "everyday-2.json"])
def test_every_step_the_set_names_is_a_robothow_action(name):
    steps = set(plugins.domain("robothow").steps)
    tasks = read(name)
    assert len(tasks) >= 20
    named = [step for task in tasks for group in task["all"] for step in group] + \
        [step for task in tasks for step in task["none"]]
    assert [step for step in named if step not in steps] == []
    # None of them is a task of the pool the planner retrieves from.
    pool = {program.task.lower() for program in plugins.domain("robothow").programs}
    assert [task["task"] for task in tasks if task["task"].lower() in pool] == []
    assert all(group for task in tasks for group in task["all"])  # an empty group could never pass


def test_the_second_set_shares_no_task_with_the_first():
    first = {task["task"].lower() for task in read("everyday.json")}
    assert [task["task"] for task in read("everyday-2.json") if task["task"].lower() in first] == []


def test_the_check_names_what_a_plan_misses():
    expected = {"all": [["find iron", "grab iron"], ["find shirt"]], "none": ["switch off iron"]}
    assert everyday.check(["walk to bedroom", "grab iron", "find shirt"], expected) == []
    missed = everyday.check(["find shirt", "switch off iron"], expected)
    assert missed == ["find iron | grab iron", "not switch off iron"]
