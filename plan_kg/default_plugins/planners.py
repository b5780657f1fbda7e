"""The built-in planners of ``plan-kg evaluate``: PLAN, its ablations, plan-paper and plan-execute, and the
baselines (llmap, vanilla, chain, nearest-task, nearest-program, second-human, reference).

Each factory gets the evaluation's ``plan_kg.evaluation.EvaluationContext`` and returns a function from a
task (``plan_kg.datasets.Example``) to ``{"steps": [...], "trace": {...}, "timings": {...}}``.
"""

from functools import partial

from plan_kg import config
from plan_kg.datasets import Example
from plan_kg.hookspecs import hookimpl

CHAIN_EXEMPLARS = 1  # the most similar shipped exemplar; [baselines] chain_exemplars in config.toml


def plan(context, changes: dict | None = None, scene_only: bool = False):
    """PLAN with ``changes`` to its settings (an ablation, the simulator in the loop). With the simulator, each
    step runs in the task's environment, or with ``scene_only`` in the bare scene, as ``plan --execute`` does."""
    from plan_kg.evaluation import plan_result
    from plan_kg.execution.metrics import task_environment

    base = context.plan_planner()
    planner = base.with_settings(**changes) if changes else base
    retrieval, voting = planner.settings.exemplar_retrieval, planner.settings.consensus.voting
    # The pool's embeddings are made before any plan is timed (the text of WikiHow's pool takes minutes).
    for by in {retrieval.retrieve_by} | ({"program"} if voting else set()):
        context.pool().embedded(by)

    def run_plan(example: Example) -> dict:
        # With the simulator, each step runs in the task's environment, the one the metrics judge in.
        task_scene = planner.settings.execution.execute and not scene_only
        environment = task_environment(tuple(example.steps)) if task_scene else None
        return plan_result(planner.plan(example.task, retriever=context.retriever(example), environment=environment))

    return run_plan


def plan_paper(context):
    """The paper's method as the earlier tables ran it: the nearest other task's program as the one exemplar
    (LLMaP's), free generation translated to the nearest admissible step."""
    from plan_kg.evaluation import plan_result
    from plan_kg.settings import PRESETS

    paper = context.plan_planner().with_settings(**PRESETS["paper"])
    return lambda example: plan_result(paper.plan(example.task, exemplar=context.exemplar(example)))


def _limits(base) -> dict:
    return {"max_steps": base.settings.selection.max_steps, "threshold": base.settings.selection.threshold}


def vanilla(context):
    from plan_kg import baselines

    base = context.plan_planner()
    admissible, seed, done, limits = base.admissible(), context.options.seed, base.domain.done, _limits(base)
    return lambda example: baselines.vanilla(example, base.backend, admissible, done=done, seed=seed, **limits)


def chain(context):
    from plan_kg import baselines

    base = context.plan_planner()
    admissible, seed, done, limits = base.admissible(), context.options.seed, base.domain.done, _limits(base)
    count = int(config.setting("baselines", "chain_exemplars", None, CHAIN_EXEMPLARS))
    chains = baselines.Pool(context.dataset.chain_exemplars(), context.translator())
    return lambda example: baselines.chain(example, base.backend, admissible, chains.nearest(example, count),
                                           done=done, seed=seed, **limits)


def llmap(context):
    from plan_kg import baselines

    base = context.plan_planner()
    admissible, seed, done = base.admissible(), context.options.seed, base.domain.done
    settings = baselines.LLMaPSettings.resolve()

    def run_llmap(example: Example) -> dict:
        return baselines.llmap(example, base.backend, admissible, context.nearest(example), settings=settings,
                               max_steps=base.settings.selection.max_steps, done=done, seed=seed)

    return run_llmap


def nearest_task(context, by: str = "task"):
    from plan_kg import baselines

    return lambda example: baselines.nearest_task(example, context.pool(), by=by)


def second_human(context):
    from plan_kg import baselines

    return lambda example: baselines.second_human(example, context.pool())


def reference(context):
    """The task's own reference program: the ceiling of the execution metrics."""
    return lambda example: {"steps": list(example.steps)}


@hookimpl
def register_planners(register):
    from plan_kg.settings import ABLATIONS

    register("plan", plan)
    register("plan-execute", partial(plan, changes={"execute": True}))  # docs/execution.md
    register("plan-execute-scene", partial(plan, changes={"execute": True}, scene_only=True))
    register("plan-paper", plan_paper)
    for name, changes in ABLATIONS.items():
        register(f"plan-{name}", partial(plan, changes=changes))
    register("llmap", llmap)
    register("vanilla", vanilla)
    register("chain", chain)
    register("nearest-task", nearest_task)
    register("nearest-program", partial(nearest_task, by="program"))
    register("second-human", second_human)
    register("reference", reference)
