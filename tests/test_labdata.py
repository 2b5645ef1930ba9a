"""Lab test files: a recorded run read from and written to CSV, .npz and .mat, units by suffix, bad files refused
in one line naming the file, the line or column, and the reason."""

from __future__ import annotations

import re

import numpy as np
import pytest

import shaketable
from shaketable.errors import LabDataError
from shaketable.labdata import MIN_SAMPLES, LabRun, read_lab_file, write_lab_file
from shaketable.units import PSI_PA, STANDARD_GRAVITY

N, DT = 64, 2e-4


def _run(source="run") -> LabRun:
    rng = np.random.default_rng(3)
    t = np.arange(N) * DT
    return LabRun(source, DT, {
        "reference_m": 1e-3 * np.sin(2 * np.pi * 50 * t), "displacement_m": 1e-3 * np.sin(2 * np.pi * 50 * t - 0.1),
        "acceleration_m_s2": rng.normal(0, 30, N), "load_pressure_pa": 2e6 + rng.normal(0, 1e5, N),
        "spool": rng.uniform(-1, 1, N), "current_a": rng.normal(0, 0.01, N)}, t0_s=0.5)


@pytest.mark.parametrize("suffix", [".csv", ".npz", ".mat"])
def test_every_format_round_trips(tmp_path, suffix):
    run = _run()
    back = read_lab_file(write_lab_file(tmp_path / f"run{suffix}", run))
    assert list(back.channels) == list(run.channels)
    assert back.dt_s == pytest.approx(DT, rel=1e-9) and back.t0_s == pytest.approx(0.5, rel=1e-9)
    for name, x in run.channels.items():  # the CSV holds 9 significant digits, the binary files every bit
        np.testing.assert_allclose(back.channel(name), x, rtol=1e-8 if suffix == ".csv" else 0,
                                   atol=1e-8 * np.max(np.abs(x)) if suffix == ".csv" else 0)
    np.testing.assert_allclose(back.time_s, run.time_s, rtol=1e-9)


def test_reads_the_file_simulate_writes(tmp_path):
    from shaketable.export import write_columns

    cols = {"t_s": np.arange(N) * DT, **{k: np.ones(N) for k in (
        "reference_m", "displacement_m", "velocity_m_s", "acceleration_m_s2", "desired_acceleration_m_s2",
        "load_pressure_pa", "spool", "current_a", "command_a", "feedforward_gain", "desired_m")}}
    run = read_lab_file(write_columns(cols, tmp_path / "simulation.csv"), required=("current_a", "displacement_m"))
    assert list(run.channels) == list(cols)[1:]


@pytest.mark.parametrize("column, factor, si", [
    ("displacement_mm", 1e-3, "displacement_m"), ("displacement_cm", 1e-2, "displacement_m"),
    ("velocity_mm_s", 1e-3, "velocity_m_s"), ("velocity_cm_s", 1e-2, "velocity_m_s"),
    ("acceleration_g", STANDARD_GRAVITY, "acceleration_m_s2"), ("acceleration_cm_s2", 1e-2, "acceleration_m_s2"),
    ("load_pressure_bar", 1e5, "load_pressure_pa"), ("load_pressure_kpa", 1e3, "load_pressure_pa"),
    ("load_pressure_MPa", 1e6, "load_pressure_pa"), ("load_pressure_psi", PSI_PA, "load_pressure_pa"),
    ("current_mA", 1e-3, "current_a"), ("command_ma", 1e-3, "command_a"), ("reference_mm", 1e-3, "reference_m"),
])
def test_each_unit_suffix_is_converted_by_its_factor(tmp_path, column, factor, si):
    values = np.linspace(-3.0, 5.0, N)
    lines = ["t_ms," + column] + [f"{k * 0.2:.1f},{float(v)!r}" for k, v in enumerate(values)]
    (tmp_path / "f.csv").write_text("\n".join(lines) + "\n")
    run = read_lab_file(tmp_path / "f.csv")
    assert run.dt_s == pytest.approx(2e-4, rel=1e-12) and list(run.channels) == [si]
    np.testing.assert_allclose(run.channel(si), values * factor, rtol=1e-15)


def test_semicolon_separated_with_comments_and_a_time_column_not_first(tmp_path):
    body = "\n".join(f"{k};{k * 1e-3:.4f}" for k in range(N))
    (tmp_path / "f.csv").write_text(f"# logged by the lab\ncurrent_ma;time_s\n{body}\n")
    run = read_lab_file(tmp_path / "f.csv")
    assert run.dt_s == pytest.approx(1e-3) and run.channel("current_a")[3] == pytest.approx(3e-3)


def _csv(tmp_path, text):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    return path


GOOD = "\n".join(f"{k * 1e-3:.3f},{k}" for k in range(N))


@pytest.mark.parametrize("text, match", [
    ("", r"bad\.csv: the file is empty"),
    (GOOD + "\n", r"bad\.csv, line 1: no header"),
    ("t_s,displacement_in\n" + GOOD, r"bad\.csv: column 'displacement_in': unknown unit suffix 'in'"),
    ("t_s,displacement\n" + GOOD, r"bad\.csv: column 'displacement': no unit suffix"),
    ("t_s,displacement_g\n" + GOOD, r"bad\.csv: column 'displacement_g': g is a unit of acceleration, but "
                                    r"displacement is a length"),
    ("t_s,displacement_m,displacement_mm\n" + GOOD, r"bad\.csv, line 2: 2 cells where the header names 3"),
    ("t_s,displacement_m,displacement_mm\n" + "\n".join(f"{k * 1e-3:.3f},1,2" for k in range(N)),
     r"bad\.csv: columns 'displacement_m' and 'displacement_mm' are the same quantity 'displacement_m'"),
    ("t_s,current_a\n" + GOOD.replace("\n0.005,5\n", "\n0.005,five\n"),
     r"bad\.csv, line 7, column 'current_a': 'five' is not a number"),
    ("t_s,current_a\n" + GOOD.replace("\n0.005,5\n", "\n0.005,nan\n"),
     r"bad\.csv, line 7, column 'current_a': nan is not a finite number"),
    ("t_s,current_a\n" + GOOD.replace("\n0.005,5\n", "\n0.004,5\n"),
     r"bad\.csv, line 7: time 0.004 s does not increase from the 0.004 s of line 6"),
    ("t_s,current_a\n" + GOOD.replace("\n0.005,5\n", "\n"), r"bad\.csv, line 7: time step 0.002 s where the "
                                                             r"file's is 0.001 s \(the time column must be "
                                                             r"uniform"),
    ("current_a,displacement_m\n" + GOOD, r"bad\.csv: no time column"),
    ("t_s\n" + "\n".join(f"{k}" for k in range(N)), r"bad\.csv: no channel besides the time column 't_s'"),
    ("t_s,current_a\n" + "\n".join(GOOD.splitlines()[: MIN_SAMPLES - 1]),
     rf"bad\.csv: {MIN_SAMPLES - 1} samples, a lab run needs at least {MIN_SAMPLES}"),
    ("t_s,current_a,current_a\n" + GOOD, r"bad\.csv, line 1: column 'current_a' is named twice"),
])
def test_each_malformed_csv_gets_one_line_naming_file_and_place(tmp_path, text, match):
    path = _csv(tmp_path, text)
    with pytest.raises(LabDataError, match=f"^{re.escape(str(tmp_path))}/{match}") as err:
        read_lab_file(path)
    assert "\n" not in str(err.value)


def test_a_missing_required_column_is_named_with_those_the_file_has(tmp_path):
    path = _csv(tmp_path, "t_s,displacement_mm\n" + GOOD)
    with pytest.raises(LabDataError, match=r"^.*bad\.csv: no column 'current_a' .*the file has displacement_m$"):
        read_lab_file(path, required=("displacement_m", "current_a"))
    with pytest.raises(LabDataError, match="no column 'load_pressure_pa'"):
        read_lab_file(path).channel("load_pressure_pa")


def test_binary_files_name_the_variable_and_sample(tmp_path):
    t = np.arange(N) * DT
    bad = np.ones(N)
    bad[9] = np.inf
    np.savez(tmp_path / "a.npz", t_s=t, current_a=bad)
    with pytest.raises(LabDataError, match=r"a\.npz, sample 10, variable 'current_a': inf is not a finite number"):
        read_lab_file(tmp_path / "a.npz")
    np.savez(tmp_path / "b.npz", t_s=t, current_a=np.ones(N - 1))
    with pytest.raises(LabDataError, match=r"b\.npz: variables of unequal lengths \(t_s 64, current_a 63\)"):
        read_lab_file(tmp_path / "b.npz")
    from scipy.io import savemat

    savemat(tmp_path / "c.mat", {"t_s": t[:, None], "current_a": np.ones((N, 2))})
    with pytest.raises(LabDataError, match=r"c\.mat: variable 'current_a' is not a vector of real numbers"):
        read_lab_file(tmp_path / "c.mat")
    savemat(tmp_path / "d.mat", {"t_ms": 1e3 * t[::-1, None], "displacement_mm": np.ones((N, 1))})
    with pytest.raises(LabDataError, match=r"d\.mat, sample 2: time .* does not increase"):
        read_lab_file(tmp_path / "d.mat")
    (tmp_path / "e.xls").write_text("t_s,current_a\n")
    with pytest.raises(LabDataError, match=r"e\.xls: a lab test file is \.csv, \.npz, \.mat, \.txt, \.dat"):
        read_lab_file(tmp_path / "e.xls")


def test_a_run_holds_si_channels_only():
    with pytest.raises(LabDataError, match="channel 'displacement_mm' is not in SI units \\(name it 'displacement_m'"):
        LabRun("x", DT, {"displacement_mm": np.ones(N)})
    with pytest.raises(LabDataError, match="channels of unequal lengths"):
        LabRun("x", DT, {"displacement_m": np.ones(N), "current_a": np.ones(N + 1)})
    run = _run()
    with pytest.raises(ValueError):
        run.channel("current_a")[0] = 1.0  # read-only


def test_exported_from_the_package_root():
    assert shaketable.LabRun is LabRun and shaketable.read_lab_file is read_lab_file
    assert shaketable.write_lab_file is write_lab_file and shaketable.LabDataError is LabDataError


# --- Text layouts (issue 25): the sample period first, LNEC's header block, whitespace columns under a header ---

@pytest.mark.parametrize("suffix, layout", [(".txt", "period"), (".txt", "lnec"), (".dat", "columns"),
                                            (".txt", "columns")])
def test_every_text_layout_round_trips_bit_for_bit(tmp_path, suffix, layout):
    run = _run()
    path = write_lab_file(tmp_path / f"run{suffix}", run, layout=layout, digits=17)
    names = list(run.channels) if layout == "period" else None
    back = read_lab_file(path, names=names)
    assert list(back.channels) == list(run.channels)
    for name, x in run.channels.items():
        np.testing.assert_array_equal(back.channel(name), x)
    assert back.dt_s == pytest.approx(DT, rel=1e-12)


def test_the_lnec_layout_reads_its_types_and_units(tmp_path):
    rows = "\n".join(f"{k * 0.5:.1f}\t{k * 1e-3:.4f}\t{k % 3}" for k in range(N))
    (tmp_path / "lnec.txt").write_text(
        "Name:\tPosL\tAccL\tCmd\nType:\tDisplacement\tAcceleration\tCurrent\nUnit:\tmm\tg\tmA\n"
        f"No. of Samples:\t{N}\t{N}\t{N}\nTime step [s]:\t0.001\t0.001\t0.001\nData:\nPosL\tAccL\tCmd\n{rows}\n")
    run = read_lab_file(tmp_path / "lnec.txt", required=("displacement_m", "acceleration_m_s2"))
    assert list(run.channels) == ["displacement_m", "acceleration_m_s2", "current_a"] and run.dt_s == 1e-3
    assert run.channel("displacement_m")[4] == pytest.approx(2e-3)
    assert run.channel("acceleration_m_s2")[4] == pytest.approx(4e-3 * STANDARD_GRAVITY)
    assert run.channel("current_a")[4] == pytest.approx(1e-3)


def test_whitespace_columns_take_their_units_from_the_line_under_the_header(tmp_path):
    rows = "\n".join(f"{k * 1e-3:.3f}   {k * 0.1:.2f} {k}" for k in range(N))
    (tmp_path / "w.dat").write_text(f"time PosL acceleration\ns mm m/s^2\n{rows}\n")
    run = read_lab_file(tmp_path / "w.dat")
    assert list(run.channels) == ["displacement_m", "acceleration_m_s2"] and run.dt_s == pytest.approx(1e-3)
    assert run.channel("displacement_m")[10] == pytest.approx(1e-3)
    (tmp_path / "v.dat").write_text(f"t_s displacement_mm acceleration_g\n{rows}\n")
    assert list(read_lab_file(tmp_path / "v.dat").channels) == ["displacement_m", "acceleration_m_s2"]


def test_lnec_channel_names_are_their_quantity_in_the_file_s_own_unit_never_a_guessed_one(tmp_path):
    """LNEC's names (Pos*, Disp*, Acc*, Ref*) are the displacement, acceleration and reference, in the unit of the
    units line or the Unit: line; without one the file is refused (issue 25)."""
    rows = "\n".join(f"{k * 1e-3:.3f} {k * 0.1:.2f} {k * 0.01:.2f} {k * 0.2:.2f}" for k in range(N))
    (tmp_path / "w.dat").write_text(f"time PosL AccL RefL\ns mm g mm\n{rows}\n")
    run = read_lab_file(tmp_path / "w.dat", required=("reference_m", "displacement_m", "acceleration_m_s2"))
    assert run.channel("displacement_m")[10] == pytest.approx(1e-3)
    assert run.channel("acceleration_m_s2")[10] == pytest.approx(0.1 * STANDARD_GRAVITY)
    assert run.channel("reference_m")[10] == pytest.approx(2e-3)
    (tmp_path / "lnec.txt").write_text(
        "Name:\tDispX\tAcc1\nType:\tVoltage\tVoltage\nUnit:\tcm\tm/s^2\nNo. of Samples:\t" + f"{N}\t{N}\n"
        "Time step [s]:\t0.001\t0.001\nData:\nDispX\tAcc1\n" + "\n".join(f"{k}\t{k}" for k in range(N)) + "\n")
    lnec = read_lab_file(tmp_path / "lnec.txt")
    assert list(lnec.channels) == ["displacement_m", "acceleration_m_s2"]
    assert lnec.channel("displacement_m")[3] == pytest.approx(0.03)
    (tmp_path / "bare.dat").write_text("t_s PosL AccL\n" + "\n".join(f"{k * 1e-3} {k} {k}" for k in range(N)) + "\n")
    with pytest.raises(LabDataError, match=r"bare\.dat: column 'PosL' \(a displacement: its unit is not guessed\)"):
        read_lab_file(tmp_path / "bare.dat")
    (tmp_path / "g.dat").write_text("time PosL\ns g\n" + "\n".join(f"{k * 1e-3} {k}" for k in range(N)) + "\n")
    with pytest.raises(LabDataError, match="g is a unit of acceleration, but displacement is a length"):
        read_lab_file(tmp_path / "g.dat")


@pytest.mark.parametrize("text, message", [
    ("0.001\n" + "\n".join(["1 2"] * N), r"p\.txt, line 1: a sample period and unnamed columns"),
    ("-1\n" + "\n".join(["1"] * N), r"p\.txt, line 1: the sample period must be a positive number"),
    ("Name:\ta\tb\nType:\tDisplacement\nUnit:\tmm\tg\nNo. of Samples:\t2\t2\nTime step [s]:\t0.1\t0.1\nData:\na\tb\n"
     "1\t2\n", r"p\.txt, line 2: 1 entries where Name: names 2 channels"),
    ("Name:\ta\nType:\tDisplacement\nUnit:\tfurlong\nNo. of Samples:\t1\nTime step [s]:\t0.1\nData:\na\n1\n",
     r"p\.txt, line 3, column 'displacement': unknown unit 'furlong'"),
    ("Name:\ta\nType:\tDisplacement\nUnit:\tmm\nNo. of Samples:\t9\nTime step [s]:\t0.1\nData:\na\n"
     + "\n".join(["1"] * N), rf"p\.txt, line 4: No\. of Samples: says 9, the data has {N} rows"),
    ("time x\ns mm\n" + "\n".join(["0 1"] * 3 + ["0.1 x"]), r"p\.txt, line 6, column 'x_mm': 'x' is not a number"),
])
def test_a_bad_text_file_is_one_line_naming_where(tmp_path, text, message):
    (tmp_path / "p.txt").write_text(text + "\n")
    with pytest.raises(LabDataError, match=message):
        read_lab_file(tmp_path / "p.txt", names=None)
