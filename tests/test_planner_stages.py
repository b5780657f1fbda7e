"""The planner's stages one by one: parsing, adaption, the symbolic executor, the step loop, domains."""

import json
import shutil
from collections import Counter

import numpy as np
import pytest
from conftest import DATA

from plan_kg import parsing, plugins
from plan_kg.datasets import Example
from plan_kg.domains import read_steps
from plan_kg.errors import PlanKGError
from plan_kg.generation import Candidate
from plan_kg.kg.edges import Edge
from plan_kg.knowledge import (
    HOUSEHOLD_RELATIONS,
    AdaptedEdge,
    actionable,
    adapt,
    by_weight,
    concept_budget,
    room_named,
    select,
)
from plan_kg.protocols import Choice, Scored
from plan_kg.stages.exemplar_retrieval import opening_in
from plan_kg.stages.knowledge_translation import step_order
from plan_kg.steps import build_prompt, goes_round, repeated_block, undoes, undoes_goal, write_plan
from plan_kg.symbolic import structure
from plan_kg.translate import AdmissibleSteps

BAD_TASKS = json.loads((DATA / "bad-inputs" / "tasks.json").read_text(encoding="utf-8"))


@pytest.fixture(scope="module")
def translator():
    return plugins.translator()


# Stage 1: entities


def test_entities_of_imperative_tasks():
    assert parsing.entities("Watch TV") == ["watch tv", "tv"]
    assert parsing.entities("Put groceries in fridge") == [
        "put groceries in fridge",
        "put groceries",
        "groceries",
        "fridge",
    ]
    assert parsing.entities("Write an email in bedroom")[:3] == ["write an email in bedroom", "write email", "email"]
    assert "turn on light" in parsing.entities("Turn on light")


@pytest.mark.parametrize("task", BAD_TASKS, ids=range(len(BAD_TASKS)))
def test_bad_tasks_give_entities_or_one_clear_error(task):
    try:
        found = parsing.entities(task)
    except PlanKGError as error:
        assert "\n" not in str(error)
        assert str(error).startswith("the task")
    else:
        # The whole task comes first, as its words: punctuation and control characters never reach a lookup.
        assert found and found[0].split() == found[0].split(" ")
        assert not any(ch in entity for entity in found for ch in "\x00;'()$")


def test_empty_emoji_and_long_tasks_are_refused():
    with pytest.raises(PlanKGError, match="empty"):
        parsing.normalize_task(" \n ")
    with pytest.raises(PlanKGError, match="has no words"):
        parsing.normalize_task("📺📺📺")
    with pytest.raises(PlanKGError, match="10000 characters long"):
        parsing.normalize_task("x" * 10_000)


# Stage 2a: adaption


def edge(head, relation, tail, weight=1.0, hop=1):
    return Edge(head, relation, tail, weight, hop, head)


def test_adaption_ranks_by_meaning_and_drops_irrelevant(translator):
    edges = [
        edge("tv", "AtLocation", "arizona"),
        edge("tv", "UsedFor", "watch show"),
        edge("tv", "AtLocation", "sport bar"),
        edge("watch tv", "HasPrerequisite", "switch tv on"),
    ]
    ranked = adapt("watch tv", edges, translator, cosine_threshold=0.4, edge_threshold=0.6)
    tails = [a.edge.tail for a in ranked]
    assert tails[0] == "watch show"
    assert "switch tv on" in tails
    assert "arizona" not in tails and "sport bar" not in tails
    assert all(a.adapted == pytest.approx((1.0 + a.cosine) / 2) for a in ranked)


def test_stored_weight_counts_in_adaption(translator):
    heavy, light = edge("tv", "UsedFor", "watch show", 10.0), edge("tv", "UsedFor", "watch news", 1.0)
    ranked = adapt("watch tv", [light, heavy], translator, 0.0, 0.0)
    assert [a.edge for a in ranked] == [heavy, light]
    assert ranked[0].adapted > 0.5 > ranked[1].adapted


def test_without_adaption_stored_weight_alone_ranks():
    edges = [edge("a", "UsedFor", "x", 1.0), edge("a", "UsedFor", "y", 3.0), edge("a", "UsedFor", "z", 1.0)]
    assert [a.edge.tail for a in by_weight(edges)] == ["y", "x", "z"]


def test_budget_counts_distinct_concepts():
    ranked = by_weight([edge("a", "UsedFor", t) for t in ["x", "y", "x", "z", "w"]])
    assert [a.edge.tail for a in select(ranked, 10, 2)] == ["x", "y", "x"]
    assert [a.edge.tail for a in select(ranked, 2, 10)] == ["x", "y"]
    assert concept_budget("watch tv", 3) == 6


# Stage 2b: symbolic structuring


def operators():
    return plugins.relation_operators()


def test_builtin_operators_cover_the_household_relations():
    assert set(operators()) >= set(HOUSEHOLD_RELATIONS)


def test_operators_turn_edges_into_procedural_sentences():
    result = structure([edge("book", "AtLocation", "living room")], operators())
    assert result.sentences == ["walk to living room", "find book"]
    assert structure([edge("tv", "UsedFor", "watch show")], operators()).sentences == [
        "find tv",
        "use tv to watch show",
    ]


def test_prerequisites_recurse_and_come_first_and_unknown_relations_are_counted():
    edges = [
        edge("watch tv", "HasSubevent", "change channel"),
        edge("watch tv", "HasPrerequisite", "turn on tv"),
        edge("turn on tv", "HasPrerequisite", "find remote", hop=2),
        edge("watch tv", "IsA", "hobby"),
        edge("watch tv", "HasLastSubevent", "turn off tv"),
    ]
    result = structure(edges, operators())
    assert result.sentences == ["find remote", "turn on tv", "change channel", "turn off tv"]
    assert result.skipped == Counter({"IsA": 1})


def test_recursion_is_cycle_safe():
    edges = [edge("a", "HasSubevent", "b"), edge("b", "HasSubevent", "a", hop=2), edge("a", "Synonym", "a")]
    assert structure(edges, operators()).sentences == ["b", "a"]


# Stages 3 to 5: the step loop


class MockBackend:
    """A mock backend that replays fixed continuations, to test the loop's rules exactly; real models are
    exercised in test_backends.py and the end-to-end planner test."""

    name = "mock"

    def __init__(self, lines):
        self.lines = list(lines)
        self.prompts = []

    def generate(self, prompts, options):
        self.prompts.extend(prompts)
        text = self.lines.pop(0) if self.lines else ""
        return [[Candidate(text, -1.0)] for _ in prompts]


STEPS = ["walk to living_room", "find television", "switch on television", "sit on sofa", "Done"]


@pytest.fixture(scope="module")
def admissible(translator):
    return AdmissibleSteps(STEPS, translator)


def test_steps_are_translated_and_fed_back_until_done(admissible):
    backend = MockBackend([" Walk to the living room", " switch the TV on", " Done", " never read"])
    written = write_plan("Watch TV", backend, admissible, ["find television"], exemplar="Task: X\nStep 1: y")
    assert written.steps == ["walk to living_room", "switch on television"]
    assert written.stop_reason == "done"
    last = backend.prompts[-1]
    assert last.startswith("Task: X\nStep 1: y\n\nTask: Watch TV\nHints: find television\n")
    assert last.endswith("Step 1: walk to living_room\nStep 2: switch on television\nStep 3:")
    assert [round(s["score"], 1) >= 0.7 for s in written.trace()[:2]] == [True, True]


def test_loop_stops_below_threshold_on_repeat_empty_and_at_max(admissible):
    assert write_plan("t", MockBackend(["find television", "quantum chromodynamics"]), admissible, []).stop_reason == (
        "below_threshold"
    )
    repeat = write_plan("t", MockBackend(["find television", "find the television"]), admissible, [])
    assert (repeat.steps, repeat.stop_reason) == (["find television"], "repeat")
    loop = write_plan(
        "t",
        MockBackend(["find television", "sit on sofa", "switch on tv", "sit on sofa", "switch on tv"]),
        admissible,
        [],
    )
    assert (loop.steps, loop.stop_reason) == (["find television", "sit on sofa", "switch on television"], "repeat")
    third = write_plan(
        "t",
        MockBackend(["find television", "sit on sofa", "find television", "switch on tv", "find television"]),
        admissible,
        [],
    )
    assert (len(third.steps), third.stop_reason) == (4, "repeat")
    assert write_plan("t", MockBackend(["   "]), admissible, []).stop_reason == "empty"
    capped = write_plan("t", MockBackend(["find television", "sit on sofa"] * 5), admissible, [], max_steps=3)
    assert (len(capped.steps), capped.stop_reason) == (3, "max_steps")


def test_skip_loops_passes_over_a_step_that_would_go_round(admissible):
    lines = ["find television", "find the television", "switch on tv", "Done"]
    stopped = write_plan("t", MockBackend(lines), admissible, [])
    assert (stopped.steps, stopped.stop_reason) == (["find television"], "repeat")
    skipped = write_plan("t", MockBackend(lines), admissible, [], skip_loops=True)
    assert skipped.steps[0] == "find television" and len(skipped.steps) >= 2
    assert all(a != b for a, b in zip(skipped.steps, skipped.steps[1:], strict=False))  # none twice in a row
    assert skipped.stop_reason == "done"


class Ranks:
    """A mock selector: a fixed ranking for each step, to test the loop's rules exactly."""

    def __init__(self, rankings):
        self.rankings = rankings

    def choose(self, context, steps):
        ranking = self.rankings[len(steps)] if len(steps) < len(self.rankings) else [context.done]
        return Choice([Scored(step, -float(rank), {}) for rank, step in enumerate(ranking)])


def test_skip_undo_passes_over_a_step_that_undoes_the_last_one():
    assert undoes("switch on tv", "switch off tv") and undoes("close fridge", "open fridge")
    assert undoes("grab cup", "put back cup") and undoes("put on shoes", "take off shoes")
    assert not undoes("switch on tv", "switch off lamp") and not undoes("open fridge", "close fridge_door")
    rankings = [["switch on tv"], ["switch off tv", "watch tv"], ["switch off tv"]]
    kept = write_plan("Watch TV", None, None, [], selector=Ranks(rankings), skip_undo=True)
    assert kept.steps == ["switch on tv", "watch tv", "switch off tv"]  # off after watching: not an undo
    assert kept.records[1].step == "watch tv"
    undone = write_plan("Watch TV", None, None, [], selector=Ranks(rankings))
    assert undone.steps[:2] == ["switch on tv", "switch off tv"]
    # Where every ranked step undoes the last, the best is still taken: the rule passes over, it never stops a plan.
    only = write_plan("Watch TV", None, None, [], selector=Ranks(rankings[:1] + rankings[2:]), skip_undo=True)
    assert only.steps[:2] == ["switch on tv", "switch off tv"]
    # Nor a goal step of the task, anywhere in the plan.
    shoes = [["find shoes"], ["take off shoes", "grab shoes"], ["put on shoes"]]
    kept = write_plan("Put on my shoes", None, None, [], selector=Ranks(shoes), skip_undo=True, goals=["put on shoes"])
    assert kept.steps == ["find shoes", "grab shoes", "put on shoes"]
    # Where the task says which way it switches, a thing switched the other way undoes a goal step whatever the
    # thing; other reverses only on its object.
    assert undoes_goal("switch off light", "switch on floor_lamp", "Turn off the lights")
    assert undoes_goal("switch on tv", "switch off lamp", "Switch on the TV")
    assert not undoes_goal("switch off dishwasher", "switch on faucet", "Unload dishwasher")  # it says no way
    assert not undoes_goal("open window", "close fridge", "Open the window")
    assert not undoes_goal("switch on tv", "switch on lamp", "Switch on the TV")
    lights = [["find floor_lamp"], ["switch on floor_lamp", "switch off light"]]
    kept = write_plan("Turn off the lights", None, None, [], selector=Ranks(lights), skip_undo=True,
                      goals=["switch off light"])
    assert kept.steps == ["find floor_lamp", "switch off light"]


def test_the_graphs_first_and_last_steps_as_admissible_steps(translator):
    admissible = AdmissibleSteps(["switch on tv", "switch off tv", "watch tv", "find remote_control", "Done"],
                                 translator)
    edges = [edge("watch tv", "HasPrerequisite", "switch tv on"), edge("watch tv", "HasLastSubevent", "turn tv off"),
             edge("watch tv", "HasFirstSubevent", "find remote"), edge("watch tv", "UsedFor", "relax"),
             edge("watch tv", "HasPrerequisite", "quantum chromodynamics")]
    first, last = step_order([AdaptedEdge(e, None, 1.0) for e in edges], admissible, 0.7)
    assert first == {"watch tv": ["switch on tv", "find remote_control"]}
    assert last == ["switch off tv"]


def test_distinct_ends_a_plan_at_a_step_it_already_has(admissible):
    lines = ["find television", "sit on sofa", "find television", "switch on tv", "Done"]
    again = write_plan("t", MockBackend(lines), admissible, [], skip_loops=True)
    assert again.steps == ["find television", "sit on sofa", "find television", "switch on television"]
    for skip_loops in (False, True):
        once = write_plan("t", MockBackend(lines), admissible, [], skip_loops=skip_loops, distinct=True)
        assert (once.steps, once.stop_reason) == (["find television", "sit on sofa"], "repeat")


def test_repeated_block():
    assert repeated_block(["a", "b", "a", "b"]) == 2
    assert repeated_block(["a", "a"]) == 1
    assert repeated_block(["a", "b", "c", "a", "b"]) == 0


def test_a_step_goes_round_when_it_repeats_the_last_block_or_comes_a_third_time():
    assert goes_round(["a", "b"], "b") and goes_round(["a", "b", "a"], "b")
    assert goes_round(["a", "x", "a", "y"], "a")  # a third time, round a longer loop
    assert not goes_round(["a", "b"], "c") and not goes_round(["a", "x"], "a")


def test_a_copied_hints_line_counts_as_its_first_hint(admissible):
    written = write_plan(
        "t", MockBackend(["find television; sit on sofa; walk to living room", "Done"]), admissible, []
    )
    assert written.steps == ["find television"]


def test_open_domain_keeps_generated_text():
    written = write_plan("t", MockBackend(["boil water", "  pour   it ", "Done"]), None, [])
    assert written.steps == ["boil water", "pour it"]


def test_prompt_without_knowledge_or_exemplar():
    assert build_prompt("Watch TV", [], []) == "Task: Watch TV\nStep 1:"


# Translation and its cache


class CountingTranslator:
    def __init__(self, real):
        self.real, self.model_id, self.calls = real, real.model_id, 0

    def embed(self, texts, progress=False):
        self.calls += 1
        return self.real.embed(texts)


def test_the_packaged_model_gives_the_vectors_sentence_transformers_gives(translator):
    from sentence_transformers import SentenceTransformer

    from plan_kg.translate import packaged_minilm_path, usual_pipeline

    assert usual_pipeline(packaged_minilm_path()) == "mean" and not hasattr(translator.model, "encode")
    long = " ".join(["put the clean plates back on the kitchen shelf"] * 60)  # past the 256-token cut
    texts = ["walk to living_room", "Watch TV", "", "schäle die Kartoffel", long, "grab remote control"] * 5
    library = SentenceTransformer(packaged_minilm_path(), device="cpu")
    expected = library.encode(texts, batch_size=4, normalize_embeddings=True, convert_to_numpy=True)
    assert np.abs(translator.embed(texts) - expected).max() < 1e-5
    assert np.abs(translator.embed(texts, progress=True) - expected).max() < 1e-5


@pytest.mark.slow
def test_other_pipelines_load_through_sentence_transformers(tmp_path):
    from plan_kg.translate import SentenceTransformerTranslator, packaged_minilm_path, usual_pipeline

    model = tmp_path / "max-pooled"
    shutil.copytree(packaged_minilm_path(), model)
    pooling = json.loads((model / "1_Pooling" / "config.json").read_text(encoding="utf-8"))
    pooling.update(pooling_mode_mean_tokens=False, pooling_mode_max_tokens=True)
    (model / "1_Pooling" / "config.json").write_text(json.dumps(pooling), encoding="utf-8")
    assert usual_pipeline(str(model)) is None and usual_pipeline(str(tmp_path)) is None  # no modules.json there
    translator = SentenceTransformerTranslator(str(model))
    assert hasattr(translator.model, "encode")  # the library's own model
    vectors = translator.embed(["open fridge", "grab milk"])
    assert vectors.shape == (2, 384) and np.allclose(np.linalg.norm(vectors, axis=1), 1.0, atol=1e-5)


def test_matching_the_same_texts_again_does_not_embed_them_again(translator):
    from plan_kg.translate import MATCHES_KEPT

    counting = CountingTranslator(translator)
    admissible = AdmissibleSteps(STEPS, counting)
    counting.calls = 0
    first = admissible.match(["switch the tv on", "sit down"])
    assert admissible.match(("switch the tv on", "sit down")) == first and counting.calls == 1
    for i in range(MATCHES_KEPT):
        admissible.match([f"step {i}"])
    assert admissible.match(["switch the tv on", "sit down"]) == first and counting.calls == MATCHES_KEPT + 2


def test_admissible_embeddings_are_cached_on_disk(translator, tmp_path, monkeypatch):
    monkeypatch.setenv("PLAN_KG_CACHE", str(tmp_path))  # an empty cache, whatever earlier runs left in the shared one
    counting = CountingTranslator(translator)
    first = AdmissibleSteps(["open fridge", "close fridge", "grab milk"], counting)
    assert counting.calls == 1
    second = AdmissibleSteps(["open fridge", "close fridge", "grab milk"], counting)
    assert counting.calls == 1
    assert np.array_equal(first.vectors, second.vectors)
    AdmissibleSteps(["open fridge", "grab milk"], counting)  # other content, other key
    assert counting.calls == 2
    assert second.match(["get the milk"])[0].step == "grab milk"


def test_the_packaged_domain_ships_its_embeddings(translator, tmp_path, monkeypatch):
    from plan_kg.retrieval import Pool
    from plan_kg.translate import PACKAGED_EMBEDDINGS, embed_steps, embeddings_name

    monkeypatch.setenv("PLAN_KG_CACHE", str(tmp_path))  # nothing cached: the vectors must come from the package
    domain = plugins.domain("robothow")
    steps = domain.steps
    pool = Pool(list(domain.programs), CountingTranslator(translator))
    names = {embeddings_name(list(dict.fromkeys(steps)), translator.model_id),
             embeddings_name(pool.texts("program"), translator.model_id)}
    assert {path.name for path in PACKAGED_EMBEDDINGS.glob("*.npy")} == names, \
        "rebuild them: python scripts/build_packaged_embeddings.py"
    assert pool.embedded("program").shape == (len(pool.tasks), 384) and pool.translator.calls == 0
    counting = CountingTranslator(translator)
    admissible = AdmissibleSteps(steps, counting)
    assert counting.calls == 0 and admissible.vectors.dtype == np.float32
    assert not list(tmp_path.rglob("*.npy"))  # read from the package, not copied into the cache
    sample = np.random.default_rng(0).choice(len(admissible.steps), 64, replace=False)
    fresh = embed_steps([admissible.steps[i] for i in sample], translator)
    assert np.abs(admissible.vectors[sample] - fresh).max() < 1e-3  # float16's rounding, nothing more
    assert admissible.match(["switch on the television"])[0].step == "switch on television"


# Domains


def test_robothow_domain_ships_all_actions():
    domain = plugins.domain("robothow")
    assert len(domain.steps) == 47_523
    assert "walk to living_room" in domain.steps and "Done" in domain.steps


def test_wikihow_needs_its_steps_file():
    with pytest.raises(PlanKGError, match="--steps-file"):
        plugins.domain("wikihow")
    domain = plugins.domain("wikihow", DATA / "wikihow" / "steps.json")
    assert len(domain.steps) == 61 and domain.exemplar.startswith("Task: How to")


def test_domain_from_a_path_and_bad_files(tmp_path):
    text = tmp_path / "kitchen.txt"
    text.write_text("open fridge\n\n  grab   milk \n", encoding="utf-8")
    assert plugins.domain(str(text)).steps == ("open fridge", "grab milk")
    assert plugins.domain("open").steps is None
    broken = tmp_path / "broken.json"
    broken.write_text('["open fridge", ', encoding="utf-8")
    with pytest.raises(PlanKGError, match="not valid JSON"):
        read_steps(broken)
    wrong = tmp_path / "wrong.json"
    wrong.write_text('{"steps": 1}', encoding="utf-8")
    with pytest.raises(PlanKGError, match="JSON list of strings"):
        read_steps(wrong)
    with pytest.raises(PlanKGError, match="not UTF-8"):
        read_steps(DATA / "bad-inputs" / "latin1.csv")
    with pytest.raises(PlanKGError, match="not found"):
        plugins.domain(str(tmp_path / "missing.json"))
    with pytest.raises(PlanKGError, match=r"unknown domain 'nowhere'; choose from: open, robothow, wikihow"):
        plugins.domain("nowhere")


@pytest.mark.shared_data
def test_packaged_tagger_agrees_with_nltks_own_model_on_task_titles(shared):
    """The packaged model is Honnibal's tagger as textblob-aptagger trained it, not NLTK's own copy: measure
    how far apart they are on the planner's input (the task as an imperative), where NLTK's model is present."""
    from nltk.tag.perceptron import PerceptronTagger
    from nltk.tokenize import wordpunct_tokenize

    from plan_kg.datasets import Dataset

    folder = shared / "nltk_data" / "taggers" / "averaged_perceptron_tagger_eng"
    model = {part: json.loads((folder / f"averaged_perceptron_tagger_eng.{part}.json").read_text())
             for part in ("weights", "tagdict", "classes")}
    nltk_model = PerceptronTagger(load=False)
    nltk_model.model.weights, nltk_model.tagdict = model["weights"], model["tagdict"]
    nltk_model.classes = nltk_model.model.classes = set(model["classes"])
    agreement = {}
    for name in ("robothow", "wikihow"):
        same = total = 0
        for example in Dataset(name, shared / name).tasks():
            words = [w for w in wordpunct_tokenize(example.task.lower()) if any(ch.isalnum() for ch in w)]
            ours, theirs = parsing.tag(words), nltk_model.tag(["you", *words])[1:]
            same += sum(a == b for a, b in zip(ours, theirs, strict=True))
            total += len(words)
        agreement[name] = same / total
    # Measured when the tagger changed: 84.6 % of RobotHow's title tokens, 97.0 % of WikiHow's.
    assert agreement["robothow"] > 0.84 and agreement["wikihow"] > 0.96, agreement


# Knowledge about the domain: rooms and actionable hints

ROOMS = ("bathroom", "bedroom", "dining_room", "home_office", "kitchen", "living_room")


def test_the_domain_rooms_come_from_its_data():
    robothow = plugins.domain("robothow")
    # The rooms its steps can walk to, as they spell them, and the ones its programs do walk to: never the
    # kitchen or the living room, whatever a house has.
    assert robothow.rooms == ROOMS
    assert robothow.walked_rooms == ("bathroom", "bedroom", "dining_room", "home_office")


def test_place_texts_name_a_domain_room_only_by_its_own_name():
    assert [room_named(text, ROOMS) for text in ("in the bedroom", "Home office", "livingroom", "bathrooms")] == [
        "bedroom", "home_office", "living_room", "bathroom"]
    # ConceptNet's lemmatised "live room" and a house are no room of the domain's.
    assert room_named("in live room", ROOMS) is None and room_named("house", ROOMS) is None


def test_only_actionable_edges_and_room_locations_are_hints():
    def edge(relation, tail):
        return Edge("tv", relation, tail, 1.0, 1, "tv")

    assert actionable(edge("HasPrerequisite", "switch tv on"), ROOMS)
    assert not actionable(edge("HasPrerequisite", "have tv"), ROOMS)  # a state, not a step
    assert not actionable(edge("HasPrerequisite", "television"), ROOMS)  # a bare concept
    assert actionable(edge("AtLocation", "bedroom"), ROOMS) and not actionable(edge("AtLocation", "store"), ROOMS)
    assert actionable(edge("AtLocation", "store"), ())  # a domain without rooms keeps every location


def test_the_task_room_is_where_its_objects_stand_in_the_scenes():
    from plan_kg.stages.grounding import room_of_objects

    walked = ("bathroom", "bedroom", "dining_room", "home_office")
    assert room_of_objects(["toothbrush", "toilet"], walked)[0] == "bathroom"
    assert room_of_objects(["television", "couch"], walked)[0] == "home_office"
    assert room_of_objects(["bed"], walked) == ("bedroom", {"bedroom": 1.0})
    assert room_of_objects(["chair"], walked)[0] is None  # in every room: no majority
    assert room_of_objects([], walked) == (None, {})
    program = Example("p", "Watch movie", ["Walk to home office", "Find couch"])
    assert opening_in(program, "bedroom", ROOMS).steps == ["Walk to bedroom", "Find couch"]
    assert opening_in(Example("q", "x", ["Find couch"]), "bedroom", ROOMS).steps == ["Find couch"]


def test_the_paper_preset_and_its_overrides():
    from plan_kg.settings import Settings

    selectors = plugins.step_selectors()
    paper = Settings.resolve(selectors, "paper")
    assert (paper.selection.selector, paper.exemplar_retrieval.retrieve, paper.adaption.domain_hints) == \
        ("generate", 0, False)
    assert paper.selector.to_dict() == {}  # the generate selector has no options of its own
    assert Settings.resolve(selectors, "paper", retrieve=2).exemplar_retrieval.retrieve == 2  # given wins
    default = Settings.resolve(selectors)
    assert (default.selection.selector, default.exemplar_retrieval.retrieve, default.subgraph.knowledge) == \
        ("score", 3, True)
    assert default.selector.to_dict() == {"width": 8, "repeat_penalty": 1.0, "hint_bonus": 1.0, "length_stop": True,
                                          "hints_in_prompt": False, "knowledge_in_full": True, "goal_wait": 3,
                                          "object_bonus": 0.0, "count_repairs": False}
    with pytest.raises(PlanKGError, match="unknown preset 'gpt'; choose from: paper"):
        Settings.resolve(selectors, "gpt")
    with pytest.raises(PlanKGError, match="unknown retrieve_by 'steps'; choose from: task, program"):
        Settings.resolve(selectors, retrieve_by="steps")


def test_each_ablation_changes_the_default_settings_it_names_and_no_others():
    from plan_kg.settings import ABLATIONS, Settings

    selectors = plugins.step_selectors()
    default = Settings.resolve(selectors).flat()
    for name, changes in ABLATIONS.items():
        ablated = Settings.resolve(selectors).changed(selectors, **changes).flat()
        moved = {key for key in default if key in ablated and ablated[key] != default[key]}
        assert changes and moved == set(changes), name  # a selector's options go with it (generate has none)


def test_settings_come_from_the_caller_then_the_config_then_the_declaration(plan_kg_home):
    from plan_kg.settings import Settings

    selectors = plugins.step_selectors()
    plan_kg_home.mkdir(parents=True, exist_ok=True)
    (plan_kg_home / "config.toml").write_text("[plan]\ntop_k = 4\nwidth = 6\nmodel = 'x'\n", encoding="utf-8")
    settings = Settings.resolve(selectors, hops="2")  # -o gives strings: read as the declared type
    assert (settings.subgraph.hops, settings.adaption.top_k, settings.selector.width) == (2, 4, 6)
    assert Settings.resolve(selectors, top_k=7).adaption.top_k == 7
    with pytest.raises(PlanKGError, match="unknown planner setting 'widht'; the settings: "):
        Settings.resolve(selectors, widht=4)
    with pytest.raises(PlanKGError, match="stage 'subgraph' option 'hops' must be int, got 'two'"):
        Settings.resolve(selectors, hops="two")
    with pytest.raises(PlanKGError, match="unknown step selector 'best'; choose from: generate, score"):
        Settings.resolve(selectors, selector="best")
    # A change of selector starts its options afresh; the stages' settings stay.
    changed = settings.changed(selectors, selector="generate")
    assert changed.selector.to_dict() == {} and changed.subgraph.hops == 2
    assert changed.changed(selectors, selector="score").selector.width == 8
    with pytest.raises(PlanKGError, match="step selector 'generate' has no option 'width'|unknown planner setting"):
        changed.changed(selectors, width=3)


def test_a_composite_drops_a_parts_opening_walk_to_the_room_the_plan_is_in():
    from plan_kg.conditions import parse
    from plan_kg.planner import joined
    from plan_kg.state import PlanState

    rooms = ("dining_room", "bedroom", "home_office")
    condition = parse("Make coffee and wash the dishes and Task: Sleep", rooms)
    coffee = PlanState("Make coffee", steps=["walk to dining_room", "walk to oven", "switch on oven"])
    dishes = PlanState("wash the dishes", steps=["walk to dining_room", "walk to sink", "Done"])
    sleep = PlanState("Sleep", steps=["walk to bedroom", "lie on bed"])
    # A walk to a thing (the oven) does not leave the dining room; a walk to another room is kept.
    assert joined("t", condition, [coffee, dishes, sleep], rooms).steps == [
        "walk to dining_room", "walk to oven", "switch on oven", "walk to sink", "walk to bedroom", "lie on bed"]


def test_a_required_step_gets_the_approach_to_its_object_where_nothing_before_reaches_it():
    from types import SimpleNamespace

    from plan_kg.goals import approached
    from plan_kg.objects import DomainObjects

    names = ["wall_clock", "tv", "cup", "plate", "lamp"]
    steps = [f"{verb} {name}" for verb in ("walk to", "find", "turn to", "grab") for name in names]
    parts = SimpleNamespace(objects=lambda: DomainObjects(steps, [], None))
    assert approached(["turn to wall_clock", "grab cup"], "turn to wall_clock", parts, 20) == [
        "find wall_clock", "turn to wall_clock", "grab cup"]
    for plan, required in ((["walk to wall_clock", "turn to wall_clock"], "turn to wall_clock"),
                           (["grab plate", "find cup"], "find cup")):
        assert approached(plan, required, parts, 20) == plan  # reached before, or an approach itself
    # Within the step limit: the last step gives way, unless the required step itself would.
    assert approached(["turn to tv", "grab cup", "grab plate"], "turn to tv", parts, 3) == [
        "find tv", "turn to tv", "grab cup"]
    assert approached(["grab cup", "grab plate", "turn to tv"], "turn to tv", parts, 3) == [
        "grab cup", "grab plate", "turn to tv"]
    # A step that moves one thing to another has the thing found and grabbed first, and the other found, where no
    # earlier step acts on them.
    moves = DomainObjects([*steps, "put cup on plate"], [], None)
    parts = SimpleNamespace(objects=lambda: moves)
    assert moves.objects_of_move("put cup on plate") == ("cup", "plate") and moves.objects_of_move("grab cup") is None
    assert approached(["walk to plate", "put cup on plate"], "put cup on plate", parts, 20) == [
        "walk to plate", "find cup", "grab cup", "put cup on plate"]
    assert approached(["grab cup", "put cup on plate"], "put cup on plate", parts, 20) == [
        "grab cup", "find plate", "put cup on plate"]


def test_an_object_the_task_names_and_the_plan_does_not_is_found_and_used_at_the_end():
    from plan_kg.objects import DomainObjects, with_named_objects

    held, switched = ["iron", "cup", "plate", "book", "pen"], ["iron", "tv", "lamp", "fan", "radio"]
    names = sorted({*held, *switched, "bed", "sofa"})  # a verb is a phrase of five objects, and not of nearly all
    steps = [f"{verb} {name}" for verb in ("walk to", "find") for name in names]
    steps += [f"grab {name}" for name in held] + [f"switch on {name}" for name in switched]
    programs = [Example("p", "x", ["Grab iron", "Grab cup", "Grab plate"])]  # grab: the verb used most
    vocabulary = DomainObjects(steps, programs, None)
    assert with_named_objects(["walk to tv", "switch on tv"], ["iron", "tv"], vocabulary, 20) == [
        "walk to tv", "switch on tv", "find iron", "grab iron"]
    assert with_named_objects(["grab cup", "put iron on cup"], ["iron", "cup"], vocabulary, 20) == [
        "grab cup", "put iron on cup"]  # a step of two objects names the iron too
    assert with_named_objects(["grab cup", "grab plate"], ["iron"], vocabulary, 3) == ["grab cup", "grab plate"]


def test_in_a_free_text_domain_the_graph_chooses_the_article_that_keeps_to_the_tasks_topic():
    from plan_kg.stages.consensus import choose
    from plan_kg.state import PlanState

    planner = plugins.get_planner(domain=plugins.domain("wikihow", DATA / "wikihow" / "steps.json"), generation=False)
    model = ["watch online tutorials", "relax and enjoy yourself"]
    mural = Example("a", "How to Paint a Wall", ["prepare the wall to be painted", "paint in the base coat of the "
                                                 "background", "seal the mural if needed"])
    chat = Example("b", "How to Improvise", ["watch online tutorials", "relax and enjoy yourself", "participate"])
    # The subgraph of "paint a mural" says wall, coat and background; only the mural article says them.
    subgraph = [Edge("mural", "AtLocation", "wall"), Edge("paint", "UsedFor", "coat"),
                Edge("mural", "HasA", "background")]
    for weight, chosen in ((0.0, "model"), (1.5, "How to Paint a Wall")):
        state = PlanState("How to Paint a Mural", programs=[mural, chat], voters=[], steps=list(model),
                          subgraph=subgraph)
        choose(state, planner.settings.changed(planner.selectors, topic_weight=weight), planner)
        assert state.consensus.chosen == chosen
    without_graph = PlanState("How to Paint a Mural", programs=[mural, chat], voters=[], steps=list(model))
    choose(without_graph, planner.settings, planner)
    assert without_graph.consensus.chosen == "model"
