"""Stage 2b, the symbolic executor: walk the kept subgraph and turn each edge into procedural sentences.

Sentences come out in procedural phases (where to go and what must hold first, then the activity, then
how it ends), and within a phase in the order of the adapted ranking. Each edge is executed once; the
recursion of HasPrerequisite / HasSubevent through ``walk`` is cycle-safe.
"""

from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

from plan_kg.kg.edges import Edge

PHASES = {
    "AtLocation": 0, "HasPrerequisite": 0, "HasFirstSubevent": 0,
    "HasLastSubevent": 2, "Causes": 2, "CausesDesire": 2, "MotivatedByGoal": 2,
}  # everything else: phase 1


@dataclass
class ProceduralPrompt:
    sentences: list[str]
    skipped: Counter = field(default_factory=Counter)  # relation -> edges with no operator


def structure(edges: Sequence[Edge], operators: dict[str, Callable]) -> ProceduralPrompt:
    """The procedural prompt P_G for ``edges`` (best first)."""
    done: set[Edge] = set()
    skipped: Counter = Counter()
    below: dict[str, list[Edge]] = {}
    for edge in edges:
        below.setdefault(edge.head, []).append(edge)

    def execute(edge: Edge, path: frozenset) -> list[str]:
        done.add(edge)
        operator = operators.get(edge.relation)
        if operator is None:
            skipped[edge.relation] += 1
            return []
        return operator(edge, lambda concept: walk(concept, path | {edge.head}))

    def walk(concept: str, path: frozenset) -> list[str]:
        if concept in path:
            return []
        sentences = []
        for edge in below.get(concept, []):
            if edge not in done:
                sentences.extend(execute(edge, path))
        return sentences

    ordered = sorted(range(len(edges)), key=lambda i: (PHASES.get(edges[i].relation, 1), i))
    sentences: list[str] = []
    for i in ordered:
        if edges[i] not in done:
            sentences.extend(execute(edges[i], frozenset()))
    return ProceduralPrompt(list(dict.fromkeys(s.strip() for s in sentences if s.strip())), skipped)
