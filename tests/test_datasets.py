"""Datasets on real rows (the fixtures cut from the release, and the whole shared sets where present), a --data
folder of the same layout, counterfactual tasks."""


import pytest
from conftest import DATA, write_layout

from plan_kg import plugins
from plan_kg.counterfactual import ROOMS, construct
from plan_kg.datasets import Dataset, Example, clean_title, parse_program
from plan_kg.errors import PlanKGError


def robothow(root=DATA):
    return plugins.dataset("robothow", root / "robothow")


def wikihow(root=DATA):
    return plugins.dataset("wikihow", root / "wikihow")


def test_robothow_real_rows():
    data = robothow()
    tasks = data.tasks()
    assert tasks[1] == Example("1", "Pick up phone", ["Walk to phone", "Grab phone"])
    assert tasks[0].steps[:2] == ["Walk to home office", "Walk to computer"]
    assert len(data.programs()) == 125
    assert "walk to home_office" in data.admissible_steps()


@pytest.mark.shared_data
def test_robothow_whole_release(shared):
    data = robothow(shared)
    assert len(data.tasks()) == 101 and data.tasks()[1] == robothow().tasks()[1]
    assert len(data.programs()) == 2205 and len(data.admissible_steps()) == 47_523
    assert len(data.tasks("final_goal")) == 52


def test_wikihow_cleans_the_source_quirks():
    tasks = wikihow().tasks()
    # "Task: How to Be an Organized Artist1" and steps ending in ".,".
    assert tasks[0].task == "How to Be an Organized Artist"
    assert tasks[0].steps[0] == "Keep related supplies in the same area"
    assert not any(step.endswith((",", ".")) or not step for task in tasks for step in task.steps)
    assert not any(task.task[-1].isdigit() for task in tasks)


@pytest.mark.shared_data
def test_wikihow_whole_release(shared):
    data = wikihow(shared)
    tasks = data.tasks()
    assert len(tasks) == 1004
    assert not any(step.endswith((",", ".")) or not step for task in tasks for step in task.steps)
    assert not any(task.task[-1].isdigit() for task in tasks)
    assert tasks[[t.task for t in tasks].index('How to Teach a Cat to "High Five"')].steps
    # The source's "Step 7: " and "Step 8: ," are dropped, not kept as empty steps.
    phantom = next(task for task in tasks if "Phantom City Studio" in task.task)
    assert all(phantom.steps)
    # No title lost in the programs pool: WikiHow has no programs.json, its tasks are the pool.
    assert len(data.programs()) == 1004
    assert len(data.admissible_steps()) == 13873


def test_broken_step_joins_are_split():
    variant = robothow().tasks("initial_configuration")[0]
    assert variant.task == "Write an email in bedroom"
    assert variant.steps[:3] == ["Walk to bedroom", "Walk to computer", "Find computer"]
    assert variant.sources == ("Write an email",)
    assert parse_program("Task: X\nStep 1: a\nStep 2: b.Step 3: c") == ("X", ["a", "b", "c"])


def test_shipped_variants_name_their_source_tasks():
    data = robothow()
    final = data.tasks("final_goal")
    assert final[1].task == "Wash hands and Watch movie"
    assert final[1].sources == ("Wash hands", "Watch movie")
    intermediate = data.tasks("intermediate_step")[2]
    assert (intermediate.task, intermediate.sources) == ("Work (Find computer)", ("Work",))
    wiki = wikihow().tasks("intermediate_step")[1]
    assert wiki.task == "How to Create a Neopoprealist Art Work (Clean up the lines and shapes as needed)"
    assert clean_title("Task: How to Be an Organized Artist1 (Keep it.,)") == "How to Be an Organized Artist (Keep it)"


def test_chain_exemplars():
    exemplars = robothow().chain_exemplars()
    assert len(exemplars) == 7
    assert exemplars[0].task == "Cook some food"
    assert exemplars[0].steps[0] == "Walk to kitchen" and exemplars[0].chain.startswith("Kitchen is")
    assert len(wikihow().chain_exemplars()) == 10


def test_wikihow_ships_one_variant_only():
    with pytest.raises(PlanKGError, match="ships no final_goal"):
        wikihow().tasks("final_goal")


def test_data_dir_of_the_same_layout(tmp_path):
    folder = write_layout(tmp_path / "mine", ["Task: Get milk\nStep 1: Walk to kitchen\nStep 2: Open fridge"])
    data = plugins.dataset("robothow", folder)
    assert data.tasks() == [Example("0", "Get milk", ["Walk to kitchen", "Open fridge"])]
    assert data.programs() == data.tasks()
    assert data.admissible_steps() == ["walk to kitchen", "open fridge"]


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("[not json", "cannot read dataset file"),
        ('{"a": 1}', "must be a JSON list of program texts"),
        ('["Step 1: no title"]', "no 'Task: ...' line"),
    ],
)
def test_broken_tasks_file(tmp_path, content, message):
    (tmp_path / "tasks.json").write_text(content, encoding="utf-8")
    with pytest.raises(PlanKGError, match=message):
        Dataset("robothow", tmp_path).tasks()


def test_missing_folder_and_file(tmp_path):
    with pytest.raises(PlanKGError, match="does not exist"):
        Dataset("robothow", tmp_path / "nowhere")
    with pytest.raises(PlanKGError, match="missing dataset file"):
        Dataset("robothow", tmp_path).tasks()


EXAMPLES = [
    Example("0", "Watch TV", ["Walk to living room", "Switch on television", "Watch television"]),
    Example("1", "Get milk", ["Walk to kitchen", "Open fridge"]),
    Example("2", "Read book", ["Find book", "Read book"]),
    Example("3", "Wash hands", ["Walk to bathroom", "Switch on faucet"]),
]


def test_initial_configuration_is_seeded_and_walks_to_the_room():
    made = construct(EXAMPLES, "initial_configuration", seed=3)
    assert made == construct(EXAMPLES, "initial_configuration", seed=3)
    for variant, example in zip(made, EXAMPLES, strict=True):
        room = variant.task.removeprefix(example.task + " in ")
        assert room in ROOMS
        assert variant.steps[0] == f"Walk to {room}"
        # A first step that walks to a room is replaced; any other first step is kept.
        rest = example.steps[1:] if example.steps[0].lower().removeprefix("walk to ") in ROOMS else example.steps
        assert variant.steps[1:] == rest
        assert variant.sources == (example.task,)


def test_intermediate_step_names_a_step_of_the_program():
    for variant, example in zip(construct(EXAMPLES, "intermediate_step", seed=0), EXAMPLES, strict=True):
        step = variant.task.removeprefix(example.task + " (").removesuffix(")")
        assert step in example.steps
        assert variant.steps == example.steps


def test_final_goal_joins_two_tasks_and_their_programs():
    made = construct(EXAMPLES, "final_goal", seed=1)
    assert len(made) == 2
    by_task = {example.task: example for example in EXAMPLES}
    for variant in made:
        first, second = variant.sources
        assert variant.task == f"{first} and {second}"
        assert variant.steps == by_task[first].steps + by_task[second].steps
    assert construct(EXAMPLES, "final_goal", seed=1) == made
    assert construct(EXAMPLES, "final_goal", seed=2) != made


def test_construct_rejects_an_unknown_setting():
    with pytest.raises(PlanKGError, match="unknown counterfactual setting"):
        construct(EXAMPLES, "original")
