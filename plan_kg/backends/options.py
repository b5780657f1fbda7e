"""Backend options: a backend's settings as a small typed class (a ``plan_kg.options.Options``), so that a
misspelt key is refused in one line that lists the valid ones, and a value from the command line (always a
string) is read as its field's type.

The same keys come from ``-o KEY VALUE`` on ``plan`` and ``evaluate``, from ``[backends.NAME]`` in config.toml
and from Python (``plan_kg.plugins.backend(name, **options)``).
"""

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from plan_kg.options import Options


@dataclass(frozen=True)
class BackendOptions(Options):
    """The base of each backend's options: its fields are the valid keys, with their types and defaults."""

    @classmethod
    def parse(cls, owner: str, given: Mapping[str, Any]) -> "BackendOptions":
        parsed = super().parse(f"backend {owner!r}", given)
        assert isinstance(parsed, BackendOptions)
        return parsed
