"""Stage ``adaption``: edge-wise adaption (``plan_kg.knowledge``). Each edge's adapted weight is
``(stored weight / max stored weight + cosine(tail, task)) / 2``; tails below the cosine threshold and edges
below the edge threshold are dropped, and the best ``top_k`` edges are kept, covering at most
``concept_ratio`` x (words in the task) concepts. Without adaption, edges are ranked by stored weight alone.

With the domain's knowledge (``domain_hints``), only edges the domain can act on are kept: a location among the rooms
its programs walk to, a procedural tail that reads as an action.
"""

from dataclasses import dataclass

from plan_kg.errors import PlanKGError
from plan_kg.knowledge import actionable, adapt, by_weight, concept_budget, select
from plan_kg.options import Options, option
from plan_kg.state import Parts, PlanState


@dataclass(frozen=True)
class Settings(Options):
    adaption: bool = option(True, "Rank edges by meaning as well as by stored weight.", experiment=True)
    cosine_threshold: float = option(0.4, "Least cosine of an edge's tail to the task.")
    edge_threshold: float = option(0.6, "Least adapted weight of a kept edge.")
    top_k: int = option(10, "Edges kept after adaption.")
    concept_ratio: int = option(3, "Distinct concepts kept per word of the task.")
    domain_hints: bool = option(True, "Only hints the domain can act on; the room the task's objects are in.",
                                experiment=True)

    def check(self) -> None:
        if self.top_k < 1 or self.concept_ratio < 1:
            raise PlanKGError("top_k and concept_ratio must be at least 1")


def run(state: PlanState, settings, parts: Parts) -> None:
    s: Settings = settings.adaption
    if s.adaption:
        ranked = adapt(state.base, state.subgraph, parts.translator, s.cosine_threshold, s.edge_threshold)
    else:
        ranked = by_weight(state.subgraph)
    # A location hint walks only where the domain's programs walk: RobotHow names a kitchen but never walks to it.
    rooms = (parts.domain.walked_rooms or parts.domain.rooms) if s.domain_hints else ()
    if s.domain_hints:
        ranked = [a for a in ranked if actionable(a.edge, rooms)]
    state.edges = select(ranked, s.top_k, concept_budget(state.base, s.concept_ratio))
