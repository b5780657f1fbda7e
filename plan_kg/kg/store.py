"""The GraphStore protocol that every store (embedded SQLite, Neo4j over Bolt, plugins) implements.

Subgraph semantics, the same in every store (the conformance suite checks it):

- Seeds and concept texts are normalized (``plan_kg.kg.concepts.normalize``); a seed that is not stored, or
  repeats an earlier seed, gives nothing.
- Each seed is expanded on its own, breadth-first over OUTGOING edges (the current node is the head).
  Hop 1's frontier is the seed. At each hop, among the edges whose head is in the frontier, whose relation is
  in ``relations`` (None or empty: every relation) and whose weight is >= ``min_weight``, the ``top_k`` with
  the highest weight are kept; ties are broken by relation, then tail, then head, ascending (code-point order).
- At hop 1, the seed's own edges, the relations take turns: each relation's edges are ranked by weight, ties by
  tail, then head; the hop keeps every relation's first, then every relation's second, ..., each turn ranked as
  above. On a graph of equal weights (the starter graph) the cut would otherwise be alphabetical: "cat" has more
  AtLocation edges than a hop keeps, and none of its CapableOf or UsedFor edges was read. Later hops keep the
  plain order: taking turns there too brought in far-off edges ("cook" -> "cook food") and lost plan quality.
- The next frontier is the kept edges' tails that this seed's expansion has not visited yet (the seed counts
  as visited). Edges into visited nodes can still be kept; they just lead nowhere new.
- The result lists, seed by seed in the given order, hop 1's kept edges in rank order, then hop 2's, ...;
  each Edge carries ``hop`` (1..hops) and ``seed`` (the normalized seed). The same edge can appear under
  two seeds.

``incoming`` reads the other way, one hop: for each concept (normalized, repeats and unknown ones giving
nothing) the ``top_k`` edges whose TAIL it is, by weight, ties by relation, then head, ascending; each Edge
carries ``hop`` 1 and ``seed`` the concept. The useful knowledge often points at the task:
``CapableOf(iron, press clothe)``, ``UsedFor(sofa, watch tv)``.
"""

from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

from plan_kg.errors import PlanKGError
from plan_kg.kg.concepts import normalize
from plan_kg.kg.edges import Edge

MAX_HOPS = 3


@dataclass(frozen=True)
class ImportCounts:
    received: int  # edges handed to the store
    imported: int  # edges that were new to it

    @property
    def duplicates(self) -> int:
        return self.received - self.imported


@runtime_checkable
class GraphStore(Protocol):
    name: str

    def import_edges(
        self, edges: Iterable[Edge | tuple[str, str, str, float]], batch_size: int = 10000, progress=None
    ) -> ImportCounts:
        """Add edges (Edge or ``(head, relation, tail, weight)``), all or nothing; an edge already stored is
        a duplicate and keeps its first weight. ``progress(edges_so_far)`` is called after each batch; an
        exception from it (KeyboardInterrupt included) rolls the whole import back."""

    def subgraph(
        self,
        seeds: Sequence[str],
        relations: Sequence[str] | None = None,
        hops: int = 1,
        top_k: int = 10,
        min_weight: float = 0.0,
    ) -> list[Edge]:
        """The edges around ``seeds``, as the module docstring defines."""

    def incoming(self, concepts: Sequence[str], relations: Sequence[str] | None = None, top_k: int = 10,
                 min_weight: float = 0.0) -> list[Edge]:
        """The edges into ``concepts``, as the module docstring defines."""

    def find_concepts(self, texts: Sequence[str]) -> dict[str, str | None]:
        """Each text (as given) -> the stored concept it maps to, or None (see ``concepts.candidates``)."""

    def stats(self) -> dict:
        """``{"nodes": int, "edges": int, "relations": {name: count}}``."""

    def clear(self) -> None:
        """Remove every concept and edge."""

    def close(self) -> None:
        """Release the connection."""


def check_subgraph_args(seeds, hops: int, top_k: int) -> list[str]:
    """Validate the shared arguments; the normalized seeds, without repeats, in order."""
    if isinstance(seeds, str):
        raise PlanKGError("seeds must be a list of concept texts, not one string")
    if not 1 <= hops <= MAX_HOPS:
        raise PlanKGError(f"hops must be between 1 and {MAX_HOPS}, not {hops}")
    if top_k < 1:
        raise PlanKGError(f"top_k must be at least 1, not {top_k}")
    return list(dict.fromkeys(s for s in (normalize(seed) for seed in seeds) if s))


def gather_incoming(concepts: list[str], one_concept) -> list[Edge]:
    """The edges into each concept in turn; ``one_concept(concept) -> [(head, relation, tail, weight)]``."""
    return [Edge(h, r, t, w, 1, concept) for concept in concepts for h, r, t, w in one_concept(concept)]


def normalized_rows(edges: Iterable) -> Iterator[tuple[str, str, str, float]]:
    """``(head, relation, tail, weight)`` with normalized texts, from Edges or tuples (a generator, not a
    function per edge: this runs once per imported edge)."""
    for edge in edges:
        head, relation, tail, weight = (
            edge if type(edge) is tuple else (edge.head, edge.relation, edge.tail, edge.weight)
        )
        # concepts.normalize, inlined.
        head = " ".join(head.replace("_", " ").lower().split())
        tail = " ".join(tail.replace("_", " ").lower().split())
        if not head or not tail or not relation:
            raise PlanKGError(f"an edge needs a head, a relation and a tail: {edge!r:.200}")
        yield head, relation, tail, weight


def expand(seeds: list[str], hops: int, one_hop) -> list[Edge]:
    """The breadth-first walk shared by the stores; ``one_hop(frontier, turns) -> [(head, relation, tail,
    weight)]`` returns the kept edges of one hop in rank order, the relations taking turns where ``turns``."""
    result: list[Edge] = []
    for seed in seeds:
        visited = {seed}
        frontier = [seed]
        for hop in range(1, hops + 1):
            if not frontier:
                break
            kept = one_hop(frontier, hop == 1)
            result.extend(Edge(h, r, t, w, hop, seed) for h, r, t, w in kept)
            frontier = []
            for _, _, tail, _ in kept:
                if tail not in visited:
                    visited.add(tail)
                    frontier.append(tail)
    return result
