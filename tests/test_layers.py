"""The package's layers, read from the import statements of every module (function bodies and type-only imports
included): the stages and the planner below the plugin host, the host below the harness and the command line,
the built-in plugins (which register the commands too) on top; no upward arrow and no cycle."""

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent / "plan_kg"

# From the top down. A module may import the modules of its own layer and of the layers below it, never above.
# A module no prefix names is in the core: the stages, the planner, the stores, backends, domains, metrics, ...
PLUGINS = ("plan_kg.default_plugins",)  # the built-in plugins (commands too): loaded by name by the host
CLI = ("plan_kg.cli", "plan_kg.serve", "plan_kg.__main__")  # plan-kg serve beside plan, whose client it is
HARNESS = ("plan_kg.evaluation", "plan_kg.workers", "plan_kg.testing")  # resolve names a user gives
HOST = ("plan_kg.plugins", "plan_kg")  # the plugin host, and the package's public API beside it
LAYERS = (PLUGINS, CLI, HARNESS, HOST)


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def modules() -> dict[str, Path]:
    return {module_name(path): path for path in PACKAGE.rglob("*.py")}


def imported(path: Path, known: set[str]) -> set[str]:
    """The package's modules that ``path`` imports: ``from plan_kg import config`` is plan_kg.config, not the
    package (whose ``__init__`` Python runs first, but which the importer does not use)."""
    name = module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                parts = alias.name.split(".")
                found.update(next(([".".join(parts[:k])] for k in range(len(parts), 0, -1)
                                   if ".".join(parts[:k]) in known), []))
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:  # relative: from the package, one level up per extra dot
                parent = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*parent, base] if base else parent)
            for alias in node.names:
                full = f"{base}.{alias.name}"
                found.update([full] if full in known else [base] if base in known else [])
    return found - {name}


def graph() -> dict[str, set[str]]:
    known = set(modules())
    return {name: imported(path, known) for name, path in modules().items()}


def layer(name: str) -> int:
    """0 for the top layer, len(LAYERS) for the core; the package itself is its public API, beside the host."""
    for depth, prefixes in enumerate(LAYERS):
        if any(name == p or (p != "plan_kg" and name.startswith(p + ".")) for p in prefixes):
            return depth
    return len(LAYERS)


def cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        for other in edges[node]:
            if other not in index:
                visit(other)
                low[node] = min(low[node], low[other])
            elif other in stack:
                low[node] = min(low[node], index[other])
        if low[node] == index[node]:
            component = []
            while (member := stack.pop()) != node:
                component.append(member)
            if component:
                found.append(sorted([node, *component]))

    for node in edges:
        if node not in index:
            visit(node)
    return found


def test_the_walk_sees_imports_in_function_bodies_and_under_type_checking():
    edges = graph()
    assert "plan_kg.plugins" in edges["plan_kg.cli.kg"]  # imported inside subgraph()
    assert "plan_kg.protocols" in edges["plan_kg.state"]  # under TYPE_CHECKING
    assert "plan_kg.config" in edges["plan_kg.domains"] and "plan_kg" not in edges["plan_kg.domains"]


def test_the_layers_of_some_modules():
    assert [layer(name) for name in ("plan_kg.default_plugins.cli", "plan_kg.cli.plan", "plan_kg.evaluation",
                                     "plan_kg.plugins", "plan_kg", "plan_kg.planner")] == [0, 1, 2, 3, 3, 4]


def test_the_cycle_finder_finds_a_cycle():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_no_import_cycles_not_even_type_only_ones():
    assert cycles(graph()) == []


def test_no_upward_imports():
    arrows = sorted(f"{name} -> {other}" for name, others in graph().items() for other in others
                    if layer(other) < layer(name))
    assert arrows == []


def test_nothing_below_the_plugin_layer_imports_it():
    edges = graph()
    below = [name for name in edges if layer(name) == len(LAYERS)]
    assert {"plan_kg.planner", "plan_kg.stages.selection", "plan_kg.execution.scenes", "plan_kg.knowledge",
            "plan_kg.kg.sqlite", "plan_kg.backends.huggingface"} <= set(below)
    assert sorted(f"{name} -> {other}" for name in below for other in edges[name]
                  if other.startswith(("plan_kg.plugins", "plan_kg.default_plugins")) or other == "plan_kg") == []


def test_the_built_in_plugins_are_imported_by_no_module():
    importers = sorted(name for name, others in graph().items() if not name.startswith("plan_kg.default_plugins")
                       and any(other.startswith("plan_kg.default_plugins") for other in others))
    assert importers == []


def test_no_module_reads_the_registry_outside_the_plugin_host():
    readers = sorted(name for name, path in modules().items()
                     if name != "plan_kg.plugins"
                     and any(isinstance(node, ast.Attribute) and node.attr in ("registry", "entries")
                             for node in ast.walk(ast.parse(path.read_text(encoding="utf-8")))))
    assert readers == []


def test_translate_and_bart_share_loading_helpers_through_a_neutral_module():
    edges = graph()
    for name in ("plan_kg.translate", "plan_kg.backends.bart"):
        assert "plan_kg.backends.huggingface" not in edges[name], name
    assert "plan_kg.loading" in edges["plan_kg.backends.bart"]


def test_one_stage_list_for_the_loop_the_timings_and_the_docs():
    from plan_kg.stages import STAGE_NAMES

    text = (PACKAGE.parent / "docs" / "architecture.md").read_text(encoding="utf-8")
    headings = [line.split("`")[1] for line in text.splitlines() if line.startswith("### `")]
    assert headings == list(STAGE_NAMES)
    # Each stage is a module of plan_kg.stages named after it, with run(state, settings, parts).
    for name in STAGE_NAMES:
        tree = ast.parse((PACKAGE / "stages" / f"{name}.py").read_text(encoding="utf-8"))
        runs = [node for node in tree.body if isinstance(node, ast.FunctionDef) and node.name == "run"]
        assert [arg.arg for arg in runs[0].args.args] == ["state", "settings", "parts"], name


def test_the_plan_loop_and_the_stages_stay_small():
    tree = ast.parse((PACKAGE / "planner.py").read_text(encoding="utf-8"))
    planner = next(node for node in tree.body if isinstance(node, ast.ClassDef) and node.name == "Planner")
    methods = {node.name: node for node in planner.body if isinstance(node, ast.FunctionDef)}
    for name in ("plan", "run"):
        assert methods[name].end_lineno - methods[name].lineno < 30, name
    for path in (PACKAGE / "stages").glob("*.py"):
        assert len(path.read_text(encoding="utf-8").splitlines()) <= 150, path.name
