"""Evaluation datasets in the layout of the PLAN release: RobotHow and WikiHow.

A dataset folder holds ``tasks.json`` (one reference program per task, ``"Task: X\\nStep 1: ..."``),
optionally ``programs.json`` (more human programs, the exemplar pool of the baselines), the admissible
steps (``actions.json`` or ``steps.json``), ``counterfactual/<setting>.json`` and
``chain_of_thought_exemplars.json``. Reading cleans the quirks of the source: the stray digit after WikiHow
titles (``Artist1``), steps ending in ``.,``, empty steps, and steps joined without a newline
(``computer.Step 3: ...``).
"""

import json
import re
from dataclasses import dataclass, field
from pathlib import Path

from plan_kg import config
from plan_kg.errors import PlanKGError

SETTINGS = ("original", "initial_configuration", "intermediate_step", "final_goal")

# "Step 3:" at a line start or glued to the previous step ("computer.Step 3:").
_STEP_MARK = re.compile(r"\s*\bStep \d+:\s*")
# The WikiHow digit sits at the end of the title proper: before " (step)" or " and Task: ..." in the variants.
_TITLE_DIGIT = re.compile(r"(?<=[A-Za-z)\"'!?])\d+(?=$| \(| and Task: )")


@dataclass(frozen=True)
class Example:
    """One task and its reference program; ``id`` is unique within a dataset and setting."""

    id: str
    task: str
    steps: list[str] = field(hash=False)
    # The tasks a counterfactual variant was made from: baselines must not retrieve their programs.
    sources: tuple[str, ...] = ()

    @property
    def source_tasks(self) -> tuple[str, ...]:
        return self.sources or (self.task,)


def clean_title(title: str) -> str:
    title = title.strip()
    if title.startswith("Task:"):
        title = title[len("Task:") :]
    title = _TITLE_DIGIT.sub("", title.strip())
    # The final-goal variants join two tasks as "Task: A and Task: B"; WikiHow's intermediate steps keep ".,".
    title = title.replace(" and Task: ", " and ")
    return re.sub(r"[.,]+\)$", ")", title).strip()


def clean_step(step: str) -> str:
    # WikiHow steps end in ".,"; RobotHow steps have no final period. A step is a headline: drop both.
    return step.strip().rstrip(",").strip().rstrip(".").strip()


def parse_program(text: str) -> tuple[str, list[str]]:
    """``"Task: X\\nStep 1: a\\nStep 2: b"`` -> ``("X", ["a", "b"])``, cleaned."""
    head, _, body = text.partition("\n")
    if not head.strip().startswith("Task:"):
        # A program without a title (chain-of-thought exemplars carry the task separately).
        head, body = "", text
    parts = _STEP_MARK.split(body)
    steps = [clean_step(part) for part in parts]
    return clean_title(head), [step for step in steps if step]


def format_program(task: str, steps: list[str]) -> str:
    """The text format of the release: ``Task: X`` then ``Step i: ...`` lines."""
    return "\n".join([f"Task: {task}"] + [f"Step {i}: {step}" for i, step in enumerate(steps, 1)])


def _read_json(path: Path):
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise PlanKGError(f"missing dataset file {path}") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise PlanKGError(f"cannot read dataset file {path}: {error}") from None


def sources_of(setting: str, title: str) -> tuple[str, ...]:
    """The original task(s) of a shipped variant's raw title ("Task: A in bedroom" -> ("A",))."""
    if setting == "final_goal":
        return tuple(clean_title(part) for part in title.split(" and Task: "))
    title = clean_title(title)
    if setting == "initial_configuration" and " in " in title:
        return (title.rsplit(" in ", 1)[0],)
    if setting == "intermediate_step" and title.endswith(")") and " (" in title:
        return (title[: title.rindex(" (")],)
    return ()


def _read_programs(path: Path, prefix: str, setting: str = "original") -> list[Example]:
    rows = _read_json(path)
    if not isinstance(rows, list) or not all(isinstance(row, str) for row in rows):
        raise PlanKGError(f"dataset file {path} must be a JSON list of program texts")
    examples = []
    for index, row in enumerate(rows):
        task, steps = parse_program(row)
        if not task:
            raise PlanKGError(f"dataset file {path}, row {index}: no 'Task: ...' line")
        head = row.partition("\n")[0]
        examples.append(Example(f"{prefix}{index}", task, steps, sources_of(setting, head)))
    return examples


class Dataset:
    """A folder in the release layout; ``name`` is also the admissible-step domain it plans in."""

    def __init__(self, name: str, data_dir: str | Path | None = None):
        self.name = name
        # The evaluation data is not part of the package: it is the PLAN release's folder, wherever a user keeps it.
        data_dir = data_dir or config.setting("datasets", name)
        if not data_dir:
            raise PlanKGError(
                f"dataset {name!r} needs its data folder (the PLAN release layout): give --data DIR, "
                f'or set {name} = "DIR" under [datasets] in {config.config_path()}'
            )
        self.data_dir = Path(data_dir).expanduser()
        if not self.data_dir.is_dir():
            raise PlanKGError(f"dataset folder {self.data_dir} does not exist (give --data DIR)")

    def tasks(self, setting: str = "original") -> list[Example]:
        """The tasks under test with their reference programs: ``tasks.json`` or a shipped variant."""
        if setting == "original":
            return _read_programs(self.data_dir / "tasks.json", "")
        if setting not in SETTINGS:
            raise PlanKGError(f"unknown setting {setting!r}; choose from: {', '.join(SETTINGS)}")
        path = self.data_dir / "counterfactual" / f"{setting}.json"
        if not path.exists():
            raise PlanKGError(f"dataset {self.name!r} ships no {setting} variant ({path} is missing)")
        return _read_programs(path, f"{setting}-", setting)

    def programs(self) -> list[Example]:
        """Every human program: ``programs.json`` where it exists, else the tasks themselves."""
        path = self.data_dir / "programs.json"
        return _read_programs(path, "program-") if path.exists() else self.tasks()

    def admissible_steps(self) -> list[str]:
        for name in ("actions.json", "steps.json"):
            path = self.data_dir / name
            if path.exists():
                steps = _read_json(path)
                if not isinstance(steps, list):
                    raise PlanKGError(f"dataset file {path} must be a JSON list of steps")
                return [step for step in (str(s).strip() for s in steps) if step]
        raise PlanKGError(f"dataset folder {self.data_dir} has no actions.json or steps.json")

    def chain_exemplars(self) -> "list[ChainExemplar]":
        """The chain-of-thought exemplars: task, program and the chain of reasons, as one Example each."""
        path = self.data_dir / "chain_of_thought_exemplars.json"
        data = _read_json(path)
        groups = data.get("exemplars", data) if isinstance(data, dict) else None
        if not isinstance(groups, dict):
            raise PlanKGError(f"dataset file {path} must hold {{'exemplars': {{category: [...]}}}}")
        exemplars = []
        for category, rows in groups.items():
            for index, row in enumerate(rows):
                _, steps = parse_program(row["program"])
                exemplars.append(ChainExemplar(f"{category}-{index}", clean_title(row["task"]), steps,
                                               chain=row.get("program_chain", "")))
        return exemplars


@dataclass(frozen=True)
class ChainExemplar(Example):
    chain: str = ""
