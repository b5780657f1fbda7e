"""The metrics on hand-computable cases; each is a plugin under its exact name."""

import math

import pytest

from plan_kg import plugins
from plan_kg.evaluation import call
from plan_kg.metrics import NAMES, paper_text, plan_text

SAME = (["Walk to kitchen", "Open fridge"], ["walk to kitchen", "open fridge"])  # case differs only
DISJOINT = (["pet cat"], ["open fridge"])


def metric(name):
    return plugins.metric(name)


def test_every_metric_is_registered_under_its_exact_name():
    assert set(NAMES) <= set(plugins.names("metrics"))
    assert NAMES == ("sbleu", "rouge1_f1", "bertscore_f1", "wmd", "wmd_paper_compat", "sbleu_paper", "rouge1_paper")


def test_paper_format_metrics_score_the_released_strings():
    assert paper_text("Watch TV", ["walk to living_room", "Switch on TV"]) == (
        "Task: Watch TV. Step 1: Walk to living room.Step 2: Switch on TV.")
    # The task line counts on both sides: 6 of 7 whitespace tokens shared, set-based, case kept.
    rouge = metric("rouge1_paper")
    assert rouge([["walk to kitchen"]], [["Walk to bedroom"]], tasks=["Cook"])[0] == pytest.approx(6 / 7, abs=1e-6)
    assert rouge([["walk to kitchen"]], [["walk to Kitchen"]], tasks=["Cook"])[0] == pytest.approx(6 / 7, abs=1e-6)
    assert metric("sbleu_paper")([["walk to kitchen"]], [["Walk to kitchen"]], tasks=["Cook"]) == [1.0]
    # Unsmoothed, on whitespace tokens: 4 of 5 unigrams, 3/4, 2/3, 1/2 of the higher n-grams match.
    expected = (4 / 5 * 3 / 4 * 2 / 3 * 1 / 2) ** 0.25
    assert metric("sbleu_paper")([["pet"]], [["open"]], tasks=["A"])[0] == pytest.approx(expected, abs=1e-6)


def test_plan_text_joins_steps_lower_case():
    assert plan_text(["Walk to kitchen", "Open fridge"]) == "walk to kitchen. open fridge"
    assert plan_text(["walk to home_office"]) == "walk to home office"


# BERTScore loads its model, the WMDs GloVe's 400,000 vectors.
MODEL_METRIC = pytest.mark.slow


@pytest.mark.parametrize("name", ["sbleu", "rouge1_f1", pytest.param("bertscore_f1", marks=MODEL_METRIC),
                                  pytest.param("wmd_paper_compat", marks=MODEL_METRIC)])
def test_identical_plans_score_one(name):
    assert metric(name)([SAME[0]], [SAME[1]])[0] == pytest.approx(1.0, abs=1e-5)


@MODEL_METRIC
def test_identical_plans_are_zero_words_apart():
    assert metric("wmd")([SAME[0]], [SAME[1]])[0] == pytest.approx(0.0, abs=1e-5)


@pytest.mark.parametrize("name", ["sbleu", "rouge1_f1"])
def test_disjoint_plans_score_zero(name):
    assert metric(name)([DISJOINT[0]], [DISJOINT[1]]) == [0.0]


def test_sentence_bleu_by_hand():
    # Precisions 5/5, 3/4, 2/3, 1/2; brevity penalty exp(1 - 6/5).
    expected = math.exp(1 - 6 / 5) * (1 * 3 / 4 * 2 / 3 * 1 / 2) ** 0.25
    score = metric("sbleu")([["put the cup on table"]], [["put the cup on the table"]])[0]
    assert score == pytest.approx(expected, abs=1e-6)


def test_rouge1_by_hand():
    # Two of three unigrams shared each way: P = R = F1 = 2/3.
    assert metric("rouge1_f1")([["walk to kitchen"]], [["walk to bedroom"]])[0] == pytest.approx(2 / 3)


@MODEL_METRIC
def test_word_vectors_ignore_order_and_rank_related_plans_closer():
    wmd, compat, bert = metric("wmd"), metric("wmd_paper_compat"), metric("bertscore_f1")
    assert compat([["open fridge walk"]], [["walk open fridge"]])[0] == pytest.approx(1.0, abs=1e-5)
    assert wmd([["open fridge walk"]], [["walk open fridge"]])[0] == pytest.approx(0.0, abs=1e-5)
    related, unrelated = [["walk to the kitchen"]], [["sing a loud song"]]
    reference = [["go into the kitchen"]]
    assert wmd(related, reference)[0] < wmd(unrelated, reference)[0]
    assert compat(related, reference)[0] > compat(unrelated, reference)[0]
    assert bert(related, reference)[0] > bert(unrelated, reference)[0]


@MODEL_METRIC
def test_an_empty_plan():
    for name in ("sbleu", "rouge1_f1", "bertscore_f1", "wmd_paper_compat"):
        assert metric(name)([[]], [["open fridge"]]) == [0.0], name
    assert math.isnan(metric("wmd")([[]], [["open fridge"]])[0])


@MODEL_METRIC
def test_metrics_score_each_task():
    predictions = [SAME[0], DISJOINT[0], []]
    references = [SAME[1], DISJOINT[1], ["open fridge"]]
    for name in NAMES:  # the paper-format metrics take the tasks too, as the evaluation gives them
        assert len(call(metric(name), predictions, references, ["Cook", "Pet cat", "Open fridge"])) == 3
    scores = metric("bertscore_f1")(predictions, references)
    assert scores[0] == pytest.approx(1.0, abs=1e-5) and 0 < scores[1] < 1 and scores[2] == 0.0
