"""Admissible-step domains: the set every plan step is translated into, an exemplar pool, a one-shot exemplar.

The pool holds human programs the planner retrieves from (RobotHow's ships with the package, see
``plan_kg/data/ATTRIBUTION.md``; WikiHow's is the ``tasks.json`` beside its steps file). The one-shot
exemplars are written by hand for plan-kg (not taken from any evaluation task), in the prompt format of
``plan_kg.steps``: a task, its knowledge hints, its numbered steps; the paper preset uses them.
"""

import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from importlib.resources import files
from pathlib import Path

from plan_kg import config
from plan_kg.datasets import Example
from plan_kg.errors import PlanKGError
from plan_kg.retrieval import read_programs

ROBOTHOW_EXEMPLAR = """Task: Brush teeth
Hints: walk to bathroom; find toothbrush; find toothpaste
Step 1: walk to bathroom
Step 2: find toothbrush
Step 3: grab toothbrush
Step 4: find toothpaste
Step 5: put toothpaste on toothbrush
Step 6: scrub teeth
Step 7: rinse toothbrush
Step 8: put back toothbrush
Step 9: Done"""

WIKIHOW_EXEMPLAR = """Task: How to Make Iced Tea
Hints: boil water; steep tea bags; add ice
Step 1: boil four cups of water in a kettle
Step 2: steep the tea bags in the hot water for five minutes
Step 3: remove the tea bags and stir in sugar while the tea is hot
Step 4: let the tea cool, then pour it over a glass full of ice
Step 5: Done"""


@lru_cache(maxsize=1)
def room_index() -> dict:
    """The rooms of the shipped VirtualHome scenes and where each object class stands in them
    (``plan_kg/data/rooms.json``, built by scripts/build_room_index.py)."""
    return json.loads((files("plan_kg") / "data" / "rooms.json").read_text(encoding="utf-8"))


def nameable_rooms(steps: Sequence[str], scene_rooms: list[str]) -> tuple[str, ...]:
    """The scenes' rooms as the domain's steps name them (the scenes' "livingroom" is the steps' living_room; where
    the steps spell a room both ways, the spelling of words wins)."""
    keys = {room.replace("_", "") for room in scene_rooms}
    named: dict[str, str] = {}
    for step in steps:
        target = step[len("walk to "):] if step.startswith("walk to ") else ""
        key = target.replace("_", "")
        if key in keys and len(target) > len(named.get(key, "")):
            named[key] = target
    return tuple(sorted(named.values()))


def walked_rooms(programs: Sequence[Example], rooms: tuple[str, ...]) -> tuple[str, ...]:
    """The ``rooms`` the domain's programs walk to (RobotHow's walk to the home office and the dining room, never
    to the kitchen or the living room that its scenes and steps also name)."""
    targets = {"_".join(step.lower().split()[2:]) for program in programs for step in program.steps
               if step.lower().startswith("walk to ")}
    return tuple(room for room in rooms if room in targets)


@dataclass(frozen=True)
class Domain:
    name: str
    steps: tuple[str, ...] | None  # None: an open domain, steps are kept as generated
    exemplar: str = ROBOTHOW_EXEMPLAR
    done: str = "Done"  # the step that ends a plan
    # Human programs to retrieve exemplars from; left out of the hash, which keys the embedded step set.
    programs: tuple[Example, ...] = field(default=(), compare=False, repr=False)
    rooms: tuple[str, ...] = ()  # the rooms its steps can walk to (as they name them)
    walked_rooms: tuple[str, ...] = ()  # those its programs open with a walk to
    # Its programs name each step once (a WikiHow article: 2 of the 1,004 repeat one; RobotHow's programs walk
    # to a room or find a thing again), so a plan that comes back to a step has run out of its own.
    distinct_steps: bool = False


def read_steps(path: str | Path) -> list[str]:
    """A JSON list of strings, or a text file with one step per line."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise PlanKGError(f"steps file not found: {path}") from None
    except UnicodeDecodeError:
        raise PlanKGError(f"steps file is not UTF-8 text: {path}") from None
    except OSError as error:
        raise PlanKGError(f"cannot read steps file {path}: {error.strerror}") from None
    if path.suffix.lower() == ".json":
        try:
            data = json.loads(text)
        except json.JSONDecodeError as error:
            raise PlanKGError(f"steps file {path} is not valid JSON: {error.msg} (line {error.lineno})") from None
        if not isinstance(data, list) or not all(isinstance(step, str) for step in data):
            raise PlanKGError(f"steps file {path} must hold a JSON list of strings")
        steps = data
    else:
        steps = text.splitlines()
    steps = [" ".join(step.split()) for step in steps if step.strip()]
    if not steps:
        raise PlanKGError(f"steps file {path} holds no steps")
    return steps


# A domain factory is ``factory(steps_file=None, steps=None)``: ``steps`` (a dataset's own) replace the file's.


def robothow(steps_file=None, steps=None) -> Domain:
    # The package's data files are real files (package-data; no zip install), so a Path reads them.
    source = steps_file or Path(str(files("plan_kg") / "data" / "robothow-actions.json"))
    programs = read_programs(Path(str(files("plan_kg") / "data" / "robothow-programs.json.gz")))
    steps = tuple(steps or read_steps(source))
    rooms = nameable_rooms(steps, room_index()["rooms"])
    return Domain("robothow", steps, programs=programs, rooms=rooms, walked_rooms=walked_rooms(programs, rooms))


def wikihow(steps_file=None, steps=None) -> Domain:
    if steps:  # a dataset's own steps; its pool comes with the dataset too
        return Domain("wikihow", tuple(steps), WIKIHOW_EXEMPLAR, distinct_steps=True)
    steps_file = config.setting("domains", "wikihow_steps", steps_file)
    if steps_file is None:
        raise PlanKGError(
            "the wikihow domain needs its steps file: --steps-file PATH (such as wikihow/steps.json of the "
            "PLAN release) or wikihow_steps under [domains] in config.toml"
        )
    # The release keeps its programs beside the steps: tasks.json (and programs.json where there is one).
    folder = Path(steps_file).parent
    pool = next((folder / name for name in ("programs.json", "tasks.json") if (folder / name).exists()), None)
    programs = read_programs(pool) if pool else ()
    return Domain("wikihow", tuple(read_steps(steps_file)), WIKIHOW_EXEMPLAR, programs=programs, distinct_steps=True)


def open_domain(steps_file=None, steps=None) -> Domain:
    return Domain("open", None)


def from_file(path: str | Path) -> Domain:
    """A domain of the steps in a JSON / text file (``read_steps``), named after the file."""
    return Domain(Path(path).stem, tuple(read_steps(path)))
