"""The planner's settings on the command line, made from their declarations (``plan_kg.settings``).

Every stage setting a user sets (not an experiment switch) is an option of ``plan`` and ``subgraph`` with its
declared help; every setting, the selector's options and the backend's are ``-o KEY VALUE``; an ablation is
``--ablation NAME``.
"""

import inspect
import typing
from collections.abc import Callable

import typer

from plan_kg.errors import PlanKGError
from plan_kg.options import Options

OPTION_HELP = ("A setting, a step selector's or a backend's option, repeatable: -o width 4, -o threads 2 (hf), "
               "-o base_url http://127.0.0.1:8000/v1 (openai); the keys of \\[plan] and \\[backends.NAME] in "
               "config.toml. plan-kg options lists them all; an unknown key lists the valid ones.")
ABLATION_HELP = "An ablation: a named set of setting changes (plan-kg options lists them); repeat to combine."


def stage_settings() -> dict[str, type[Options]]:
    from plan_kg.settings import STAGE_SETTINGS

    return STAGE_SETTINGS


def with_setting_options(command: Callable, stages: tuple[str, ...] | None = None) -> Callable:
    """``command`` with one keyword option per product setting of ``stages`` (default: all), each None unless
    given; the command receives them as keyword arguments of the same names."""
    parameters = list(inspect.signature(command).parameters.values())
    extra = [parameter for parameter in parameters if parameter.kind is inspect.Parameter.VAR_KEYWORD]
    fixed = [parameter for parameter in parameters if parameter.kind is not inspect.Parameter.VAR_KEYWORD]
    assert extra, "the command takes the settings as **settings"
    for stage, kind in stage_settings().items():
        if stages is not None and stage not in stages:
            continue
        hints = typing.get_type_hints(kind)
        for item in kind.declared(stage):
            if item.experiment:
                continue
            annotation = hints[item.name]
            optional = annotation if type(None) in typing.get_args(annotation) else annotation | None
            help_text = f"{item.help} (default: {item.default})"
            fixed.append(inspect.Parameter(item.name, inspect.Parameter.KEYWORD_ONLY, annotation=optional,
                                           default=typer.Option(None, help=help_text, show_default=False)))
    command.__signature__ = inspect.Signature(fixed)  # type: ignore[attr-defined]
    return command


def pairs(values: list[str] | None) -> dict[str, str]:
    """``-o KEY VALUE`` pairs (joined by ``plan_kg.cli.pair_options``) as a dict."""
    from plan_kg.cli import PAIR

    options: dict[str, str] = {}
    for pair in values or []:
        key, separator, value = pair.partition(PAIR)
        if not separator:
            raise PlanKGError(f"-o takes a key and a value: -o KEY VALUE, got -o {pair}")
        if key in options:
            raise PlanKGError(f"option {key!r} given twice")
        options[key] = value
    return options


def split_options(values: list[str] | None) -> tuple[dict[str, str], dict[str, str]]:
    """``-o`` pairs as (planner settings, backend options): a setting of a stage or of a step selector is the
    planner's, anything else the backend's (which refuses a key it does not know)."""
    from plan_kg import plugins

    settings_names = {name for kind in stage_settings().values() for name in kind.names()}
    settings_names |= {name for factory in plugins.step_selectors().values() for name in factory.options.names()}
    given = pairs(values)
    settings = {key: value for key, value in given.items() if key in settings_names}
    return settings, {key: value for key, value in given.items() if key not in settings}


def ablation_changes(names: list[str] | None) -> dict:
    """The setting changes of the ablations ``names``, in order (a later one wins a clash)."""
    from plan_kg.settings import ABLATIONS

    changes: dict = {}
    for name in names or []:
        if name not in ABLATIONS:
            raise PlanKGError(f"unknown ablation {name!r}; choose from: {', '.join(ABLATIONS)}")
        changes.update(ABLATIONS[name])
    return changes
