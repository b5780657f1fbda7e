"""The goal steps of a task: the admissible steps that achieve it, which the length stop waits for and the
consensus puts in a plan that lacks them (``plan_kg.stages.grounding``)."""

from plan_kg.objects import APPROACH
from plan_kg.state import Parts, PlanState

GOALS = 2
GOAL_FLOOR = 0.8  # least cosine of a goal step to the text it translates
GOAL_RELATIONS = ("HasPrerequisite", "HasSubevent")  # what doing the task takes; a last subevent undoes it


def goal_steps(state: PlanState, parts: Parts, floor: float) -> list[str]:
    """The admissible steps that achieve the task, best first: the nearest to the task's words and its verb phrase,
    at least ``GOAL_FLOOR`` similar, that say one of its words ("brush teeth" is no "eat toothbrush") and act on
    one object (or none: "sleep") with a verb that says something
    (not an approach, nor a verb the domain admits for nearly everything, unless the task itself says it: "wash
    hands"). ConceptNet's last subevents are no goal: "turn off light" ends "turn on light" there."""
    admissible, vocabulary = parts.admissible(), parts.objects()
    assert admissible is not None
    texts = list(dict.fromkeys(state.entities[:2]))
    similarity = parts.translator.embed(texts) @ admissible.vectors.T
    found: dict[str, float] = {}
    for text, row in zip(texts, similarity, strict=True):
        for i in row.argsort()[::-1]:
            if row[i] < max(floor, GOAL_FLOOR):
                break
            step = admissible.steps[i]
            said = set(step.replace("_", " ").split()) & set(text.split())  # it says a word of the task's
            if not said or (vocabulary.object_of_step(step) is None and " " in step):
                continue
            verb = vocabulary.verb_of_step(step)
            if f" {verb} " in f" {text} " or (verb not in APPROACH and not vocabulary.universal(verb)):
                found.setdefault(step, float(row[i]))
                break
    return sorted(found, key=lambda step: -found[step])[:GOALS]


def graph_goal_steps(state: PlanState, parts: Parts, floor: float, own: list[str]) -> list[str]:
    """The steps the graph says the task takes (``GOAL_RELATIONS`` from one of its seeds), as admissible steps at
    least ``floor`` similar, each on one of ``own``, the objects the task's own words name, with a verb that says
    something."""
    admissible, vocabulary = parts.admissible(), parts.objects()
    assert admissible is not None
    tails = list(dict.fromkeys(a.edge.tail for a in state.edges
                               if a.edge.relation in GOAL_RELATIONS and a.edge.head in state.seeds))
    if not own or not tails:
        return []
    found = []
    for match in admissible.match(tails):
        verb = vocabulary.verb_of_step(match.step)
        if (match.score >= floor and vocabulary.object_of_step(match.step) in set(own) and verb not in APPROACH
                and not vocabulary.universal(verb) and match.step not in state.goals):
            found.append(match.step)
    return list(dict.fromkeys(found))
