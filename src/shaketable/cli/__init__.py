"""The ``shaketable`` command line.

Each sub-command lives in a module of this package next to the part of the
library it drives, imported only when that command runs (so ``shaketable
params`` does not load the controller or simulation stack). Every error ends
the command with one line on stderr, ``shaketable: error: ...``, and exit
status :data:`EXIT_ERROR`, never a traceback: bad input
(:class:`~shaketable.errors.ShaketableError`), unreadable or undecodable
files, an exhausted memory, and click's own usage errors (a missing argument,
a bad choice or type, an unknown option). An interrupt (Ctrl-C) ends it with
one line and :data:`EXIT_INTERRUPTED`.
"""

from __future__ import annotations

import contextlib
import gc
import importlib
import os
import sys

import click

from ..errors import ShaketableError

# The command line writes figures to files and never opens a window: matplotlib's file backend,
# whatever MPLBACKEND the user's environment holds (a bogus one would stop matplotlib's import).
os.environ["MPLBACKEND"] = "Agg"

#: Exit status of a command refused (bad input, click's usage errors included), and of one interrupted (Ctrl-C:
#: 128 + SIGINT, as a shell reports it).
EXIT_ERROR, EXIT_INTERRUPTED = 1, 130

#: The cyclic garbage collector's thresholds in a command's process (:func:`run`; Python's default ``(700, 10, 10)``).
GC_THRESHOLDS = (50_000, 20, 20)

#: Command name -> (module of this package defining ``command``, one-line help for ``shaketable --help``).
#: The help line is kept here so that listing the commands imports none of them.
COMMANDS = {
    "params": ("params", "Show the shaker's parameters (SI) and derived sizing quantities."),
    "linearize": ("linearize", "Linearise the plant (eqs. 9-10) about an operating point."),
    "figure": ("figure", "Draw one of the paper's figures (PNG and the CSV of its data)."),
    "record": ("record", "Read, report and plot strong-motion records."),
    "records": ("records", "Fetch and verify the paper's public strong-motion records (pinned by sha256)."),
    "design": ("design", "Design a registered controller and print its analysis."),
    "simulate": ("simulate", "Simulate the closed loop tracking a record."),
    "export": ("export", "Export a saved design as C for a real-time target, with golden vectors to check it."),
    "paper": ("paper", "Reproduce the paper's study (Tables 2-4, Figures 5-6)."),
    "capacity": ("capacity", "Can this shaker play this record at N g? Capacity, bandwidth and friction limits."),
    "size": ("size", "The smallest catalogue actuator, valve and supply that play these records at these g-levels."),
    "identify": ("identify", "Identify the machine from its test data: machine.toml with each parameter's 1-sigma."),
    "campaign": ("campaign", "Run a robustness Monte Carlo or sweep from a TOML spec (Dask, resumable)."),
    "score": ("score", "Score a shake a lab ran (its recorded response) against its target, as simulate scores."),
    "testsignal": ("testsignal", "Write an identification drive (noise or sweep) at a safe level for a lab to play."),
    "drive": ("drive", "Iterate a test day's drive by files: init a project, read each response, write the next."),
    "play": ("play", "Play a drive file through a simulated machine and write its response (rehearse a test day)."),
}


class _Group(click.Group):
    def list_commands(self, ctx: click.Context) -> list[str]:
        return list(COMMANDS)

    def get_command(self, ctx: click.Context, name: str):
        if name not in COMMANDS:
            return None
        return importlib.import_module(f"{__name__}.{COMMANDS[name][0]}").command

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        with formatter.section("Commands"):
            formatter.write_dl([(name, help_line) for name, (_, help_line) in COMMANDS.items()])

    def make_context(self, info_name, args, parent=None, **extra) -> click.Context:
        with _one_line_errors():  # the group's own options and command name
            return super().make_context(info_name, args, parent=parent, **extra)

    def invoke(self, ctx: click.Context):
        with _one_line_errors():  # the sub-command's options and arguments, then its run
            return super().invoke(ctx)


def _fail(message: str) -> None:
    """End the command with ``shaketable: error: MESSAGE`` (one line) on stderr and :data:`EXIT_ERROR`."""
    one_line = " ".join(part.strip() for part in str(message).splitlines() if part.strip())
    click.echo(f"shaketable: error: {one_line}", err=True)
    sys.exit(EXIT_ERROR)


def _usage_message(exc: click.ClickException) -> str:
    """Click's message for ``exc`` in the command line's style: lower case, the command and its help named."""
    message = exc.format_message().strip().rstrip(".")
    if message[:1].isupper() and message[1:2].islower():
        message = message[0].lower() + message[1:]
    ctx = getattr(exc, "ctx", None)
    return message if ctx is None else f"{message} (see '{ctx.command_path} --help')"


@contextlib.contextmanager
def _one_line_errors():
    """Within: every error a user can cause is one ``shaketable: error:`` line and :data:`EXIT_ERROR`; an interrupt
    one line and :data:`EXIT_INTERRUPTED`. Help asked for by giving a group no command stays help."""
    try:
        yield
    except click.exceptions.NoArgsIsHelpError:
        raise
    except click.ClickException as exc:
        _fail(_usage_message(exc))
    except (ShaketableError, OSError, UnicodeError) as exc:
        _fail(str(exc))
    except MemoryError:
        _fail("out of memory (the input asks for more than this machine has)")
    except (KeyboardInterrupt, click.Abort):
        click.echo("shaketable: interrupted", err=True)
        sys.exit(EXIT_INTERRUPTED)


@click.group(cls=_Group, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="shaketable")
def main() -> None:
    """Design and simulate the control system of a centrifuge shaking table."""


def run() -> None:
    """The ``shaketable`` program (its console script and ``python -m shaketable``): :data:`main` in a process of its
    own, the garbage collector set for a command.

    A command is a short process that loads numba's typing registries and its compiled kernels (some 120 000
    objects it keeps to its end) and allocates millions more on the way. With Python's default thresholds the
    cyclic collector traverses them some 280 times in a warm ``simulate`` (0.14 s of its 1.7 s), and the
    interpreter's collections at the exit take another 0.15-0.3 s; in a first run's compilation the collector
    costs 1 s of 12 (issue 27). Here a collection comes after :data:`GC_THRESHOLDS` allocations (some 20
    collections, 0.05 s, in a warm ``simulate``; the same peak memory, 583 MB over a cold ``paper``'s processes), and
    at the end every object the collector tracks is frozen (:func:`gc.freeze`): left to the operating system as the
    process ends, not traversed once more (cyclic garbage not yet collected included: a finalizer of one, ``__del__``,
    does not run; the package's files are closed and renamed in place by then, its exit handlers run). A library
    caller's process keeps its own collector settings: these are the program's, not the package's.
    """
    gc.set_threshold(*GC_THRESHOLDS)
    try:
        main()
    finally:
        gc.freeze()
