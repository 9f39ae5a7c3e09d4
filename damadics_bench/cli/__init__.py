"""The ``damadics`` command line: argument handling and printing only; the work is in the library.

One module per command group, each with a ``register(app)``; this root imports them (never the reverse) and wraps
every command once in the error-to-exit-code mapping of :func:`._common.guard`. Nothing heavier than typer and rich
is imported before a command runs.
"""

from __future__ import annotations

from typing import Optional

import typer

from . import _common, calibrate, evaluate, generate, inspect, plant, simulate

app = typer.Typer(
    help="DAMADICS actuator benchmark: simulate the DABLib v1.22 valve actuator and its 19 faults.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    cls=_common.Group,
)
app.callback()(_common.options)


class _Guarded:
    """``app`` as the leaves see it: every command they register is guarded."""

    def command(self, *args, **kwargs):
        kwargs.setdefault("cls", _common.Command)
        return lambda fn: app.command(*args, **kwargs)(_common.guard(fn))


for _leaf in (simulate, generate, inspect, evaluate, calibrate, plant):
    _leaf.register(_Guarded())
app.add_typer(plant.suite_app, name="suite")


def main(argv: Optional[list[str]] = None):
    app(args=argv, prog_name="damadics")
