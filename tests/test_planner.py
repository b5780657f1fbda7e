"""The planner end to end: the shipped starter graph, the packaged sentence-transformer and the packaged
Gemma 3 270M, through the Python API and ``plan-kg plan``."""

import json

import pytest
from conftest import DATA, run_plan_kg

from plan_kg import Planner, plugins
from plan_kg.steps import goes_round

BAD_TASKS = json.loads((DATA / "bad-inputs" / "tasks.json").read_text(encoding="utf-8"))
ROBOTHOW = set(plugins.domain("robothow").steps)


@pytest.fixture(scope="module")
def planner():
    return Planner(seed=0)


def test_watch_tv_plan_is_admissible_and_grounded(planner):
    plan = planner.plan("Watch TV")
    assert 1 <= len(plan.steps) <= 20
    assert all(step in ROBOTHOW for step in plan.steps)
    trace = plan.trace
    assert trace["seeds"] == ["watch tv", "tv"]
    assert trace["edges"] and all(e["cosine"] >= 0.4 and e["adapted"] >= 0.6 for e in trace["edges"])
    assert trace["procedural_prompt"] and all(s in ROBOTHOW for s in trace["admissible_prompt"])
    assert any("tv" in s or "television" in s for s in trace["admissible_prompt"])
    assert trace["stop_reason"] in {"max_steps", "done", "repeat", "length"}
    # The default selector chose every step among a shortlist it shows, best first; a better one was passed
    # over only because it would have gone round a loop.
    written = trace["consensus"]["model_steps"]
    for i, record in enumerate(trace["steps"][: len(written)]):
        scores = [c["score"] for c in record["candidates"]]
        ranked = [c["step"] for c in record["candidates"]]
        assert record["step"] == written[i] and scores == sorted(scores, reverse=True)
        assert all(goes_round(written[:i], step) for step in ranked[: ranked.index(record["step"])])
    assert trace["exemplars"] and len(trace["exemplars"]) == 3
    assert set(plan.timings) >= {
        "parsing",
        "retrieval",
        "adaption",
        "knowledge_translation",
        "exemplar_retrieval",
        "selection",
        "total",
    }


def test_watch_tv_walks_to_the_living_room_and_switches_on_the_tv(planner):
    # The graph places a tv in the living room (the retrieved programs open in the home office) and its
    # prerequisites switch it on.
    plan = planner.plan("Watch TV")
    assert plan.steps[0] == "walk to living_room" and plan.trace["room"] == "living_room"
    assert {"switch on tv", "switch on television"} & set(plan.steps)


def test_greedy_plan_is_the_same_whatever_the_seed():
    # As --seed's help says: PLAN decodes greedily, so the seed (sent with each request) changes nothing.
    planner = Planner(seed=3, max_steps=4)
    first = planner.plan("Make coffee").steps
    assert planner.plan("Make coffee").steps == first
    planner.seed = 11
    assert first and planner.plan("Make coffee").steps == first


def test_ablations_change_what_the_prompt_holds():
    base = Planner(max_steps=1).plan("Read book").trace
    no_adaption = Planner(max_steps=1, adaption=False).plan("Read book").trace
    assert all(e["cosine"] is None for e in no_adaption["edges"])
    no_symbolic = Planner(max_steps=1, symbolic=False).plan("Read book").trace
    assert no_symbolic["procedural_prompt"] == list(dict.fromkeys(e["tail"] for e in no_symbolic["edges"]))
    raw = Planner(max_steps=1, knowledge_translation=False).plan("Read book").trace
    assert raw["admissible_prompt"] == raw["procedural_prompt"] == base["procedural_prompt"]
    assert base["admissible_prompt"] != base["procedural_prompt"]


def test_task_with_no_known_concept_plans_with_the_lm_alone(planner):
    plan = Planner(max_steps=2).plan("asdkjh qwpoeiru zmxncb")
    assert plan.trace["seeds"] == [] and plan.trace["edges"] == []
    assert plan.trace["notes"] == ["no known concept in the task: planned with the language model alone"]


def test_plan_command_json(cli):
    code, out, err = cli("plan", "Watch TV", "--max-steps", "3", "--json")
    assert code == 0, err
    result = json.loads(out)
    assert result["task"] == "Watch TV" and result["domain"] == "robothow"
    assert 1 <= len(result["steps"]) <= 3 and all(step in ROBOTHOW for step in result["steps"])
    assert {"entities", "edges", "procedural_prompt", "admissible_prompt", "steps"} <= set(result["trace"])
    assert result["timings"]["total"] > 0


def test_plan_command_explain_and_table(cli):
    code, out, _ = cli("plan", "Watch TV", "--max-steps", "2", "--explain")
    assert code == 0
    for part in ["Entities: watch tv, tv", "Subgraph:", "P_G:", "P^_G:", "admissible step", "Plan: Watch TV",
                 "Consensus (mean ROUGE-1 with the others and the voters:"]:
        assert part in out


def test_open_domain_and_steps_file_domain(cli, tmp_path):
    steps = tmp_path / "tv.txt"
    steps.write_text("walk to living room\nswitch on tv\nsit on sofa\nDone\n", encoding="utf-8")
    code, out, _ = cli("plan", "Watch TV", "--domain", str(steps), "--max-steps", "3", "--json")
    assert code == 0
    assert set(json.loads(out)["steps"]) <= {"walk to living room", "switch on tv", "sit on sofa"}
    code, out, _ = cli("plan", "Watch TV", "--domain", "open", "--max-steps", "2", "--json")
    assert code == 0 and json.loads(out)["domain"] == "open"


@pytest.mark.parametrize("task", BAD_TASKS, ids=range(len(BAD_TASKS)))
def test_bad_tasks_plan_or_fail_with_one_line(cli, task):
    code, out, err = cli("plan", task, "--max-steps", "1", "--json")
    if code == 0:
        assert set(json.loads(out)["steps"]) <= ROBOTHOW
    else:
        assert code == 1
        lines = [line for line in err.splitlines() if line.startswith("Error:")]
        assert len(lines) == 1 and "Traceback" not in err


@pytest.mark.parametrize(
    "option, name, valid",
    [
        ("--backend", "nope", "bart, hf, openai"),
        ("--domain", "nope", "open, robothow, wikihow"),
        ("--translator", "nope", "sentence-transformers"),
        ("--store", "nope", "neo4j, sqlite"),
    ],
)
def test_unknown_names_list_the_valid_ones(cli, option, name, valid):
    code, _, err = cli("plan", "Watch TV", option, name)
    assert code == 1
    assert err.strip().endswith(f"'{name}'; choose from: {valid}")


def test_bad_hyperparameters(cli):
    code, _, err = cli("plan", "Watch TV", "--hops", "4")
    assert code == 1 and "Error: hops must be 1, 2 or 3" in err


def test_missing_tagger_is_one_line_naming_the_fix(tmp_path):
    # A textblob_aptagger package without its model file, ahead of the real one on the path.
    (tmp_path / "textblob_aptagger").mkdir()
    (tmp_path / "textblob_aptagger" / "__init__.py").write_text("")
    result = run_plan_kg("plan", "Watch TV", env={"PYTHONPATH": str(tmp_path)})
    assert result.returncode == 1
    line = result.stderr.strip().splitlines()[-1]
    assert line.startswith("Error: cannot read the part-of-speech tagger ")
    assert line.endswith("reinstall plan-kg's dependency textblob-aptagger (pip install textblob-aptagger)")
    assert "Traceback" not in result.stderr
