"""Stages 1b and 2a: the task-relevant subgraph and its edge-wise adaption.

Adaption scores each edge by meaning as well as by its stored weight:
``adapted = (weight / max weight in the subgraph + cosine(tail, task)) / 2``. Normalising the weight lets
the cosine count on graphs whose weights run from 1 to 10 (ConceptNet 5.7) as on graphs of weight 1
(the starter graph); halving puts the sum on the cosine's scale, so the edge threshold reads as a cosine.
Edges whose tail is not task-relevant (cosine below ``cosine_threshold``) or whose adapted weight is
below ``edge_threshold`` are dropped; of the rest, the best ``top_k`` are kept, covering at most
``concept_ratio`` x (words in the task) distinct concepts. Without adaption, edges are ranked by stored
weight alone.

The store is asked for ``RETRIEVAL_WIDTH`` edges per hop, more than are kept: it can rank only by stored
weight, which on a graph of equal weights says nothing, so relevance is decided here, by meaning.
"""

import re
from dataclasses import dataclass

import numpy as np

from plan_kg.kg.edges import Edge

# The relations that PLAN keeps for procedural planning; the starter graph holds these alone.
HOUSEHOLD_RELATIONS = (
    "AtLocation",
    "UsedFor",
    "CapableOf",
    "Causes",
    "CausesDesire",
    "HasPrerequisite",
    "HasSubevent",
    "HasFirstSubevent",
    "HasLastSubevent",
    "MotivatedByGoal",
    "Synonym",
    "LocatedNear",
)

RETRIEVAL_WIDTH = 50


@dataclass(frozen=True)
class AdaptedEdge:
    edge: Edge
    cosine: float | None
    adapted: float

    def to_dict(self) -> dict:
        e = self.edge
        return {
            "head": e.head,
            "relation": e.relation,
            "tail": e.tail,
            "weight": e.weight,
            "hop": e.hop,
            "seed": e.seed,
            "cosine": self.cosine,
            "adapted": self.adapted,
        }


def concept_budget(task: str, concept_ratio: int) -> int:
    return max(1, concept_ratio * len(task.split()))


def adapt(
    task: str, edges: list[Edge], translator, cosine_threshold: float, edge_threshold: float
) -> list[AdaptedEdge]:
    """All edges with their cosine and adapted weight, best first, the irrelevant ones dropped."""
    if not edges:
        return []
    tails = list(dict.fromkeys(edge.tail for edge in edges))
    vectors = translator.embed([task, *tails])
    cosines = dict(zip(tails, (vectors[1:] @ vectors[0]).tolist(), strict=True))
    top = max(edge.weight for edge in edges) or 1.0
    scored = [AdaptedEdge(e, cosines[e.tail], (e.weight / top + cosines[e.tail]) / 2) for e in edges]
    kept = [a for a in scored if cosines[a.edge.tail] >= cosine_threshold and a.adapted >= edge_threshold]
    order = np.argsort([-a.adapted for a in kept], kind="stable")
    return [kept[i] for i in order]


def by_weight(edges: list[Edge]) -> list[AdaptedEdge]:
    """The no-adaption ablation: rank by the stored weight alone (stable, so store order breaks ties)."""
    return sorted((AdaptedEdge(e, None, e.weight) for e in edges), key=lambda a: -a.adapted)


def select(ranked: list[AdaptedEdge], top_k: int, budget: int) -> list[AdaptedEdge]:
    """The best ``top_k`` edges whose tails cover at most ``budget`` distinct concepts."""
    kept: list[AdaptedEdge] = []
    concepts: set[str] = set()
    for item in ranked:
        if len(kept) == top_k:
            break
        if item.edge.tail not in concepts and len(concepts) >= budget:
            continue
        concepts.add(item.edge.tail)
        kept.append(item)
    return kept


# Knowledge about the domain (``Settings.domain_hints``; the paper preset keeps every edge as above).
# Relations whose tail the operators turn into a step of its own: it has to read as an action.
PROCEDURAL = frozenset({"HasPrerequisite", "HasSubevent", "HasFirstSubevent", "HasLastSubevent", "CapableOf",
                        "Causes", "CausesDesire", "MotivatedByGoal"})
STATE_VERBS = frozenset({"have", "be", "get", "need", "want", "own", "feel", "like", "love", "know"})


def room_named(text: str, rooms: tuple[str, ...]) -> str | None:
    """The domain room a place text names, as the domain spells it: "in the bedroom", "Home office", "livingroom"
    -> bedroom, home_office, living_room. Only the words differ in form, never the room: ConceptNet's
    "live room" is no room of RobotHow's."""
    words = [w for w in re.split(r"[\s_-]+", text.lower()) if w and w not in ("in", "the", "a", "your", "my")]
    key = "".join(words)
    return next((room for room in rooms if key in (room.replace("_", ""), room.replace("_", "") + "s")), None)


def actionable(edge: Edge, rooms: tuple[str, ...]) -> bool:
    """Whether an edge gives hints a domain can act on: a location that is one of its rooms, or a procedural
    tail that reads as an action (two words or more, not a state such as "have tv" or "be near tv")."""
    if edge.relation == "AtLocation" and rooms:
        return room_named(edge.tail, rooms) is not None
    if edge.relation in PROCEDURAL:
        words = edge.tail.split()
        return len(words) >= 2 and words[0] not in STATE_VERBS
    return True
