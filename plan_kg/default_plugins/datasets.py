"""The built-in datasets: RobotHow and WikiHow in the PLAN release layout.

Their folder is ``--data DIR`` or ``[datasets]`` in config.toml."""

from plan_kg.datasets import Dataset
from plan_kg.hookspecs import hookimpl


def robothow(data_dir=None) -> Dataset:
    return Dataset("robothow", data_dir)


def wikihow(data_dir=None) -> Dataset:
    return Dataset("wikihow", data_dir)


@hookimpl
def register_datasets(register):
    register("robothow", robothow)
    register("wikihow", wikihow)
