"""One test per hook, ``test_hook_<name>``: a plugin registered by hand, used through the plugin layer the way
plan-kg uses it, so the contract docs/plugins.md writes down is the one the code calls."""

import numpy as np
import pytest
import typer
from conftest import DATA

from plan_kg import evaluation, plugins
from plan_kg.datasets import Dataset
from plan_kg.domains import Domain
from plan_kg.errors import PlanKGError
from plan_kg.generation import Candidate
from plan_kg.hookspecs import hookimpl
from plan_kg.kg.edges import Edge
from plan_kg.selectors import Choice, Scored
from plan_kg.steps import write_plan
from plan_kg.symbolic import structure
from plan_kg.translate import AdmissibleSteps


@pytest.fixture
def register():
    """``register(plugin_object)``: registered by hand under a name of its own, removed after the test."""
    names = []

    def add(plugin):
        name = f"hook-test-{len(names)}"
        plugins.register_plugin(plugin, name=name)
        names.append(name)

    yield add
    for name in names:
        plugins.unregister_plugin(name)


class Script:
    """A backend that writes the given lines in turn, whatever the prompt."""

    name = "script"

    def __init__(self, model=None, lines=("walk to kitchen", "Done")):
        self.model, self.lines, self.prompts = model, list(lines), []

    def generate(self, prompts, options):
        self.prompts.extend(prompts)
        return [[Candidate(self.lines.pop(0) if self.lines else "Done", -0.5)] * options.n for _ in prompts]


class Letters:
    """An embedder: one L2-normalized row per text, counting its letters."""

    name = "letters"
    model_id = "letters-v1"

    def __init__(self, model=None):
        self.model = model

    def embed(self, texts, progress=False):
        rows = np.array([[text.count(c) + 0.01 for c in "abcdefghijklmnopqrstuvwxyz"] for text in texts], "float32")
        return rows / np.linalg.norm(rows, axis=1, keepdims=True)


def test_hook_register_backends(register):
    class Plugin:
        @hookimpl
        def register_backends(self, register):
            register("script", Script)

    register(Plugin())
    backend = plugins.backend("script", model="m", lines=["open fridge", "Done"])
    assert backend.model == "m"
    written = write_plan("Get milk", backend, None, [], max_steps=5)  # an open domain: the backend's own words
    assert written.steps == ["open fridge"] and written.stop_reason == "done"
    assert "Task: Get milk" in backend.prompts[0]


def test_hook_register_translators(register):
    class Plugin:
        @hookimpl
        def register_translators(self, register):
            register("letters", Letters)

    register(Plugin())
    translator = plugins.translator("letters", "any")
    assert translator.model == "any" and plugins.translator("letters", "any") is translator  # loaded once
    steps = AdmissibleSteps(["open fridge", "walk to bathroom"], translator)
    assert [m.step for m in steps.match(["fridge open", "bathroom walk"])] == ["open fridge", "walk to bathroom"]


def test_hook_register_relation_operators(register):
    class Plugin:
        @hookimpl
        def register_relation_operators(self, register):
            register("ReceivesAction", lambda edge, walk: [f"find {edge.head}", f"{edge.tail} {edge.head}"])

    register(Plugin())
    operators = plugins.relation_operators()
    edges = [Edge("door", "ReceivesAction", "open"), Edge("door", "NotARelation", "x")]
    structured = structure(edges, operators)
    assert structured.sentences == ["find door", "open door"]
    assert dict(structured.skipped) == {"NotARelation": 1}


def test_hook_register_stores(register):
    made = []

    def toy_store(db=None, depth=1):
        made.append((db, depth))
        return object()

    class Plugin:
        @hookimpl
        def register_stores(self, register):
            register("toy", toy_store)

    register(Plugin())
    plugins.store("toy", db=None, depth=2)  # None options are left out: the store's own default stands
    assert made == [(None, 2)]
    with pytest.raises(PlanKGError, match="store 'toy': got an unexpected keyword argument 'colour'"):
        plugins.store("toy", colour="red")


def test_hook_register_domains(register):
    class Plugin:
        @hookimpl
        def register_domains(self, register):
            register("kitchen", lambda steps_file=None: Domain("kitchen", ("walk to kitchen", "open fridge")))

    register(Plugin())
    domain = plugins.domain("kitchen")
    assert domain.name == "kitchen" and domain.steps == ("walk to kitchen", "open fridge")
    with pytest.raises(PlanKGError, match="unknown domain 'nowhere'; choose from: .*kitchen"):
        plugins.domain("nowhere")


def test_hook_register_datasets(register):
    class Plugin:
        @hookimpl
        def register_datasets(self, register):
            register("mini", lambda data_dir=None: Dataset("mini", data_dir or DATA / "robothow"))

    register(Plugin())
    dataset = plugins.dataset("mini")
    assert dataset.name == "mini" and len(dataset.tasks()) == 8
    assert dataset.admissible_steps() and dataset.programs()


def test_hook_register_metrics(register, tmp_path):
    class Plugin:
        @hookimpl
        def register_metrics(self, register):
            register("length-ratio", lambda preds, refs: [len(p) / len(r) for p, r in zip(preds, refs, strict=True)])

    register(Plugin())
    options = evaluation.Options(dataset="robothow", data_dir=DATA / "robothow", out=tmp_path, planners=["reference"],
                                 metrics=["length-ratio"], limit=3)
    result = evaluation.evaluate(options)
    assert result["summary"]["reference"]["length-ratio"] == 1.0  # the reference against itself
    assert "length-ratio" in (tmp_path / "metrics.csv").read_text(encoding="utf-8").splitlines()[0]


def test_hook_register_planners(register, tmp_path):
    class Plugin:
        @hookimpl
        def register_planners(self, register):
            register("half", lambda context: lambda example: {"steps": example.steps[: len(example.steps) // 2]})

    register(Plugin())
    options = evaluation.Options(dataset="robothow", data_dir=DATA / "robothow", out=tmp_path, planners=["half"],
                                 metrics=["lcs"], limit=3)
    result = evaluation.evaluate(options)
    assert result["summary"]["half"]["tasks"] == 3
    assert 0.3 < result["summary"]["half"]["lcs"] <= 0.5  # half the reference, in order, over the longer plan


def test_hook_register_scenes(register):
    graph = {"nodes": [{"id": 1, "class_name": "character"}], "edges": []}

    class Plugin:
        @hookimpl
        def register_scenes(self, register):
            register("tiny", lambda: graph)
            register("broken", lambda: {"nodes": "none"})

    register(Plugin())
    assert plugins.scene("tiny") is graph
    with pytest.raises(PlanKGError, match="scene 'broken' is not a VirtualHome graph"):
        plugins.scene("broken")


def test_hook_register_step_selectors(register):
    from dataclasses import dataclass

    from plan_kg.datasets import Example
    from plan_kg.options import Options, option
    from plan_kg.settings import Settings

    @dataclass(frozen=True)
    class FirstOptions(Options):
        skip: int = option(0, "Program steps to pass over first.")

    class FirstProgramStep:
        """A selector with an option of its own: the first program step it has not used, after ``skip``."""

        options = FirstOptions

        def __init__(self, options: FirstOptions):
            self.skip = options.skip

        def choose(self, context, steps):
            left = [s for p in context.programs for s in p.steps if s not in steps][self.skip:] or [context.done]
            return Choice([Scored(left[0], 1.0, {"source": "program"})])

    class Plugin:
        @hookimpl
        def register_step_selectors(self, register):
            register("first", FirstProgramStep)

    register(Plugin())
    assert plugins.step_selectors()["first"] is FirstProgramStep
    # Its option comes from the planner's settings like any other (-o skip 1 gives the string "1").
    settings = Settings.resolve(plugins.step_selectors(), selector="first", skip="1")
    assert settings.selector == FirstOptions(skip=1) and settings.flat()["skip"] == 1
    assert ("selector first", "skip", 0) in [(d.owner, d.name, d.default) for d in plugins.declared_options()]
    written = write_plan("Cook", Script(), None, [], programs=[Example("p", "Cook", ["walk to kitchen", "cook"])],
                         selector=FirstProgramStep(settings.selector), max_steps=4)
    assert written.steps == ["cook"] and written.stop_reason == "done"


def test_hook_register_commands(register, cli):
    def greet(name: str = typer.Argument("world")) -> None:
        """Say hello."""
        typer.echo(f"hello {name}")

    group = typer.Typer()
    group.command("one")(lambda: typer.echo("one ran"))
    group.command("two")(lambda: typer.echo("two ran"))

    class Plugin:
        @hookimpl
        def register_commands(self, register):
            register("greet", greet)
            register("group", group)

    register(Plugin())
    result = cli("greet", "tester")
    assert result[:2] == (0, "hello tester\n"), result
    assert cli("group", "two")[:2] == (0, "two ran\n")
