"""Exports of a closed-loop run that labs and other tools read: CSV, NPZ, MATLAB, Parquet, pandas, xarray.

Every history is written with its unit (in the column name, and as an
attribute where the format has them). The *drive file* is what a lab's
controller plays: time and drive displacement (and optionally acceleration)
at the controller's rate.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .errors import SimulationError
from .output import atomic_path
from .shipped import FORMATS
from .textformat import format_rows
from .units import column_unit

def unit_of(name: str) -> str:
    """The unit a column name carries (``displacement_m`` -> ``m``: :func:`shaketable.units.column_unit`),
    ``"1"`` if none."""
    parsed = column_unit(name)
    return "1" if parsed is None else parsed[2]


def _checked(columns: dict[str, np.ndarray], decimate: int) -> dict[str, np.ndarray]:
    if not (isinstance(decimate, int) and decimate >= 1):
        raise SimulationError(f"decimate: must be a whole number >= 1, got {decimate!r}")
    lengths = {np.asarray(v).size for v in columns.values()}
    if len(lengths) != 1:
        raise SimulationError(f"columns of unequal lengths {sorted(lengths)}")
    return {k: np.asarray(v, dtype=float)[::decimate] for k, v in columns.items()}


def to_dataframe(columns: dict[str, np.ndarray]):
    """A pandas ``DataFrame`` of the columns, units in ``df.attrs["units"]`` (needs the ``dataframe`` extra)."""
    import pandas as pd

    df = pd.DataFrame({k: np.asarray(v, dtype=float) for k, v in columns.items()})
    df.attrs["units"] = {k: unit_of(k) for k in columns}
    return df


def to_xarray(columns: dict[str, np.ndarray], time: str = "t_s"):
    """An xarray ``Dataset`` on the time coordinate, each variable with its ``units`` attribute."""
    import xarray as xr

    t = np.asarray(columns[time], dtype=float)
    data = {k: ("time", np.asarray(v, dtype=float), {"units": unit_of(k)}) for k, v in columns.items() if k != time}
    return xr.Dataset(data, coords={"time": ("time", t, {"units": "s"})})


def write_columns(columns: dict[str, np.ndarray], path: Path, fmt: str = "csv", decimate: int = 1,
                  digits: int = 9) -> Path:
    """Write equal-length columns as ``fmt`` (:data:`FORMATS`), every ``decimate``-th sample; returns the path.

    A CSV's numbers have ``digits`` significant digits (17: every float read back as it was).

    ``mat`` holds one MATLAB variable per column plus ``units``, a struct of
    the units (``scipy.io.savemat``); ``parquet`` needs pandas and pyarrow.
    """
    if fmt not in FORMATS:
        raise SimulationError(f"format: must be one of {', '.join(FORMATS)}, got {fmt!r}")
    cols = _checked(columns, decimate)
    with atomic_path(path) as tmp:
        if fmt == "csv":
            _write_csv(tmp, cols, digits)
        elif fmt == "npz":
            with open(tmp, "wb") as fh:
                np.savez_compressed(fh, allow_pickle=False, **cols)
        elif fmt == "mat":
            from scipy.io import savemat

            savemat(tmp, {**{k: v[:, None] for k, v in cols.items()}, "units": {k: unit_of(k) for k in cols}},
                    do_compression=True)
        else:
            to_dataframe(cols).to_parquet(tmp)
    return Path(path)


def _write_csv(path: Path, cols: dict[str, np.ndarray], digits: int) -> None:
    """The header line of the column names, then a row of ``%.{digits}g`` numbers a sample: ``np.savetxt``'s
    bytes, formatted by :func:`shaketable.textformat.format_rows` (compiled loops for a run's 1.3 million numbers:
    0.36 -> 0.03 s, issue 27; a small table Python's ``%``)."""
    with open(path, "wb") as fh:
        fh.write((",".join(cols) + "\n").encode("latin-1"))  # np.savetxt's encoding
        fh.write(format_rows(np.column_stack(list(cols.values())), digits))


def drive_columns(t_s: np.ndarray, drive_m: np.ndarray, controller_ts_s: float,
                  acceleration_m_s2: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """The drive file's columns at the controller's rate: time (s), drive displacement (m) [and acceleration]."""
    t = np.asarray(t_s, dtype=float)
    dt = float(t[1] - t[0]) if t.size > 1 else controller_ts_s
    step = int(round(controller_ts_s / dt))
    if step < 1 or abs(step * dt - controller_ts_s) > 1e-9 * controller_ts_s:
        raise SimulationError(f"the controller's sample time {controller_ts_s:g} s is not a whole multiple of "
                              f"the drive's {dt:g} s")
    out = {"t_s": t[::step], "drive_displacement_m": np.asarray(drive_m, dtype=float)[::step]}
    if acceleration_m_s2 is not None:
        out["drive_acceleration_m_s2"] = np.asarray(acceleration_m_s2, dtype=float)[::step]
    return out
