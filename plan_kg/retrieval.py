"""The exemplar pool: human programs by task, and the programs of the tasks most similar to a new one.

A domain supplies its pool (RobotHow's ships with the package; WikiHow's is the ``tasks.json`` beside its
steps file); evaluation builds one from the dataset and never offers the task under test.
"""

import gzip
import json
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Generic, TypeVar

from plan_kg.datasets import Example, format_program, parse_program
from plan_kg.errors import PlanKGError
from plan_kg.translate import cached_embeddings

E = TypeVar("E", bound=Example)  # chain-of-thought exemplars are pooled too
RETRIEVE_BY = ("task", "program")


def check_retrieve_by(by: str) -> None:
    if by not in RETRIEVE_BY:
        raise PlanKGError(f"unknown retrieve_by {by!r}; choose from: {', '.join(RETRIEVE_BY)}")


class Pool(Generic[E]):
    """Human programs by task, with task embeddings for retrieval."""

    def __init__(self, programs: Sequence[E], translator):
        self.programs: dict[str, list[E]] = defaultdict(list)
        for program in programs:
            self.programs[program.task].append(program)
        self.tasks = list(self.programs)
        self.translator = translator
        self.vectors: dict[str, Any] = {}  # by what is embedded: "task" (the name) or "program" (its text)

    def nearest(self, example: Example, k: int = 1, exclude_own: bool = True, by: str = "task") -> list[E]:
        """The first program of each of the ``k`` tasks most similar to ``example.task``: never its own (nor
        those it was made from) unless ``exclude_own`` is off, as for a user's task. ``by`` "task" compares
        the task with the pool's task names, "program" with each task's program text (name and steps)."""
        if not self.tasks or k < 1:
            return []
        excluded = {task.lower() for task in example.source_tasks} if exclude_own else set()
        scores = self.embedded(by) @ self.translator.embed([example.task])[0]
        ranked = [i for i in scores.argsort()[::-1] if self.tasks[i].lower() not in excluded]
        return [self.programs[self.tasks[i]][0] for i in ranked[:k]]

    def texts(self, by: str) -> list[str]:
        """What retrieval ``by`` compares the task with: the task names, or each task's (first) program."""
        check_retrieve_by(by)
        if by == "task":
            return self.tasks
        return [format_program(task, list(self.programs[task][0].steps)) for task in self.tasks]

    def embedded(self, by: str):
        if by not in self.vectors:
            self.vectors[by] = cached_embeddings(self.texts(by), self.translator)  # a program's text takes a while
        return self.vectors[by]

    def second_human(self, example: Example) -> list[str] | None:
        """A human program of the same task that differs from the reference, if the pool has one."""
        if example.sources:  # a counterfactual variant has one reference only
            return None
        for program in self.programs.get(example.task, []):
            if program.steps != example.steps:
                return program.steps
        return None


def read_programs(path: str | Path) -> tuple[Example, ...]:
    """A JSON list of programs in the release format ("Task: X\\nStep 1: ..."), gzipped or not."""
    path = Path(path)
    try:
        raw = path.read_bytes()
        rows = json.loads(gzip.decompress(raw) if raw[:2] == b"\x1f\x8b" else raw)
    except FileNotFoundError:
        raise PlanKGError(f"programs file not found: {path}") from None
    except (OSError, EOFError, json.JSONDecodeError, UnicodeDecodeError) as error:
        raise PlanKGError(f"cannot read programs file {path}: {error}") from None
    if not isinstance(rows, list) or not all(isinstance(row, str) for row in rows):
        raise PlanKGError(f"programs file {path} must hold a JSON list of program texts")
    programs = []
    for index, row in enumerate(rows):
        task, steps = parse_program(row)
        if task and steps:
            programs.append(Example(f"program-{index}", task, steps))
    return tuple(programs)
