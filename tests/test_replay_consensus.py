"""benchmarks/replay_consensus.py: the consensus stage replayed from an evaluation's records gives the plans a real
evaluation gives, with the settings unchanged and changed (the real model, RobotHow's shared tasks)."""

import importlib.util
import json
from pathlib import Path

import pytest

from plan_kg.errors import PlanKGError

ROOT = Path(__file__).resolve().parent.parent
spec = importlib.util.spec_from_file_location("replay_consensus", ROOT / "benchmarks" / "replay_consensus.py")
replay_consensus = importlib.util.module_from_spec(spec)
spec.loader.exec_module(replay_consensus)

# "Turn on light" (task 4): the consensus keeps the model's plan and puts a goal step into it.
TASK = ("--skip", "3", "--limit", "4")
METRICS = ("--metric", "rouge1_f1", "--metric", "sbleu")
OFF = {"goal_in_plan": False, "objects_in_plan": False}


def plans(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / "plans.jsonl").read_text(encoding="utf-8").splitlines()]


@pytest.mark.slow
@pytest.mark.shared_data
def test_a_replay_plans_what_the_evaluation_plans(cli, shared, tmp_path):
    data = shared / "robothow"
    default, off = tmp_path / "default", tmp_path / "off"
    code, _, err = cli("evaluate", "--dataset", "robothow", "--data", data, "--planner", "plan", "--unseen", "0.7",
                       *TASK, *METRICS, "--out", default)
    assert code == 0, err
    settings = [arg for key, value in OFF.items() for arg in ("-o", key, str(value).lower())]
    code, _, err = cli("evaluate", "--dataset", "robothow", "--data", data, "--planner", "plan", "--unseen", "0.7",
                       *TASK, *METRICS, *settings, "--out", off)
    assert code == 0, err
    [recorded], [real] = plans(default), plans(off)
    assert recorded["steps"] != real["steps"]  # the settings change this plan
    [same] = replay_consensus.replay(default, "plan", {})
    assert same["steps"] == recorded["steps"]
    [changed] = replay_consensus.replay(default, "plan", OFF)
    assert changed["steps"] == real["steps"]
    result = replay_consensus.scored([changed], "robothow")
    assert result["changed"] == 1 and result["changed_tasks"] == ["Turn on light"]
    assert result["metrics"]["rouge1_f1"]["replayed"] == pytest.approx(real["metrics"]["rouge1_f1"])
    assert result["metrics"]["rouge1_f1"]["recorded"] == pytest.approx(recorded["metrics"]["rouge1_f1"])


def test_a_folder_that_is_no_evaluation_or_a_baseline_is_one_error(tmp_path):
    with pytest.raises(PlanKGError, match="no evaluation's --out folder"):
        replay_consensus.replay(tmp_path, "plan", {})
    (tmp_path / "run.json").write_text('{"dataset": "robothow"}', encoding="utf-8")
    (tmp_path / "plans.jsonl").write_text('{"planner": "plan", "id"\n', encoding="utf-8")  # cut short
    with pytest.raises(PlanKGError, match="no evaluation's --out folder"):
        replay_consensus.replay(tmp_path, "plan", {})
    (tmp_path / "plans.jsonl").write_text("", encoding="utf-8")
    with pytest.raises(PlanKGError, match="only plan and its ablations"):
        replay_consensus.replay(tmp_path, "nearest-task", {})
