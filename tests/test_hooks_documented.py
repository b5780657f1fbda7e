"""In the manner of datasette: every hook the plugin manager knows is documented with its exact signature and
has a ``test_hook_<name>`` test that exercises its contract (tests/test_hooks.py)."""

import ast
import inspect
from pathlib import Path

import pytest

from plan_kg import hookspecs, plugins

ROOT = Path(__file__).resolve().parent.parent
HOOKS = sorted(name for name, caller in vars(plugins.plugin_manager().hook).items()
               if not name.startswith("_") and caller.has_spec())


def test_every_kind_has_its_hook():
    assert sorted(plugins.KINDS.values()) == HOOKS


@pytest.mark.parametrize("hook", HOOKS)
def test_hook_is_documented_with_its_signature(hook):
    # The def line exactly as hookspecs.py spells it, annotations included.
    signature = inspect.getsource(getattr(hookspecs, hook)).splitlines()[1].strip().rstrip(":")
    assert signature.startswith(f"def {hook}(")
    assert signature in (ROOT / "docs" / "plugins.md").read_text(encoding="utf-8")


def defined_tests() -> set[str]:
    """The test names tests/test_hooks.py defines: functions, and names bound to one (one test, two hooks)."""
    tree = ast.parse((ROOT / "tests" / "test_hooks.py").read_text(encoding="utf-8"))
    names = {node.name for node in tree.body if isinstance(node, ast.FunctionDef)}
    for node in tree.body:
        if isinstance(node, ast.Assign) and isinstance(node.value, ast.Name) and node.value.id in names:
            names.update(target.id for target in node.targets if isinstance(target, ast.Name))
    return names


@pytest.mark.parametrize("hook", HOOKS)
def test_hook_has_a_contract_test(hook):
    assert f"test_hook_{hook}" in defined_tests(), f"tests/test_hooks.py lacks test_hook_{hook}"
