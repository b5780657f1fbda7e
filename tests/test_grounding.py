"""The knowledge as the domain's steps (issue 23): the domain's objects read from its steps, the task's objects,
goal steps and room, the unseen-task pool, and the conditions a task carries (issue 24), through the stages up to
the step loop on the shipped starter graph and the packaged translator; the step loop itself is a mock backend's."""

import json

import pytest

from plan_kg import get_planner, plugins
from plan_kg.datasets import Example
from plan_kg.domains import Domain
from plan_kg.objects import DomainObjects
from plan_kg.retrieval import Pool, near_copy, same_task

# A verb is a phrase that takes five objects or more.
SWITCHED, SEATS, HELD = ("tv", "iron", "lamp", "radio", "fan"), ("bed", "couch", "chair", "sofa", "stool"), \
    ("cup", "book", "phone", "mug", "iron")
STEPS = [*(f"{verb} {thing}" for verb in ("walk to", "find") for thing in SWITCHED + SEATS + HELD),
         *(f"switch {way} {thing}" for way in ("on", "off") for thing in SWITCHED),
         *(f"{verb} {thing}" for verb in ("sit on", "lie on") for thing in SEATS),
         *(f"grab {thing}" for thing in HELD), "put iron on bed"]


class NoTranslator:
    """A mock translator for what needs no meaning: embedding anything is an error here."""

    def embed(self, texts, progress=False):
        raise AssertionError(f"embedded {texts}")


def test_the_objects_of_a_domain_are_read_from_its_steps():
    vocabulary = DomainObjects(STEPS, [Example("p", "x", ["Grab cup", "Switch on tv", "Grab book", "Grab mug"])],
                               NoTranslator())
    assert vocabulary.usable and {"tv", "iron", "bed", "cup"} <= set(vocabulary.names)
    assert vocabulary.object_of_step("switch on tv") == "tv" and vocabulary.object_of_step("put iron on bed") is None
    assert vocabulary.verb_of_step("lie on bed") == "lie on" and vocabulary.verb_of_step("put iron on bed") == "put"
    # The approach first, then the verbs the programs use most among those the object takes.
    assert vocabulary.steps_for("tv") == ["walk to tv", "find tv", "switch on tv", "switch off tv"]
    assert vocabulary.steps_for("cup") == ["walk to cup", "find cup", "grab cup"]
    assert vocabulary.steps_for("iron")[:3] == ["walk to iron", "find iron", "grab iron"]  # grab: used most
    assert vocabulary.objects_of(["tv", "iron"]) == ["tv", "iron"]  # by name: nothing to embed
    assert vocabulary.objects_of(["lamps", "cups"]) == ["lamp", "cup"]  # a plural by its singular's name
    sentences = DomainObjects(["boil four cups of water in a kettle", "let the tea cool, then pour it"], [],
                              NoTranslator())
    assert not sentences.usable  # WikiHow-like: no objects


@pytest.fixture(scope="module")
def knowledge_planner():
    return get_planner(seed=0, generation=False)  # the knowledge stages, no language model


@pytest.mark.slow
def test_the_task_objects_come_from_its_words_and_the_graph(knowledge_planner):
    state = knowledge_planner.run("Iron a shirt", until="grounding")
    assert state.objects[:2] == ["iron", "shirt"]  # the task's own words, the verb read as the thing too
    assert {"find iron", "grab iron", "switch on iron"} <= set(state.object_steps)
    vacuum = knowledge_planner.run("Vacuum the floor", until="grounding")
    assert vacuum.objects[0] == "vacuum_cleaner"  # by meaning: "vacuum" is no object name of RobotHow's
    # A room is where the task happens, never one of its objects.
    assert not set(knowledge_planner.run("Watch TV in the bedroom", until="grounding").objects) & \
        set(knowledge_planner.domain.rooms)


@pytest.mark.slow
def test_the_tasks_tools_are_what_the_graph_says_does_it_held_in_hand(knowledge_planner):
    # UsedFor(broom, sweep floor): the broom is held (RobotHow's programs grab it) and near the task in meaning.
    assert knowledge_planner.run("Sweep the floor", until="grounding").tools == ["broom"]
    # UsedFor(dvd, watch movie) names a dvd_player, too far from the task (cosine 0.46); UsedFor(sofa, watch tv)
    # names a thing no program holds; "Iron a shirt" has no UsedFor edge pointing at it.
    for task in ("Watch movie", "Watch TV", "Iron a shirt"):
        assert knowledge_planner.run(task, until="grounding").tools == [], task


@pytest.mark.slow
def test_goal_steps_and_the_room_of_the_objects(knowledge_planner):
    watch = knowledge_planner.run("Watch TV", until="grounding")
    assert watch.goals[0] == "watch tv"
    brush = knowledge_planner.run("Brush my teeth", until="grounding")
    assert brush.room == "bathroom" and brush.room_votes["bathroom"] == pytest.approx(sum(brush.room_votes.values()))
    # No goal step that is a mere approach, nor one whose verb the domain admits for everything.
    for task in ("Go to bed", "Watch TV", "Turn on light", "Pick up phone"):
        goals = knowledge_planner.run(task, until="grounding").goals
        assert not any(goal.startswith(("walk to", "find", "turn to", "look at", "point at")) for goal in goals), goals
    assert knowledge_planner.run("Pick up phone", until="grounding").goals[0] == "grab phone"
    # On the object the task says by name ("switch off lighting" is nearer in meaning), and, where no verb that
    # says something is close, a verb the domain admits for everything, on what the task names.
    assert knowledge_planner.run("Turn off the lights", until="grounding").goals[0] == "switch off light"
    assert brush.goals[0] == "wash teeth"


@pytest.mark.slow
def test_the_graph_says_what_the_task_takes_as_a_goal_step(knowledge_planner):
    # HasPrerequisite(go to bed, lie in bed): on the bed the task names; "go to bed" itself translates to no goal.
    assert knowledge_planner.run("Go to bed", until="grounding").goals == ["lie on bed"]
    assert knowledge_planner.with_settings(graph_goals=False).run("Go to bed", until="grounding").goals == []
    # HasSubevent(read news, open newspaper), on the newspaper "news" names.
    assert knowledge_planner.run("Read news", until="grounding").goals == ["open newspaper"]
    assert knowledge_planner.with_settings(graph_goals=False).run("Read news", until="grounding").goals == []


@pytest.mark.slow
def test_a_goal_step_says_the_tasks_particle_and_may_move_what_the_task_names(knowledge_planner):
    # "put" has several particles in RobotHow ("put back", "put on"): a task that says "put" but not "on" is no
    # "put on shoes"; where it names both things, the step that moves one to the other is its goal.
    assert knowledge_planner.run("Put shoes in shoe rack", until="grounding").goals == ["put shoes on shoe_rack"]
    assert knowledge_planner.run("Put the milk in the fridge", until="grounding").goals[0] == "put milk in fridge"
    # A task that does not say the verb needs no particle: "light" is "switch on".
    assert knowledge_planner.run("Light a candle", until="grounding").goals == ["switch on candle"]


@pytest.mark.slow
def test_without_the_graph_no_objects_no_goals_but_the_condition_holds(knowledge_planner):
    bare = knowledge_planner.with_settings(knowledge=False)
    state = bare.run("Watch TV (sit on couch) in the bedroom", until="exemplar_retrieval")
    assert state.objects == [] and state.object_steps[:2] == ["walk to couch", "find couch"]
    assert (state.room, state.required, state.goals) == ("bedroom", "sit on couch", ["sit on couch"])
    # Every retrieved program opens with the walk to the place the task names.
    assert state.programs and all(p.steps[0] == "Walk to bedroom" for p in state.programs)
    assert state.entities[0] == "watch tv"  # retrieval and knowledge read the task without its condition


@pytest.mark.slow
def test_a_location_hint_walks_only_where_the_domains_programs_walk(knowledge_planner):
    # RobotHow's steps name a kitchen, but none of its programs walks there: its kitchen is the dining room.
    assert "kitchen" in knowledge_planner.domain.rooms and "kitchen" not in knowledge_planner.domain.walked_rooms
    for task in ("Look in refrigerator", "Chop vegetables", "Watch TV"):
        state = knowledge_planner.run(task, until="knowledge_translation")
        assert not [hint for hint in state.hints if hint in ("walk to kitchen", "walk to living_room")], state.hints
    wider = knowledge_planner.with_settings(domain_hints=False).run("Look in refrigerator", until="adaption")
    assert any(a.edge.relation == "AtLocation" and "kitchen" in a.edge.tail for a in wider.edges)


@pytest.mark.slow
def test_the_graphs_words_choose_the_retrieved_programs(knowledge_planner):
    state = knowledge_planner.run("Iron a shirt", until="exemplar_retrieval")
    assert state.about.startswith("iron shirt")  # the task's objects, then its best edges' tails
    by_name = knowledge_planner.with_settings(graph_query=0.0).run("Iron a shirt", until="exemplar_retrieval")
    assert by_name.about == "" and [p.task for p in by_name.programs] != [p.task for p in state.programs]
    bare = knowledge_planner.with_settings(knowledge=False).run("Iron a shirt", until="exemplar_retrieval")
    assert bare.about == "" and [p.task for p in bare.programs] == [p.task for p in by_name.programs]


def test_the_unseen_pool_keeps_close_names_and_copies_out(tmp_path):
    translator = plugins.translator()
    programs = [Example("a", "Sit", ["Walk to chair", "Sit on chair"]),
                Example("b", "Sit in chair", ["Walk to chair", "Sit on chair"]),
                Example("c", "Watch  TV", ["Walk to home office", "Switch on tv"]),
                Example("d", "Turn on TV", ["Walk to home office", "Switch on television"]),
                Example("e", "Read book", ["Find book", "Read book"])]
    task = Example("t", "Watch tv", ["Walk to home office", "Find remote control", "Switch on tv"])
    # Names that differ in case or spacing are the same task, in every setting.
    assert same_task("Watch  TV") == same_task("watch tv")
    assert "Watch  TV" not in [p.task for p in Pool(programs, translator).nearest(task, 5)]
    unseen = Pool(programs, translator, unseen=0.7)
    assert "Turn on TV" not in [p.task for p in unseen.nearest(task, 5)]  # a close name: out
    sit = Example("s", "Sit", ["Walk to chair", "Sit on chair"])
    assert near_copy(programs[1].steps, sit.steps)
    assert [p.task for p in unseen.nearest(sit, 5)] == [p.task for p in unseen.nearest(sit, 5)
                                                        if p.task not in ("Sit", "Sit in chair")]
    assert "Sit in chair" in [p.task for p in Pool(programs, translator).nearest(sit, 5)]  # seen: it stays


def test_the_medoid_is_the_program_that_agrees_most_with_the_others():
    programs = [Example("1", "Make coffee", ["Walk to kitchen", "Find oven", "Put pot on oven"]),
                Example("2", "Make coffee", ["Find coffee maker", "Switch on coffee maker", "Grab cup"]),
                Example("3", "Make coffee", ["Walk to kitchen", "Find coffee maker", "Switch on coffee maker"]),
                Example("4", "Make coffee", ["Find coffee maker", "Switch on coffee maker", "Find cup"])]
    pool = Pool(programs, NoTranslator())
    assert pool.medoid("Make coffee", programs).id == "3"  # the opening of 1, the coffee maker of 2 and 4
    assert pool.medoid("Make coffee", programs[:2]).id == "1"  # two programs: the first


class DoneAtOnce:
    """A mock scoring backend that likes "Done" best, whatever the prompt: a plan is its opening steps alone."""

    name = "done-at-once"

    def generate(self, prompts, options):
        raise AssertionError("the score selector scores; it does not generate")

    def vocabulary(self, texts):
        return None

    def score(self, prompt, continuations, vocabulary=None, first_only=False):
        return [[0.0 if text.strip() == "Done" else -5.0] for text in continuations]


@pytest.mark.slow
def test_a_composite_goal_is_planned_part_by_part_and_joined(knowledge_planner):
    from plan_kg.planner import Planner

    p = knowledge_planner
    settings = p.settings.changed(p.selectors, consensus=False, goal_in_plan=False,
                                  objects_in_plan=False)  # the parts' openings alone
    planner = Planner(DoneAtOnce(), p.translator, p.store, p.domain, p.selectors, p.operators, settings=settings)
    plan = planner.plan("Make coffee in the kitchen and wash the dishes in the kitchen")
    parts = plan.state.parts
    assert [part.condition.base for part in parts] == ["Make coffee", "wash the dishes"]
    assert [part.steps for part in parts] == [["walk to kitchen"], ["walk to kitchen"]]  # each opens in its place
    # Each part retrieved for itself; the second part's opening walk to the room the plan is in is dropped.
    assert parts[0].programs != parts[1].programs
    assert plan.steps == ["walk to kitchen"]
    assert plan.trace["parts"][1]["condition"]["base"] == "wash the dishes"


@pytest.mark.slow
def test_a_plan_that_holds_no_goal_step_gets_the_first(knowledge_planner):
    from plan_kg.planner import Planner

    p = knowledge_planner
    # Without the goal step, the laptop the task names is still found and used (objects_in_plan).
    for goal_in_plan, objects_in_plan, expected in ((True, True, ["find laptop", "switch on laptop"]),
                                                    (False, True, ["find laptop", "grab laptop"]), (False, False, [])):
        settings = p.settings.changed(p.selectors, consensus=False, goal_in_plan=goal_in_plan,
                                      objects_in_plan=objects_in_plan)
        planner = Planner(DoneAtOnce(), p.translator, p.store, p.domain, p.selectors, p.operators, settings=settings)
        plan = planner.plan("Switch on the laptop")  # the mock model says "Done" at once
        assert plan.state.goals[0] == "switch on laptop" and plan.steps == expected
    short = Planner(DoneAtOnce(), p.translator, p.store, p.domain, p.selectors, p.operators,
                    settings=p.settings.changed(p.selectors, consensus=False, max_steps=1))
    assert short.plan("Switch on the laptop").steps == ["switch on laptop"]  # within max_steps, the goal first
    # "Listen to music" names no object of the domain's: the graph's first (CapableOf(radio, play music)) is used.
    music = Planner(DoneAtOnce(), p.translator, p.store, p.domain, p.selectors, p.operators,
                    settings=p.settings.changed(p.selectors, consensus=False)).plan("Listen to music")
    assert (music.state.named, music.state.objects[0], music.steps) == ([], "radio", ["find radio", "grab radio"])
    # "Sweep the floor" names the floor; a plan that sweeps with no broom (UsedFor(broom, sweep floor)) takes one.
    sweep = Planner(DoneAtOnce(), p.translator, p.store, p.domain, p.selectors, p.operators,
                    settings=p.settings.changed(p.selectors, consensus=False)).plan("Sweep the floor")
    assert sweep.steps[-2:] == ["find broom", "grab broom"]


@pytest.mark.slow
def test_a_free_text_domain_keeps_a_required_step_it_lacks_as_the_user_wrote_it(tmp_path):
    # WikiHow's steps file lacks the last letter of many steps: the nearest step is then another text, and the
    # plan keeps the user's words; a step the domain has (near verbatim) is taken as the domain writes it.
    steps = tmp_path / "steps.json"
    steps.write_text(json.dumps(["land an internship", "move up to a supervisor positio", "create a reel"]))
    planner = get_planner(seed=0, generation=False, domain=str(steps))
    lacks = planner.run("How to Be a Visual Effects Artist (Move up to a supervisor position.)", until="grounding")
    assert lacks.required == "move up to a supervisor position"
    has = planner.run("How to Be a Visual Effects Artist (Land an internship)", until="grounding")
    assert has.required == "land an internship"


def test_a_free_text_domain_retrieves_by_the_task_name_alone():
    # WikiHow's sentences share words with the edges' tails more than a task: there the name alone is the query.
    steps = ("buy some paint", "clean your brushes", "hang your sketches")
    programs = (Example("a", "How to Paint a Wall", ["Buy some paint"]),
                Example("b", "How to Organize a Studio", ["Hang your sketches"]))
    planner = get_planner(seed=0, generation=False, domain=Domain("articles", steps, programs=programs))
    state = planner.run("How to Be an Organized Artist", until="exemplar_retrieval")
    assert state.edges and state.about == "" and [p.task for p in state.programs]  # edges, but not in the query
