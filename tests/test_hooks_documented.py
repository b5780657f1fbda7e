"""In the manner of datasette: every hookspec is documented with its exact signature and tested."""

import inspect
from pathlib import Path

import pytest

from plan_kg import hookspecs

ROOT = Path(__file__).resolve().parent.parent
HOOKS = [name for name, fn in vars(hookspecs).items() if callable(fn) and hasattr(fn, "plan_kg_spec")]


def test_there_are_hooks():
    assert len(HOOKS) == 10


@pytest.mark.parametrize("hook", HOOKS)
def test_hook_is_documented_with_its_signature(hook):
    # The def line exactly as hookspecs.py spells it, annotations included.
    signature = inspect.getsource(getattr(hookspecs, hook)).splitlines()[1].strip().rstrip(":")
    assert signature.startswith(f"def {hook}(")
    assert signature in (ROOT / "docs" / "plugins.md").read_text(encoding="utf-8")


@pytest.mark.parametrize("hook", HOOKS)
def test_hook_is_exercised_by_a_test(hook):
    others = [path for path in (ROOT / "tests").glob("test_*.py") if path.name != Path(__file__).name]
    assert any(f"def {hook}(" in path.read_text(encoding="utf-8") for path in others)
