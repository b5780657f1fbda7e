"""Backend options: a backend's settings as a small typed class, so that a misspelt key is refused in one line
that lists the valid ones, and a value from the command line (always a string) is read as its field's type.

The same keys come from ``-o KEY VALUE`` on ``plan`` and ``evaluate``, from ``[backends.NAME]`` in config.toml
and from Python (``plan_kg.plugins.backend(name, **options)``).
"""

import types
import typing
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields
from typing import Any

from plan_kg.errors import PlanKGError

TRUE, FALSE = ("true", "yes", "on", "1"), ("false", "no", "off", "0")


@dataclass(frozen=True)
class BackendOptions:
    """The base of each backend's options: its fields are the valid keys, with their types and defaults."""

    @classmethod
    def parse(cls, backend: str, given: Mapping[str, Any]) -> "BackendOptions":
        names = [f.name for f in fields(cls)]
        unknown = sorted(set(given) - set(names))
        if unknown:
            valid = ", ".join(names) or "none"
            raise PlanKGError(f"backend {backend!r} has no option {unknown[0]!r}; its options: {valid}")
        hints = typing.get_type_hints(cls)
        return cls(**{key: _read(backend, key, value, hints[key]) for key, value in given.items()})

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _read(backend: str, key: str, value: Any, kind: Any) -> Any:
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
    raise PlanKGError(f"backend {backend!r} option {key!r} must be {wanted.__name__}, got {value!r}")


def _is_union(kind: Any) -> bool:
    return typing.get_origin(kind) in (typing.Union, types.UnionType)
