"""Consensus among candidate plans: the one that agrees most with the others (minimum Bayes risk).

The candidates are the model's plan and the retrieved programs (as admissible steps). Each is scored by its
mean ROUGE-1 F1 (unigram overlap, ``plan_kg.metrics.words``) against the others and the voters (the programs
nearest the task by their text, which the prompt does not hold), and the best is the plan; the model's plan
wins a tie. A model's plan that wandered off (a loop stopped after one step, a less similar
program followed to the end) agrees with none of the programs, and the most typical program takes its place.
In a domain of free text the graph may weigh in: a candidate's share of the words of the task's subgraph
(``topic_words``, ``topic_share``) says how near it stays to the task's topic.
"""

import re
from collections import Counter

from plan_kg.metrics import words

# Words every edge and article says: they tell no topic apart.
STOP_WORDS = frozenset(("a", "an", "the", "of", "to", "and", "or", "in", "on", "for", "with", "your", "you", "it", "is",
                        "be", "at", "by", "from", "as", "that", "this", "how", "into", "up", "out"))
_LETTERS = re.compile(r"[a-z]+")  # letters only, not ``metrics.words``: the topic weight was chosen with these words


def topic_words(task: str, edges) -> set[str]:
    """The words of the ends of ``edges`` (``plan_kg.kg.Edge``), less the task's own words and stop words."""
    found = {word for edge in edges for word in _LETTERS.findall(f"{edge.head} {edge.tail}".lower())}
    return found - set(_LETTERS.findall(task.lower())) - STOP_WORDS


def topic_share(plans: list[list[str]], topic: set[str]) -> list[float]:
    """The share of the ``topic`` words each plan says."""
    if not topic:
        return [0.0] * len(plans)
    return [len(set(_LETTERS.findall(" ".join(plan).lower())) & topic) / len(topic) for plan in plans]


def overlap_f1(a: list[str], b: list[str]) -> float:
    """ROUGE-1 F1 of two plans' words."""
    first, second = Counter(words(a)), Counter(words(b))
    common = sum((first & second).values())
    if not common:
        return 0.0
    precision, recall = common / sum(first.values()), common / sum(second.values())
    return 2 * precision * recall / (precision + recall)


def agreement(plans: list[list[str]], voters: list[list[str]] | None = None) -> list[float]:
    """Each plan's mean overlap with the other plans and the ``voters`` (plans that are not candidates)."""
    others = len(plans) - 1 + len(voters or [])
    if others < 1:
        return [1.0] * len(plans)
    return [sum(overlap_f1(plan, other) for other in plans[:i] + plans[i + 1 :] + (voters or [])) / others
            for i, plan in enumerate(plans)]


def most_agreed(scores: list[float]) -> int:
    """The index of the plan that agrees most with the others, given their ``agreement``; the first wins a tie."""
    return max(range(len(scores)), key=lambda i: (scores[i], -i))
