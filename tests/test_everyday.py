"""The everyday task sets (benchmarks/everyday.json, everyday-2.json) and their check: every step they name is
admissible, no task is a pool task or in both sets, the check passes and fails the plans it should, and a broken
set file or a task the planner refuses gets a one-line answer (a held-back set is run with the same script)."""

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import DATA

from plan_kg import get_planner, plugins
from plan_kg.errors import PlanKGError
from plan_kg.parsing import normalize_task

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


@pytest.mark.parametrize("content", [
    b"{", b'\xff\xfe{"tasks": []}', b"[]", b'{"tasks": []}', b'{"tasks": [{"task": "Iron a shirt"}]}',
    b'{"tasks": [{"task": "Iron a shirt", "all": [[]]}]}', b'{"tasks": [{"task": 3, "all": [["find iron"]]}]}',
    b'{"tasks": [{"task": "Iron a shirt", "all": [["find iron"]], "none": "switch off iron"}]}', None,
])
def test_a_file_that_is_no_task_set_stops_with_one_line(tmp_path, content):
    path = tmp_path / "set.json"
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(SystemExit) as stopped:
        everyday.read_tasks(path)
    message = str(stopped.value.code)
    assert message.startswith("everyday: ") and "\n" not in message and str(path) in message


def test_the_script_exits_non_zero_with_one_line_on_a_broken_set(tmp_path):
    path = tmp_path / "set.json"
    path.write_text('{"tasks": [{"task": "Iron a shirt", "all": "find iron"}]}', encoding="utf-8")
    done = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "everyday.py"), "--tasks", str(path)],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 1 and done.stdout == ""
    assert done.stderr.strip().splitlines() == [f"everyday: task 1 of {path} is not {everyday.TASK_FORMAT} with no "
                                                "empty group"]


@pytest.mark.slow
def test_a_task_the_planner_refuses_fails_and_the_set_goes_on():
    planner = get_planner(seed=0, generation=False)  # a refused task is refused before any model runs
    tasks = json.loads((DATA / "bad-inputs" / "tasks.json").read_text(encoding="utf-8"))
    refused = []
    for task in tasks:
        try:
            normalize_task(task)
        except PlanKGError as error:
            refused.append((task, str(error)))
    assert len(refused) >= 4  # empty, blank, a newline, 10,000 characters, emoji only
    for task, error in refused:
        row = everyday.plan_row(planner, {"task": task, "all": [["find iron"]]})
        assert row["passed"] is False and row["steps"] == [] and row["missed"] == [f"refused: {error}"]
    assert everyday.cell("a | b\nc\x00d") == "a \\| b c d"  # a hostile task stays one cell of the table
