"""Consensus among candidate plans (plan_kg.consensus): pure functions, checked against the evaluation's metric."""

import pytest

from plan_kg.consensus import agreement, most_agreed, overlap_f1, topic_share, topic_words
from plan_kg.kg.edges import Edge
from plan_kg.metrics import rouge1_f1

TV = ["walk to living_room", "find remote_control", "switch on television"]
TV_LONGER = ["walk to living_room", "find television", "switch on television", "sit on sofa"]
ODD = ["grab coffee_cup"]


@pytest.mark.parametrize(("a", "b"), [(TV, TV_LONGER), (TV, ODD), (["Walk to home office"], ["walk to home_office"]),
                                      ([], TV)])
def test_overlap_is_the_evaluations_rouge1_f1(a, b):
    assert overlap_f1(a, b) == pytest.approx(rouge1_f1([a], [b])[0])


def test_the_plan_agreeing_most_with_the_others_wins():
    assert most_agreed(agreement([ODD, TV, TV_LONGER])) in (1, 2)
    assert most_agreed(agreement([[], TV, TV_LONGER])) != 0  # an empty plan agrees with nothing
    scores = agreement([ODD, TV, TV_LONGER])
    assert scores[0] < min(scores[1:])


def test_the_first_plan_wins_a_tie_and_one_plan_is_its_own_consensus():
    assert most_agreed(agreement([TV, list(TV)])) == 0
    assert agreement([TV]) == [1.0] and most_agreed(agreement([TV])) == 0


def test_voters_vote_but_are_never_chosen():
    # Two candidates tie on each other, so the first would win; a voter like the second tips it.
    assert most_agreed(agreement([ODD, TV])) == 0
    scores = agreement([ODD, TV], voters=[TV_LONGER])
    assert len(scores) == 2 and most_agreed(scores) == 1
    assert scores[1] == pytest.approx((overlap_f1(TV, ODD) + overlap_f1(TV, TV_LONGER)) / 2)
    assert agreement([TV], voters=[TV_LONGER]) == [pytest.approx(overlap_f1(TV, TV_LONGER))]


def test_the_topic_is_the_subgraphs_words_less_the_tasks_own_and_the_stop_words():
    edges = [Edge("tea", "AtLocation", "tea cup"), Edge("iced tea", "UsedFor", "cool off on a hot day")]
    topic = topic_words("How to Make Iced Tea", edges)
    assert topic == {"cup", "cool", "off", "hot", "day"}
    articles = [["Pour the tea into a cup.", "Add ice."], ["Sit in the shade on a hot day.", "Cool off."], ["Add ice."]]
    assert topic_share(articles, topic) == [pytest.approx(1 / 5), pytest.approx(4 / 5), 0.0]
    assert topic_share(articles, set()) == [0.0, 0.0, 0.0]  # no graph: the share weighs nothing
