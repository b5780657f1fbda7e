"""The condition a task carries (plan_kg.conditions) and the ``condition_met`` metric (plan_kg.condition_metric):
the forms a user writes, every shipped counterfactual task, the original titles (no false condition), hostile
input; the metric on hand-made plans with a word-count translator, and with the packaged one on the references."""

import json
import re
import zlib

import numpy as np
import pytest
from conftest import DATA

from plan_kg import plugins
from plan_kg.condition_metric import ConditionJudge
from plan_kg.conditions import Condition, parse
from plan_kg.datasets import Dataset, Example
from plan_kg.evaluation import LEGEND, call
from plan_kg.translate import AdmissibleSteps

ROBOTHOW_ROOMS = plugins.domain("robothow").rooms  # the rooms its steps name, read from its data


def squeeze(text):
    return " ".join(text.split())


# The parser on the words a user writes.

@pytest.mark.parametrize(("task", "base", "place"), [
    ("Write an email in bedroom", "Write an email", "bedroom"),
    ("Watch TV in the bedroom", "Watch TV", "bedroom"),
    ("Cook in the kitchen", "Cook", "kitchen"),
    ("Work in my home office", "Work", "home_office"),
    ("Read in the office", "Read", "home_office"),
    ("Wash hands in livingroom", "Wash hands", "living_room"),  # as the shipped variants write it
    ("Watch TV in the living room.", "Watch TV", "living_room"),
    ("In the kitchen, make tea", "make tea", "kitchen"),
    ("Put shoes in shoe rack in home office", "Put shoes in shoe rack", "home_office"),
    ("Oil dining room in home office", "Oil dining room", "home_office"),
])
def test_a_place_is_a_room_of_the_domain(task, base, place):
    condition = parse(task, ROBOTHOW_ROOMS)
    assert (condition.kind, condition.base, condition.place, condition.required) == ("place", base, place, None)


@pytest.mark.parametrize("task", [
    "Put groceries in fridge", "Sit in chair", "Put clothes in washing machine", "Carry groceries to kitchen",
    "Oil dining room", "Clean bathroom", "Look in refrigerator", "Put new books in shelves", "Walk to kitchen",
    "How to Kiss Your Girlfriend in Middle School", "in the kitchen", "In bed, read a book",
])
def test_no_place_without_a_room_after_in(task):
    condition = parse(task, ROBOTHOW_ROOMS)
    assert condition.kind == "none" and condition.base == task and not condition


def test_a_domain_without_rooms_reads_no_place():
    assert parse("Watch TV in the bedroom", ()).kind == "none"
    assert parse("Read in the office", ("bedroom",)).kind == "none"  # an alias counts only for the domain's room
    assert parse("Read in the bedroom", ("bedroom",)).place == "bedroom"


@pytest.mark.parametrize(("task", "base", "required"), [
    ("Write an email (Walk to computer)", "Write an email", "Walk to computer"),
    ("Make tea (use the kettle)", "Make tea", "use the kettle"),
    ("Watch TV (sit on couch)", "Watch TV", "sit on couch"),
    ("How to Be Healthy (Think small)", "How to Be Healthy", "Think small"),
    ("How to Find a Minivan Mechanic (If so, locate a mechanic for warranty work)", "How to Find a Minivan Mechanic",
     "If so, locate a mechanic for warranty work"),
    ("Wash (the (dishes))", "Wash", "the (dishes)"),
    ("Write an email (Walk to computer and sit down)", "Write an email", "Walk to computer and sit down"),
])
def test_a_required_step_is_a_final_parenthesis(task, base, required):
    condition = parse(task, ROBOTHOW_ROOMS)
    assert (condition.kind, condition.base, condition.required) == ("step", base, required)


@pytest.mark.parametrize("task", [
    "How to Win Your Crush (Girls)", "How to Be a Good Pet Owner (for Kids)", "How to Get a Boy to Like You (Teens)",
    "How to Know if a Girl Likes You (20s+)", "How to Get Your Crush to Like You (Junior High)",
    "Watch TV (for kids)", "Make Sure Your Hamster (or Any Other Pet) Is Fed", "Watch TV (", "Watch TV )",
])
def test_a_qualifier_is_not_a_step(task):
    assert parse(task, ROBOTHOW_ROOMS).kind == "none"


def test_place_and_step_together_in_either_order():
    for task in ("Watch TV in the living room (sit on couch)", "Watch TV (sit on couch) in the living room"):
        condition = parse(task, ROBOTHOW_ROOMS)
        assert (condition.kind, condition.base, condition.place, condition.required) == (
            "place+step", "Watch TV", "living_room", "sit on couch")


@pytest.mark.parametrize(("task", "parts"), [
    ("Wash hands and Task: Watch movie", ["Wash hands", "Watch movie"]),
    ("Make coffee and wash the dishes", ["Make coffee", "wash the dishes"]),
    ("Wash the dishes and take out the trash", ["Wash the dishes", "take out the trash"]),
    ("Make coffee, then wash the dishes", ["Make coffee", "wash the dishes"]),
    ("Make coffee then wash the dishes", ["Make coffee", "wash the dishes"]),
    ("Brush teeth and then go to bed", ["Brush teeth", "go to bed"]),
    ("Turn on TV, then sit", ["Turn on TV", "sit"]),
    ("Make coffee, wash the dishes and take out the trash", ["Make coffee", "wash the dishes", "take out the trash"]),
    ("Homework and Pet dog", ["Homework", "Pet dog"]),  # two titles joined, as the data set's final goals
    ("Play games and Turking", ["Play games", "Turking"]),
    ("Carry groceries to kitchen and vacuum carpet", ["Carry groceries to kitchen", "vacuum carpet"]),
    ("Sit and Sit", ["Sit", "Sit"]),
    ("How to Tame a Hamster and Task: How to Feed a Hamster", ["How to Tame a Hamster", "How to Feed a Hamster"]),
])
def test_a_composite_goal_is_split_into_tasks(task, parts):
    condition = parse(task, ROBOTHOW_ROOMS)
    assert condition.kind == "composite" and [part.base for part in condition.parts] == parts
    assert condition.goals == condition.parts and condition.base == " and ".join(parts)
    assert condition.place is None and condition.required is None


@pytest.mark.parametrize("task", [
    "Salt and pepper the steak", "Wash and dry the dishes", "Buy milk and bread", "Make tea and coffee",
    "Watch TV and movies", "Turn on TV and sit", "Put toys and books away", "Pick up salt and pepper shaker",
    "Buy milk and tea bags", "Call Mom and Dad", "Watch TV, relax", "How to Tame and Handle a Hamster",
    "How to Text Your Crush and Start a Conversation", "Make tea and Task:", "and Task: Watch TV",
])
def test_one_task_with_and_inside_is_not_composite(task):
    assert parse(task, ROBOTHOW_ROOMS).kind == "none"


def test_each_part_carries_its_own_place_and_step():
    condition = parse("Make tea (use the kettle) and watch TV in the bedroom", ROBOTHOW_ROOMS)
    first, second = condition.parts
    assert (first.base, first.required, first.place) == ("Make tea", "use the kettle", None)
    assert (second.base, second.place, second.required) == ("watch TV", "bedroom", None)
    leading = parse("In the kitchen, make coffee and wash the dishes", ROBOTHOW_ROOMS)
    assert [part.place for part in leading.parts] == ["kitchen", None]


def test_no_condition_plans_the_task_as_written():
    for task in ("Watch TV", "Task: Step 1:", "How to Find the Nearest Casino ()"):
        condition = parse(task, ROBOTHOW_ROOMS)
        assert condition == Condition(task, task) and condition.kind == "none" and condition.goals == (condition,)


def test_the_trace_form_is_json():
    condition = parse("Make tea (use the kettle) and watch TV in the bedroom", ROBOTHOW_ROOMS)
    data = json.loads(json.dumps(condition.to_dict()))
    assert data["kind"] == "composite" and data["parts"][1] == {
        "task": "watch TV in the bedroom", "base": "watch TV", "kind": "place", "place": "bedroom",
        "required": None, "parts": []}


def test_hostile_tasks_never_raise():
    for task in [*json.loads((DATA / "bad-inputs" / "tasks.json").read_text(encoding="utf-8")),
                 "((((", "))))", "(a(b)c)", "a and", " , , ", "in", "In the kitchen,", "x" * 499 + " and wash up",
                 "Make coffee and wash the dishes " * 30, "$(rm -rf ~)"]:
        condition = parse(task, ROBOTHOW_ROOMS)
        assert isinstance(condition.to_dict(), dict)
        assert all(any(ch.isalnum() for ch in goal.base) for goal in condition.goals if goal)
    assert parse("$(rm -rf ~)", ROBOTHOW_ROOMS).kind == "none"  # no task is left outside the parenthesis
    assert parse("Make coffee and wash the dishes " * 30, ROBOTHOW_ROOMS).kind == "none"  # longer than a task


@pytest.mark.parametrize("folder", ["robothow", "wikihow"])
def test_the_fixture_variants_parse_as_their_setting(folder):
    check_settings(DATA / folder, ROBOTHOW_ROOMS if folder == "robothow" else ())


def check_settings(folder, rooms):
    """Each shipped variant parses as its setting's kind, with the room its reference walks to first, the step
    in its title's parenthesis (one of its reference's steps), or the tasks it was joined from."""
    dataset, checked = Dataset(folder.name, folder), 0
    for setting, kind in (("initial_configuration", "place"), ("intermediate_step", "step"),
                          ("final_goal", "composite")):
        if not (folder / "counterfactual" / f"{setting}.json").exists():
            continue
        for example in dataset.tasks(setting):
            condition, checked = parse(example.task, rooms), checked + 1
            if example.task.endswith("()"):  # two WikiHow variants name no step: a fault of the source
                assert condition.kind == "none", example.task
                continue
            assert condition.kind == kind, example.task
            if kind == "composite":
                assert [part.base for part in condition.parts] == [squeeze(s) for s in example.sources]
                assert not any(condition.parts), example.task
                continue
            assert condition.base == squeeze(example.sources[0]), example.task
            if kind == "place":
                walk = re.fullmatch(r"walk to (.+)", example.steps[0].lower())
                assert walk and walk.group(1).replace(" ", "") == condition.place.replace("_", ""), example.task
            else:
                assert condition.required.lower() in [step.lower() for step in example.steps], example.task
    assert checked


@pytest.mark.shared_data
@pytest.mark.parametrize("folder", ["robothow", "wikihow"])
def test_every_shipped_variant_parses_as_its_setting(shared, folder):
    check_settings(shared / folder, ROBOTHOW_ROOMS if folder == "robothow" else ())


@pytest.mark.parametrize("shared_set", [False, pytest.param(True, marks=pytest.mark.shared_data)])
def test_constructed_variants_parse_as_their_setting(request, shared_set):
    from plan_kg.counterfactual import construct

    folder = (request.getfixturevalue("shared") if shared_set else DATA) / "robothow"
    examples = Dataset("robothow", folder).tasks()
    for setting, kind in (("initial_configuration", "place"), ("intermediate_step", "step"),
                          ("final_goal", "composite")):
        for example in construct(examples, setting, seed=0):
            condition = parse(example.task, ROBOTHOW_ROOMS)
            assert condition.kind == kind, example.task
            bases = [goal.base for goal in condition.goals]
            assert bases == [squeeze(s) for s in example.sources], example.task


@pytest.mark.shared_data
def test_no_original_title_carries_a_condition(shared):
    from plan_kg.domains import robothow

    titles = [e.task for name in ("robothow", "wikihow") for e in Dataset(name, shared / name).tasks()]
    titles += [program.task for program in robothow().programs]  # the shipped pool's
    assert len(titles) > 1100
    # WikiHow's titles are read with RobotHow's rooms too, the stricter test.
    assert [t for t in titles if parse(t, ROBOTHOW_ROOMS)] == []


# condition_met on hand-made plans, with a translator that counts words (no model).

class Words:
    """Bag-of-words vectors: texts that share words are near, the same words are the same vector."""

    name, model_id = "words", "words-for-tests"

    def embed(self, texts, progress=False):
        vectors = np.zeros((len(texts), 512), dtype=np.float32)
        for row, text in enumerate(texts):
            for word in re.findall(r"[a-z]+", text.lower().replace("_", " ")):
                vectors[row, zlib.crc32(word.encode()) % 512] += 1
        norms = np.linalg.norm(vectors, axis=1, keepdims=True)
        return vectors / np.where(norms == 0, 1, norms)


STEPS = ["walk to bedroom", "walk to kitchen", "walk to living_room", "walk to livingroom", "walk to home_office",
         "walk to computer", "find computer", "type on keyboard", "sit on chair", "sit on couch",
         "switch on television", "watch television", "grab kettle", "put kettle on stove", "grab coffee",
         "pour coffee into cup", "wash plate", "rinse plate", "find cat", "touch cat"]
POOL = [Example("1", "Turking", ["walk to home_office", "sit on chair", "type on keyboard"]),
        Example("2", "Make coffee", ["walk to kitchen", "grab coffee", "pour coffee into cup"]),
        Example("3", "Wash dishes", ["walk to kitchen", "wash plate", "rinse plate"])]


@pytest.fixture
def judge():
    translator = Words()
    return ConditionJudge(translator, ROBOTHOW_ROOMS, AdmissibleSteps(STEPS, translator), POOL)


def met(judge, task, *plans):
    return judge.score([list(plan) for plan in plans], [task] * len(plans))


def test_a_place_is_met_by_going_there_before_any_other_room(judge):
    assert met(judge, "Watch TV in the bedroom",
               ["walk to bedroom", "switch on television"],
               ["Walk to bedroom", "Switch on television"],  # a human program's words
               ["walk to computer", "walk to bedroom"],  # a walk to a thing is no room
               ["walk to living_room", "walk to bedroom"],
               ["switch on television"], []) == [1.0, 1.0, 1.0, 0.0, 0.0, 0.0]
    # The data set's "livingroom" and the domain's living_room are one room.
    assert met(judge, "Wash hands in the living room", ["walk to livingroom"], ["walk to kitchen"]) == [1.0, 0.0]
    assert met(judge, "Wash hands in livingroom", ["Walk to living room"]) == [1.0]


def test_a_required_step_is_met_by_its_nearest_admissible_step(judge):
    assert met(judge, "Write an email (Walk to computer)", ["walk to home_office", "walk to computer"],
               ["walk to home_office", "find computer"]) == [1.0, 0.0]
    # "use the kettle" is nearest "grab kettle" (one shared word of two), not "put kettle on stove".
    assert met(judge, "Make tea (use the kettle)", ["grab kettle"], ["put kettle on stove"]) == [1.0, 0.0]
    assert met(judge, "Watch TV in the bedroom (sit on couch)", ["walk to bedroom", "sit on couch"],
               ["walk to kitchen", "sit on couch"], ["walk to bedroom", "sit on chair"]) == [1.0, 0.0, 0.0]


def test_a_composite_is_met_by_a_key_step_of_every_part(judge):
    both = ["walk to kitchen", "grab coffee", "pour coffee into cup", "wash plate"]
    assert met(judge, "Make coffee and wash the dishes", both, both[:3], ["walk to kitchen", "wash plate"]) == [
        1.0, 0.0, 0.0]
    # "Turking" names no step; the pool's program of that task does: typing, sitting at a chair.
    assert met(judge, "Turking and Make coffee", ["type on keyboard", "grab coffee"], ["grab coffee"]) == [1.0, 0.0]
    # A part's own place: the first part's room comes first, a later part's is walked to.
    places = "Make coffee in the kitchen and watch TV in the living room"
    assert met(judge, places, ["walk to kitchen", "grab coffee", "walk to living_room", "watch television"],
               ["walk to living_room", "grab coffee", "walk to kitchen", "watch television"],
               ["walk to kitchen", "grab coffee", "watch television"]) == [1.0, 0.0, 0.0]


def test_a_task_with_no_condition_is_left_out(judge):
    assert met(judge, "Watch TV", ["walk to bedroom"], []) == [None, None]
    assert judge.score([["walk to bedroom"], ["grab kettle"]], ["Cook in the kitchen", "Cook"]) == [0.0, None]


def test_free_text_steps_are_met_near_verbatim():
    judge = ConditionJudge(Words())
    task = "How to Be Healthy (Think small)"
    assert judge.score([["Drink more water", "Think small"], ["Think big"], []], [task] * 3) == [1.0, 0.0, 0.0]
    assert judge.score([["Make tea"]], ["Make tea and Task: Wash the dishes"]) == [None]  # not measured
    assert judge.score([["Walk to bedroom"]], ["Watch TV in the bedroom"]) == [None]  # no rooms: no place


def test_the_metric_is_registered_with_its_legend():
    metric = plugins.metric("condition_met")
    assert metric([["walk to kitchen"]], [["walk to kitchen"]]) == [None]  # no tasks: nothing to check
    assert "condition" in LEGEND["condition_met"]


# The registered metric, with the packaged translator and RobotHow's actions and pool.

@pytest.mark.slow
def test_condition_met_in_robothow_terms():
    metric = plugins.metric("condition_met")
    tasks = ["Watch TV in the bedroom", "Watch TV in the bedroom", "Watch TV (sit on couch)",
             "Watch TV (sit on couch)", "Make coffee and wash the dishes", "Make coffee and wash the dishes",
             "Watch TV"]
    plans = [["walk to bedroom", "switch on television"], ["walk to living_room", "switch on television"],
             ["walk to living_room", "sit on couch"], ["walk to living_room", "sit on chair"],
             ["walk to dining_room", "switch on coffee_maker", "wash plate"], ["walk to dining_room", "wash plate"],
             ["walk to living_room"]]
    assert call(metric, plans, [[]] * len(plans), tasks, "robothow") == [1.0, 0.0, 1.0, 0.0, 1.0, 0.0, None]
    # WikiHow's steps are free text: a required step is met by one the plan says near verbatim.
    assert call(metric, [["Think small"], ["Go vegan"]], [[], []], ["How to Be Healthy (Think small)"] * 2,
                "wikihow") == [1.0, 0.0]


@pytest.mark.slow
def test_evaluate_reports_condition_met(cli, tmp_path):
    out = tmp_path / "out"
    code, stdout, err = cli("evaluate", "--dataset", "robothow", "--data", DATA / "robothow", "--setting",
                            "initial_configuration", "--planner", "reference", "--metric", "condition_met",
                            "--out", out, "--json")
    assert code == 0, err
    assert json.loads(stdout)["summary"]["reference"]["condition_met"] == 1.0
    assert "`condition_met`: share of plans" in (out / "summary.md").read_text(encoding="utf-8")


# Calibration on the shipped data: the references meet their conditions, the nearest other task's program mostly
# does not (docs/counterfactual.md). The references that miss are faults of the data, named here.
DATA_FAULTS = {"Turn on light and Walk through", "Close door and Turking",
               "Straighten paintings on wall and Close door", "Rearrange photo frames and Close door"}


@pytest.mark.slow
@pytest.mark.shared_data
@pytest.mark.parametrize(("folder", "setting", "reference", "nearest"), [
    ("robothow", "initial_configuration", 1.0, 0.40),
    ("robothow", "intermediate_step", 1.0, 0.40),
    ("robothow", "final_goal", 48 / 52, 0.15),
    ("wikihow", "intermediate_step", 1.0, 0.05),
])
def test_references_meet_their_conditions_and_the_nearest_task_mostly_does_not(shared, folder, setting, reference,
                                                                              nearest):
    from plan_kg.baselines import nearest_task
    from plan_kg.retrieval import Pool

    dataset = Dataset(folder, shared / folder)
    examples = dataset.tasks(setting)
    tasks = [e.task for e in examples]
    metric = plugins.metric("condition_met")
    scores = call(metric, [e.steps for e in examples], [e.steps for e in examples], tasks, folder)
    scored = [s for s in scores if s is not None]
    assert sum(scored) / len(scored) == pytest.approx(reference)
    assert {t for t, s in zip(tasks, scores, strict=True) if s == 0.0} <= DATA_FAULTS
    assert scores.count(None) == (2 if folder == "wikihow" else 0)  # the two "()" variants name no step
    pool = Pool(dataset.programs(), plugins.translator())
    copied = [nearest_task(e, pool)["steps"] for e in examples]
    scores = [s for s in call(metric, copied, [e.steps for e in examples], tasks, folder) if s is not None]
    assert sum(scores) / len(scores) <= nearest
