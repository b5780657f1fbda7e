"""How long executing a plan takes, and the human programs' executable rate under each environment definition.

    python benchmarks/execution.py                 # all 101 shared RobotHow tasks (../shared/data/robothow)
    python benchmarks/execution.py --scene TestScene1

Per plan: one run of ``plan_kg.execution.execute`` in the task's prepared environment, grounding of every
object name included (the environment is prepared once per task, as an evaluation does; its cost is shown
apart). The plans are the 101 reference programs and the 2,205 human programs of ``programs.json``, each
run in the environment of its task (prepared from that task's reference). Then the references' own
executable rate with steps 2-4 of the environment definition switched on one by one (docs/execution.md).
The machine is shared and noisy: the load average is printed beside the figures.
"""

import argparse
import collections
import os
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from plan_kg import plugins  # noqa: E402
from plan_kg.execution import execute, prepare  # noqa: E402

VARIANTS = {
    "the scene as it is": {"defaults": False, "add": False, "presume": False},
    "+ switchables off, openables closed": {"add": False, "presume": False},
    "+ missing objects added": {"presume": False},
    "+ presumed states (the definition)": {},
}


def percentile(values: list[float], share: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, round(share * (len(ordered) - 1)))]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", default=None, help="scene graph (default TrimmedTestScene1)")
    parser.add_argument("--data", default=str(ROOT.parent / "shared" / "data" / "robothow"),
                        help="RobotHow folder of the PLAN release layout")
    args = parser.parse_args()
    data = plugins.dataset("robothow", args.data)
    tasks = data.tasks()
    print(f"load average {os.getloadavg()[0]:.2f} at the start")

    started = time.perf_counter()
    environments = {example.task: prepare(example.steps, args.scene) for example in tasks}
    for environment in environments.values():
        environment.simulator_graph()
    preparing = (time.perf_counter() - started) * 1000 / len(tasks)
    plans = [(example.steps, environments[example.task]) for example in tasks]
    plans += [(program.steps, environments[program.task]) for program in data.programs()
              if program.task in environments]
    execute(*plans[0])  # warm-up
    times, steps = [], []
    for program, environment in plans:
        started = time.perf_counter()
        execute(program, environment)
        times.append((time.perf_counter() - started) * 1000)
        steps.append(len(program))
    print(f"{len(plans)} plans, {statistics.mean(steps):.1f} steps each: median {statistics.median(times):.1f} ms, "
          f"p95 {percentile(times, 0.95):.1f} ms, max {max(times):.1f} ms per plan; environment preparation "
          f"{preparing:.1f} ms per task (once per task)")
    print(f"load average {os.getloadavg()[0]:.2f} after timing\n")

    for name, switches in VARIANTS.items():
        kinds = collections.Counter()
        executable = 0
        for example in tasks:
            result = execute(example.steps, prepare(example.steps, args.scene, **switches))
            executable += result.executable
            if result.failure:
                kinds[result.failure.status] += 1
        print(f"{name:52s} executable {executable}/{len(tasks)} ({executable / len(tasks):.1%})  "
              f"failures: {dict(kinds)}")


if __name__ == "__main__":
    main()
