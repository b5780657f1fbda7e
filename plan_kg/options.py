"""Options declared once: a small frozen dataclass per owner (a planner stage, a step selector, a backend), each
field with its default and help text, so that config.toml, ``-o KEY VALUE``, the ablations, the command-line help
and ``plan-kg options`` all read the same declaration.

A field made with ``option(default, help)`` is one a user sets; ``experiment=True`` marks a switch that exists to
measure a lever (an ablation), not to be tuned. A value from the command line (always a string) is read as its
field's type; a misspelt key is refused in one line that lists the valid ones.
"""

import types
import typing
from collections.abc import Mapping
from dataclasses import MISSING, asdict, dataclass, field, fields
from typing import Any

from plan_kg.errors import PlanKGError

TRUE, FALSE = ("true", "yes", "on", "1"), ("false", "no", "off", "0")


def option(default: Any, help: str, *, experiment: bool = False) -> Any:
    """A declared option: its default, its help text, and whether it is an experiment switch."""
    return field(default=default, metadata={"help": help, "experiment": experiment})


@dataclass(frozen=True)
class Declared:
    """One option as ``plan-kg options`` lists it."""

    owner: str
    name: str
    default: Any
    type: str
    help: str
    experiment: bool


@dataclass(frozen=True)
class Options:
    """The base of every options class: its fields are the valid keys, with their types, defaults and help."""

    @classmethod
    def names(cls) -> list[str]:
        return [f.name for f in fields(cls)]

    @classmethod
    def parse(cls, owner: str, given: Mapping[str, Any]) -> "Options":
        """The options ``given`` (strings from the command line, or typed values) over the defaults."""
        unknown = sorted(set(given) - set(cls.names()))
        if unknown:
            raise PlanKGError(f"{owner} has no option {unknown[0]!r}; its options: {', '.join(cls.names()) or 'none'}")
        hints = typing.get_type_hints(cls)
        parsed = cls(**{key: read_value(owner, key, value, hints[key]) for key, value in given.items()})
        parsed.check()
        return parsed

    def check(self) -> None:
        """Refuse values out of range (a PlanKGError); an options class overrides it where it has ranges."""

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def declared(cls, owner: str) -> list[Declared]:
        hints = typing.get_type_hints(cls)
        return [Declared(owner, f.name, None if f.default is MISSING else f.default, type_name(hints[f.name]),
                         f.metadata.get("help", ""), f.metadata.get("experiment", False)) for f in fields(cls)]


def type_name(kind: Any) -> str:
    if _is_union(kind):
        return " | ".join(type_name(k) for k in typing.get_args(kind))
    return "None" if kind is type(None) else getattr(kind, "__name__", str(kind))


def read_value(owner: str, key: str, value: Any, kind: Any) -> Any:
    """``value`` as ``kind``: a string from the command line is converted, a typed value is kept."""
    if not isinstance(value, str):
        return value  # from config.toml or Python: typed already
    choices = [k for k in typing.get_args(kind) if k is not type(None)] if _is_union(kind) else [kind]
    if len(choices) < len(typing.get_args(kind)) and value.lower() in ("none", ""):
        return None
    wanted = choices[0]
    if wanted is bool:
        if value.lower() in TRUE + FALSE:
            return value.lower() in TRUE
    elif wanted in (int, float):
        try:
            return wanted(value)
        except ValueError:
            pass
    else:
        return value
    raise PlanKGError(f"{owner} option {key!r} must be {wanted.__name__}, got {value!r}")


def _is_union(kind: Any) -> bool:
    return typing.get_origin(kind) in (typing.Union, types.UnionType)
