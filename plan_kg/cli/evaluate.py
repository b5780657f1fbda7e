"""``plan-kg evaluate``: planners over a dataset's tasks; plans, per-task metrics and a summary in --out."""

from pathlib import Path
from typing import Annotated

import typer

from plan_kg.cli.output import err_console, print_json
from plan_kg.cli.settings import OPTION_HELP, split_options
from plan_kg.errors import PlanKGError
from plan_kg.settings import ABLATIONS

PLANNERS_HELP = ("A planner plugin, repeatable (default: plan, llmap, vanilla); plan-kg plugins lists them all, "
                 "plan-NAME for each ablation NAME among them.")


def evaluate(
    dataset: str = typer.Option(..., help="robothow, wikihow, or a dataset plugin's name."),
    out: Annotated[Path, typer.Option(help="Folder for plans.jsonl, metrics.csv, summary.md; a rerun resumes.")] = ...,  # type: ignore[assignment]  # noqa: E501
    data: Annotated[Path | None, typer.Option(
        "--data", help="The dataset folder, PLAN release layout (default: \\[datasets] NAME in config.toml).")] = None,
    setting: str = typer.Option("original", help="original, initial_configuration, intermediate_step, final_goal."),
    planner: Annotated[list[str] | None, typer.Option("--planner", help=PLANNERS_HELP)] = None,
    ablation: Annotated[list[str] | None, typer.Option(
        "--ablation", help=f"Adds planner plan-NAME, repeatable: {', '.join(ABLATIONS)}.")] = None,
    metric: Annotated[list[str] | None, typer.Option("--metric", help="A metric; repeat (default: all five).")] = None,
    limit: int = typer.Option(None, help="Only the first N tasks."),
    skip: int = typer.Option(0, help="Leave out the first N tasks (with --limit: tasks N+1 to LIMIT), to split a "
                             "long run or finish one begun elsewhere; the pool stays the whole dataset's."),
    seed: int = typer.Option(0, help="Seed of the sampling planners (llmap) and of constructed counterfactual "
                             "tasks; the greedy ones (plan and its ablations, vanilla, chain) plan alike "
                             "whatever the seed."),
    constructed: bool = typer.Option(
        False, "--constructed", help="Build the counterfactual tasks with --seed instead of the shipped ones."
    ),
    backend: str = typer.Option(None, help="Generation backend (default: hf)."),
    model: str = typer.Option(None, help="Model name or path for the backend."),
    option: Annotated[list[str] | None, typer.Option(
        "--option", "-o", metavar="KEY VALUE", help=OPTION_HELP)] = None,
    jobs: int = typer.Option(1, help="Plan in N worker processes at once (each loads the model once, one thread)."),
    unseen: float = typer.Option(None, help="The unseen-task setting: keep out of the pool (exemplars, voters, "
                                 "nearest-task, ...) every task whose name is at least this cosine-similar to the "
                                 "task under test, and every program nearly equal to its reference."),
    json_output: bool = typer.Option(False, "--json", help="Print the summary as JSON."),
) -> None:
    """Evaluate planners on RobotHow or WikiHow with the paper's metrics (--ablation adds plan-<ablation>)."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from plan_kg.evaluation import Options
    from plan_kg.evaluation import evaluate as run

    if limit is not None and limit < 1:
        raise PlanKGError("--limit must be at least 1")
    if skip < 0:
        raise PlanKGError("--skip must be 0 or more")
    if limit is not None and skip >= limit:
        raise PlanKGError("--skip must be less than --limit")
    if jobs < 1:
        raise PlanKGError("--jobs must be at least 1")
    if unseen is not None and not 0 < unseen <= 1:
        raise PlanKGError("--unseen must be a cosine in (0, 1]")
    settings, backend_options = split_options(option)
    options = Options(dataset=dataset, out=out, data_dir=data, setting=setting, limit=limit, skip=skip, seed=seed,
                      constructed=constructed, backend=backend, model=model, jobs=jobs, unseen=unseen,
                      settings=settings, backend_options=backend_options)
    if planner:
        options.planners = list(planner)
    if ablation:
        options.ablations = list(ablation)
    if metric:
        options.metrics = list(metric)
    bar = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                   console=err_console, transient=True)
    task_ids: list = []

    def progress(done: int, total: int, description: str) -> None:
        # Started on the first report, so an early error prints alone.
        if not task_ids:
            bar.start()
            task_ids.append(bar.add_task("evaluating", total=total))
        bar.update(task_ids[0], completed=done, total=total, description=description[:60])

    try:
        result = run(options, progress)
    finally:
        if task_ids:  # stopping a bar never started still prints a blank line
            bar.stop()
    if json_output:
        print_json(result)
        return
    typer.echo((out / "summary.md").read_text(encoding="utf-8"), nl=False)  # markdown, unwrapped
    err_console.print(f"Plans, per-task metrics and the summary are in {out}")
