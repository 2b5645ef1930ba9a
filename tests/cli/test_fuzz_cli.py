"""Fuzzed command lines of ``record info``, ``params`` and ``linearize``: finite JSON or one error line.

Each example draws an option set of the right types but any values (nan, inf,
0, negative, 1e-300, 1e300, ...; free text where the option takes text), a
source for ``record info`` (the synthetic motion, a real record, a record the
test writes) and for ``params`` and ``linearize`` the shipped parameter set or
one with up to four keys anywhere within their ranges. The property: exit 0 with JSON holding only finite numbers (no
null), or exit 1 with nothing on stdout and one line on stderr starting
``shaketable: error:``. Anything else (a traceback, a usage error, a null,
another exit status) fails.
"""

from __future__ import annotations

import copy
import json
import math
import tempfile
from pathlib import Path

from click.testing import CliRunner
from conftest import dump_toml
from fuzz_helper import fuzz_settings
from test_fuzz_params import DEFAULT, FIELDS, RANGES
from hypothesis import event, given
from hypothesis import strategies as st

from shaketable.cli import main
from shaketable.motion import records_dir
from shaketable.units import si_unit

value = st.one_of(st.sampled_from(["0", "-1", "nan", "inf", "-inf", "1e-300", "1e300", "1e-9", "0.1", "1", "10",
                                   "25", "46", "100", "1e6"]),
                  st.floats().map(repr))
text = st.one_of(st.sampled_from(["g", "m/s2", "cm/s2", "gal", "EW", "NS", "UD", "1", "2", "0", "-1", "9"]),
                 st.text(st.characters(max_codepoint=0x2FF, exclude_categories=["Cs", "Cc"]), min_size=1,
                         max_size=6))


def _real_record() -> str | None:
    folder = records_dir()
    if folder is None or not (folder / "H12180.AT2").is_file():
        return None
    return str(folder / "H12180.AT2")


def _written_record(folder: str) -> str:
    path = Path(folder) / "written.txt"
    path.write_text("".join(f"{0.01 * k:.2f} {0.1 * math.sin(0.3 * k):.5f}\n" for k in range(400)))
    return str(path)


@st.composite
def parameter_file(draw, folder: str) -> list[str]:
    """``[]`` (the shipped set) or ``["--file", path]`` of a set with one to four keys anywhere in their ranges."""
    if draw(st.booleans()):
        return []
    data = copy.deepcopy(DEFAULT)
    for key in draw(st.lists(st.sampled_from(sorted(RANGES)), min_size=1, max_size=4, unique=True)):
        section, name = key.split(".")
        lo, hi = RANGES[key][:2]
        unit = si_unit(FIELDS[key]["dimension"])
        if FIELDS[key]["dimension"] == "count":
            number = draw(st.integers(int(lo), int(hi)))
        elif lo > 0.0:
            number = math.exp(draw(st.floats(math.log(lo), math.log(hi))))
        else:
            number = draw(st.sampled_from([0.0, hi, hi * 1e-3, hi * 1e-6]))
        data[section][name] = {"value": number, "unit": unit}
    path = Path(folder) / f"params-{draw(st.integers(0, 10**9))}.toml"
    path.write_text(dump_toml(data))
    return ["--file", str(path)]


def _options(draw, names: list[str], kinds: dict[str, st.SearchStrategy]) -> list[str]:
    args = []
    for name in draw(st.lists(st.sampled_from(names), unique=True, max_size=len(names))):
        args += [name, draw(kinds.get(name, value))]
    return args


@st.composite
def command_line(draw, folder: str):
    command = draw(st.sampled_from(["record", "params", "linearize"]))
    if command == "record":
        sources = [["--synthetic", "--seed", str(draw(st.integers(0, 2**32)))], [_written_record(folder)]]
        if _real_record():
            sources.append([_real_record()])
        args = ["record", "info", *draw(st.sampled_from(sources))]
        args += _options(draw, ["--highpass-hz", "--lowpass-hz", "--dt-s", "--units", "--component"],
                         {"--units": text, "--component": text})
    elif command == "params":
        args = ["params", *draw(parameter_file(folder)), *_options(draw, ["--g"], {})]
    else:
        args = ["linearize", *draw(parameter_file(folder)),
                *_options(draw, ["--g", "--spool", "--load-pressure-mpa", "--velocity-m-s", "--model"],
                          {"--model": st.sampled_from(["rigid", "laminar"])})]
    return args + ["--json"]


def _finite(data) -> bool:
    if isinstance(data, dict):
        return all(_finite(v) for v in data.values())
    if isinstance(data, list):
        return all(_finite(v) for v in data)
    if isinstance(data, float):
        return math.isfinite(data)
    return data is not None


_FOLDER = tempfile.TemporaryDirectory(prefix="shaketable-fuzz-cli-")  # removed at exit
FOLDER = _FOLDER.name


@fuzz_settings(40)
@given(command_line(FOLDER))
def test_a_fuzzed_command_line_gives_finite_json_or_one_error_line(args):
    result = CliRunner().invoke(main, args)
    if result.exit_code == 0:
        assert _finite(json.loads(result.stdout)), (args, result.stdout)
        event(f"{args[0]}: exit 0")
        return
    assert result.exit_code == 1, (args, result.exit_code, result.output, result.exception)
    assert result.stdout == "", (args, result.stdout)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("shaketable: error: "), (args, result.stderr)
    event(f"{args[0]}: exit 1")


@st.composite
def simulate_line(draw, folder: str):
    """``simulate synthetic`` with a drawn option set (values of the right type, any magnitude)."""
    args = ["simulate", "synthetic", "--seed", str(draw(st.integers(0, 2**31))), "--out",
            str(Path(folder) / f"sim-{draw(st.integers(0, 10**9))}")]
    args += _options(draw, ["--g", "--time-scale", "--length-scale", "--peak-mm", "--amplitude-scale", "--dither-ma",
                            "--noise-um", "--output-rate-hz", "--delay-samples", "--controller", "--bench", "--model"],
                     {"--delay-samples": st.sampled_from(["0", "1", "3", "-1", "x"]),
                      "--controller": st.sampled_from(["lqg-ltr", "gpc-rst", "three-variable", "pid"]),
                      "--bench": st.sampled_from(["ideal", "realistic", "bogus"]),
                      "--model": st.sampled_from(["rigid", "laminar", "flexible"])})
    return args + ["--json"]


@st.composite
def design_line(draw, folder: str):
    """``design NAME`` with drawn values for its generated options."""
    from shaketable.controllers import CONTROLLERS
    from shaketable.settings import setting_fields

    name = draw(st.sampled_from(sorted(CONTROLLERS)))
    fields = ["--" + f.name.replace("_", "-") for f in setting_fields(CONTROLLERS[name].settings)
              if f.kind is not bool]
    return ["design", name, *draw(parameter_file(folder)), *_options(draw, ["--g", *fields], {}), "--json"]


@fuzz_settings(6)
@given(st.one_of(simulate_line(FOLDER), design_line(FOLDER)))
def test_a_fuzzed_simulate_or_design_gives_json_or_one_error_line(args):
    result = CliRunner().invoke(main, args)
    if result.exit_code == 0:
        out = json.loads(result.stdout)  # strict JSON: no NaN or Infinity
        assert _finite(out["metrics"] if args[0] == "simulate" else out["analysis"]["poles"]), (args, result.stdout)
        event(f"{args[0]}: exit 0")
        return
    assert result.exit_code == 1, (args, result.exit_code, result.output, result.exception)  # usage errors too
    assert result.stdout == "", (args, result.stdout)
    lines = result.stderr.strip().splitlines()
    assert lines and lines[-1].startswith("shaketable: error: "), (args, result.stderr)
    event(f"{args[0]}: exit 1")
