"""Stage ``exemplar_retrieval``: the programs of the ``retrieve`` tasks of the domain's pool most similar to the
task are the prompt's exemplars, most similar last (``plan_kg.retrieval``); with ``retrieve = 0``, the domain's
hand-written exemplar. The consensus's voters (the programs nearest by their text, those in the prompt left out)
are retrieved here too. Evaluation passes both, from the pool without the task under test.

Where the graph places the task in a room, the programs' opening walk goes to that room.
"""

from dataclasses import dataclass, replace

from plan_kg.datasets import Example
from plan_kg.errors import PlanKGError
from plan_kg.knowledge import room_named
from plan_kg.options import Options, option
from plan_kg.retrieval import RETRIEVE_BY, check_retrieve_by
from plan_kg.selectors import display, programs_prompt
from plan_kg.state import Parts, PlanState


@dataclass(frozen=True)
class Settings(Options):
    retrieve: int = option(3, "Programs retrieved from the domain's pool as exemplars (0: its hand-written one).")
    retrieve_by: str = option("task", f"What the task is compared with: {' or '.join(RETRIEVE_BY)} (the pool's "
                              "task names, or their programs' text).", experiment=True)

    def check(self) -> None:
        if self.retrieve < 0:
            raise PlanKGError("retrieve must be 0 or more")
        check_retrieve_by(self.retrieve_by)


def nearest(parts: Parts, task: str, k: int, by: str) -> list[Example]:
    """The programs of the ``k`` pool tasks most similar to ``task``, most similar last."""
    if not k or not parts.domain.programs:
        return []
    return parts.pool().nearest(Example("task", task, []), k, exclude_own=False, by=by)[::-1]


def opening_in(program: Example, room: str, rooms: tuple[str, ...]) -> Example:
    """``program`` opening with a walk to ``room`` where it opens with a walk to another room: the graph says
    where the task happens, the retrieved program how it goes."""
    first = program.steps[0] if program.steps else ""
    if first.lower().startswith("walk to ") and room_named(first[len("walk to "):], rooms) not in (None, room):
        return replace(program, steps=[display(f"walk to {room}"), *program.steps[1:]])
    return program


def run(state: PlanState, settings, parts: Parts) -> None:
    s: Settings = settings.exemplar_retrieval
    if state.programs is None:
        state.programs = nearest(parts, state.task, s.retrieve, s.retrieve_by)
    if state.voters is None:
        state.voters = nearest(parts, state.task, settings.consensus.voting, "program")
    in_prompt = {program.task for program in state.programs}
    state.voters = [voter for voter in state.voters if voter.task not in in_prompt]
    if state.room:
        rooms = parts.domain.rooms
        state.programs = [opening_in(program, state.room, rooms) for program in state.programs]
        state.voters = [opening_in(voter, state.room, rooms) for voter in state.voters]
    if state.exemplar is None:
        state.exemplar = programs_prompt(state.programs) if state.programs else parts.domain.exemplar
