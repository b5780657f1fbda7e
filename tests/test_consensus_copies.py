"""benchmarks/consensus_copies.py: which plans the consensus took from a retrieved program, and what keeping the
model's plan would have done, on hand-made evaluation records and the real translator."""

import importlib.util
from pathlib import Path

import pytest

from plan_kg import get_planner

ROOT = Path(__file__).resolve().parent.parent
spec = importlib.util.spec_from_file_location("consensus_copies", ROOT / "benchmarks" / "consensus_copies.py")
consensus_copies = importlib.util.module_from_spec(spec)
spec.loader.exec_module(consensus_copies)


def record(task, steps, reference, chosen, model_steps, entities):
    consensus = {"chosen": chosen, "model_steps": model_steps}
    return {"task": task, "steps": steps, "reference": reference,
            "trace": {"consensus": consensus, "exemplars": ["Surf internet", "Sit in chair"], "entities": entities}}


@pytest.mark.slow
def test_a_copy_of_a_far_program_that_drops_the_tasks_object_is_found_and_scored():
    planner = get_planner(seed=0, generation=False)
    reference = ["walk to home_office", "find tv", "switch on tv", "watch tv"]
    records = [
        # The consensus took "Surf internet", which has no tv; the model's plan watched the tv.
        record("Watch TV", ["walk to home_office", "find computer", "switch on computer"], reference,
               "Surf internet", ["find tv", "switch on tv", "watch tv"], ["watch tv", "tv"]),
        # The model's own plan was kept: not a copy.
        record("Sit", ["find chair", "sit on chair"], ["sit on chair"], "model", ["find chair", "sit on chair"],
               ["sit"]),
    ]
    copies = consensus_copies.copies_of(records, planner)
    assert [(c["task"], c["chosen"], c["fewer_own_objects"]) for c in copies] == [("Watch TV", "Surf internet", True)]
    assert copies[0]["model"] > copies[0]["kept"]
    assert copies[0]["cosine"] < 0.5  # "Watch TV" and "Surf internet" are far apart
    by_rule = {row["rule"]: row for row in consensus_copies.rules(copies, len(records))}
    assert by_rule["fewer of the task's own objects"]["better"] == 1
    assert by_rule["name cosine below 0.4"]["plans"] == (copies[0]["cosine"] < 0.4)
    change = by_rule["name cosine below 0.8"]["rouge1_change"]
    assert change == pytest.approx((copies[0]["model"] - copies[0]["kept"]) / 2, abs=1e-4)


def test_a_folder_without_records_is_one_error_line(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr("sys.argv", ["consensus_copies.py", str(tmp_path)])
    with pytest.raises(SystemExit) as exit_info:
        consensus_copies.main()
    assert exit_info.value.code == 2
    assert capsys.readouterr().err.splitlines()[-1].endswith("holds no plans.jsonl: give an evaluation's --out folder")
