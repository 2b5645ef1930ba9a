"""Exports of a run: CSV, NPZ, MATLAB (named fields), Parquet, pandas and xarray with units, the drive file."""

from __future__ import annotations

import numpy as np
import pytest

from shaketable import textformat
from shaketable.errors import SimulationError
from shaketable.export import drive_columns, to_dataframe, to_xarray, unit_of, write_columns

COLUMNS = {"t_s": np.arange(10) * 0.1, "displacement_m": np.linspace(0, 1e-3, 10),
           "acceleration_m_s2": np.linspace(-2, 2, 10), "load_pressure_pa": np.full(10, 2e6),
           "current_a": np.zeros(10), "spool": np.ones(10)}


def test_units_follow_the_suffix_rule():
    assert [unit_of(k) for k in COLUMNS] == ["s", "m", "m/s^2", "Pa", "A", "1"]
    assert unit_of("velocity_m_s") == "m/s"


def test_mat_file_loads_in_scipy_with_named_fields(tmp_path):
    from scipy.io import loadmat

    path = write_columns(COLUMNS, tmp_path / "run.mat", "mat")
    data = loadmat(path)
    for name, values in COLUMNS.items():
        np.testing.assert_array_equal(data[name].ravel(), values)
    assert str(data["units"]["acceleration_m_s2"][0, 0][0]) == "m/s^2"


def test_csv_and_npz_round_trip_with_decimation(tmp_path):
    csv = write_columns(COLUMNS, tmp_path / "run.csv", "csv", decimate=3)
    back = np.genfromtxt(csv, delimiter=",", names=True)
    np.testing.assert_allclose(back["displacement_m"], COLUMNS["displacement_m"][::3], rtol=1e-8)  # 9 digits
    npz = np.load(write_columns(COLUMNS, tmp_path / "run.npz", "npz"))
    np.testing.assert_array_equal(npz["load_pressure_pa"], COLUMNS["load_pressure_pa"])


def test_csv_is_numpy_savetxt_s_bytes(tmp_path, monkeypatch):
    """Issue 27: the CSV is formatted by shaketable.textformat (compiled loops from its COMPILED_NUMBERS); its bytes
    are np.savetxt's (the documented output), for NaN and infinities too, by either way."""
    rng = np.random.default_rng(3)
    n = 20_000
    cols = {"t_s": np.arange(n) * 2.5e-4, "displacement_m": rng.normal(size=n) * 1e-3,
            "force_n": np.where(rng.random(n) < 0.1, np.nan, rng.normal(size=n) * 1e6), "x": np.full(n, -np.inf)}
    for digits, compiled in ((9, 0), (9, 10 ** 9), (17, 0)):
        monkeypatch.setattr(textformat, "COMPILED_NUMBERS", compiled)
        write_columns(cols, tmp_path / "ours.csv", digits=digits)
        np.savetxt(tmp_path / "numpy.csv", np.column_stack(list(cols.values())), delimiter=",",
                   header=",".join(cols), comments="", fmt=f"%.{digits}g")
        assert (tmp_path / "ours.csv").read_bytes() == (tmp_path / "numpy.csv").read_bytes()


def test_parquet_pandas_and_xarray_carry_units(tmp_path):
    pd = pytest.importorskip("pandas")
    pytest.importorskip("pyarrow")
    xr = pytest.importorskip("xarray")
    df = pd.read_parquet(write_columns(COLUMNS, tmp_path / "run.parquet", "parquet"))
    np.testing.assert_array_equal(df["acceleration_m_s2"].to_numpy(), COLUMNS["acceleration_m_s2"])
    assert to_dataframe(COLUMNS).attrs["units"]["load_pressure_pa"] == "Pa"
    ds = to_xarray(COLUMNS)
    assert isinstance(ds, xr.Dataset) and ds["displacement_m"].attrs["units"] == "m"
    np.testing.assert_array_equal(ds["time"].to_numpy(), COLUMNS["t_s"])


def test_drive_file_is_at_the_controller_rate():
    t = np.arange(100) * 2e-4
    cols = drive_columns(t, np.sin(t), 4e-3, acceleration_m_s2=-np.sin(t))
    assert list(cols) == ["t_s", "drive_displacement_m", "drive_acceleration_m_s2"]
    np.testing.assert_allclose(np.diff(cols["t_s"]), 4e-3)
    with pytest.raises(SimulationError, match="whole multiple"):
        drive_columns(t, np.sin(t), 3e-4)


@pytest.mark.parametrize("kwargs, match", [({"fmt": "xlsx"}, "format"), ({"decimate": 0}, "decimate")])
def test_bad_export_options(tmp_path, kwargs, match):
    with pytest.raises(SimulationError, match=match):
        write_columns(COLUMNS, tmp_path / "x", **kwargs)
