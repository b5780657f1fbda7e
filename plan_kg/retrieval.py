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

from plan_kg.consensus import agreement, most_agreed, overlap_f1
from plan_kg.datasets import Example, format_program, parse_program
from plan_kg.errors import PlanKGError
from plan_kg.translate import cached_embeddings

E = TypeVar("E", bound=Example)  # chain-of-thought exemplars are pooled too
RETRIEVE_BY = ("task", "program")
PICKS = ("first", "medoid")  # which of a task's programs the pool offers


def check_retrieve_by(by: str) -> None:
    if by not in RETRIEVE_BY:
        raise PlanKGError(f"unknown retrieve_by {by!r}; choose from: {', '.join(RETRIEVE_BY)}")


def same_task(name: str) -> str:
    """A task name as evaluation compares them: names that differ only in case or spacing are one task."""
    return " ".join(name.lower().split())


class Pool(Generic[E]):
    """Human programs by task, with task embeddings for retrieval.

    ``unseen`` (evaluation's ``--unseen COS``) keeps out of every answer for a task each pool task whose name is
    at least COS similar to it, and each program nearly equal to its reference: what a user outside the pool
    gets. A task's program is its first, or with ``pick="medoid"`` the one that agrees most with its others."""

    def __init__(self, programs: Sequence[E], translator, unseen: float | None = None):
        self.programs: dict[str, list[E]] = defaultdict(list)
        for program in programs:
            self.programs[program.task].append(program)
        self.tasks = list(self.programs)
        self.translator = translator
        self.unseen = unseen
        self.vectors: dict[str, Any] = {}  # by what is embedded: "task" (the name) or "program" (its text)
        self._medoids: dict[str, E] = {}

    def nearest(self, example: Example, k: int = 1, exclude_own: bool = True, by: str = "task",
                pick: str = "first", about: str = "", weight: float = 0.0) -> list[E]:
        """The program of each of the ``k`` tasks most similar to ``example.task``: never its own (nor those it
        was made from) unless ``exclude_own`` is off, as for a user's task. ``by`` "task" compares the task with
        the pool's task names, "program" with each task's program text (name and steps). ``about`` (the graph's
        words for the task) joins the query with ``weight`` beside the task's name; what is kept out stays
        decided by the name alone."""
        if not self.tasks or k < 1:
            return []
        excluded = {same_task(task) for task in example.source_tasks} if exclude_own else set()
        name = self.translator.embed([example.task])[0]
        if exclude_own and self.unseen is not None:
            close = self.embedded("task") @ name >= self.unseen
            excluded |= {same_task(task) for task, near in zip(self.tasks, close, strict=True) if near}
        # The sum need not be normalised: only the order of the scores is read.
        query = name + weight * self.translator.embed([about])[0] if about and weight else name
        scores = self.embedded(by) @ query
        found: list[E] = []
        for i in scores.argsort()[::-1]:
            task = self.tasks[i]
            if same_task(task) in excluded:
                continue
            programs = self.programs[task]
            if exclude_own and self.unseen is not None:
                programs = [p for p in programs if not near_copy(p.steps, example.steps)]
            if programs:
                found.append(self.medoid(task, programs) if pick == "medoid" else programs[0])
            if len(found) == k:
                break
        return found

    def medoid(self, task: str, programs: list[E]) -> E:
        """The program of ``task`` with the highest mean ROUGE-1 F1 against its others (the first wins a tie)."""
        if len(programs) < 3:
            return programs[0]
        key = task if programs == self.programs[task] else None
        if key is not None and key in self._medoids:
            return self._medoids[key]
        chosen = programs[most_agreed(agreement([list(p.steps) for p in programs]))]
        if key is not None:
            self._medoids[key] = chosen
        return chosen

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


NEAR_COPY = 0.9  # ROUGE-1 F1 of a program's words with the reference at which it counts as a copy of it


def near_copy(steps: Sequence[str], reference: Sequence[str]) -> bool:
    """Whether a program's steps nearly equal the reference ("Sit" and "Sit in chair" have the same one)."""
    return bool(reference) and overlap_f1(list(steps), list(reference)) >= NEAR_COPY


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
