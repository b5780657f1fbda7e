"""Every hook a plan-kg plugin can implement.

Each hook hands the plugin a ``register(name, thing)`` callback, so one plugin may register several
things and name clashes are checked in one place (``plan_kg.plugins``): the first registration of a name
wins, a later one is refused with a warning.
"""

from collections.abc import Callable

import pluggy

hookspec = pluggy.HookspecMarker("plan_kg")
hookimpl = pluggy.HookimplMarker("plan_kg")

Register = Callable[[str, object], None]


@hookspec
def register_backends(register: Register) -> None:
    """Register generation backends: ``register(name, factory)``; ``factory(model=None, **options)`` gives a Backend."""


@hookspec
def register_translators(register: Register) -> None:
    """Register embedding models: ``register(name, factory)``; ``factory(model=None)`` returns a Translator."""


@hookspec
def register_relation_operators(register: Register) -> None:
    """Register relation operators: ``register(relation, operator)``; ``operator(edge, walk)`` returns sentences."""


@hookspec
def register_stores(register: Register) -> None:
    """Register graph stores: ``register(name, factory)``; ``factory(**options)`` returns a GraphStore."""


@hookspec
def register_domains(register: Register) -> None:
    """Register domains: ``register(name, factory)``; ``factory(steps_file=None, steps=None)`` returns a Domain."""


@hookspec
def register_datasets(register: Register) -> None:
    """Register evaluation datasets: ``register(name, factory)``; ``factory(data_dir=None)`` returns a Dataset."""


@hookspec
def register_metrics(register: Register) -> None:
    """Register metrics: ``register(name, metric)``; ``metric(predictions, references)`` returns per-task scores."""


@hookspec
def register_scenes(register: Register) -> None:
    """Register VirtualHome scene graphs: ``register(name, factory)``; ``factory()`` returns ``{"nodes", "edges"}``."""


@hookspec
def register_step_selectors(register: Register) -> None:
    """Register step selectors: ``register(name, factory)``; ``factory(options)`` returns a StepSelector."""


@hookspec
def register_planners(register: Register) -> None:
    """Register evaluation planners: ``register(name, factory)``; ``factory(context)`` returns ``plan(example)``."""


@hookspec
def register_commands(register: Register) -> None:
    """Register CLI commands: ``register(name, command)``; a function becomes a command, a ``typer.Typer`` a group."""
