"""``plan-kg import conceptnet``, ``plan-kg kg stats`` and ``plan-kg subgraph``."""

from pathlib import Path

import typer
from rich.progress import BarColumn, DownloadColumn, Progress, TextColumn, TimeRemainingColumn

from plan_kg import config
from plan_kg.cli.output import console, err_console, print_json, print_table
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


def task_entities(task: str) -> list[str]:
    """The seed texts of a task: the planner's entity parser (``plan_kg.parsing.entities``), the one place
    to swap it."""
    from plan_kg import parsing

    return parsing.entities(task)


def subgraph(
    task: str = typer.Argument(..., help="The task, e.g. 'Watch TV'."),
    hops: int = typer.Option(None, help="Hops from each entity, 1 to 3 (default 3)."),
    top_k: int = typer.Option(None, help="Edges kept per hop and entity (default 10)."),
    relations: str = typer.Option(None, help="Relations to follow, comma-separated, or * (default: household)."),
    store: str = typer.Option(None, help=STORE_HELP),
    db: str = typer.Option(None, help=DB_HELP),
    json_output: bool = typer.Option(False, "--json", help="Print JSON."),
) -> None:
    """Show the task's entities and the part of the graph around them that the planner would use."""
    from plan_kg.knowledge import HOUSEHOLD_RELATIONS

    chosen = _relations(relations) or list(HOUSEHOLD_RELATIONS)
    entities = task_entities(task)
    graph = open_cli_store(store, db)
    try:
        found = graph.find_concepts(entities)
        seeds = list(dict.fromkeys(concept for concept in found.values() if concept))
        edges = graph.subgraph(
            seeds,
            relations=None if "*" in chosen else chosen,
            hops=config.setting("plan", "hops", hops, 3),
            top_k=config.setting("plan", "top_k", top_k, 10),
        )
    finally:
        graph.close()
    result = {
        "task": task,
        "entities": entities,
        "concepts": found,
        "edges": [
            {"head": e.head, "relation": e.relation, "tail": e.tail, "weight": e.weight, "hop": e.hop, "seed": e.seed}
            for e in edges
        ],
    }
    if json_output:
        print_json(result)
        return
    mapped = ", ".join(f"{entity} -> {concept or '-'}" for entity, concept in found.items())
    print_table(
        f"{len(edges)} edges around: {mapped}",
        ["seed", "hop", "head", "relation", "tail", "weight"],
        [[e.seed, e.hop, e.head, e.relation, e.tail, e.weight] for e in edges],
    )
