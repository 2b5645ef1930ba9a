"""The ``shaketable`` command line.

Each sub-command lives in a module of this package next to the part of the
library it drives. Errors raised for bad input (:class:`~shaketable.errors.ShaketableError`)
and unreadable files end the command with a one-line message on stderr and a
non-zero exit status, never a traceback.
"""

from __future__ import annotations

import importlib
import sys

import click

from ..errors import ShaketableError

_COMMAND_MODULES = ("params", "linearize", "figure", "record", "design", "simulate", "paper")


class _Group(click.Group):
    def invoke(self, ctx: click.Context):
        try:
            return super().invoke(ctx)
        except (ShaketableError, OSError) as exc:
            click.echo(f"shaketable: error: {exc}", err=True)
            sys.exit(1)


@click.group(cls=_Group)
@click.version_option(package_name="shaketable")
def main() -> None:
    """Design and simulate the control system of a centrifuge shaking table."""


for _name in _COMMAND_MODULES:
    try:
        _module = importlib.import_module(f"{__name__}.{_name}")
    except ModuleNotFoundError as _exc:  # a command whose module is not written yet
        if _exc.name != f"{__name__}.{_name}":
            raise
        continue
    main.add_command(_module.command)
