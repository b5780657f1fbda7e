"""``plan-kg execute PLAN.json|-``: run a plan written elsewhere in VirtualHome's evolving-graph simulator."""

import json
import sys
from pathlib import Path

import typer

from plan_kg.cli.output import print_json, print_table
from plan_kg.errors import PlanKGError


def read_plan(source: str) -> list[str]:
    """The steps of ``plan-kg plan --json`` output, or a JSON list of steps, from a file or ``-`` (stdin)."""
    try:
        text = sys.stdin.read() if source == "-" else Path(source).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise PlanKGError(f"plan file not found: {source}") from None
    except UnicodeDecodeError:
        raise PlanKGError(f"plan file is not UTF-8 text: {source}") from None
    except OSError as error:
        raise PlanKGError(f"cannot read plan file {source}: {error.strerror}") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as error:
        raise PlanKGError(f"plan is not valid JSON: {error.msg} (line {error.lineno})") from None
    steps = data.get("steps") if isinstance(data, dict) else data
    if not isinstance(steps, list) or not all(isinstance(step, str) for step in steps):
        raise PlanKGError("a plan is a JSON list of steps, or an object with a 'steps' list (plan-kg plan --json)")
    steps = [step for step in steps if step.strip()]
    if not steps:
        raise PlanKGError("the plan has no steps")
    return steps


def execute(
    plan: str = typer.Argument(..., help="A JSON file (plan-kg plan --json, or a list of steps); - reads stdin."),
    reference: str = typer.Option(None, help="The task's reference program (same formats): the environment is "
                                             "prepared from it, as plan-kg evaluate does."),
    scene: str = typer.Option(None, help="Scene graph (default TrimmedTestScene1; plan-kg plugins lists them)."),
    json_output: bool = typer.Option(False, "--json", help="Print JSON."),
) -> None:
    """Run a RobotHow plan step by step in VirtualHome's evolving graph; say where and why it fails."""
    from plan_kg import plugins
    from plan_kg.execution import ConversionError, prepare, to_script
    from plan_kg.execution import execute as run

    steps = read_plan(plan)
    for number, step in enumerate(steps, 1):
        try:
            to_script(step)
        except ConversionError as error:
            raise PlanKGError(f"step {number}: {error}") from None
    environment = prepare(read_plan(reference) if reference else None, scene, scenes=plugins.scene)
    result = run(steps, environment)
    if json_output:
        print_json({**result.to_dict(), "scene": environment.scene, "added": environment.added,
                    "presumed": environment.presumed})
    else:
        print_table(f"Execution in {environment.scene}: "
                    f"{'executable' if result.executable else 'not executable'}, "
                    f"{sum(s.ok for s in result.steps)} of {len(steps)} steps ran",
                    ["#", "step", "script line", "result"],
                    [[i, s.step, s.line or "", s.status + (f": {s.reason}" if s.reason else "")]
                     for i, s in enumerate(result.steps, 1)])
    if not result.executable:
        raise typer.Exit(2)
