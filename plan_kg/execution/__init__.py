"""Executability: RobotHow plans run in VirtualHome's evolving-graph simulator (virtualhome-eval).

``script`` turns a step into a script line, ``scenes`` holds the scene graphs (a plugin kind),
``environment`` prepares a scene for a task, ``run`` executes a plan step by step. See docs/execution.md.
"""

from plan_kg.execution.environment import Environment, prepare
from plan_kg.execution.run import Execution, Simulation, StepResult, execute
from plan_kg.execution.script import ConversionError, to_script

__all__ = ["ConversionError", "Environment", "Execution", "Simulation", "StepResult", "execute", "prepare",
           "to_script"]
