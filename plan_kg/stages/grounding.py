"""Stage ``grounding``: the knowledge as the domain's own steps, beyond the hints.

- **The task's objects** (``objects``): the objects the task names, then those the graph links it to (the
  tails of the seeds' UsedFor, AtLocation and CapableOf edges, and the heads of the UsedFor and CapableOf edges
  that point at a seed: ``CapableOf(iron, press clothe)``, ``UsedFor(sofa, watch tv)``), each mapped onto the
  domain's objects (``plan_kg.objects``) and ranked by meaning. Their steps ("find iron", "switch on iron")
  become candidates the selector scores in full every step. The task's tools (``state.tools``) are those of them
  that the graph says do the task and the domain's programs take in hand (``UsedFor(broom, sweep floor)``).
- **The goal steps** (``goal_steps``): the step that achieves the task: the task's own words and its verb phrase
  translated, when the translation is close, acts on one object and its verb says something (no mere approach,
  "walk to", "find"), or that moves one thing the task names to another ("put milk in fridge"); then, with
  ``graph_goals``, what the graph says the task takes (its HasPrerequisite and
  HasSubevent edges: "go to bed" takes "lie in bed"), translated, on an object the task's own words name. The
  length stop waits for one.
- **The room** (with ``domain_hints``): the domain room the task's objects stand in, by the domain's scenes;
  the retrieved programs' opening walk goes there, where they open with one.
- **The condition** (``plan_kg.conditions``), with or without the graph: the task's own place is its room, and its
  required step, translated, is a goal step, with the approach to its object among the candidates. A free-text
  domain that has no step near verbatim keeps the step as the user wrote it.
"""

from dataclasses import dataclass

from plan_kg import parsing
from plan_kg.conditions import SAME_STEP, Condition
from plan_kg.domains import room_index
from plan_kg.errors import PlanKGError
from plan_kg.goals import GOALS, goal_steps, graph_goal_steps
from plan_kg.objects import APPROACH, VERB_FLOOR
from plan_kg.options import Options, option
from plan_kg.state import Parts, PlanState

OBJECT_RELATIONS = ("UsedFor", "AtLocation", "CapableOf")  # whose tails name things the task uses
POINTING_AT = ("UsedFor", "CapableOf")  # whose heads, pointing at the task, are what does it
INCOMING = 20  # edges read into each seed
# Least cosine of a tool's name to the task, chosen on RobotHow 1-50, where the tools under it ("Watch movie": a
# dvd_player, 0.46; "Eat dinner": a steak, 0.46) lose S-BLEU in every setting; "Sweep the floor" takes the broom (0.57).
TOOL_FLOOR = 0.5
ROOM_MAJORITY = 2 / 3  # the share of the objects' votes a room needs to be the task's


@dataclass(frozen=True)
class Settings(Options):
    objects: int = option(3, "The task's objects whose steps are candidates every step (0: none).")
    goal_steps: bool = option(True, "Find the step that achieves the task; the length stop waits for it.",
                              experiment=True)
    graph_goals: bool = option(True, "Goal steps from the graph too: what its HasPrerequisite and HasSubevent edges "
                               "say the task takes, on an object the task names (\"go to bed\": \"lie on bed\").",
                               experiment=True)

    def check(self) -> None:
        if self.objects < 0:
            raise PlanKGError("objects must be 0 or more")


def run(state: PlanState, settings, parts: Parts) -> None:
    s: Settings = settings.grounding
    admissible, vocabulary = parts.admissible(), parts.objects()
    if admissible is None:
        return
    knowledge = settings.subgraph.knowledge and vocabulary.usable
    if knowledge:
        state.named = list(dict.fromkeys(own_objects(state.base, state.entities, parts)))
    if knowledge and s.objects:
        pointing = parts.store.incoming(state.seeds, relations=POINTING_AT, top_k=INCOMING) if state.seeds else []
        state.objects = task_objects(state, parts, pointing, s.objects, settings.adaption.cosine_threshold)
        state.tools = task_tools(state, parts, pointing)
        state.object_steps = list(dict.fromkeys(step for name in state.objects for step in vocabulary.steps_for(name)))
    if knowledge and s.goal_steps:
        state.goals = goal_steps(state, parts, settings.selection.threshold)
        if s.graph_goals:
            state.goals = [*state.goals, *graph_goal_steps(state, parts, settings.selection.threshold)][:GOALS]
    if settings.adaption.domain_hints and parts.domain.walked_rooms:
        state.room, state.room_votes = room_of_objects(state.objects, parts.domain.walked_rooms)
    condition = state.condition
    if condition is not None and condition.place:  # the task's own place wins over where its objects are
        state.room = condition.place
    if condition is not None and condition.required:  # a goal step, with the approach to its object
        match = admissible.match([condition.required])[0]
        # A free-text domain may not have the step at all (WikiHow's steps file lacks the last letter of 1,178 of
        # its 13,873 steps): its nearest step is then another one, and the plan keeps the user's own words.
        state.required = match.step if vocabulary.usable or match.score >= SAME_STEP else required_text(condition)
        state.goals = [state.required, *(goal for goal in state.goals if goal != state.required)]
        needed = vocabulary.object_of_step(state.required)
        approach = vocabulary.steps_for(needed)[: len(APPROACH)] if needed else []
        state.object_steps = list(dict.fromkeys([*approach, *state.object_steps]))


def required_text(condition: Condition) -> str:
    """The required step as the user wrote it, in the form of a free-text domain's steps (lower case, no final
    stop)."""
    assert condition.required
    return " ".join(condition.required.lower().split()).rstrip(".!")


def task_objects(state: PlanState, parts: Parts, pointing: list, most: int, floor: float) -> list[str]:
    """The domain objects of the task's own words first, then the graph's (``pointing``: the edges that point at
    its seeds), most relevant to the task first (those less than ``floor`` similar to it left out)."""
    vocabulary = parts.objects()
    if not vocabulary.usable:
        return []
    rooms = set(parts.domain.rooms)  # a room is where the task happens, not a thing it uses
    own = state.named
    linked = [e.tail for e in state.subgraph if e.hop == 1 and e.relation in OBJECT_RELATIONS]
    linked += [e.head for e in pointing]
    graph = [name for name in dict.fromkeys(vocabulary.objects_of(list(dict.fromkeys(linked))))
             if name and name not in own and name not in rooms]
    return list(dict.fromkeys(own + vocabulary.by_relevance(graph, state.base, floor)))[:most]


def task_tools(state: PlanState, parts: Parts, pointing: list) -> list[str]:
    """What the graph says does the task that the domain's programs take in hand: the heads of the UsedFor edges
    pointing at the task's own verb phrase (``UsedFor(broom, sweep floor)``), at least ``TOOL_FLOOR`` similar to
    the task, nearest first."""
    verb = state.base.lower().split()[0] if state.base.strip() else ""
    heads = [e.head for e in pointing if e.relation == "UsedFor" and " " in e.tail and e.tail.split()[0] == verb]
    vocabulary = parts.objects()
    held = set(vocabulary.verbs.get("grab", ()))
    tools = [name for name in dict.fromkeys(vocabulary.objects_of(list(dict.fromkeys(heads)))) if name in held]
    return vocabulary.by_relevance(tools, state.base, TOOL_FLOOR)


def own_objects(task: str, entities: list[str], parts: Parts) -> list[str]:
    """The domain objects the task's own words name (its nouns, its verbs that name a thing: "vacuum"), no room."""
    vocabulary, rooms = parts.objects(), set(parts.domain.rooms)
    tagged = dict(parsing.tag(task.lower().split()))
    nouns = [text for text in entities[1:] if not tagged.get(text, "NN").startswith("VB")]
    verbs = [word for word, tag in tagged.items() if tag.startswith("VB")]
    return [name for name in vocabulary.objects_of(nouns) + vocabulary.objects_of(verbs, VERB_FLOOR)
            if name and name not in rooms]


def room_of_objects(objects: list[str], rooms: tuple[str, ...]) -> tuple[str | None, dict[str, float]]:
    """The domain room the task's objects stand in, by the scenes (``plan_kg.domains.room_index``): each object's
    share of its instances in each room, summed; a room is the task's only with ``ROOM_MAJORITY`` of the votes."""
    where = room_index()["objects"]
    votes: dict[str, float] = {}
    for name in objects:
        counts = {room: count for room, count in where.get(name, {}).items() if room in rooms}
        for room, count in counts.items():
            votes[room] = votes.get(room, 0.0) + count / sum(counts.values())
    best = max(votes, key=lambda room: votes[room], default=None)
    if best is None or votes[best] < ROOM_MAJORITY * sum(votes.values()):
        return None, votes
    return best, votes
