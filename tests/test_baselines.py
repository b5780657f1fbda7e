"""The baselines: retrieval from the pool, the chain prompt, and every LM planner wired to a real (tiny) model."""

import json

import pytest
from conftest import build_tiny_gpt2, write_layout

from plan_kg import plugins
from plan_kg.baselines import LLMaPSettings, Pool, chain_prompt
from plan_kg.datasets import ChainExemplar, Example
from plan_kg.errors import PlanKGError

PROGRAMS = [
    Example("p0", "Watch TV", ["Walk to living room", "Switch on television"]),
    Example("p1", "Watch TV", ["Find remote control", "Switch on television"]),
    Example("p2", "Watch movie", ["Walk to living room", "Find television", "Switch on television"]),
    Example("p3", "Wash dishes", ["Walk to kitchen", "Grab plate"]),
]


@pytest.fixture(scope="module")
def pool():
    return Pool(PROGRAMS, plugins.translator())


def test_nearest_never_offers_the_task_under_test(pool):
    [nearest] = pool.nearest(Example("t", "Watch TV", []))
    assert nearest.id == "p2"
    assert [e.task for e in pool.nearest(Example("t", "Watch TV", []), k=5)] == ["Watch movie", "Wash dishes"]


def test_nearest_never_offers_the_sources_of_a_variant(pool):
    variant = Example("v", "Watch TV and Wash dishes", [], ("Watch TV", "Wash dishes"))
    assert [e.task for e in pool.nearest(variant, k=5)] == ["Watch movie"]


def test_nearest_by_program_text_finds_a_task_named_otherwise():
    """A pool task whose name says little ("Relax") but whose program is about the task's object."""
    pool = Pool([PROGRAMS[3], Example("p4", "Turn off the lights", ["Walk to bedroom", "Switch off light"]),
                 Example("p5", "Relax", ["Walk to living room", "Sit on sofa", "Switch on television"])],
                plugins.translator())
    task = Example("t", "Turn on the television", [])
    assert pool.nearest(task, by="task")[0].task != "Relax"
    assert pool.nearest(task, by="program")[0].task == "Relax"
    with pytest.raises(PlanKGError, match="unknown retrieve_by 'steps'"):
        pool.nearest(task, by="steps")


def test_the_graphs_words_steer_retrieval_but_not_what_is_kept_out():
    """"Press a shirt" is nearer "Fold the laundry" by name; with the graph's word for it (iron), ironing."""
    programs = [Example("a", "Fold the laundry", ["Grab clothes shirt"]), Example("b", "Use the iron", ["Find iron"]),
                Example("c", "Press a shirt", ["Find iron"])]
    pool = Pool(programs, plugins.translator())
    task = Example("t", "Press a shirt", [])
    assert pool.nearest(task)[0].task == "Fold the laundry"
    assert pool.nearest(task, about="iron", weight=1.0)[0].task == "Use the iron"
    assert "Press a shirt" not in [p.task for p in pool.nearest(task, k=3, about="iron", weight=1.0)]
    assert pool.nearest(task, about="iron", weight=0.0)[0].task == "Fold the laundry"


def test_second_human_differs_from_the_reference(pool):
    assert pool.second_human(Example("t", "Watch TV", PROGRAMS[0].steps)) == PROGRAMS[1].steps
    assert pool.second_human(Example("t", "Wash dishes", PROGRAMS[3].steps)) is None
    assert pool.second_human(Example("v", "Watch TV in bedroom", PROGRAMS[0].steps, ("Watch TV",))) is None


def test_chain_prompt_puts_the_reasons_before_the_steps():
    exemplar = ChainExemplar("c", "Cook some food", ["Walk to kitchen", "Switch on stove"], chain="Cooking needs heat.")
    assert chain_prompt([exemplar]) == (
        "Task: Cook some food\nReasoning: Cooking needs heat.\nStep 1: Walk to kitchen\nStep 2: Switch on stove"
    )


def test_llmap_settings_follow_the_paper_and_the_config(plan_kg_home):
    assert LLMaPSettings.resolve() == LLMaPSettings(samples=10, beta=0.3, cutoff=0.8)
    plan_kg_home.mkdir(parents=True, exist_ok=True)
    (plan_kg_home / "config.toml").write_text("[llmap]\nbeta = 0.5\nsamples = 4\n", encoding="utf-8")
    assert (LLMaPSettings.resolve().beta, LLMaPSettings.resolve().samples) == (0.5, 4)


@pytest.mark.slow
def test_every_lm_planner_runs_on_a_real_model(cli, tmp_path, plan_kg_home):
    """No mock: a randomly initialised two-layer GPT-2 through the hf backend, the translator, the store."""
    model = build_tiny_gpt2(tmp_path / "tiny-gpt2")
    data = write_layout(
        tmp_path / "data",
        ["Task: Watch TV\nStep 1: Walk to living room\nStep 2: Switch on television"],
        ["Task: Watch movie\nStep 1: Walk to living room\nStep 2: Find television"],
        steps=["walk to living room", "switch on television", "find television", "Done"],
    )
    (data / "chain_of_thought_exemplars.json").write_text(json.dumps({"exemplars": {"other": [
        {"task": "Read book", "program": "Step 1: Find book\nStep 2: Read book", "program_chain": "Books are read."}
    ]}}), encoding="utf-8")
    # Keep every step: random weights write noise, which the translation still maps to an admissible step.
    plan_kg_home.mkdir(parents=True, exist_ok=True)
    (plan_kg_home / "config.toml").write_text(
        "[plan]\nmax_steps = 2\nthreshold = -1.0\nhops = 1\n[llmap]\nsamples = 2\ncutoff = -100.0\n", encoding="utf-8"
    )
    out = tmp_path / "out"
    code, stdout, err = cli(
        "evaluate", "--dataset", "robothow", "--data", data, "--backend", "hf", "--model", model, "--planner", "plan",
        "--planner", "vanilla", "--planner", "llmap", "--planner", "chain", "--ablation", "no-symbolic",
        "--out", out, "--json", "--metric", "sbleu",
    )
    assert code == 0, err
    summary = json.loads(stdout)["summary"]
    assert list(summary) == ["plan", "plan-no-symbolic", "vanilla", "llmap", "chain"]
    admissible = {"walk to living room", "switch on television", "find television"}
    for line in (out / "plans.jsonl").read_text(encoding="utf-8").splitlines():
        record = json.loads(line)
        assert record["error"] is None, record
        assert set(record["steps"]) <= admissible and len(record["steps"]) <= 2
        assert record["trace"]["stop_reason"]
    records = {json.loads(line)["planner"]: json.loads(line) for line in (out / "plans.jsonl").open()}
    assert records["llmap"]["trace"]["exemplar"] == "Watch movie"
    assert records["chain"]["trace"]["exemplars"] == ["Read book"]
    assert records["plan-no-symbolic"]["trace"]["settings"]["symbolic"] is False
