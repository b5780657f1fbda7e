"""Stage ``exemplar_retrieval``: the programs of the ``retrieve`` tasks of the domain's pool most similar to the
task are the prompt's exemplars, most similar last (``plan_kg.retrieval``); with ``retrieve = 0``, the domain's
hand-written exemplar. The query is the task's name and, with ``graph_query`` in a domain whose steps name
objects, the graph's words for it (its objects, its best edges' tails: "iron shirt; press clothe"), so that the
graph chooses which programs the plan learns from; what evaluation keeps out stays decided by the name. The
consensus's voters (the programs nearest by their text, those in the prompt left out) are retrieved here too.
Evaluation passes both, from the pool without the task under test.

Where the task's objects stand in one room, the programs' opening walk goes to that room; where the task names a
place, every program opens with the walk there.
"""

from dataclasses import dataclass, replace

from plan_kg.datasets import Example
from plan_kg.errors import PlanKGError
from plan_kg.knowledge import room_named
from plan_kg.options import Options, option
from plan_kg.retrieval import PICKS, RETRIEVE_BY, check_retrieve_by
from plan_kg.selectors import display, programs_prompt
from plan_kg.state import Parts, PlanState

ABOUT_EDGES = 5  # kept edges whose tails join the retrieval query


@dataclass(frozen=True)
class Settings(Options):
    retrieve: int = option(3, "Programs retrieved from the domain's pool as exemplars (0: its hand-written one).")
    retrieve_by: str = option("task", f"What the task is compared with: {' or '.join(RETRIEVE_BY)} (the pool's "
                              "task names, or their programs' text).", experiment=True)
    representative: str = option("first", f"Which of a pool task's programs it offers: {' or '.join(PICKS)} (the "
                                 "one that agrees most with the task's others).", experiment=True)
    graph_query: float = option(1.5, "Weight of the graph's words for the task (its objects, its best edges' "
                                "tails) beside its name in the retrieval query (0: the name alone).", experiment=True)

    def check(self) -> None:
        if self.retrieve < 0:
            raise PlanKGError("retrieve must be 0 or more")
        check_retrieve_by(self.retrieve_by)
        if self.representative not in PICKS:
            raise PlanKGError(f"unknown representative {self.representative!r}; choose from: {', '.join(PICKS)}")


def nearest(parts: Parts, task: str, k: int, by: str, pick: str = "first", about: str = "",
            weight: float = 0.0) -> list[Example]:
    """The programs of the ``k`` tasks of the domain's pool most similar to ``task`` (and ``about``, with
    ``weight``), most similar last."""
    if not k or not parts.domain.programs:
        return []
    return parts.pool().nearest(Example("task", task, []), k, exclude_own=False, by=by, pick=pick, about=about,
                                weight=weight)[::-1]


def graph_words(state: PlanState) -> str:
    """What the graph says the task is about, for the retrieval query: its objects and its best edges' tails."""
    objects = " ".join(name.replace("_", " ") for name in state.objects)
    return "; ".join([objects] * bool(objects) + [adapted.edge.tail for adapted in state.edges[:ABOUT_EDGES]])


def with_opening(program: Example, room: str, rooms: tuple[str, ...]) -> Example:
    """``program`` opening with the walk to ``room`` a place condition asks for: its own opening walk to a room
    replaced, or the walk put first."""
    program = opening_in(program, room, rooms)
    if opens_in_a_room(program, rooms):
        return program
    return replace(program, steps=[display(f"walk to {room}"), *program.steps])


def opens_in_a_room(program: Example, rooms: tuple[str, ...]) -> bool:
    first = program.steps[0].lower() if program.steps else ""
    return first.startswith("walk to ") and room_named(first[len("walk to "):], rooms) is not None


def opening_in(program: Example, room: str, rooms: tuple[str, ...]) -> Example:
    """``program`` opening with a walk to ``room`` where it opens with a walk to another room: the graph says
    where the task happens, the retrieved program how it goes."""
    first = program.steps[0] if program.steps else ""
    if opens_in_a_room(program, rooms) and room_named(first[len("walk to "):], rooms) != room:
        return replace(program, steps=[display(f"walk to {room}"), *program.steps[1:]])
    return program


def run(state: PlanState, settings, parts: Parts) -> None:
    s: Settings = settings.exemplar_retrieval
    task = state.base  # a task's condition is not what its neighbours are about
    retrieve = state.retriever or (lambda *query: nearest(parts, *query))
    if state.programs is None:
        # Only where the domain's steps name objects: WikiHow's sentences share a word with the edges' tails
        # ("create art") more than a task (its first 100 tasks: ROUGE-1 0.198 with them, 0.205 without).
        state.about = graph_words(state) if s.graph_query and parts.objects().usable else ""
        state.programs = (retrieve(task, s.retrieve, s.retrieve_by, s.representative, state.about, s.graph_query)
                          if s.retrieve else [])
    if state.voters is None:
        voting = settings.consensus.voting
        state.voters = retrieve(task, voting, "program", s.representative, "", 0.0) if voting else []
    in_prompt = {program.task for program in state.programs}
    state.voters = [voter for voter in state.voters if voter.task not in in_prompt]
    room, rooms = state.room, parts.domain.rooms
    if room:
        named = bool(state.condition and state.condition.place)
        state.programs = [with_opening(p, room, rooms) if named else opening_in(p, room, rooms) for p in state.programs]
        state.voters = [with_opening(p, room, rooms) if named else opening_in(p, room, rooms) for p in state.voters]
    if state.exemplar is None:
        state.exemplar = programs_prompt(state.programs) if state.programs else parts.domain.exemplar
