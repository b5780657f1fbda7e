"""Stage ``knowledge_translation``: symbolic structuring and the first translation. Each kept edge goes through
its relation operator (a plugin, ``plan_kg.symbolic``) into procedural sentences, P_G; each sentence is
translated to its nearest admissible step (``plan_kg.translate``), P^_G: the hints. Without symbolic
structuring the raw concept nodes are the hints; without the translation, P_G is.

With the domain's knowledge, a hint whose nearest step is below the threshold is dropped (it is not that step),
and the walk to the task's room (``grounding``) goes first.
"""

from dataclasses import dataclass

from plan_kg.options import Options, option
from plan_kg.state import Parts, PlanState
from plan_kg.symbolic import structure


@dataclass(frozen=True)
class Settings(Options):
    symbolic: bool = option(True, "Turn edges into procedural sentences with the relation operators.",
                            experiment=True)
    knowledge_translation: bool = option(True, "Translate the sentences to admissible steps (P^_G, not P_G).",
                                         experiment=True)


def run(state: PlanState, settings, parts: Parts) -> None:
    s: Settings = settings.knowledge_translation
    admissible = parts.admissible()
    if s.symbolic:
        structured = structure([a.edge for a in state.edges], parts.operators)
        state.procedural, state.skipped_relations = structured.sentences, dict(structured.skipped)
    else:
        state.procedural = list(dict.fromkeys(a.edge.tail for a in state.edges))  # raw concept nodes
    hints = state.procedural
    if s.symbolic and s.knowledge_translation and admissible is not None and hints:
        matches = admissible.match(hints)
        if settings.adaption.domain_hints:  # a hint whose nearest step is far from it is not that step
            matches = [m for m in matches if m.score >= settings.selection.threshold]
        hints = list(dict.fromkeys(m.step for m in matches))
    walk = f"walk to {state.room}" if state.room else None
    if walk and (admissible is None or walk in admissible.steps):
        hints = [walk] + [hint for hint in hints if hint != walk]  # the opening walk first
    state.hints = hints
