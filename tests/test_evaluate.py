"""``plan-kg evaluate``: outputs, resuming, one task's error, --data folders, constructed variants, bad input."""

import csv
import json

import pytest
from conftest import DATA, run_plan_kg, write_layout

from plan_kg import plugins
from plan_kg.datasets import Dataset
from plan_kg.hookspecs import hookimpl

FAST = ("--metric", "sbleu", "--metric", "rouge1_f1")
TASKS = [
    "Task: Watch TV\nStep 1: Walk to living room\nStep 2: Switch on television\nStep 3: Watch television",
    "Task: Get milk\nStep 1: Walk to kitchen\nStep 2: Open fridge\nStep 3: Grab milk",
    "Task: Read book\nStep 1: Walk to bedroom\nStep 2: Find book\nStep 3: Read book",
]
# "Read book" is not in the pool, so the pool offers the other two; a second "Watch TV" program exists.
PROGRAMS = [TASKS[0], "Task: Watch TV\nStep 1: Find remote control\nStep 2: Switch on television", TASKS[1]]


@pytest.fixture
def data(tmp_path):
    return write_layout(tmp_path / "data", TASKS, PROGRAMS)


def read_plans(out):
    return [json.loads(line) for line in (out / "plans.jsonl").read_text(encoding="utf-8").splitlines()]


def test_outputs_of_a_run(cli, data, tmp_path):
    out = tmp_path / "out"
    code, stdout, err = cli("evaluate", "--dataset", "robothow", "--data", data, "--planner", "nearest-task",
                            "--planner", "second-human", "--planner", "nearest-program", "--out", out, "--json", *FAST)
    assert code == 0, err
    result = json.loads(stdout)
    assert (result["dataset"], result["setting"], result["tasks"]) == ("robothow", "original", 3)
    nearest = result["summary"]["nearest-task"]
    assert {"sbleu", "rouge1_f1", "steps_mean", "seconds"} <= set(nearest)
    assert nearest["tasks"] == 3 and nearest["errors"] == 0
    # The second human program exists for "Watch TV" alone.
    assert result["summary"]["second-human"]["tasks"] == 1
    plans = {(r["planner"], r["task"]): r for r in read_plans(out)}
    assert plans[("nearest-task", "Watch TV")]["trace"]["nearest_task"] != "Watch TV"
    assert plans[("nearest-program", "Watch TV")]["trace"]["nearest_task"] == "Get milk"  # never its own
    assert plans[("second-human", "Watch TV")]["steps"] == ["Find remote control", "Switch on television"]
    rows = list(csv.DictReader((out / "metrics.csv").open(encoding="utf-8")))
    assert len(rows) == 9 and set(rows[0]) >= {"planner", "id", "task", "sbleu", "rouge1_f1", "steps", "seconds"}
    summary = (out / "summary.md").read_text(encoding="utf-8")
    assert "| planner | sbleu | rouge1_f1 |" in summary and "| nearest-task |" in summary


def test_the_unseen_setting_is_named_in_the_summary(cli, data, tmp_path):
    out = tmp_path / "out"
    code, stdout, err = cli("evaluate", "--dataset", "robothow", "--data", data, "--planner", "nearest-task",
                            "--unseen", "0.8", "--out", out, "--json", *FAST)
    assert code == 0, err
    assert json.loads(stdout)["unseen"] == 0.8
    assert (out / "summary.md").read_text(encoding="utf-8").startswith("# robothow, original, unseen 0.8: 3 tasks")


def test_a_rerun_skips_finished_tasks(cli, data, tmp_path):
    out = tmp_path / "out"
    args = ("evaluate", "--dataset", "robothow", "--data", data, "--planner", "nearest-task", "--out", out, *FAST)
    assert cli(*args, "--limit", "2")[0] == 0
    assert [r["task"] for r in read_plans(out)] == ["Watch TV", "Get milk"]
    # Mark a finished plan: a rerun that planned it again would overwrite the mark.
    lines = read_plans(out)
    lines[0]["steps"] = ["a mark"]
    (out / "plans.jsonl").write_text("".join(json.dumps(r) + "\n" for r in lines), encoding="utf-8")
    code, stdout, err = cli(*args, "--json")
    assert code == 0, err
    plans = read_plans(out)
    assert [r["task"] for r in plans] == ["Watch TV", "Get milk", "Read book"]
    assert plans[0]["steps"] == ["a mark"]
    assert json.loads(stdout)["summary"]["nearest-task"]["tasks"] == 3


def test_skip_leaves_out_the_first_tasks_but_not_their_programs(cli, data, tmp_path):
    out = tmp_path / "out"
    code, stdout, err = cli("evaluate", "--dataset", "robothow", "--data", data, "--planner", "nearest-task",
                            "--skip", "1", "--limit", "2", "--out", out, "--json", *FAST)
    assert code == 0, err
    plans = read_plans(out)
    assert [r["task"] for r in plans] == ["Get milk"]
    assert plans[0]["trace"]["nearest_task"] == "Watch TV"  # the first task's programs stay in the pool
    assert json.loads(stdout)["tasks"] == 1


def test_an_error_on_one_task_is_recorded_and_the_run_goes_on(cli, tmp_path):
    # The pool holds "Watch TV" alone: nearest-task has no other task to offer for it.
    data = write_layout(tmp_path / "data", TASKS[:2], PROGRAMS[:1])
    out = tmp_path / "out"
    code, stdout, err = cli("evaluate", "--dataset", "robothow", "--data", data, "--planner", "nearest-task",
                            "--out", out, "--json", *FAST)
    assert code == 0, err
    plans = {r["task"]: r for r in read_plans(out)}
    assert "no other task" in plans["Watch TV"]["error"]
    assert plans["Get milk"]["error"] is None and plans["Get milk"]["steps"]
    summary = json.loads(stdout)["summary"]["nearest-task"]
    assert (summary["tasks"], summary["errors"]) == (1, 1)
    assert "no other task" in (out / "metrics.csv").read_text(encoding="utf-8")


def test_constructed_counterfactual_tasks(cli, data, tmp_path):
    out = tmp_path / "out"
    code, stdout, err = cli("evaluate", "--dataset", "robothow", "--data", data, "--setting", "final_goal",
                            "--seed", "4", "--planner", "nearest-task", "--out", out, "--json", *FAST)
    assert code == 0, err
    plans = read_plans(out)
    assert len(plans) == 1 and " and " in plans[0]["task"]
    # The pool never offers a task the variant was made from.
    first, second = plans[0]["task"].split(" and ")
    assert plans[0]["trace"]["nearest_task"] not in (first, second)
    # Another setting into the same folder would mix two runs.
    code, _, err = cli("evaluate", "--dataset", "robothow", "--data", data, "--planner", "nearest-task",
                       "--out", out, *FAST)
    assert code == 1 and err.startswith("Error: ") and "another --out" in err


@pytest.mark.slow
def test_robothow_rows_with_every_metric(cli, tmp_path):
    out = tmp_path / "out"
    code, stdout, err = cli("evaluate", "--dataset", "robothow", "--data", DATA / "robothow", "--setting",
                            "initial_configuration", "--planner", "nearest-task", "--limit", "3", "--out", out,
                            "--json")
    assert code == 0, err
    entry = json.loads(stdout)["summary"]["nearest-task"]
    assert set(entry) >= {"sbleu", "rouge1_f1", "bertscore_f1", "wmd", "wmd_paper_compat", "steps_mean", "seconds"}
    assert all(0 <= entry[m] <= 1 for m in ("sbleu", "rouge1_f1", "bertscore_f1", "wmd_paper_compat"))
    assert entry["wmd"] > 0
    first = read_plans(out)[0]
    assert first["task"] == "Write an email in bedroom" and first["trace"]["nearest_task"] != "Write an email"


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("--dataset", "nope"), "unknown dataset 'nope'"),
        (("--dataset", "robothow", "--planner", "gpt5"), "unknown planner 'gpt5'"),
        (("--dataset", "robothow", "--ablation", "no-brain"), "unknown ablation 'no-brain'"),
        (("--dataset", "robothow", "--metric", "bleu4"), "unknown metric 'bleu4'"),
        (("--dataset", "robothow", "--setting", "sideways"), "unknown setting 'sideways'"),
        (("--dataset", "robothow", "--limit", "0"), "--limit must be at least 1"),
        (("--dataset", "robothow", "--jobs", "0"), "--jobs must be at least 1"),
        (("--dataset", "robothow", "--skip", "-1"), "--skip must be 0 or more"),
        (("--dataset", "robothow", "--skip", "2", "--limit", "2"), "--skip must be less than --limit"),
    ],
)
def test_bad_input_is_one_error_line(cli, data, tmp_path, args, message):
    code, stdout, err = cli("evaluate", "--data", data, "--out", tmp_path / "out", *args)
    assert code == 1 and stdout == ""
    assert err.startswith("Error: ") and message in err and err.count("\n") == 1


def test_a_broken_or_missing_dataset_is_one_error_line(cli, tmp_path):
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "tasks.json").write_text('["Task: A\\nStep 1: b", ', encoding="utf-8")
    for folder, message in ((broken, "cannot read dataset file"), (tmp_path / "nowhere", "does not exist")):
        code, _, err = cli("evaluate", "--dataset", "robothow", "--data", folder, "--planner", "nearest-task",
                           "--out", tmp_path / "out")
        assert code == 1 and err.startswith("Error: ") and message in err and err.count("\n") == 1


class KitchenPlugin:
    """A third-party dataset and metric, registered by hand as a package's entry point would be."""

    def __init__(self, folder):
        self.folder = folder

    @hookimpl
    def register_datasets(self, register):
        register("kitchen", lambda data_dir=None: Dataset("kitchen", data_dir or self.folder))

    @hookimpl
    def register_metrics(self, register):
        register("steps_ratio", lambda preds, refs: [len(p) / max(len(r), 1) for p, r in zip(preds, refs, strict=True)])


@pytest.fixture
def kitchen_plugin(data):
    plugins.register_plugin(KitchenPlugin(data), name="kitchen-plugin")
    yield
    plugins.unregister_plugin("kitchen-plugin")


def test_plugin_dataset_and_metric(cli, kitchen_plugin, tmp_path):
    code, stdout, err = cli("evaluate", "--dataset", "kitchen", "--planner", "nearest-task", "--metric", "steps_ratio",
                            "--out", tmp_path / "out", "--json")
    assert code == 0, err
    result = json.loads(stdout)
    assert result["dataset"] == "kitchen" and result["tasks"] == 3
    assert result["summary"]["nearest-task"]["steps_ratio"] > 0
    assert "`steps_ratio`: a plugin metric" in (tmp_path / "out" / "summary.md").read_text(encoding="utf-8")


def test_a_misspelt_backend_option_fails_before_any_work(tmp_path):
    result = run_plan_kg("evaluate", "--dataset", "robothow", "--data", DATA / "robothow", "--planner", "vanilla",
                         "-o", "thread", "1", "--out", tmp_path / "out")
    assert result.returncode == 1
    assert result.stderr.splitlines() == ["Error: backend 'hf' has no option 'thread'; its options: threads, device, "
                                          "reuse_cache"]
    assert not (tmp_path / "out" / "plans.jsonl").exists()
