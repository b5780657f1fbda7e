"""Printing for people (rich tables) and for machines (``--json``)."""

import json
import sys
from collections.abc import Sequence

from rich.console import Console
from rich.table import Table

console = Console()
# Progress bars and notes go to stderr, so stdout stays clean for --json and pipes.
err_console = Console(stderr=True)


def print_json(data) -> None:
    sys.stdout.write(json.dumps(data, indent=2, ensure_ascii=False) + "\n")


def print_table(title: str | None, columns: list[str], rows: Sequence[Sequence]) -> None:
    table = Table(title=title)
    for column in columns:
        table.add_column(column)
    for row in rows:
        table.add_row(*(str(cell) for cell in row))
    console.print(table)
