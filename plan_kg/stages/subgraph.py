"""Stage ``subgraph``: the entities mapped to stored concepts (the seeds), and the seeds' 1..3-hop subgraph over
the household relations, read from the graph store.

The store is asked for ``RETRIEVAL_WIDTH`` edges a hop, more than are kept: it can rank only by stored weight,
which on a graph of equal weights says nothing, so relevance is decided by the next stage, by meaning.
"""

from dataclasses import dataclass

from plan_kg.errors import PlanKGError
from plan_kg.knowledge import HOUSEHOLD_RELATIONS, RETRIEVAL_WIDTH
from plan_kg.options import Options, option
from plan_kg.state import Parts, PlanState


@dataclass(frozen=True)
class Settings(Options):
    knowledge: bool = option(True, "Use the knowledge graph at all.", experiment=True)
    hops: int = option(3, "Hops of the subgraph around each seed concept, 1 to 3.")

    def check(self) -> None:
        if not 1 <= self.hops <= 3:
            raise PlanKGError("hops must be 1, 2 or 3")


def run(state: PlanState, settings, parts: Parts) -> None:
    s: Settings = settings.subgraph
    if not s.knowledge:
        return
    state.concepts = parts.store.find_concepts(state.entities)
    state.seeds = list(dict.fromkeys(concept for concept in state.concepts.values() if concept))
    if not state.seeds:
        state.notes.append("no known concept in the task: planned with the language model alone")
        return
    state.subgraph = parts.store.subgraph(state.seeds, relations=HOUSEHOLD_RELATIONS, hops=s.hops,
                                          top_k=RETRIEVAL_WIDTH)
