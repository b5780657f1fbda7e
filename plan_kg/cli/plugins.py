"""``plan-kg plugins``: every plugin, its hooks and what it registered."""

import typer

from plan_kg import plugins
from plan_kg.cli.output import print_json, print_table


def list_plugins(json_output: bool = typer.Option(False, "--json", help="Print JSON.")) -> None:
    """List the installed plugins, their hooks and what each registered."""
    listing = plugins.listing()
    if json_output:
        print_json({"plugins": listing})
        return
    rows = [
        [
            item["name"],
            item["version"],
            "yes" if item["builtin"] else "no",
            "; ".join(f"{kind}: {', '.join(names)}" for kind, names in item["registered"].items() if names),
        ]
        for item in listing
    ]
    print_table("plan-kg plugins", ["plugin", "version", "built-in", "registered"], rows)
