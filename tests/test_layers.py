"""The plugin layer's seams: only the orchestration modules turn names into plugins."""

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent / "plan_kg"
# The modules that may import plan_kg.plugins: the plugin layer itself, the command line, the planner and
# the evaluation (which resolve the names a user gives), the executor's scene lookup, and the server's one
# module of calls into the library (names from a request).
MAY_IMPORT_PLUGINS = ("plan_kg.plugins", "plan_kg.cli", "plan_kg.planner", "plan_kg.evaluation",
                      "plan_kg.execution.scenes", "plan_kg.serve.library")


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports(path: Path) -> set[str]:
    """Every module ``path`` imports, anywhere in it (function bodies too), as absolute names."""
    found = set()
    package = module_name(path) if path.name == "__init__.py" else module_name(path).rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:  # relative: from the package, one level up per extra dot
                parent = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*parent, base] if base else parent)
            found.add(base)
            found.update(f"{base}.{alias.name}" for alias in node.names)
    return found


def modules() -> dict[str, Path]:
    return {module_name(path): path for path in PACKAGE.rglob("*.py")}


def allowed(name: str) -> bool:
    return any(name == prefix or name.startswith(prefix + ".") for prefix in MAY_IMPORT_PLUGINS)


def test_the_walk_sees_imports_in_function_bodies():
    assert "plan_kg.plugins" in imports(PACKAGE / "cli" / "kg.py")  # imported inside open_cli_store
    assert "plan_kg.protocols" in imports(PACKAGE / "steps.py")


def test_no_arrow_into_the_plugin_layer_from_below():
    arrows = sorted(f"{name} -> plan_kg.plugins" for name, path in modules().items()
                    if not allowed(name) and any(i == "plan_kg.plugins" or i.startswith("plan_kg.plugins.")
                                                 for i in imports(path)))
    assert arrows == []
    for stage in ("parsing", "knowledge", "symbolic", "translate", "steps", "selection", "retrieval", "domains",
                  "kg.sqlite", "kg.bolt", "backends.huggingface", "backends.bart", "backends.openai_api"):
        assert not allowed(f"plan_kg.{stage}")


def test_no_module_reads_the_registry_outside_the_plugin_layer():
    readers = sorted(name for name, path in modules().items()
                     if not name.startswith("plan_kg.plugins")
                     and any(isinstance(node, ast.Attribute) and node.attr in ("registry", "entries")
                             for node in ast.walk(ast.parse(path.read_text(encoding="utf-8")))))
    assert readers == []


def test_translate_and_bart_share_loading_helpers_through_a_neutral_module():
    for name in ("plan_kg.translate", "plan_kg.backends.bart"):
        assert not any(i.startswith("plan_kg.backends.huggingface") for i in imports(modules()[name])), name
    assert {"plan_kg.loading.set_threads", "plan_kg.loading.load_pretrained"} <= \
        set(imports(modules()["plan_kg.backends.bart"]))
    assert "plan_kg.kg.conceptnet.HOUSEHOLD_RELATIONS" not in imports(modules()["plan_kg.planner"])


def test_no_built_in_plugin_module_shadows_a_getter():
    # Importing plan_kg.plugins.X sets the package's attribute X: a getter of that name would be replaced.
    from plan_kg import plugins

    tree = ast.parse((PACKAGE / "plugins" / "__init__.py").read_text(encoding="utf-8"))
    getters = {node.name for node in tree.body if isinstance(node, ast.FunctionDef)}
    assert getters & set(plugins.BUILTINS) == set()


def test_one_stages_list_for_the_timings_and_the_docs():
    from plan_kg.planner import STAGE_NAMES

    text = (PACKAGE.parent / "docs" / "architecture.md").read_text(encoding="utf-8")
    headings = [line.split("`")[1] for line in text.splitlines() if line.startswith("### `")]
    assert headings == list(STAGE_NAMES)
    # Every timing the planner records is a stage's (lap() refuses others); the step loop adds "selection".
    source = (PACKAGE / "planner.py").read_text(encoding="utf-8")
    laps = [node.args[0].value for node in ast.walk(ast.parse(source)) if isinstance(node, ast.Call)
            and getattr(node.func, "id", None) == "lap"]
    assert laps and set(laps) <= set(STAGE_NAMES)
    assert [name for name in STAGE_NAMES if name in laps] == laps
