"""The plugin system: built-ins, entry points, PLAN_KG_PLUGINS, broken and clashing plugins."""

import json
import subprocess
import sys
import textwrap

import pytest
from conftest import ROOT, run_plan_kg

from plan_kg import plugins
from plan_kg.errors import PlanKGError, PluginError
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
    builtin = {name.rsplit(".", 1)[1] for name in plugins.builtin_modules()}
    assert builtin <= set(listed)
    for name in builtin:
        assert listed[name]["builtin"] is True
        assert set(listed[name]["registered"]) == set(plugins.KINDS)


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


def test_two_plugins_registering_one_name_is_an_error(mock_plugin):
    class Clash:
        @hookimpl
        def register_domains(self, register):
            register("mock-domain", object())

    plugins.register_plugin(Clash(), name="clash")
    try:
        with pytest.raises(PluginError, match="'mock-domain' is registered by both 'mock' and 'clash'"):
            plugins.registry()
    finally:
        plugins.unregister_plugin("clash")


def test_misspelt_hook_registered_by_hand_is_caught():
    from pluggy import PluginValidationError

    class Misspelt:
        @hookimpl
        def register_metric(self, register):
            pass

    with pytest.raises(PluginValidationError):
        plugins.register_plugin(Misspelt(), name="misspelt")
    plugins.unregister_plugin("misspelt")
