"""Command-line conventions: ``-h`` everywhere, complete short help lines, shell completion, and one convention for
errors, units in option names, ``--g``, short flags and help text on every command (issue 23)."""

from __future__ import annotations

import json
import re

import click
import pytest
from click.shell_completion import ShellComplete
from click.testing import CliRunner

from shaketable.cli import COMMANDS, main

#: Commands whose short help is known to be complete (the others' files are edited elsewhere).
COMPLETE_SHORT_HELP = ("params", "linearize", "figure", "record", "records")


def _paths(group: click.Group, ctx: click.Context, prefix: tuple[str, ...] = ()):
    """Every command path below a group, sub-groups included."""
    for name in group.list_commands(ctx):
        cmd = group.get_command(ctx, name)
        yield (*prefix, name)
        if isinstance(cmd, click.Group):
            yield from _paths(cmd, ctx, (*prefix, name))


ALL_PATHS = [(), *_paths(main, click.Context(main))]


@pytest.mark.parametrize("path", ALL_PATHS, ids=lambda p: " ".join(p) or "shaketable")
def test_dash_h_is_help(path):
    runner = CliRunner()
    short, long = (runner.invoke(main, [*path, flag], prog_name="shaketable") for flag in ("-h", "--help"))
    assert short.exit_code == long.exit_code == 0, short.output
    assert short.output == long.output and "Usage: shaketable" in short.output


@pytest.mark.parametrize("name", COMPLETE_SHORT_HELP)
def test_short_help_lines_are_complete(name):
    ctx = click.Context(main)
    cmd = main.get_command(ctx, name)
    for sub in ([cmd] + [cmd.get_command(ctx, n) for n in cmd.list_commands(ctx)]
                if isinstance(cmd, click.Group) else [cmd]):
        line = sub.get_short_help_str(limit=80 - 6 - max(map(len, COMMANDS)))
        assert not line.endswith("...") and line.endswith("."), (sub.name, line)


def test_shell_completion_lists_the_commands():
    complete = ShellComplete(main, {}, "shaketable", "_SHAKETABLE_COMPLETE")
    assert [c.value for c in complete.get_completions([], "rec")] == ["record", "records"]
    assert [c.value for c in complete.get_completions(["records"], "")] == ["fetch", "verify"]
    script = CliRunner().invoke(main, [], prog_name="shaketable", env={"_SHAKETABLE_COMPLETE": "bash_source"})
    assert script.exit_code == 0 and "_shaketable_completion" in script.output


# --- One command-line convention (issue 23): every command is walked, so a new command or option is covered ---

def _command(path: tuple[str, ...]) -> click.Command:
    cmd, ctx = main, click.Context(main)
    for name in path:
        cmd = cmd.get_command(ctx, name)
    return cmd


LEAVES = [path for path in ALL_PATHS if path and not isinstance(_command(path), click.Group)]
GROUPS = [path for path in ALL_PATHS if isinstance(_command(path), click.Group)]
_ids = " ".join


def _arguments(cmd: click.Command) -> list[str]:
    """A valid value for each required argument of ``cmd`` (parsing only: the command never runs)."""
    return [p.type.choices[0] if isinstance(p.type, click.Choice) else "synthetic"
            for p in cmd.params if isinstance(p, click.Argument) and p.required]


def _required(cmd: click.Command) -> list[str]:
    """:func:`_arguments`, then a valid value for each required option of ``cmd`` (a g-level of 10)."""
    return [*_arguments(cmd), *(arg for p in cmd.params if isinstance(p, click.Option) and p.required
                                for arg in (p.opts[0], "10"))]


def _error_line(result, path) -> str:
    """The one error line of a refused command line, after checking the convention around it."""
    assert result.exit_code == 1, (path, result.exit_code, result.output)
    assert result.stdout == "" and isinstance(result.exception, SystemExit), (path, result.output)
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("shaketable: error: "), (path, result.stderr)
    assert "Traceback" not in result.stderr and "Usage:" not in result.stderr
    return lines[0]


def _invoke(args):
    return CliRunner().invoke(main, list(args), prog_name="shaketable")


@pytest.mark.parametrize("path", LEAVES + GROUPS, ids=_ids)
def test_an_unknown_option_or_command_is_one_error_line(path):
    line = _error_line(_invoke([*path, "--no-such-option"]), path)
    assert "--no-such-option" in line and f"'{' '.join(('shaketable', *path))} --help'" in line
    if isinstance(_command(path), click.Group):
        assert "no such command 'bogus'" in _error_line(_invoke([*path, "bogus"]), path)


@pytest.mark.parametrize("path", [p for p in LEAVES if _arguments(_command(p))], ids=_ids)
def test_a_missing_argument_is_one_error_line(path):
    assert "missing argument" in _error_line(_invoke(path), path)


def _typed_options(cmd: click.Command):
    """The options of ``cmd`` taking a value click checks (a number, a choice, a g-level), with a bad value each."""
    for p in cmd.params:
        if isinstance(p, click.Option) and not p.is_flag and not isinstance(p.type, (click.types.StringParamType,
                                                                                      click.Path)):
            yield p, ["not-a-value"] * p.nargs


@pytest.mark.parametrize("path", LEAVES, ids=_ids)
def test_a_bad_choice_or_type_is_one_error_line_naming_the_option(path):
    cmd = _command(path)
    for option, bad in _typed_options(cmd):
        line = _error_line(_invoke([*path, *_arguments(cmd), option.opts[0], *bad]), path)
        assert f"'{option.opts[0]}'" in line and "not-a-value" in line, line


def test_an_interrupt_is_one_line_and_exit_130(monkeypatch):
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr("shaketable.cli.params.parameters", interrupted)
    result = _invoke(["params"])
    assert result.exit_code == 130 and result.stdout == "" and result.stderr == "shaketable: interrupted\n"


#: Sphinx's inline markup: a role (:func:`x`) or an inline literal (``x``).
SPHINX_MARKUP = re.compile(r":[a-z]+(:[a-z]+)?:`|``")


@pytest.mark.parametrize("path", ALL_PATHS, ids=lambda p: " ".join(p) or "shaketable")
def test_help_has_no_sphinx_markup(path):
    text = _invoke([*path, "--help"]).output
    assert not SPHINX_MARKUP.search(text), SPHINX_MARKUP.search(text).string[
        max(0, SPHINX_MARKUP.search(text).start() - 80):SPHINX_MARKUP.search(text).end() + 40]


def _options(path):
    return [p for p in _command(path).params if isinstance(p, click.Option)]


def test_the_same_short_flag_means_the_same_option_on_every_command():
    short_of: dict[str, set] = {}  # long name -> short flags it has (empty: none) on the commands taking it
    for path in LEAVES:
        for option in _options(path):
            longs = [o for o in option.opts if o.startswith("--")]
            shorts = frozenset(o for o in option.opts if not o.startswith("--"))
            for name in longs:
                short_of.setdefault(name, set()).add(shorts)
    assert {name: flags for name, flags in short_of.items() if len(flags) > 1} == {}
    owners: dict[str, set] = {}
    for name, (shorts,) in ((n, tuple(f)) for n, f in short_of.items()):
        for short in shorts:
            owners.setdefault(short, set()).add(name)
    assert {short: names for short, names in owners.items() if len(names) > 1} == {}
    assert owners["-c"] == {"--component"} and owners["-u"] == {"--units"}


#: The suffixes that say an option's unit (its last words), and the options whose numbers have none.
UNIT_SUFFIXES = ("-hz", "-mm", "-um", "-ma", "-s", "-m-s", "-m-s2", "-pa", "-mpa", "-db", "-deg", "-samples")
DIMENSIONLESS = {"--g", "--time-scale", "--length-scale", "--amplitude-scale", "--iterate-gain", "--spool"}


@pytest.mark.parametrize("path", [p for p in LEAVES if p[0] != "design"], ids=_ids)
def test_an_option_taking_a_dimensional_number_names_its_unit(path):
    """(``design NAME``'s options are its settings' field names, kept as they are in the saved designs.)"""
    for option in _options(path):
        if option.type in (click.FLOAT,) or getattr(option.type, "name", "") == "float":
            name = option.opts[0]
            assert name in DIMENSIONLESS or name.endswith(UNIT_SUFFIXES), (path, name)


def _renamed(path):
    return [o for o in _options(path) if getattr(o, "former", ())]


def test_former_spellings_are_hidden_and_set_the_same_value():
    from shaketable.cli.options import RenamedOption

    former = set()
    for path in LEAVES:
        cmd = _command(path)
        text = _invoke([*path, "--help"]).output
        for option in _renamed(path):
            assert isinstance(option, RenamedOption)
            value = "2.5" if option.type is click.FLOAT else "3"
            for old in option.former:
                former.add(old)
                assert not re.search(rf"(?<![\w-]){re.escape(old)}(?![\w-])", text), (path, old)
                new_ctx = cmd.make_context(path[-1], [*_required(cmd), option.opts[0], value])
                old_ctx = cmd.make_context(path[-1], [*_required(cmd), old, value])
                assert old_ctx.params[option.name] == new_ctx.params[option.name] is not None, (path, old)
    assert former >= {"--dither", "--dither-frequency", "--accel-noise", "--pressure-noise", "--output-rate", "--dt",
                      "--highpass", "--lowpass", "--load-pressure", "--velocity"}


def test_a_former_spelling_runs_as_the_new_one():
    new = _invoke(["linearize", "--json", "--spool", "0.5", "--load-pressure-mpa", "3", "--velocity-m-s", "0.2"])
    old = _invoke(["linearize", "--json", "--spool", "0.5", "--load-pressure", "3", "--velocity", "0.2"])
    assert new.exit_code == old.exit_code == 0, old.output
    assert json.loads(new.stdout) == json.loads(old.stdout)
    point = json.loads(new.stdout)["operating_point"]
    assert point["y_dot"] == 0.2 and point["p_L"] == 3e6


def _g_paths():
    return [p for p in LEAVES if any("--g" in o.opts for o in _options(p))]


def test_g_takes_one_form_on_every_command():
    from shaketable.cli.options import GLevel

    messages = set()
    for path in _g_paths():
        cmd = _command(path)
        (g,) = [o for o in _options(path) if "--g" in o.opts]
        assert isinstance(g.type, GLevel), path
        line = _error_line(_invoke([*path, *_arguments(cmd), "--g", "ten"]), path)
        messages.add(line.split(" (see ")[0])
        if g.type.several:
            ctx = cmd.make_context(path[-1], [*_arguments(cmd), "--g", "1, 10", "--g", "40"])
            assert ctx.params[g.name] == (1.0, 10.0, 40.0)
        else:
            assert cmd.make_context(path[-1], [*_arguments(cmd), "--g", "10"]).params[g.name] == 10.0
            assert "one g-level" in _error_line(_invoke([*path, *_arguments(cmd), "--g", "1,10"]), path)
    assert messages == {"shaketable: error: invalid value for '--g': 'ten' is not a g-level, a number N in g"}
    assert {p[0] for p in _g_paths()} >= {"params", "linearize", "figure", "design", "simulate", "capacity"}


def test_the_help_says_the_librarys_defaults():
    """Issue 27: --help imports no library module, so the dither's and the golden run's defaults are written in the
    help text: the library's own values."""
    from shaketable.codegen.export import GOLDEN_SAMPLES
    from shaketable.controllers.dither import BREAKAWAY_MARGIN, Dither
    from shaketable.drive.identification import SETTLE_S

    simulate, export, play = (" ".join(CliRunner().invoke(main, [name, "--help"]).output.split())
                              for name in ("simulate", "export", "play"))
    assert f"({BREAKAWAY_MARGIN:g} times;" in simulate
    assert f"(default {Dither.frequency_hz:g} Hz;" in simulate and f"(default {Dither.frequency_hz:g} Hz;" in export
    assert f"default {GOLDEN_SAMPLES})" in export
    assert f"(default {SETTLE_S:g} s)" in play


def test_a_bad_choice_names_the_registered_ones():
    res = CliRunner().invoke(main, ["capacity", "synthetic", "--g", "10", "--controller", "pid"])
    assert res.exit_code == 1
    assert "'pid' is not one of 'lqg-ltr', 'gpc-rst', 'three-variable', 'feedback-linearisation'" in res.output


def test_the_program_sets_the_collector_and_frees_nothing_at_its_end():
    """Issue 27: the console script and ``python -m shaketable`` run :func:`shaketable.cli.run`, which sets the
    collector's thresholds for a command and freezes what is alive as the command ends, its exit status kept; a
    library caller's process (this one: :data:`main` through click's runner) keeps Python's own settings."""
    import gc
    import subprocess
    import sys
    import tomllib
    from pathlib import Path

    from shaketable.cli import GC_THRESHOLDS

    root = Path(__file__).resolve().parents[2]
    scripts = tomllib.loads((root / "pyproject.toml").read_text(encoding="utf-8"))["project"]["scripts"]
    assert scripts["shaketable"] == "shaketable.cli:run"
    before = gc.get_threshold()
    assert CliRunner().invoke(main, ["params"]).exit_code == 0
    assert gc.get_threshold() == before
    # what the process is at its very end: an exit handler runs after run() has returned (atexit: last in, first out)
    probe = ("import atexit, gc, sys\n"
             "atexit.register(lambda: print(gc.get_threshold(), gc.get_freeze_count() > 0, flush=True))\n"
             "sys.argv = ['shaketable', *sys.argv[1:]]\n"
             "import runpy; runpy.run_module('shaketable', run_name='__main__')\n")
    for args, status in ((["params"], 0), (["params", "--g", "-3"], 1)):
        done = subprocess.run([sys.executable, "-c", probe, *args], capture_output=True, text=True)
        assert done.returncode == status, done.stderr
        assert done.stdout.splitlines()[-1] == f"{GC_THRESHOLDS} True"
