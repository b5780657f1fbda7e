"""Stage ``knowledge_translation``: symbolic structuring and the first translation. Each kept edge goes through
its relation operator (a plugin, ``plan_kg.symbolic``) into procedural sentences, P_G; each sentence is
translated to its nearest admissible step (``plan_kg.translate``), P^_G: the hints. Without symbolic
structuring the raw concept nodes are the hints; without the translation, P_G is.

With the domain's knowledge, a hint whose nearest step is below the threshold is dropped (it is not that step),
and the walk to the task's room (``grounding``) goes first. With ``hint_order`` the edges that say what comes first
(HasPrerequisite, HasFirstSubevent) and last (HasLastSubevent) order the selector's prior for the hints: a step's
waits until the steps the graph puts before it are in the plan ("watch tv" after "switch on tv", ``state.first``),
and a last step's until the plan's next step is its last by the length stop ("switch off tv", ``state.last``).
"""

from collections.abc import Sequence
from dataclasses import dataclass

from plan_kg.knowledge import AdaptedEdge
from plan_kg.options import Options, option
from plan_kg.protocols import Admissible
from plan_kg.state import Parts, PlanState
from plan_kg.symbolic import structure


@dataclass(frozen=True)
class Settings(Options):
    symbolic: bool = option(True, "Turn edges into procedural sentences with the relation operators.",
                            experiment=True)
    knowledge_translation: bool = option(True, "Translate the sentences to admissible steps (P^_G, not P_G).",
                                         experiment=True)
    hint_order: bool = option(True, "A hint's prior waits for the steps the graph puts before it (HasPrerequisite, "
                              "HasFirstSubevent), a last step's (HasLastSubevent) for the plan's end.",
                              experiment=True)


FIRST = ("HasPrerequisite", "HasFirstSubevent")  # the tail comes before the head
LAST = ("HasLastSubevent",)  # the tail ends the head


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
    if s.symbolic and s.knowledge_translation and s.hint_order and admissible is not None:
        state.first, state.last = step_order(state.edges, admissible, settings.selection.threshold)


def step_order(edges: Sequence[AdaptedEdge], admissible: Admissible,
               threshold: float) -> tuple[dict[str, list[str]], list[str]]:
    """As admissible steps: each step the kept edges put after others, with those others; and the last steps."""
    ordered = [a.edge for a in edges if a.edge.relation in FIRST + LAST]
    texts = list(dict.fromkeys(text for edge in ordered for text in (edge.head, edge.tail)))
    steps = {text: m.step for text, m in zip(texts, admissible.match(texts), strict=True) if m.score >= threshold}
    first: dict[str, list[str]] = {}
    last: list[str] = []
    for edge in ordered:
        if edge.relation in LAST and edge.tail in steps:
            last.append(steps[edge.tail])
        elif edge.head in steps and edge.tail in steps and steps[edge.head] != steps[edge.tail]:
            first.setdefault(steps[edge.head], []).append(steps[edge.tail])
    return first, list(dict.fromkeys(last))
