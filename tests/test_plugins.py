"""The plugin system: built-ins, entry points, PLAN_KG_PLUGINS, broken and clashing plugins."""

import json
import subprocess
import sys
import textwrap

import pytest
from conftest import DATA, ROOT, run_plan_kg

from plan_kg import plugins
from plan_kg.errors import PlanKGError
from plan_kg.hookspecs import hookimpl


def pip_install_target(source, target):
    # A real install into a folder of its own, then put on PYTHONPATH: the test venv stays untouched.
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "install",
            "-q",
            "--no-deps",
            "--no-build-isolation",
            "--target",
            str(target),
            str(source),
        ],
        check=True,
        capture_output=True,
        timeout=300,
    )
    return str(target)


@pytest.fixture(scope="session")
def example_plugin_path(tmp_path_factory):
    return pip_install_target(ROOT / "examples" / "plan-kg-example-plugin", tmp_path_factory.mktemp("example"))


def make_package(tmp_path, name, module_source):
    package = tmp_path / name
    package.mkdir()
    (package / "pyproject.toml").write_text(
        textwrap.dedent(f"""
        [build-system]
        requires = ["setuptools>=69"]
        build-backend = "setuptools.build_meta"
        [project]
        name = "{name}"
        version = "9.9"
        [project.entry-points.plan_kg]
        {name} = "{name}"
        [tool.setuptools]
        py-modules = ["{name}"]
    """)
    )
    (package / f"{name}.py").write_text(textwrap.dedent(module_source))
    return pip_install_target(package, tmp_path / f"{name}-site")


def plugins_json(pythonpath, plugin_names=None):
    env = {"PYTHONPATH": pythonpath}
    if plugin_names is None:
        env["PLAN_KG_PLUGINS"] = ""
    result = run_plan_kg("plugins", "--json", env=env)
    return result, result.stdout and {p["name"]: p for p in json.loads(result.stdout)["plugins"]}


def test_builtin_plugins_listed(cli):
    code, out, _ = cli("plugins", "--json")
    assert code == 0
    listed = {p["name"]: p for p in json.loads(out)["plugins"]}
    # Each built-in plugin registers the things of one kind, like any plugin, and nothing else.
    kinds = {"backends": "backends", "translators": "translators", "operators": "relation_operators",
             "stores": "stores", "domains": "domains", "datasets": "datasets", "metrics": "metrics",
             "scenes": "scenes", "selectors": "step_selectors", "planners": "planners", "cli": "commands"}
    assert {name for name, p in listed.items() if p["builtin"]} == set(kinds)
    for name, kind in kinds.items():
        registered = listed[name]["registered"]
        assert registered[kind] and not any(names for other, names in registered.items() if other != kind), name
    assert {"plan", "evaluate", "plugins"} <= set(listed["cli"]["registered"]["commands"])
    assert {"plan", "plan-no-adaption", "llmap", "reference"} <= set(listed["planners"]["registered"]["planners"])


@pytest.mark.slow
def test_example_plugin_discovered_and_hidden(example_plugin_path):
    env = {"PYTHONPATH": example_plugin_path, "PLAN_KG_PLUGINS": "example"}
    result = run_plan_kg("plugins", "--json", env=env)
    assert result.returncode == 0, result.stderr
    example = {p["name"]: p for p in json.loads(result.stdout)["plugins"]}["example"]
    assert example["builtin"] is False
    assert example["version"] == "0.1.0"
    assert example["registered"]["backends"] == ["repeat"]
    assert example["registered"]["relation_operators"] == ["ReceivesAction"]
    assert example["registered"]["commands"] == ["hello"]
    assert example["hooks"] == ["register_backends", "register_commands", "register_relation_operators"]
    hello = run_plan_kg("hello", "tester", env=env)
    assert hello.stdout.strip() == "hello tester from plan-kg-example-plugin"

    hidden = run_plan_kg("plugins", "--json", env={"PYTHONPATH": example_plugin_path, "PLAN_KG_PLUGINS": ""})
    assert "example" not in {p["name"] for p in json.loads(hidden.stdout)["plugins"]}
    other = run_plan_kg("plugins", "--json", env={"PYTHONPATH": example_plugin_path, "PLAN_KG_PLUGINS": "x,y"})
    assert "example" not in {p["name"] for p in json.loads(other.stdout)["plugins"]}


def test_unset_plugin_variable_loads_all_external(example_plugin_path):
    import os

    env = {k: v for k, v in os.environ.items() if k != "PLAN_KG_PLUGINS"}
    env["PYTHONPATH"] = example_plugin_path
    result = subprocess.run(
        [sys.executable, "-m", "plan_kg", "plugins", "--json"], capture_output=True, text=True, env=env, timeout=300
    )
    assert "example" in {p["name"] for p in json.loads(result.stdout)["plugins"]}


def test_plugin_crashing_at_import_is_skipped_with_one_warning(tmp_path, example_plugin_path):
    broken = make_package(tmp_path, "brokenplugin", "raise RuntimeError('boom at import')\n")
    env = {"PYTHONPATH": f"{broken}:{example_plugin_path}", "PLAN_KG_PLUGINS": "brokenplugin,example"}
    result = run_plan_kg("plugins", "--json", env=env)
    assert result.returncode == 0
    warnings = [line for line in result.stderr.splitlines() if line.strip()]
    assert warnings == ["Warning: plugin 'brokenplugin' failed to load and was skipped: RuntimeError: boom at import"]
    listed = {p["name"] for p in json.loads(result.stdout)["plugins"]}
    assert "example" in listed and "brokenplugin" not in listed


def test_plugin_failing_in_registration_and_misspelt_hook(tmp_path):
    failing = make_package(
        tmp_path,
        "failingplugin",
        """
        from plan_kg.hookspecs import hookimpl
        @hookimpl
        def register_backends(register):
            register("half", object())
            raise ValueError("bad registration")
        @hookimpl
        def register_domains(register):
            register("fine-domain", object())
    """,
    )
    misspelt = make_package(
        tmp_path,
        "misspeltplugin",
        """
        from plan_kg.hookspecs import hookimpl
        @hookimpl
        def register_backend(register):
            register("never", object())
    """,
    )
    env = {"PYTHONPATH": f"{failing}:{misspelt}", "PLAN_KG_PLUGINS": "failingplugin,misspeltplugin"}
    result = run_plan_kg("plugins", "--json", env=env)
    assert result.returncode == 0, result.stderr
    assert "Warning: plugin 'misspeltplugin' skipped: it implements unknown hook 'register_backend'" in result.stderr
    assert (
        "Warning: plugin 'failingplugin' failed in register_backends and was skipped: ValueError: bad registration"
    ) in result.stderr
    listed = {p["name"]: p for p in json.loads(result.stdout)["plugins"]}
    assert "misspeltplugin" not in listed
    # What the failing hook registered before it raised is dropped; its other hook still counts.
    assert listed["failingplugin"]["registered"]["backends"] == []
    assert listed["failingplugin"]["registered"]["domains"] == ["fine-domain"]


class MockPlugin:
    """A mock plugin implementing every hook, registering one marker object per kind."""

    things = {kind: object() for kind in plugins.KINDS}

    @hookimpl
    def register_backends(self, register):
        register("mock-backend", self.things["backends"])

    @hookimpl
    def register_translators(self, register):
        register("mock-translator", self.things["translators"])

    @hookimpl
    def register_relation_operators(self, register):
        register("MockRelation", self.things["relation_operators"])

    @hookimpl
    def register_stores(self, register):
        register("mock-store", self.things["stores"])

    @hookimpl
    def register_domains(self, register):
        register("mock-domain", self.things["domains"])

    @hookimpl
    def register_datasets(self, register):
        register("mock-dataset", self.things["datasets"])

    @hookimpl
    def register_metrics(self, register):
        register("mock-metric", self.things["metrics"])

    @hookimpl
    def register_commands(self, register):
        def mock_command() -> None:
            print("mock command ran")

        register("mock-command", mock_command)


@pytest.fixture
def mock_plugin():
    plugins.register_plugin(MockPlugin(), name="mock")
    yield MockPlugin
    plugins.unregister_plugin("mock")


def test_every_hook_registers(mock_plugin, cli):
    registry = plugins.registry()
    for kind, name in [
        ("backends", "mock-backend"),
        ("translators", "mock-translator"),
        ("relation_operators", "MockRelation"),
        ("stores", "mock-store"),
        ("domains", "mock-domain"),
        ("datasets", "mock-dataset"),
        ("metrics", "mock-metric"),
    ]:
        assert plugins.get(kind, name) is mock_plugin.things[kind]
        assert registry.owners[kind][name] == "mock"
    code, out, _ = cli("mock-command")
    assert (code, out) == (0, "mock command ran\n")
    plugins.unregister_plugin("mock")
    assert "mock-backend" not in plugins.names("backends")
    plugins.register_plugin(MockPlugin(), name="mock")


def test_unknown_name_lists_valid_ones(mock_plugin):
    with pytest.raises(PlanKGError, match=r"unknown backend 'nope'; choose from: .*mock-backend"):
        plugins.get("backends", "nope")


def test_a_name_registered_twice_keeps_the_first_owner_with_one_warning(mock_plugin, caplog):
    class Clash:
        @hookimpl
        def register_domains(self, register):
            register("mock-domain", object())
            register("clash-domain", "kept")

    plugins.register_plugin(Clash(), name="clash")
    try:
        with caplog.at_level("WARNING", logger="plan_kg"):
            registry = plugins.registry()
        assert [r.getMessage() for r in caplog.records] == [
            "domain 'mock-domain' of plugin 'clash' refused: 'mock' already registers it"]
        assert registry.owners["domains"]["mock-domain"] == "mock"
        assert plugins.get("domains", "mock-domain") is MockPlugin.things["domains"]
        assert plugins.get("domains", "clash-domain") == "kept"  # the rest of the plugin still counts
    finally:
        plugins.unregister_plugin("clash")


PLANNER_PLUGIN = """
    import typer
    from plan_kg.hookspecs import hookimpl


    def first_steps(context):
        # A planner that needs no model: each task's plan is the first program of the dataset's pool.
        first = context.dataset.programs()[0]
        return lambda example: {"steps": list(first.steps[:2]), "trace": {"from": first.task}}


    def plan(task: str = typer.Argument(...)) -> None:
        print("the plugin's plan")


    def steps_count(task: str = typer.Argument(...)) -> None:
        print(len(task.split()))


    @hookimpl
    def register_planners(register):
        register("first-steps", first_steps)


    @hookimpl
    def register_commands(register):
        register("plan", plan)
        register("steps-count", steps_count)
"""


@pytest.fixture(scope="module")
def planner_plugin_path(tmp_path_factory):
    return make_package(tmp_path_factory.mktemp("planner"), "plannerplugin", PLANNER_PLUGIN)


@pytest.mark.slow
def test_plugin_package_adds_a_planner_that_evaluate_runs(planner_plugin_path, tmp_path):
    env = {"PYTHONPATH": planner_plugin_path, "PLAN_KG_PLUGINS": "plannerplugin"}
    out = tmp_path / "eval"
    result = run_plan_kg("evaluate", "--dataset", "robothow", "--data", DATA / "robothow", "--planner", "first-steps",
                         "--limit", 2, "--metric", "lcs", "--out", out, env=env)
    assert result.returncode == 0, result.stderr
    records = [json.loads(line) for line in (out / "plans.jsonl").read_text().splitlines()]
    assert [r["planner"] for r in records] == ["first-steps", "first-steps"]
    assert all(r["error"] is None and len(r["steps"]) == 2 and "lcs" in r["metrics"] for r in records)
    assert records[0]["trace"]["from"] == "Write an email"  # the first program of tests/data/robothow
    assert "| first-steps |" in result.stdout


def test_plugin_command_named_like_a_built_in_is_refused_with_one_warning(planner_plugin_path):
    env = {"PYTHONPATH": planner_plugin_path, "PLAN_KG_PLUGINS": "plannerplugin"}
    result = run_plan_kg("steps-count", "Watch the TV", env=env)
    assert (result.returncode, result.stdout) == (0, "3\n")
    assert result.stderr.splitlines() == [
        "Warning: command 'plan' of plugin 'plannerplugin' refused: 'cli' already registers it"]
    built_in = run_plan_kg("plan", "--help", env=env)
    assert "the plugin's plan" not in built_in.stdout and "Write a step-by-step plan" in built_in.stdout
    listed = {p["name"]: p for p in json.loads(run_plan_kg("plugins", "--json", env=env).stdout)["plugins"]}
    assert listed["plannerplugin"]["registered"]["commands"] == ["steps-count"]
    assert listed["plannerplugin"]["registered"]["planners"] == ["first-steps"]
    assert "plan" in listed["cli"]["registered"]["commands"]


def test_unknown_planner_lists_the_registered_ones(tmp_path):
    result = run_plan_kg("evaluate", "--dataset", "robothow", "--data", DATA / "robothow", "--planner", "nope",
                         "--out", tmp_path / "eval")
    assert result.returncode == 1
    assert result.stderr.startswith("Error: unknown planner 'nope'; choose from: ")
    assert all(name in result.stderr for name in ("chain", "llmap", "plan-no-adaption", "reference"))


def test_misspelt_hook_registered_by_hand_is_caught():
    from pluggy import PluginValidationError

    class Misspelt:
        @hookimpl
        def register_metric(self, register):
            pass

    with pytest.raises(PluginValidationError):
        plugins.register_plugin(Misspelt(), name="misspelt")
    plugins.unregister_plugin("misspelt")
