"""``plan-kg options``: every setting, step selector option and backend option, with its default and help; and
the ablations and presets, the named sets of changes to them."""

from dataclasses import asdict

import typer

from plan_kg import plugins
from plan_kg.cli.output import print_json, print_table


def list_options(json_output: bool = typer.Option(False, "--json", help="Print JSON.")) -> None:
    """List every option: the stages' settings, the step selectors' and backends' options, and the ablations."""
    from plan_kg.settings import ABLATIONS, PRESETS

    declared = plugins.declared_options()
    if json_output:
        print_json(listing())
        return
    print_table("plan-kg options (-o KEY VALUE, \\[plan] or \\[backends.NAME] in config.toml)",
                ["owner", "option", "default", "type", "kind", "help"],
                [[item.owner, item.name, item.default, item.type, "experiment" if item.experiment else "",
                  item.help] for item in declared])
    changes = {**{f"--ablation {name}": change for name, change in ABLATIONS.items()},
               **{f"--preset {name}": change for name, change in PRESETS.items()}}
    print_table("Ablations and presets", ["name", "settings"],
                [[name, ", ".join(f"{key}={value}" for key, value in change.items())]
                 for name, change in changes.items()])


def listing() -> dict:
    """What ``options --json`` prints (``plan-kg serve`` answers ``/v1/options`` with it too)."""
    from plan_kg.settings import ABLATIONS, PRESETS

    return {"options": [asdict(item) for item in plugins.declared_options()], "ablations": ABLATIONS,
            "presets": PRESETS}
