"""The planner end to end: the shipped starter graph, the packaged sentence-transformer and the packaged
Gemma 3 270M, through the Python API and ``plan-kg plan``."""

import json
import statistics

import pytest
from conftest import DATA, run_plan_kg

from plan_kg import get_planner, plugins
from plan_kg.parsing import normalize_task
from plan_kg.stages import STAGE_NAMES
from plan_kg.steps import goes_round, undoes, undoes_goal

pytestmark = pytest.mark.slow  # the packaged Gemma 3 270M plans every task here

BAD_TASKS = json.loads((DATA / "bad-inputs" / "tasks.json").read_text(encoding="utf-8"))
ROBOTHOW = set(plugins.domain("robothow").steps)


@pytest.fixture(scope="module")
def planner():
    return get_planner(seed=0)


def test_watch_tv_plan_is_admissible_and_grounded(planner):
    plan = planner.plan("Watch TV")
    state = plan.state
    assert plan.steps and all(step in ROBOTHOW for step in plan.steps)
    assert state.seeds == ["watch tv", "tv"]
    assert state.edges and all(a.cosine >= 0.4 and a.adapted >= 0.6 for a in state.edges)
    assert state.procedural and all(s in ROBOTHOW for s in state.hints)
    assert any("tv" in s or "television" in s for s in state.hints)
    # The model's plan ended for the reason the trace gives: at the retrieved programs' median length, on
    # "Done", or at the step limit.
    written = state.written
    lengths = [len(program.steps) for program in state.programs]
    ends = {"length": len(written.steps) == round(statistics.median(lengths)),
            "done": written.records[-1].step == "Done", "max_steps": len(written.steps) == 20}
    assert ends[written.stop_reason], (written.stop_reason, len(written.steps), lengths)
    # The default selector chose every step among a shortlist it shows, best first; a better one was passed
    # over only because it would have gone round a loop or undone the last step or a goal step.
    assert state.consensus.model_steps == written.steps
    for i, record in enumerate(written.records[: len(written.steps)]):
        scores = [c["score"] for c in record.candidates]
        ranked = [c["step"] for c in record.candidates]
        assert record.step == written.steps[i] and scores == sorted(scores, reverse=True)
        last = written.steps[max(0, i - 1) : i]
        assert all(goes_round(written.steps[:i], step) or any(undoes(before, step) for before in last)
                   or any(undoes_goal(goal, step, state.base) for goal in state.goals)
                   for step in ranked[: ranked.index(record.step)])
    assert len(state.programs) == 3
    assert list(plan.timings) == [*STAGE_NAMES, "total"]


def test_watch_tv_opens_in_a_room_the_domains_programs_walk_to_and_switches_on_the_tv(planner):
    # RobotHow's programs never walk to a "living room" (they open in the home office, dining room, bedroom and
    # bathroom): the plan opens with a walk to one of those. The task's room, where the graph's objects name one
    # by a majority of the scenes, is one of them too.
    plan = planner.plan("Watch TV")
    walked = plugins.domain("robothow").walked_rooms
    assert "living_room" not in walked and plan.state.room in (None, *walked)
    assert plan.steps[0] in {f"walk to {room}" for room in walked}
    assert {"switch on tv", "switch on television"} & set(plan.steps)
    # The graph's order: HasPrerequisite(watch tv, switch tv on) puts the switching on first, and
    # HasLastSubevent(watch tv, turn tv off) keeps "switch off tv" for the end, never right after "switch on tv".
    assert plan.state.first["watch tv"] == ["switch on tv"] and plan.state.last == ["switch off tv"]
    assert plan.steps.index("switch on tv") < plan.steps.index("watch tv")
    assert "switch off tv" not in plan.steps[plan.steps.index("switch on tv") : -1]


def test_the_issues_counterfactual_tasks_follow_their_condition(planner):
    # A place: the plan opens there and watches the tv.
    bedroom = planner.plan("Watch TV in the bedroom").steps
    assert bedroom[0] == "walk to bedroom" and {"watch tv", "watch television"} & set(bedroom)
    # A required step: it is in the plan.
    assert "sit on couch" in planner.plan("Watch TV (sit on couch)").steps
    # Two goals: each part is planned, and both are done, with no second walk into the room the plan is in.
    plan = planner.plan("Make coffee and wash the dishes")
    coffee, dishes = (part.steps for part in plan.state.parts)
    assert {"find coffee", "drink coffee", "pour coffee into coffee_maker", "switch on coffee_maker"} & set(coffee)
    assert {"wash plate", "rinse plate", "put plate on dishwasher", "switch on dishwasher"} & set(dishes)
    rooms = [step for step in plan.steps if step[len("walk to "):] in plugins.domain("robothow").rooms]
    assert len(rooms) == len(set(rooms)) and plan.steps[: len(coffee)] == coffee


def test_greedy_plan_is_the_same_whatever_the_seed(planner):
    # As --seed's help says: PLAN decodes greedily, so the seed (sent with each request) changes nothing.
    short = planner.with_settings(max_steps=4)
    first = short.plan("Make coffee").steps
    assert short.plan("Make coffee").steps == first
    short.seed = 11
    assert first and short.plan("Make coffee").steps == first


def test_ablations_change_what_the_prompt_holds(planner):
    base = planner.with_settings(max_steps=1).run("Read book", until="knowledge_translation")
    no_adaption = planner.with_settings(adaption=False).run("Read book", until="knowledge_translation")
    assert no_adaption.edges and all(a.cosine is None for a in no_adaption.edges)
    no_symbolic = planner.with_settings(symbolic=False).run("Read book", until="knowledge_translation")
    assert no_symbolic.procedural == list(dict.fromkeys(a.edge.tail for a in no_symbolic.edges))
    raw = planner.with_settings(knowledge_translation=False).run("Read book", until="knowledge_translation")
    # Untranslated, the hints are P_G itself, after the walk to the task's room.
    opening = [f"walk to {raw.room}"] if raw.room else []
    assert raw.procedural == base.procedural and raw.hints == opening + raw.procedural
    assert base.hints != base.procedural


def test_task_with_no_known_concept_plans_with_the_lm_alone(planner):
    plan = planner.with_settings(max_steps=2).plan("asdkjh qwpoeiru zmxncb")
    assert plan.state.seeds == [] and plan.state.edges == [] and plan.steps
    assert plan.state.notes == ["no known concept in the task: planned with the language model alone"]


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
    result = json.loads(out)
    # The open domain keeps the model's own words: no step is translated, so no candidate has a cosine.
    assert code == 0 and result["domain"] == "open" and result["steps"]
    assert all(set(record["candidates"][0]) == {"step", "score", "logprob"} for record in result["trace"]["steps"])


# The bad tasks a user might type that are refused before any model loads, with why; every other one plans.
REFUSED = {0: "the task is empty", 1: "the task is empty", 2: "the task is empty",
           3: "the task is 10000 characters long; the most is 500", 5: "has no words"}


@pytest.mark.parametrize("index", range(len(BAD_TASKS)))
def test_bad_tasks_plan_or_fail_with_one_line(cli, index):
    code, out, err = cli("plan", BAD_TASKS[index], "--max-steps", "1", "--json")
    if index in REFUSED:
        assert code == 1 and "Traceback" not in err
        assert err.splitlines() == [err.splitlines()[0]] and REFUSED[index] in err and err.startswith("Error: ")
    else:
        plan = json.loads(out)
        assert code == 0, err
        assert plan["task"] == normalize_task(BAD_TASKS[index]) and plan["steps"] and set(plan["steps"]) <= ROBOTHOW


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
