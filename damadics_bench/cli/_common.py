"""What every command shares: the consoles, the error-to-exit-code mapping, one progress-bar factory and the
``NAME=VALUE`` parameter syntax. Only typer and rich are imported here, so ``damadics --help`` stays fast."""

from __future__ import annotations

import functools
import json
from enum import Enum

import typer
from typer.core import TyperCommand, TyperGroup
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, Progress, ProgressColumn, TextColumn, TimeElapsedColumn

# Printed text is text: markup only where a call asks for it, so that "[s]" or a path like "runs[2]" stays as it is.
err = Console(stderr=True, soft_wrap=True, markup=False)
out = Console(soft_wrap=True, markup=False)
_state = {"debug": False}


def _print_version(value: bool) -> None:
    if value:
        from .. import __version__

        out.print(f"damadics-bench {__version__}", highlight=False)
        raise typer.Exit()


def options(
    debug: bool = typer.Option(False, "--debug", help="Show the full traceback on errors."),
    version: bool = typer.Option(False, "--version", callback=_print_version, is_eager=True,
                                 help="Print the version and exit."),
):
    """DAMADICS actuator benchmark: simulate the DABLib v1.22 valve actuator and its 19 faults."""
    _state["debug"] = debug


def _as_text(param) -> None:
    """A parameter's help shown as written (rich would read "[s]" as a tag), and a flag shown without a value
    type: it takes none."""
    if param.help:
        param.help = escape(param.help)
    if getattr(param, "is_flag", False) and param.metavar is None:
        param.metavar = ""


class _TextHelp:
    """Help pages as text: the command's and its parameters' help strings escaped for rich, flags without a type."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        if self.help:
            self.help = escape(self.help)
        for param in self.params:
            _as_text(param)

    def get_help_option(self, ctx):
        option = super().get_help_option(ctx)
        if option is not None:
            option.metavar = ""  # --help is a flag too
        return option


class Command(_TextHelp, TyperCommand):
    pass


class Group(_TextHelp, TyperGroup):
    pass


def _labels(fn) -> dict[str, str]:
    """{parameter name: how the command line spells it}: an option's first long flag (``--out``), an argument's
    name in words."""
    import inspect
    import typing

    from typer.models import OptionInfo

    labels = {}
    for name, par in inspect.signature(fn).parameters.items():
        infos = [par.default, *getattr(par.annotation, "__metadata__", ())]
        if isinstance(par.annotation, str):  # postponed annotations: Annotated metadata only once resolved
            try:
                infos += getattr(typing.get_type_hints(fn, include_extras=True).get(name), "__metadata__", ())
            except Exception:  # noqa: BLE001 - a label is a nicety
                pass
        flags = [d for info in infos if isinstance(info, OptionInfo) for d in (info.param_decls or ())
                 if d.startswith("--")]
        labels[name] = flags[0].split("/")[0] if flags else name.replace("_", " ")
    return labels


def _refuse_broken_links(kwargs: dict, labels: dict[str, str]) -> None:
    """One message, before any work, for a path given on the command line (to read or to write) whose symbolic
    links lead nowhere: a loop of links, or a link to nothing (see :func:`damadics_bench._files.link_problem`)."""
    import os

    from .._files import link_problem
    from ..errors import DamadicsError

    for name, value in kwargs.items():
        for item in value if isinstance(value, (list, tuple)) else (value,):
            if not isinstance(item, (str, os.PathLike)) or not str(item):
                continue
            problem = link_problem(item)
            if problem is not None:
                raise DamadicsError(f"{labels.get(name, name)} {item}: {problem}")


def guard(fn):
    """Turn a DamadicsError into one message on stderr and its exit code (1 bad input, 3 regression); Ctrl-C
    into exit code 130. A path argument whose symbolic links lead nowhere is refused first."""
    from ..errors import DamadicsError

    labels = _labels(fn)

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            _refuse_broken_links(kwargs, labels)
            return fn(*args, **kwargs)
        except DamadicsError as exc:
            if _state["debug"]:
                raise
            err.print(f"[bold red]error:[/] {escape(str(exc))}", highlight=False, markup=True, soft_wrap=True)
            raise typer.Exit(exc.exit_code) from None
        except KeyboardInterrupt:
            err.print("interrupted")
            raise typer.Exit(130) from None

    return wrapper


def progress(*columns: ProgressColumn | str) -> Progress:
    """A progress bar on stderr: the task's description, a bar, ``columns``, the elapsed time. It is drawn only
    on a terminal and disappears when done."""
    middle = [TextColumn(c) if isinstance(c, str) else c for c in columns]
    return Progress(TextColumn("{task.description}"), BarColumn(), *middle, TimeElapsedColumn(), console=err,
                    transient=True, disable=not err.is_terminal)


class ExecutorName(str, Enum):
    """Where the work runs: ``--executor``."""

    local = "local"
    dask = "dask"


#: The help of every ``--jobs``: 0 is all cores, in every command.
JOBS_HELP = "Worker processes (0: one per CPU core, or $DAMADICS_JOBS when set)."


def out_option(help: str, required: bool = True):
    """The ``--out``/``-o`` option of every command that writes."""
    return typer.Option(... if required else None, "--out", "-o", help=help)


def print_table(table, console: Console | None = None) -> None:
    """Print a rich table whole: at the console's width when it fits, else as wide as it needs (a terminal wraps
    the long lines; a pipe or a log gets them as they are), so that no cell is cut short. Off a terminal rich
    assumes 80 columns (or $COLUMNS); a cell may wrap at a space, never lose characters."""
    from rich.measure import Measurement

    console = console or out
    for column in table.columns:
        column.overflow = "fold"
    need = Measurement.get(console, console.options.update_width(1 << 16), table).minimum
    width = console.width
    if need <= width:
        console.print(table)
        return
    console.width = need
    try:
        console.print(table)
    finally:
        console.width = width


def parse_params(pairs: list[str]) -> dict:
    """``NAME=VALUE`` pairs as a dict, each VALUE read as JSON where it is JSON (numbers, true, null, lists,
    quoted strings), else kept as text (so a path needs no quotes)."""
    params = {}
    for pair in pairs:
        name, sep, text = pair.partition("=")
        if not sep or not name.strip():
            raise typer.BadParameter(f"expected NAME=VALUE, got {pair!r}", param_hint="--param")
        try:
            params[name.strip()] = json.loads(text)
        except json.JSONDecodeError:
            params[name.strip()] = text
    return params
