"""Planning with the simulator: a step checker the step loop asks before it accepts a step.

``StepChecker(environment)`` is the loop's ``accept(step, steps)``: it runs the step in the evolving state
of the plan so far and accepts it only if it executes, so a step that fails its preconditions (or names an
object the environment lacks, or is no script line) is replaced by the loop's next candidate; "Done" ends
the plan only as the selector's first choice, never in place of a step that failed. ``records``
says, for each accepted step, what the simulator did and which candidates it refused before, and why.
"""

import time
from collections import Counter, defaultdict
from collections.abc import Mapping, Sequence

from plan_kg.execution.environment import Environment
from plan_kg.execution.run import Simulation
from plan_kg.execution.script import ConversionError, to_script

# The script actions that put down what the character holds: the first object leaves the hand.
RELEASES = ("PUTOBJBACK", "DROP", "PUTBACK", "PUTIN", "RELEASE")


def held_while(programs: Sequence) -> dict[str, list[str]]:
    """For each script action, what the human programs hold in hand while they do it, most often first (WIPE: the
    rag, then the towel): the thing to grab where the simulator refuses a step for empty hands. A program holds what
    it grabs until it puts that back, drops it or puts it somewhere."""
    counts: dict[str, Counter] = defaultdict(Counter)
    for program in programs:
        hand: list[str] = []
        for step in program.steps:
            try:
                converted = to_script(step)
            except ConversionError:
                continue
            objects = converted.objects
            if converted.action == "GRAB" and objects:
                hand.append(objects[0])
            elif converted.action in RELEASES and objects and objects[0] in hand:
                hand.remove(objects[0])
            else:
                counts[converted.action].update(name for name in hand if name not in objects)
    return {action: [name for name, _ in held.most_common()] for action, held in counts.items()}


class StepChecker:
    def __init__(self, environment: Environment, done: str = "Done", held: Mapping[str, list[str]] | None = None):
        """``held``: for each script action, the things to grab for it where the character's hands are empty
        (``held_while`` of the programs near the task)."""
        self.simulation = Simulation(environment)
        self.done = done.lower()
        self.held = held or {}
        self.records: list[dict] = []
        self._refused: list[dict] = []
        self.seconds = 0.0  # spent in the simulator

    def __call__(self, step: str, steps: list[str]) -> bool:
        started = time.perf_counter()
        try:
            return self._check(step)
        finally:
            self.seconds += time.perf_counter() - started

    def _check(self, step: str) -> bool:
        if step.lower() == self.done:  # the end of the plan is no action
            if self._refused:  # ending the plan is no way to carry out the step that failed: try the next
                self._refused.append({"step": step, "status": "skipped",
                                      "reason": "the plan does not end in place of a step that failed"})
                return False
            self.records.append({"step": step, "status": "done", "line": None, "reason": None,
                                 "refused": self._refused})
            return True
        result, after = self.simulation.try_step(step)
        if after is None:
            self._refused.append({"step": step, "status": result.status, "reason": result.reason})
            return False
        self.simulation.state = after
        self.records.append({"step": step, "status": result.status, "line": result.line, "reason": None,
                             "refused": self._refused})
        self._refused = []
        return True

    def repairs(self, step: str) -> list[str]:
        """The steps that the simulator's refusal of ``step`` asks for first, to try in turn: stand up where the
        character sits or lies, the approach to the step's objects where they were not near, opening them where one
        is closed or the closed thing that holds one, plugging in one unplugged, grabbing the one the step needs in
        hand (or, where the step needs anything in hand, the first thing of ``held`` for its action that the scene has:
        a rag to wipe with), turning to them where the character does not face them; none for a step refused
        otherwise."""
        reason = next((r["reason"] or "" for r in reversed(self._refused) if r["step"] == step), "")
        try:
            converted = to_script(step)
        except ConversionError:
            return []
        objects = converted.objects
        if "is sitting" in reason or "is lying" in reason:
            return ["stand up"]
        if "inside other closed thing" in reason:  # open what holds it: the cupboard, not the cutting board
            return [f"open {around}" for name in objects for around in self.simulation.closed_around(name)]
        if "is unplugged" in reason:  # "switch on toaster" with its plug out
            return [f"plug in {name}" for name in objects]
        if "does not hold anything" in reason:  # "wipe desk" with empty hands: what the programs wipe with
            return [f"grab {name}" for name in self.held.get(converted.action, [])
                    if self.simulation.environment.resolve(name) is not None][:1]
        if "is not holding" in reason:  # "put cup on table" with no cup in hand
            return [f"grab {name}" for name in objects
                    if f"<{self.simulation.environment.resolve(name)}>" in reason]
        if "closed" in reason:
            return [f"open {name}" for name in objects]
        if "does not face" in reason:
            return [f"turn to {name}" for name in objects]
        if "close to" in reason or "walked to or found" in reason:
            return [f"{verb} {name}" for name in objects for verb in ("find", "walk to")]
        return []

    def trace(self, plan_length: int) -> list[dict]:
        """One record per step of the final plan (the loop may drop a repeated tail it ran), then the candidates
        refused when the plan ended because every one failed."""
        records = self.records[:plan_length]
        if self._refused:
            records.append({"step": None, "status": "refused", "line": None, "reason": None,
                            "refused": self._refused})
        return records
