"""The goal steps of a task: the admissible steps that achieve it (found in ``plan_kg.stages.grounding``), which the
length stop waits for; and how the consensus puts a goal or required step into a plan that lacks it."""

import numpy as np

from plan_kg.objects import APPROACH, own_names
from plan_kg.state import Parts, PlanState

GOALS = 2
GOAL_FLOOR = 0.8  # least cosine of a goal step to the text it translates
# Verbs that only face, reach or watch a thing: no goal even on what the task names ("go to bed" is no "turn to bed").
ATTENTION = ("turn to", "look at", "point at", "watch", "touch", "run to")
GOAL_RELATIONS = ("HasPrerequisite", "HasSubevent")  # what doing the task takes; a last subevent undoes it


def goal_steps(state: PlanState, parts: Parts, floor: float) -> list[str]:
    """The admissible steps that achieve the task, best first: the nearest to the task's words and its verb phrase,
    at least ``GOAL_FLOOR`` similar, that say one of its words ("brush teeth" is no "eat toothbrush") and act on
    one object (or none: "sleep") with a verb that says something (``says_something``), on an object the task says
    by name where one is that close. Where no verb says something, a verb the domain admits for nearly everything
    will do (but no ``ATTENTION``), on an object the task names ("brush teeth": "wash teeth"). ConceptNet's last
    subevents are no goal: "turn off light" ends "turn on light" there."""
    admissible, vocabulary = parts.admissible(), parts.objects()
    assert admissible is not None
    texts = list(dict.fromkeys(state.entities[:2]))
    similarity = parts.translator.embed(texts) @ admissible.vectors.T
    said_names = {name for text in state.entities for name in own_names(text)}

    def moves_named(step: str) -> bool:  # "put milk in fridge" for "put the milk in the fridge": both said
        moved = vocabulary.objects_of_move(step)
        return moved is not None and set(moved) <= said_names

    found: dict[str, float] = {}
    for text, row in zip(texts, similarity, strict=True):
        near = sorted(np.flatnonzero(row >= max(floor, GOAL_FLOOR)), key=lambda i: -row[i])
        score = {admissible.steps[i]: float(row[i]) for i in near}
        close = [step for step in score if set(step.replace("_", " ").split()) & set(text.split())
                 and (vocabulary.object_of_step(step) is not None or " " not in step or moves_named(step))
                 and says_its_particle(vocabulary.verb_of_step(step), text, vocabulary)]
        achieving = [step for step in close if says_something(step, text, vocabulary)]
        if not achieving and " " in text:  # a text that says what to do ("bed" alone says nothing)
            achieving = [step for step in close if vocabulary.object_of_step(step) in said_names
                         and vocabulary.verb_of_step(step) not in (*APPROACH, *ATTENTION)]
        # The object the task says by name first: "turn off lights" is "switch off light", though the embedding
        # puts "switch off lighting" nearer.
        own = [step for step in achieving if vocabulary.object_of_step(step) in said_names or moves_named(step)]
        if achieving:
            best = (own or achieving)[0]
            found.setdefault(best, score[best])
    return sorted(found, key=lambda step: -found[step])[:GOALS]


def says_something(step: str, text: str, vocabulary) -> bool:
    """Whether the step's verb says something of the task: the task says it, or it is no approach and no verb the
    domain admits for nearly everything."""
    verb = vocabulary.verb_of_step(step)
    return f" {verb} " in f" {text} " or (verb not in APPROACH and not vocabulary.universal(verb))


def says_its_particle(verb: str, text: str, vocabulary) -> bool:
    """Whether a task that says a verb the domain has with several particles ("put back", "put on") says this
    one's too: "put shoes in shoe rack" is no "put on shoes", "put the milk in the fridge" no "put back milk". A
    verb with no rival ("sit on": "sit in chair") needs none, nor one the task does not say ("light a candle":
    "switch on candle")."""
    head, _, particle = verb.partition(" ")
    words = text.split()
    rivals = [other for other in vocabulary.verbs if other != verb and other.split(" ", 1)[0] == head]
    return not particle or not rivals or head not in words or particle in words


def graph_goal_steps(state: PlanState, parts: Parts, floor: float) -> list[str]:
    """The steps the graph says the task takes (``GOAL_RELATIONS`` from one of its seeds), as admissible steps at
    least ``floor`` similar, each on an object the task's own words name (``state.named``), with a verb that says
    something."""
    admissible, vocabulary = parts.admissible(), parts.objects()
    assert admissible is not None
    tails = list(dict.fromkeys(a.edge.tail for a in state.edges
                               if a.edge.relation in GOAL_RELATIONS and a.edge.head in state.seeds))
    if not state.named or not tails:
        return []
    found = []
    for match in admissible.match(tails):
        verb = vocabulary.verb_of_step(match.step)
        if (match.score >= floor and vocabulary.object_of_step(match.step) in state.named and verb not in APPROACH
                and not vocabulary.universal(verb) and match.step not in state.goals):
            found.append(match.step)
    return list(dict.fromkeys(found))


def approached(steps: list[str], required: str, parts: Parts, most: int) -> list[str]:
    """``steps`` with the approach to the required step's object ("find wall_clock") just before it, where no
    earlier step acts on that object: "turn to wall_clock" as the first step has nothing to turn to. A step that
    moves one thing to another ("put milk in fridge") has the thing found and grabbed, and the other found, where
    no earlier step acts on them. Within ``most`` steps, the plan's last step giving way."""
    vocabulary = parts.objects()
    if required not in steps or vocabulary.verb_of_step(required) in APPROACH:
        return steps
    moved = vocabulary.objects_of_move(required)
    needs = [(moved[0], True), (moved[1], False)] if moved else [(vocabulary.object_of_step(required), False)]
    at = steps.index(required)
    approach = []
    for name, held in needs:
        if not name or any(vocabulary.object_of_step(step) == name for step in steps[:at]):
            continue
        # "find X" where the domain has it: its programs' way
        approach += [step for step in vocabulary.steps_for(name) if vocabulary.verb_of_step(step) in APPROACH][-1:]
        approach += [f"grab {name}"] if held and name in vocabulary.verbs.get("grab", ()) else []
    if not approach:
        return steps
    placed = [*steps[:at], *approach, *steps[at:]]
    if len(placed) <= most:
        return placed
    return placed[:most] if at + len(approach) < most else steps


def with_required(steps: list[str], required: str, parts: Parts, most: int) -> list[str]:
    """``steps`` with the required step after the last step on its object, or at the end after finding it; within
    ``most`` steps, the plan's last steps giving way."""
    vocabulary = parts.objects()
    needed = vocabulary.object_of_step(required)
    find = f"find {needed}"
    for keep in range(len(steps), -1, -1):
        kept = steps[:keep]
        on_it = [i for i, step in enumerate(kept) if needed and vocabulary.object_of_step(step) == needed]
        if on_it:
            placed = [*kept[: on_it[-1] + 1], required, *kept[on_it[-1] + 1 :]]
        else:
            placed = [*kept, *([find] if needed and find in vocabulary.steps_for(needed) else []), required]
        if len(placed) <= most:
            return placed
    return [required]
