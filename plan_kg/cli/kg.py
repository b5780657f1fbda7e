"""``plan-kg import conceptnet``, ``plan-kg kg stats`` and ``plan-kg subgraph``."""

from dataclasses import asdict
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.progress import BarColumn, DownloadColumn, Progress, TextColumn, TimeRemainingColumn

from plan_kg import config
from plan_kg.cli.output import console, err_console, print_json, print_table
from plan_kg.cli.settings import with_setting_options
from plan_kg.errors import PlanKGError

import_app = typer.Typer(help="Import knowledge into a graph store.", no_args_is_help=True)
kg_app = typer.Typer(help="Inspect the knowledge graph store.", no_args_is_help=True)

STORE_HELP = "Graph store: sqlite (default) or neo4j (settings from NEO4J_URI, NEO4J_USERNAME, ...)."
DB_HELP = "The sqlite store's file (default: PLAN_KG_HOME/conceptnet.sqlite)."


def open_cli_store(store: str | None, db: str | None):
    from plan_kg import plugins

    name = config.setting("store", "name", store, plugins.DEFAULT_STORE)
    if db is not None and name != "sqlite":
        raise PlanKGError(f"--db is for the sqlite store, not {name!r}")
    return plugins.store(name, db=db)


def describe(store) -> str:
    return f"{store.name}:{getattr(store, 'path', None) or getattr(store, 'uri', '')}"


def _relations(option: str | None):
    if option is None:
        return None
    names = [name.strip() for name in option.split(",") if name.strip()]
    if not names:
        raise PlanKGError("--relations needs relation names, e.g. AtLocation,UsedFor (or * for all)")
    return names


class _NoBar:
    """Stands in for the progress bar when stderr is not a terminal, so logs and tests get no bar residue."""

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def add_task(self, *args, **kwargs):
        return 0

    def update(self, *args, **kwargs):
        pass


def _bar():
    if not err_console.is_terminal:
        return _NoBar()
    return Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        DownloadColumn(),
        TimeRemainingColumn(),
        console=err_console,
        transient=True,
    )


def _fetch(source: str) -> Path:
    if not source.startswith(("http://", "https://")):
        return Path(source)
    from plan_kg.kg.conceptnet import download

    with _bar() as bar:
        task = bar.add_task("downloading", total=None)
        return download(
            source, config.home() / "downloads", lambda done, total: bar.update(task, completed=done, total=total)
        )


@import_app.command("conceptnet")
def import_conceptnet(
    source: str = typer.Argument(..., help="conceptnet-assertions-5.7.0.csv[.gz], a triples TSV, or an http(s) URL."),
    store: str = typer.Option(None, help=STORE_HELP),
    db: str = typer.Option(None, help=DB_HELP),
    lang: str = typer.Option("en", help="Keep edges whose two ends are in this language; 'all' keeps every one."),
    relations: str = typer.Option(
        None, help="Relations to keep, comma-separated, or * for all (default: all but the linguistic ones)."
    ),
    batch_size: int = typer.Option(10000, min=1, help="Edges per batch written to the store."),
    json_output: bool = typer.Option(False, "--json", help="Print JSON."),
) -> None:
    """Import ConceptNet into the graph store: all of it or nothing, with no duplicates."""
    from plan_kg.kg.conceptnet import import_file

    chosen = _relations(relations)
    path = _fetch(source)
    graph = open_cli_store(store, db)
    try:
        with _bar() as bar:
            task = bar.add_task("importing", total=None)
            summary = import_file(
                graph,
                path,
                lang=lang,
                relations=chosen,
                batch_size=batch_size,
                progress=lambda done, total: bar.update(task, completed=done, total=total),
            )
        summary["store"] = describe(graph)
    except KeyboardInterrupt:
        # Typer turns ^C into a silent exit 130; say what happened, since the store rolled back.
        raise PlanKGError("interrupted: nothing was imported, the store is as it was") from None
    finally:
        graph.close()
    if json_output:
        print_json(summary)
        return
    skipped = ", ".join(f"{count:,} {why}" for why, count in summary["skipped"].items())
    console.print(
        f"Imported {summary['edges_imported']:,} edges from {summary['rows_read']:,} rows in {summary['seconds']} s "
        f"({summary['rows_per_second']:,} rows/s, {summary['edges_per_second']:,} edges/s) into {summary['store']}; "
        f"skipped: {skipped}"
    )
    if summary["malformed_lines"]:
        console.print(f"First malformed lines: {', '.join(map(str, summary['malformed_lines']))}")


@kg_app.command("stats")
def stats(
    store: str = typer.Option(None, help=STORE_HELP),
    db: str = typer.Option(None, help=DB_HELP),
    json_output: bool = typer.Option(False, "--json", help="Print JSON."),
) -> None:
    """Count the concepts and edges of the graph store, by relation."""
    graph = open_cli_store(store, db)
    try:
        result = graph.stats()
    finally:
        graph.close()
    if json_output:
        print_json(result)
        return
    rows = [[name, f"{count:,}"] for name, count in result["relations"].items()]
    print_table(
        f"{result['nodes']:,} concepts, {result['edges']:,} edges",
        ["relation", "edges"],
        rows,
    )


def subgraph(
    task: str = typer.Argument(..., help="The task, e.g. 'Watch TV'."),
    domain: str = typer.Option(None, help="robothow, wikihow, open, or a JSON / text file of steps."),
    steps_file: str = typer.Option(None, help="The admissible steps file of a domain that needs one (wikihow)."),
    store: str = typer.Option(None, help=STORE_HELP),
    db: str = typer.Option(None, help=DB_HELP),
    option: Annotated[list[str] | None, typer.Option(
        "--option", "-o", metavar="KEY VALUE", help="A planner setting: -o domain_hints false.")] = None,
    json_output: bool = typer.Option(False, "--json", help="Print JSON."),
    **settings: Any,
) -> None:
    """Show what the planner retrieves for TASK: its entities, the subgraph the store returns, the edges kept
    after adaption, and the task's objects, goal steps and room, with the planner's own settings (no language
    model is loaded)."""
    from plan_kg import parsing, plugins
    from plan_kg.cli.settings import pairs

    task = parsing.normalize_task(task)
    given: dict[str, Any] = {**pairs(option), **{key: value for key, value in settings.items() if value is not None}}
    planner = plugins.get_planner(domain=domain, steps_file=steps_file, store=store,
                                  store_options={"db": db} if db else None, generation=False, **given)
    try:
        result = retrieved(planner, task)
    finally:
        planner.store.close()
    if json_output:
        print_json(result)
        return
    edges = result["edges"]
    mapped = ", ".join(f"{entity} -> {concept or '-'}" for entity, concept in result["concepts"].items())
    print_table(
        f"{len(edges)} edges around: {mapped or 'no known concept'}; {result['kept']} kept",
        ["seed", "hop", "head", "relation", "tail", "weight", "kept", "adapted"],
        [[e["seed"], e["hop"], e["head"], e["relation"], e["tail"], e["weight"], "yes" if e["kept"] else "",
          "" if e["adapted"] is None else f"{e['adapted']:.2f}"] for e in edges],
    )
    console.print(f"Task objects: {', '.join(result['objects']) or 'none'}; goal steps: "
                  f"{'; '.join(result['goals']) or 'none'}; room: {result['room'] or 'none'}")


with_setting_options(subgraph, stages=("subgraph", "adaption", "grounding"))


def retrieved(planner, task: str) -> dict:
    """What ``subgraph --json`` prints: the planner's stages up to grounding over ``task``, every edge of the
    subgraph with the kept ones marked, and the task's objects, goal steps and room (``plan-kg serve`` answers
    ``/v1/subgraph`` with it too)."""
    state = planner.run(task, until="grounding")
    kept = {a.edge: a for a in state.edges}
    edges = [{**asdict(edge), "kept": edge in kept, "cosine": kept[edge].cosine if edge in kept else None,
              "adapted": kept[edge].adapted if edge in kept else None} for edge in state.subgraph]
    return {"task": state.task, "entities": state.entities, "concepts": state.concepts, "seeds": state.seeds,
            "edges": edges, "kept": len(kept), "objects": state.objects, "object_steps": state.object_steps,
            "goals": state.goals, "room": state.room}
