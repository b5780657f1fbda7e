"""Run a plan in VirtualHome's evolving-graph simulator, step by step, in a prepared environment.

Each step is converted to a script line (``script``), its objects grounded in the environment (``resolve``),
and executed on the evolving state. A step reports ``executed``, or why not: ``conversion`` (no script
line reads it), ``grounding`` (the environment has no such object) or ``precondition`` (the simulator's
reason, "character is not close to <tv>"). The run stops at the first failure; later steps are ``not run``.
"""

import re
from dataclasses import asdict, dataclass, field

from plan_kg.execution.environment import Environment
from plan_kg.execution.script import ConversionError, ScriptStep, to_script

EXECUTED, CONVERSION, GROUNDING, PRECONDITION = "executed", "conversion", "grounding", "precondition"
NOT_RUN = "not run"
_WHEN = re.compile(r' when executing ".*?"')
_NODE = re.compile(r"<([^>]+)> \(\d+\)")


@dataclass
class StepResult:
    step: str
    status: str
    line: str | None = None  # the script line, with the graph ids the simulator bound
    reason: str | None = None

    @property
    def ok(self) -> bool:
        return self.status == EXECUTED


@dataclass
class Execution:
    steps: list[StepResult] = field(default_factory=list)

    @property
    def executable(self) -> bool:
        """Every step ran (an empty plan does nothing, so it is not executable)."""
        return bool(self.steps) and all(s.ok for s in self.steps)

    @property
    def executed_share(self) -> float:
        return sum(s.ok for s in self.steps) / len(self.steps) if self.steps else 0.0

    @property
    def failure(self) -> StepResult | None:
        return next((s for s in self.steps if not s.ok and s.status != NOT_RUN), None)

    def to_dict(self) -> dict:
        failure = self.failure
        return {"executable": self.executable, "executed_steps": self.executed_share,
                "failure": failure.status if failure else None, "steps": [asdict(s) for s in self.steps]}


def _reason(messages: list[str]) -> str:
    """The simulator's message in words: '<character> (65) is not close to <tv> (12) when ...' ->
    'character is not close to <tv>'."""
    text = _WHEN.sub("", messages[-1]) if messages else "the simulator found no way to run it"
    text = _NODE.sub(lambda m: "character" if m.group(1) == "character" else f"<{m.group(1)}>", text)
    text = " ".join(text.split())
    if text.endswith(" cannot be found"):  # the script object was never bound: no walk or find to it yet
        text = text.removesuffix(" cannot be found") + " was not walked to or found first"
    return text


class Simulation:
    """The evolving state of one run: ``try_step`` checks a step without keeping it, ``step`` keeps it.

    ``in_place=True`` lets the simulator change the state in place instead of copying it each step (a fifth
    faster); a failed step may then leave it half changed (a find that walks, then fails), so only a run that
    stops at the first failure may use it."""

    def __init__(self, environment: Environment, in_place: bool = False):
        from virtualhome_eval.simulation.evolving_graph.environment import EnvironmentState

        self.environment = environment
        self.in_place = in_place
        self.state = EnvironmentState(environment.simulator_graph(), _equivalence(), instance_selection=False)

    def try_step(self, step: str):
        """(StepResult, the state after it or None)."""
        from virtualhome_eval.simulation.evolving_graph.execution import ExecutionInfo, ScriptExecutor
        from virtualhome_eval.simulation.evolving_graph.scripts import Action, Script, ScriptLine, ScriptObject

        try:
            converted = to_script(step)
        except ConversionError as error:
            return StepResult(step, CONVERSION, reason=str(error)), None
        names = []
        for name in converted.objects:
            resolved = self.environment.resolve(name)
            if resolved is None:
                return StepResult(step, GROUNDING, converted.line(), f"no {name.replace('_', ' ')} in the scene"), None
            names.append(resolved)
        shown = ScriptStep(step, converted.action, tuple(names))
        line = ScriptLine(Action[converted.action], [ScriptObject(n, 1) for n in names], 1)
        info = ExecutionInfo()
        try:
            after = next(ScriptExecutor.call_action_method(Script([line]), self.state, info, 0,
                                                           in_place=self.in_place), None)
        except Exception as error:  # the simulator's own assertion on a graph it cannot walk
            # OPEN on an object no walk or find has bound fails inside the simulator: say so, as other actions do
            unbound = [n for n in names if self.state.get_script_node(n, 1) is None]
            reason = f"<{unbound[0]}> was not walked to or found first" if unbound else f"simulator: {error}"
            return StepResult(step, PRECONDITION, shown.line(), reason), None
        if after is None:
            return StepResult(step, PRECONDITION, shown.line(), _reason(info.messages)), None
        ids = tuple(after.get_script_node(n, 1) or 0 for n in names)
        return StepResult(step, EXECUTED, shown.line(ids)), after

    def closed_around(self, name: str) -> list[str]:
        """The closed things (no room) that the bound instance of ``name`` is inside: what to open to reach it (the
        cutting board in the cupboard)."""
        from virtualhome_eval.simulation.evolving_graph.environment import Relation, State
        from virtualhome_eval.simulation.evolving_graph.scripts import ScriptObject

        resolved = self.environment.resolve(name)
        node = self.state.get_state_node(ScriptObject(resolved, 1)) if resolved else None
        if node is None:
            return []
        return [around.class_name for around in self.state.get_nodes_from(node, Relation.INSIDE)
                if State.CLOSED in around.states and around.category != "Rooms"]

    def step(self, step: str) -> StepResult:
        result, after = self.try_step(step)
        if after is not None:
            self.state = after
        return result


def _equivalence():
    from plan_kg.execution.scenes import resources

    return resources()["equivalence"]


def execute(steps: list[str], environment: Environment) -> Execution:
    """Run ``steps`` from the environment's initial state until the first failure."""
    simulation = Simulation(environment, in_place=True)
    execution = Execution()
    for step in steps:
        if execution.failure is not None:
            execution.steps.append(StepResult(step, NOT_RUN))
            continue
        execution.steps.append(simulation.step(step))
    return execution
