"""The execution layer on the real evolving-graph simulator (virtualhome-eval) and real shipped scene graphs."""

import json

import pytest

from plan_kg import plugins
from plan_kg.execution import ConversionError, execute, prepare, to_script
from plan_kg.execution.metrics import METRICS, executable, executed_steps, lcs
from plan_kg.hookspecs import hookimpl

# Human programs from the RobotHow tasks of the PLAN release (VirtualHome programs).
WRITE_AN_EMAIL = ["Walk to home office", "Walk to computer", "Find computer", "Turn to computer", "Look at computer",
                  "Walk to computer", "Find chair", "Sit on chair", "Find keyboard", "Grab keyboard", "Find mouse",
                  "Grab mouse", "Type on keyboard"]
ENJOY_VIEW = ["Walk to home office", "Walk to chair", "Find chair", "Sit on chair", "Find window", "Turn to window",
              "Look at window"]


@pytest.mark.parametrize(("step", "line"), [
    ("Walk to home office", "[WALK] <home_office> (1)"),
    ("run to kitchen", "[RUN] <kitchen> (1)"),
    ("switch on tv", "[SWITCHON] <tv> (1)"),
    ("put cup on kitchen counter", "[PUTBACK] <cup> (1) <kitchen_counter> (1)"),
    ("put cup in fridge", "[PUTIN] <cup> (1) <fridge> (1)"),
    ("put back cup", "[PUTOBJBACK] <cup> (1)"),
    ("put on clothes_shirt", "[PUTON] <clothes_shirt> (1)"),
    ("take off shoes", "[PUTOFF] <shoes> (1)"),
    ("pour milk into cup", "[POUR] <milk> (1) <cup> (1)"),
    ("plug out toaster", "[PLUGOUT] <toaster> (1)"),
    ("type on keyboard", "[TYPE] <keyboard> (1)"),
    ("look at television", "[LOOKAT] <television> (1)"),
    ("stand up", "[STANDUP]"),
    ("sleep", "[SLEEP]"),
])
def test_steps_become_script_lines(step, line):
    assert to_script(step).line() == line


@pytest.mark.parametrize("step", ["fly to the moon", "", "find <cup> (1)", "grab cup; rm -rf ~",
                                  "Watch TV'; MATCH (n) DETACH DELETE n; //"])
def test_a_step_no_action_reads_is_a_conversion_error(step):
    with pytest.raises(ConversionError):
        to_script(step)


def test_a_human_program_executes_in_its_environment():
    result = execute(WRITE_AN_EMAIL, prepare(WRITE_AN_EMAIL))
    assert result.executable and result.executed_share == 1.0
    # Grounded in the scene graph: TrimmedTestScene1's home office is node 319.
    assert result.steps[0].line == "[WALK] <home_office> (319)"


def test_a_human_program_fails_a_named_precondition():
    result = execute(ENJOY_VIEW, prepare(ENJOY_VIEW))
    assert not result.executable
    failure = result.failure
    assert (failure.step, failure.status, failure.reason) == ("Find window", "precondition", "character is sitting")
    assert [s.status for s in result.steps] == ["executed"] * 4 + ["precondition", "not run", "not run"]
    assert result.executed_share == pytest.approx(4 / 7)


def test_an_object_the_scene_lacks_fails_on_grounding():
    plan = ["walk to dining room", "find cup", "grab cup"]
    result = execute(plan, prepare())
    assert result.failure.status == "grounding" and result.failure.reason == "no cup in the scene"
    # The environment of a task whose reference uses a cup has one, placed where VirtualHome puts cups.
    environment = prepare(["walk to dining room", "find cup", "grab cup"])
    assert environment.added == ["cup"]
    assert execute(plan, environment).executable


def test_an_object_first_used_in_an_open_container_starts_inside_it():
    program = ["walk to dining room", "find freezer", "open freezer", "find milk", "grab milk", "close freezer"]
    environment = prepare(program)
    milk = next(node for node in environment.graph["nodes"] if node["class_name"] == "milk")
    freezer = next(node for node in environment.graph["nodes"] if node["class_name"] == "freezer")
    assert {"from_id": milk["id"], "relation_type": "INSIDE", "to_id": freezer["id"]} in environment.graph["edges"]
    assert execute(program, environment).executable


def test_names_ground_through_the_equivalences():
    environment = prepare()
    assert environment.resolve("tv") == "television"  # listed under television
    assert environment.resolve("kitchen") == "dining_room"
    assert environment.resolve("sofa") == "couch"
    assert environment.resolve("unicorn") is None


def test_the_environment_presumes_what_the_program_presumes():
    program = ["walk to home office", "find television", "switch off television"]
    assert not execute(program, prepare()).executable  # switchables start off
    environment = prepare(program)
    assert environment.presumed == ["television on"]
    assert execute(program, environment).executable


def test_a_failed_step_leaves_the_state_and_reports_why():
    result = execute(["walk to home office", "grab computer"], prepare())
    assert result.failure.status == "precondition"
    assert "computer" in result.failure.reason


def test_metrics():
    bad = ["walk to home office", "fly away"]
    assert executable([WRITE_AN_EMAIL, bad, []], [WRITE_AN_EMAIL] * 3) == [1.0, 0.0, 0.0]
    assert executed_steps([WRITE_AN_EMAIL, bad, []], [WRITE_AN_EMAIL] * 3) == [1.0, 0.5, 0.0]
    plans = [WRITE_AN_EMAIL, bad, ["walk to home office", "grab unicorn"], ENJOY_VIEW, []]
    kinds = {name: METRICS[f"{name}_failure"](plans, [WRITE_AN_EMAIL] * 5)
             for name in ("conversion", "grounding", "precondition")}
    assert kinds == {"conversion": [0, 1, 0, 0, 0], "grounding": [0, 0, 1, 0, 0], "precondition": [0, 0, 0, 1, 0]}
    # LCS over the longer plan; "go to" and "walk to" are the same script line.
    assert lcs([["go to home office", "find computer"]], [["Walk to home office", "Find chair", "Find computer"]]) \
        == [pytest.approx(2 / 3)]


class TinyScene:
    @hookimpl
    def register_scenes(self, register):
        graph = {"nodes": [{"id": 1, "class_name": "kitchen", "category": "Rooms", "properties": [], "states": []},
                           {"id": 2, "class_name": "character", "category": "Characters", "properties": [],
                            "states": []},
                           {"id": 3, "class_name": "mug", "category": "Props", "properties": ["GRABBABLE"],
                            "states": []}],
                 "edges": [{"from_id": 2, "relation_type": "INSIDE", "to_id": 1},
                           {"from_id": 3, "relation_type": "INSIDE", "to_id": 1}]}
        register("tiny-kitchen", lambda: graph)


def test_a_plugin_scene_runs_plans():
    plugins.register_plugin(TinyScene(), name="tiny-scene")
    try:
        assert "tiny-kitchen" in plugins.names("scenes")
        environment = prepare(scene="tiny-kitchen", scenes=plugins.scene)
        result = execute(["walk to kitchen", "find cup", "grab cup"], environment)
        assert result.executable, result.to_dict()
        assert result.steps[2].line == "[GRAB] <cup> (3)"  # a cup is a mug in VirtualHome's equivalences
    finally:
        plugins.unregister_plugin("tiny-scene")


def test_an_unknown_scene_is_an_error(cli, tmp_path):
    plan = tmp_path / "plan.json"
    plan.write_text(json.dumps(["walk to kitchen"]))
    code, _, err = cli("execute", plan, "--scene", "NoSuchScene")
    assert code == 1 and err.startswith("Error: unknown scene 'NoSuchScene'") and err.count("\n") == 1


def test_execute_command_table_and_json(cli, tmp_path):
    plan = tmp_path / "plan.json"
    plan.write_text(json.dumps({"task": "Write an email", "steps": WRITE_AN_EMAIL}))
    code, out, _ = cli("execute", plan)
    assert code == 0 and "executable, 13 of 13 steps ran" in out
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(ENJOY_VIEW))
    code, out, _ = cli("execute", bad, "--json")
    data = json.loads(out)
    assert code == 2 and data["executable"] is False and data["failure"] == "precondition"
    assert data["steps"][4]["reason"] == "character is sitting"
    code, out, _ = cli("execute", bad, "--reference", bad, "--json")
    assert json.loads(out)["scene"] == "TrimmedTestScene1"


@pytest.mark.parametrize(("text", "message"), [
    ('["walk to kitchen", "fly to the moon"]', "Error: step 2: unknown verb"),
    ("[]", "Error: the plan has no steps"),
    ('{"steps": ["find cup; rm -rf ~"]}', "Error: step 1: object name"),
    ('["walk to kitchen"', "Error: plan is not valid JSON"),
    ('{"task": "x"}', "Error: a plan is a JSON list of steps"),
    ("[1, 2]", "Error: a plan is a JSON list of steps"),
])
def test_bad_plans_are_one_error_line(cli, tmp_path, text, message):
    plan = tmp_path / "plan.json"
    plan.write_text(text)
    code, out, err = cli("execute", plan)
    assert code == 1 and out == "" and err.startswith(message) and err.count("\n") == 1


def test_a_missing_or_binary_plan_file_is_one_error_line(cli, tmp_path):
    code, _, err = cli("execute", tmp_path / "none.json")
    assert code == 1 and err.startswith("Error: plan file not found")
    binary = tmp_path / "binary.json"
    binary.write_bytes(b"\xff\xfe\x00")
    code, _, err = cli("execute", binary)
    assert code == 1 and err.startswith("Error: plan file is not UTF-8") and err.count("\n") == 1


@pytest.mark.shared_data
def test_bad_input_tasks_as_steps_never_give_a_traceback(cli, tmp_path, shared):
    for text in json.loads((shared / "bad-inputs" / "tasks.json").read_text(encoding="utf-8")):
        plan = tmp_path / "plan.json"
        plan.write_text(json.dumps([text]))
        code, _, err = cli("execute", plan)
        assert code in (1, 2), text
        if code == 1:
            assert err.startswith("Error: ") and err.count("\n") == 1, text


def test_the_step_checker_accepts_what_executes_and_records_what_it_refused():
    from plan_kg.execution.checker import StepChecker

    checker = StepChecker(prepare())
    assert checker("walk to home office", [])
    assert not checker("grab unicorn", ["walk to home office"])  # grounding
    assert not checker("grab computer", ["walk to home office"])  # precondition
    assert checker("find computer", ["walk to home office"])
    assert checker("switch on computer", ["walk to home office", "find computer"])  # the state evolved
    assert not checker("switch on computer", ["walk to home office", "find computer", "switch on computer"])
    assert not checker("Done", [])  # the plan does not end in place of the step that failed
    assert checker("turn to computer", [])
    assert checker("Done", [])
    trace = checker.trace(3)
    assert [r["step"] for r in trace] == ["walk to home office", "find computer", "switch on computer"]
    assert [(r["step"], r["status"]) for r in trace[1]["refused"]] == [("grab unicorn", "grounding"),
                                                                       ("grab computer", "precondition")]
    assert trace[2]["line"] == "[SWITCHON] <computer> (170)"
    assert [r["status"] for r in checker.records[3]["refused"]] == ["precondition", "skipped"]
    # A plan that ended because every candidate was refused says so last.
    checker = StepChecker(prepare())
    assert not checker("sit on computer", [])
    assert checker.trace(0) == [{"step": None, "status": "refused", "line": None, "reason": None,
                                 "refused": [{"step": "sit on computer", "status": "precondition",
                                              "reason": "<computer> was not walked to or found first"}]}]


def test_a_refused_step_names_the_steps_its_precondition_asks_for():
    from plan_kg.execution.checker import StepChecker

    checker = StepChecker(prepare())
    assert checker("walk to home office", []) and not checker("switch on computer", [])
    assert checker.repairs("switch on computer") == ["find computer", "walk to computer"]
    assert checker("find chair", []) and checker("sit on chair", [])
    assert not checker("walk to kitchen", [])
    assert checker.repairs("walk to kitchen") == ["stand up"]
    assert checker.repairs("grab unicorn") == []  # never refused, or refused for no precondition: nothing to do


def test_a_thing_inside_a_closed_one_asks_for_that_one_opened_and_a_step_on_a_thing_in_hand_for_grabbing_it():
    from plan_kg.execution.checker import StepChecker

    # The environment puts the cutting board where the program first uses it: in the cupboard it opens, closed.
    reference = ["Walk to dining room", "Walk to cupboard", "Find cupboard", "Open cupboard", "Find cutting board",
                 "Grab cutting board", "Find table", "Put cutting board on table"]
    checker = StepChecker(prepare(reference))
    assert checker("walk to dining room", []) and checker("find cutting_board", [])
    assert not checker("grab cutting_board", []) and checker.repairs("grab cutting_board") == ["open cupboard"]
    # OPEN on a thing no walk or find has bound: the simulator's crash is reported as the precondition it is.
    assert not checker("open cupboard", [])
    assert checker._refused[-1]["reason"] == "<cupboard> was not walked to or found first"
    assert checker.repairs("open cupboard") == ["find cupboard", "walk to cupboard"]
    assert checker("find cupboard", []) and checker("open cupboard", []) and checker("find table", [])
    assert not checker("put cutting_board on table", [])
    assert checker.repairs("put cutting_board on table") == ["grab cutting_board"]
    assert checker("find cutting_board", []) and checker("grab cutting_board", [])
    assert checker("find table", []) and checker("put cutting_board on table", [])
    # The toaster the program plugs in starts plugged out: switching it on asks for plugging it in.
    checker = StepChecker(prepare(["Walk to dining room", "Find toaster", "Plug in toaster", "Switch on toaster"]))
    assert checker("walk to dining room", []) and checker("find toaster", [])
    assert not checker("switch on toaster", []) and checker.repairs("switch on toaster") == ["plug in toaster"]


def test_wiping_with_empty_hands_asks_for_what_the_programs_wipe_with_that_the_scene_has():
    from plan_kg.datasets import Example
    from plan_kg.execution.checker import StepChecker, held_while

    programs = [Example("p1", "Clean desk", ["Find rag", "Grab rag", "Wipe desk", "Put back rag", "Wipe table"]),
                Example("p2", "Dust", ["Grab towel", "Find unicorn", "Grab unicorn", "Wipe shelf", "Drop towel"]),
                Example("p3", "Polish", ["Grab rag", "Walk to desk", "Wipe desk"])]
    held = held_while(programs)
    assert held["WIPE"] == ["rag", "towel", "unicorn"]  # what is put back or dropped is no longer held
    reference = ["Walk to home office", "Find rag", "Grab rag", "Find desk", "Wipe desk"]
    for known, expected in ((held, ["grab rag"]), ({"WIPE": ["unicorn", "towel"]}, []), ({}, [])):
        checker = StepChecker(prepare(reference), held=known)
        assert checker("walk to home office", []) and checker("find desk", [])
        assert not checker("wipe desk", [])
        assert checker._refused[-1]["reason"] == "character does not hold anything in hands"
        assert checker.repairs("wipe desk") == expected  # a thing the scene lacks is no repair (the unicorn)
    assert not checker("grab rag", []) and checker("find rag", []) and checker("grab rag", [])
    assert checker("find desk", []) and checker("wipe desk", [])


class Ranked:
    """A mock step selector: the same ranking every turn, "Done" once the plan holds ``last``."""

    def __init__(self, steps, last):
        self.steps, self.last = steps, last

    def choose(self, context, steps):
        from plan_kg.protocols import Choice, Scored

        ranked = ["Done"] if self.last in steps else self.steps
        return Choice([Scored(step, 0.0, {}) for step in ranked])


def test_the_step_loop_takes_what_a_refused_step_asks_for_then_the_step():
    from plan_kg.execution.checker import StepChecker
    from plan_kg.steps import write_plan

    selector = Ranked(["switch on computer", "find chair", "sit on chair"], "switch on computer")
    for repair, expected in ((True, ["find computer", "switch on computer"]),
                             (False, ["find chair", "sit on chair"])):
        checker = StepChecker(prepare())
        written = write_plan("Work", None, None, [], selector=selector, accept=checker, max_steps=4,
                             skip_loops=True, repairs=checker.repairs if repair else None)
        assert written.steps[: len(expected)] == expected, (repair, written.steps)
        assert execute(written.steps, prepare()).executable


def test_the_steps_repairs_take_count_toward_the_length_stop_only_when_asked():
    from plan_kg.execution.checker import StepChecker
    from plan_kg.protocols import Choice, Scored
    from plan_kg.steps import write_plan

    class Counting:  # a mock step selector: the same ranking every turn, stopping at 2 counted steps
        def __init__(self, count):
            self.count = count

        def choose(self, context, steps):
            stop = "length" if len(steps) - (0 if self.count else context.repaired) >= 2 else None
            return Choice([] if stop else [Scored("switch on computer", 0.0, {})], stop=stop)

    for count, expected in ((True, ["find computer", "switch on computer"]),
                            (False, ["find computer", "switch on computer"])):
        checker = StepChecker(prepare())
        written = write_plan("Work", None, None, [], selector=Counting(count), accept=checker, max_steps=6,
                             repairs=checker.repairs)
        assert written.steps[:2] == expected
        # Counted, the repair's "find computer" ends the plan at 2; not counted, the plan goes on for one more
        # turn, which repeats "switch on computer" and so ends it (the simulator refuses it: already on).
        assert written.stop_reason == ("length" if count else "refused"), written.stop_reason


@pytest.mark.slow
def test_planning_with_the_simulator_keeps_only_steps_that_run():
    from plan_kg import get_planner

    plan = get_planner(seed=0, max_steps=6, execute=True).plan("Watch TV")
    records = plan.trace["execution"]
    assert plan.steps and [r["step"] for r in records[: len(plan.steps)]] == plan.steps
    assert all(r["status"] == "executed" and r["line"] for r in records[: len(plan.steps)])
    assert all(r["status"] in {"grounding", "precondition", "conversion", "skipped"} and r["reason"]
               for record in records for r in record["refused"])
    # Replayed from the start, the plan runs to the end in the same environment.
    assert execute(plan.steps, prepare()).executable
    assert plan.timings["execution"] > 0


@pytest.mark.slow
def test_plan_command_shows_the_simulator(cli):
    code, out, err = cli("plan", "Watch TV", "--max-steps", "3", "--execute", "--json")
    assert code == 0, err
    result = json.loads(out)
    # Each step of the plan ran in the scene, in order, as the script line the record names.
    records = result["trace"]["execution"]
    assert result["steps"] and [r["step"] for r in records[: len(result["steps"])]] == result["steps"]
    assert all(r["status"] == "executed" and r["line"].startswith("[") for r in records[: len(result["steps"])])
    assert execute(result["steps"], prepare()).executable
    code, out, _ = cli("plan", "Watch TV", "--max-steps", "3", "--execute")
    assert code == 0 and "each step run in TrimmedTestScene1" in out and "simulator" in out
    assert any(f"[{action}]" in out for action in ("WALK", "RUN", "FIND", "TURNTO", "SWITCHON"))


@pytest.mark.slow
def test_plan_execute_scene_plans_in_the_bare_scene_and_plan_execute_in_the_tasks_environment(cli, tmp_path,
                                                                                               plan_kg_home):
    """The task's environment holds the objects its reference names (here printing_paper, which the bare scene
    lacks), so the simulator lets plan-execute use them; plan-execute-scene, as ``plan --execute``, cannot."""
    from conftest import write_layout

    reference = ["Walk to home office", "Walk to desk", "Find printing paper", "Grab printing paper"]
    data = write_layout(
        tmp_path / "data",
        ["Task: Print out document\n" + "\n".join(f"Step {i}: {s}" for i, s in enumerate(reference, 1))],
        ["Task: Add paper to printer\nStep 1: Walk to home office\nStep 2: Find printing paper\n"
         "Step 3: Grab printing paper"],
        steps=["walk to home_office", "walk to desk", "find desk", "find printing_paper", "grab printing_paper",
               "Done"],
    )
    plan_kg_home.mkdir(parents=True, exist_ok=True)
    (plan_kg_home / "config.toml").write_text("[plan]\nmax_steps = 3\nhops = 1\n", encoding="utf-8")
    out = tmp_path / "out"
    code, _, err = cli("evaluate", "--dataset", "robothow", "--data", data, "--planner", "plan-execute",
                       "--planner", "plan-execute-scene", "--metric", "executable", "--out", out)
    assert code == 0, err
    plans = {r["planner"]: r for r in map(json.loads, (out / "plans.jsonl").read_text(encoding="utf-8").splitlines())}
    in_task, in_scene = plans["plan-execute"]["steps"], plans["plan-execute-scene"]["steps"]
    assert "find printing_paper" in in_task and execute(in_task, prepare(reference)).executable
    assert in_scene and not any("printing_paper" in step for step in in_scene)
    assert execute(in_scene, prepare()).executable
