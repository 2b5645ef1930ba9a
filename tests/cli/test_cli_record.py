"""``shaketable record info`` and ``record plot``."""

from __future__ import annotations

import json

import pytest
from click.testing import CliRunner
from records_helper import real_record_path

from shaketable.cli import main
from shaketable.units import STANDARD_GRAVITY as G

JSON_KEYS = {"dt_s", "npts", "duration_s", "peak_acceleration_m_s2", "peak_velocity_m_s", "peak_displacement_m",
             "significant_duration_s", "dominant_frequency_hz"}


def run(*args):
    return CliRunner().invoke(main, ["record", *map(str, args)])


def test_info_sct_east_west():
    path = real_record_path("sct190985.txt")
    text = run("info", path, "--component", "EW", "--units", "g")
    assert text.exit_code == 0, text.output
    assert "1.6786 m/s²" in text.output and "EW" in text.output
    result = run("info", path, "--component", "EW", "--units", "g", "--json")
    data = json.loads(result.stdout)
    assert JSON_KEYS <= set(data)
    assert data["peak_acceleration_m_s2"] == pytest.approx(1.68, abs=0.005)
    assert (data["dt_s"], data["npts"]) == (0.02, 8171)
    assert data["peak_acceleration_time_s"] == pytest.approx(58.10)
    assert 0.4 < data["dominant_frequency_hz"] < 0.6  # the SCT site's 2 s period


def test_info_mammoth_needs_no_options():
    path = real_record_path("RSN245_MAMMOTH.K_K-LUL000.AT2")
    data = json.loads(run("info", path, "--json").stdout)
    assert data["peak_acceleration_m_s2"] / G == pytest.approx(0.1102, abs=5e-5)
    assert data["duration_s"] == pytest.approx(29.99)
    text = run("info", path)
    assert text.exit_code == 0 and "0.1102 g" in text.output


def test_info_synthetic_without_records():
    result = run("info", "--synthetic", "--seed", "4", "--json")
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert data["peak_acceleration_m_s2"] == pytest.approx(0.2 * G) and data["npts"] == 3001
    assert 0.0 < data["peak_displacement_m"] < 1.0 and data["significant_duration_s"] > 5.0


@pytest.mark.parametrize(
    "args, message",
    [
        (["info"], "no record: give FILE, --paper NAME or --synthetic"),
        (["info", "--paper", "umbria"], "Umbria-Italia 19-04-1980 record"),
        (["info", "{missing}"], "cannot read the file"),
        (["info", "{bad}", "--units", "g"], "line 2: 'abc' is not a number"),
        (["info", "--synthetic", "--highpass-hz", "5", "--lowpass-hz", "2"], "must be below"),
        (["info", "--synthetic", "{bad}"], "not several"),
        (["plot", "{bad}", "--units", "g"], "line 2: 'abc' is not a number"),
        (["info", "--synthetic", "--component", "7"], "--component does not apply to the synthetic motion"),
        (["info", "--synthetic", "--dt-s", "0.01"], "--dt-s does not apply to the synthetic motion"),
        (["info", "--synthetic", "--highpass-hz", "1e-9"], "padding at each end, more than"),
    ],
)
def test_bad_input_is_one_line(tmp_path, args, message):
    bad = tmp_path / "bad.txt"
    bad.write_text("0.0 0.1\n0.01 abc\n")
    args = [a.format(missing=tmp_path / "missing.AT2", bad=bad) for a in args]
    result = run(*args)
    assert result.exit_code == 1
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("shaketable: error: ") and message in lines[0]
    assert "Traceback" not in result.output


def test_plot_writes_pngs(tmp_path):
    result = run("plot", "--synthetic", "--out", tmp_path)
    assert result.exit_code == 0, result.output
    written = sorted(tmp_path.glob("*.png"))
    assert [p.name for p in written] == ["synthetic-0-histories.png", "synthetic-0-spectra.png"]
    for path in written:
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 10_000
    assert result.stdout.split() == [str(p) for p in written]


def test_plot_of_a_column_file(tmp_path):
    data = tmp_path / "two.txt"
    data.write_text("".join(f"{0.01 * k:.2f} {0.0} {0.001 * (k % 7 - 3)}\n" for k in range(500)))
    result = run("plot", data, "-c", "2", "-u", "g", "--out", tmp_path / "out")
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["two-channel2-histories.png",
                                                                    "two-channel2-spectra.png"]


def test_plot_of_a_file_named_with_mathtext(tmp_path):
    """A ``$`` in the record's name is shown as written, not parsed as mathtext (issue 22: ``$^$`` crashed)."""
    data = tmp_path / "quake$^$.txt"
    data.write_text("".join(f"{0.001 * (k % 7 - 3)}\n" for k in range(500)))
    result = run("plot", data, "--dt-s", "0.01", "-u", "g", "--out", tmp_path / "out")
    assert result.exit_code == 0, result.output
    assert len(list((tmp_path / "out").glob("*.png"))) == 2


def test_negative_seed_is_a_usage_error():
    result = run("info", "--synthetic", "--seed", "-1")
    assert result.exit_code == 1 and result.stderr.startswith("shaketable: error: ") and "--seed" in result.output
    assert "Traceback" not in result.output and isinstance(result.exception, SystemExit)


def test_a_component_given_for_a_paper_record_is_used_or_refused():
    real_record_path("sct190985.txt")
    data = json.loads(run("info", "--paper", "mexico", "--component", "NS", "--json").stdout)
    assert data["component"] == "NS"
    result = run("info", "--paper", "mexico", "--component", "9")
    assert result.exit_code == 1 and "component 9 does not exist" in result.stderr
