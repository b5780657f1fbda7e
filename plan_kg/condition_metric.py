"""``condition_met``: whether a plan satisfies the condition its task carries (``plan_kg.conditions``).

Each plan scores 1.0 when it satisfies every part of its condition, else 0.0; a task with no condition scores
None, which the evaluation leaves out of the mean, so the metric runs on the original setting too. The
condition is parsed from the task text alone; the reference is never read. docs/counterfactual.md gives the
calibration on the shipped data.

In a domain with rooms and admissible steps (RobotHow), steps compare as admissible steps: a step that is one
(lower case, underscores read as spaces, "livingroom" read as "living room") is itself, any other text (a
human program's "Grab water", a user's "use the kettle") its nearest admissible step by the translator's cosine,
as the planner translates.

- A place: the plan's first walk (or run, or go) to a room goes to that room. A plan that walks to no room, or
  to another room first, fails.
- A required step: its nearest admissible step is one of the plan's steps.
- A composite goal: for each part, one of the part's key steps is in the plan, with the part's own place (the
  first part's room is the plan's first room, a later part's one it walks to) and required step. A plan that
  does one part, or neither, fails. A part's key steps are what doing it takes, read from the part's words and
  the domain's knowledge, never from the reference argument: its name's nearest admissible steps (the name read
  as a step: "Pet cat" -> "find cat", "point at cat", "watch cat"), and, where the domain's pool of human
  programs holds that task (a title at cosine 0.8 or more: "wash the dishes" is its "Clean dishes" and "Do
  dishes"), the steps of those programs that few tasks use (those of at most 15% of the pool's tasks, walks to
  rooms left out): "wash plate", "rinse cup", "put plate on dishwasher", not "walk to kitchen" or "find chair".
  RobotHow's task names often do not say what their programs do ("Turking" is working at a computer), so the
  names alone recognise few human programs; the pool does. For the shipped tasks the pool holds the reference
  programs themselves (docs/counterfactual.md says what that does to the calibration).

In a domain of free text (WikiHow: no rooms, its steps not shipped), a required step is in the plan when a
step of the plan says it near verbatim (cosine 0.9 or more); a composite scores None (no way to tell a free
text part's key step from its name alone, and no data to calibrate one on).
"""

from __future__ import annotations

import re
from collections import Counter, defaultdict
from collections.abc import Sequence

import numpy as np

from plan_kg.conditions import SAME_STEP, Condition, parse, room_named
from plan_kg.datasets import Example
from plan_kg.protocols import Translator
from plan_kg.translate import AdmissibleSteps

SAME_TASK = 0.8  # a pool title at this cosine or more names the part's task ("wash the dishes": "Clean dishes")
NAME_KEYS = 3  # a part's name's nearest admissible steps that count as its key steps
SPECIFIC_SHARE = 0.15  # a pool step is specific to a task where at most this share of the pool's tasks use it
MATCH_BATCH = 64  # texts matched at once: each is a row of cosines with every admissible step
_WALK = re.compile(r"^(walk|run|go) to (.+)$")


def normal(step: str) -> str:
    return " ".join(step.lower().replace("_", " ").split())


class ConditionJudge:
    """Checks plans against their tasks' conditions in one domain's terms (see the module's docstring)."""

    def __init__(self, translator: Translator, rooms: Sequence[str] = (), admissible: AdmissibleSteps | None = None,
                 programs: Sequence[Example] = ()):
        self.translator, self.rooms, self.admissible = translator, tuple(rooms), admissible
        self.known = {self._canonical(normal(step)) for step in admissible.steps} if admissible else set()
        self._translated: dict[str, str] = {}
        self._keys: dict[str, frozenset[str]] = {}
        self._vectors: dict[str, np.ndarray] = {}
        # The pool by task: each program as its set of admissible steps, and in how many tasks each step occurs.
        by_task: dict[str, list[Example]] = defaultdict(list)
        for program in programs if admissible else ():
            by_task[" ".join(program.task.split())].append(program)
        self.titles = list(by_task)
        self.task_steps = [set().union(*(set(self.as_steps(p.steps)) for p in by_task[t])) for t in self.titles]
        self.spread = Counter(step for steps in self.task_steps for step in steps)
        self.title_vectors = self._embed(self.titles) if self.titles else None

    def score(self, plans: Sequence[Sequence[str]], tasks: Sequence[str]) -> list[float | None]:
        conditions = [parse(task, self.rooms) for task in tasks]
        # The model's time goes in its calls, not in their texts: one batch for all the plans.
        required = [g.required for c in conditions for g in c.goals if g.required]
        if self.admissible is not None:
            self.as_steps([s for plan, c in zip(plans, conditions, strict=True) if c for s in plan] + required)
            self._prepare_keys([g.base for c in conditions if c.parts for g in c.goals])
        else:
            self._embed(required + [s for plan, c in zip(plans, conditions, strict=True) if c.required for s in plan])
        return [self.met(condition, list(plan)) for condition, plan in zip(conditions, plans, strict=True)]

    def met(self, condition: Condition, plan: list[str]) -> float | None:
        """1.0 where ``plan`` satisfies ``condition``, 0.0 where not, None where there is nothing to satisfy."""
        if not condition or (condition.parts and self.admissible is None):
            return None
        steps = set(self.as_steps(plan)) if self.admissible is not None else set()
        rooms = self.rooms_walked(plan)
        for index, goal in enumerate(condition.goals):
            if goal.place and not (rooms[:1] == [goal.place] if index == 0 else goal.place in rooms):
                return 0.0
            if goal.required and not self.holds(goal.required, plan, steps):
                return 0.0
            if condition.parts and not self.key_steps(goal.base) & steps:
                return 0.0
        return 1.0

    def rooms_walked(self, plan: Sequence[str]) -> list[str]:
        """The rooms the plan walks to, in order."""
        found = []
        for step in plan:
            match = _WALK.match(normal(step))
            room = room_named(match.group(2), self.rooms) if match else None
            if room:
                found.append(room)
        return found

    def holds(self, required: str, plan: Sequence[str], steps: set[str]) -> bool:
        if self.admissible is not None:
            return self.as_steps([required])[0] in steps
        if not plan:
            return False
        vectors = self._embed([required, *plan])
        return float((vectors[1:] @ vectors[0]).max()) >= SAME_STEP

    def key_steps(self, part: str) -> frozenset[str]:
        """What doing ``part`` takes, as admissible steps (the module's docstring says which)."""
        self._prepare_keys([part])
        return self._keys[part]

    def _prepare_keys(self, parts: Sequence[str]) -> None:
        new = [part for part in dict.fromkeys(parts) if part not in self._keys]
        if not new or self.admissible is None:
            return
        vectors = self._embed(new)
        limit = max(1.0, SPECIFIC_SHARE * len(self.titles))  # a step of this task alone is specific to it
        for row, part in enumerate(new):
            # Ties in step order, as AdmissibleSteps.nearest breaks them.
            top = np.argsort(-(self.admissible.vectors @ vectors[row]), kind="stable")[:NAME_KEYS]
            keys = {self._canonical(normal(self.admissible.steps[i])) for i in top}
            if self.title_vectors is not None:
                for task in np.flatnonzero(self.title_vectors @ vectors[row] >= SAME_TASK):
                    keys |= {step for step in self.task_steps[task] if self.spread[step] <= limit}
            self._keys[part] = frozenset(step for step in keys if not self._room_walk(step))

    def _embed(self, texts: Sequence[str]) -> np.ndarray:
        """The translator's vectors of ``texts``, each text embedded once."""
        new = [text for text in dict.fromkeys(texts) if text not in self._vectors]
        if new:
            self._vectors.update(zip(new, self.translator.embed(new), strict=True))
        return np.array([self._vectors[text] for text in texts])

    def as_steps(self, texts: Sequence[str]) -> list[str]:
        """Each text as an admissible step (normalized): itself where it is one, else its nearest."""
        assert self.admissible is not None
        unknown = [t for t in dict.fromkeys(texts) if t not in self._translated]
        for text in [t for t in unknown if self._canonical(normal(t)) in self.known]:
            self._translated[text] = self._canonical(normal(text))
        missing = [t for t in unknown if t not in self._translated]
        for start in range(0, len(missing), MATCH_BATCH):
            batch = missing[start:start + MATCH_BATCH]
            for text, match in zip(batch, self.admissible.match(batch), strict=True):
                self._translated[text] = self._canonical(normal(match.step))
        return [self._translated[text] for text in texts]

    def _canonical(self, step: str) -> str:
        # A walk to a room names the room as the domain does: "walk to livingroom" is "walk to living room".
        match = _WALK.match(step)
        room = room_named(match.group(2), self.rooms) if match else None
        return f"{match.group(1)} to {room.replace('_', ' ')}" if match and room else step

    def _room_walk(self, step: str) -> bool:
        match = _WALK.match(step)
        return bool(match and room_named(match.group(2), self.rooms))
