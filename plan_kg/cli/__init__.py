"""The ``plan-kg`` command line. Commands only parse options, call the library and print."""

import importlib.metadata
import logging
import sys
import traceback

import typer
import typer.exceptions

from plan_kg.errors import PlanKGError
from plan_kg.plugins import commands as plugin_commands

_verbose = False


def _version(value: bool) -> None:
    if value:
        typer.echo(f"plan-kg {importlib.metadata.version('plan-kg')}")
        raise typer.Exit()


def make_app() -> typer.Typer:
    app = typer.Typer(
        name="plan-kg",
        help="Neuro-symbolic procedural planning over ConceptNet (PLAN).",
        no_args_is_help=True,
        pretty_exceptions_enable=False,
        add_completion=False,
    )

    @app.callback()
    def root(
        verbose: bool = typer.Option(False, "--verbose", "-v", help="Show debug logging and tracebacks."),
        version: bool = typer.Option(
            False, "--version", callback=_version, is_eager=True, help="Show the version and exit."
        ),
    ) -> None:
        global _verbose
        _verbose = verbose
        if verbose:
            logging.getLogger("plan_kg").setLevel(logging.DEBUG)

    # The built-in commands are plugins too (plan_kg/plugins/cli.py), registered first.
    for name, command in plugin_commands().items():
        if isinstance(command, typer.Typer):
            app.add_typer(command, name=name)
        else:
            app.command(name)(command)
    return app


OPTION_FLAGS = ("-o", "--option")
PAIR = "\x1f"  # joins KEY and VALUE of ``-o KEY VALUE`` into the one value Typer's list options take


def pair_options(args: list[str]) -> list[str]:
    """``-o KEY VALUE`` as one argument, ``-o KEY<PAIR>VALUE``: Typer has no option of two values that repeats
    (click's ``nargs=2, multiple=True``). ``plan_kg.cli.plan.backend_options`` splits them again."""
    paired: list[str] = []
    i = 0
    while i < len(args):
        if args[i] == "--":
            return paired + args[i:]
        if args[i] in OPTION_FLAGS and i + 2 < len(args) and not args[i + 1].startswith("-"):
            paired += [args[i], f"{args[i + 1]}{PAIR}{args[i + 2]}"]
            i += 3
            continue
        paired.append(args[i])
        i += 1
    return paired


def _setup_logging() -> None:
    logger = logging.getLogger("plan_kg")
    if not logger.handlers:
        handler = logging.StreamHandler(sys.stderr)
        handler.setFormatter(logging.Formatter("%(levelname_word)s: %(message)s"))
        handler.addFilter(_add_level_word)
        logger.addHandler(handler)
        logger.propagate = False
    logger.setLevel(logging.WARNING)


def _add_level_word(record: logging.LogRecord) -> bool:
    record.levelname_word = record.levelname.capitalize()
    return True


def _error(message: str) -> None:
    # One line, always: a multi-line message is folded so scripts can rely on it.
    print("Error: " + " ".join(str(message).split()), file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    global _verbose
    _verbose = False
    _setup_logging()
    try:
        args = pair_options(sys.argv[1:] if argv is None else list(argv))
        result = make_app()(args=args, prog_name="plan-kg", standalone_mode=False)
        if result == 130:  # Typer turns Ctrl-C into a silent exit code 130
            _error("interrupted")
        return result if isinstance(result, int) else 0
    except typer.Exit as stop:
        return stop.exit_code
    except (typer.Abort, KeyboardInterrupt):
        _error("interrupted")
        return 130
    except typer.exceptions.TyperException as error:  # usage errors: bad option, missing argument
        if error.format_message():  # empty when no command was given and the help was shown
            _error(error.format_message())
        return error.exit_code
    except PlanKGError as error:
        if _verbose:
            traceback.print_exc()
        _error(str(error))
        return 1
    except Exception as error:  # the last line of defence: never a traceback unless asked for
        if _verbose:
            traceback.print_exc()
        _error(f"{type(error).__name__}: {error}")
        return 1
