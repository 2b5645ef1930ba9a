"""Where the motion tests find the real records (``SHAKETABLE_RECORDS``), and what is known of them.

The PGA values are those published in ``shared/records/SOURCES.md`` (computed
there from the files by the person who copied them), not results of this
package.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from shaketable.motion import RECORDS_ENV, records_dir

#: file -> (component to read, PGA in g from SOURCES.md, its rounding, npts, dt_s)
SOURCES_PEAK_ACCELERATION_G: dict[str, tuple[str | None, float, float, int, float]] = {
    "sct190985.txt": ("EW", 0.17117, 5e-6, 8171, 0.02),
    "RSN244_MAMMOTH.K_K-CVK090.AT2": (None, 0.1344, 5e-5, 5999, 0.005),
    "RSN244_MAMMOTH.K_K-CVK180.AT2": (None, 0.0993, 5e-5, 5999, 0.005),
    "RSN244_MAMMOTH.K_K-CVK-UP.AT2": (None, 0.0500, 5e-5, 5999, 0.005),
    "RSN245_MAMMOTH.K_K-LUL000.AT2": (None, 0.1102, 5e-5, 5999, 0.005),
    "RSN245_MAMMOTH.K_K-LUL090.AT2": (None, 0.0722, 5e-5, 5999, 0.005),
    "RSN245_MAMMOTH.K_K-LUL-UP.AT2": (None, 0.0273, 5e-5, 5999, 0.005),
    "RSN230_MAMMOTH.I_I-CVK090.AT2": (None, 0.4195, 5e-5, 5999, 0.005),
    "RSN230_MAMMOTH.I_I-CVK180.AT2": (None, 0.4424, 5e-5, 5999, 0.005),
    "RSN231_MAMMOTH.I_I-LUL000.AT2": (None, 0.4303, 5e-5, 5999, 0.005),
    "RSN231_MAMMOTH.I_I-LUL090.AT2": (None, 0.2713, 5e-5, 5999, 0.005),
    "RSN232_MAMMOTH.I_I-MLS254.AT2": (None, 0.3243, 5e-5, 5999, 0.005),
    "RSN232_MAMMOTH.I_I-MLS344.AT2": (None, 0.2429, 5e-5, 5999, 0.005),
    "B-BAG270.AT2": (None, 0.0581, 5e-5, 14488, 0.0029),
    "GIL067.AT2": (None, 0.3570, 5e-5, 7991, 0.005),
    "H12180.AT2": (None, 0.2571, 5e-5, 4000, 0.01),
}


def real_records() -> Path:
    """The records folder, or skip the test saying why."""
    folder = records_dir()
    if folder is None:
        pytest.skip(f"no real records: {RECORDS_ENV} is not set and ../shared/records is absent")
    if not folder.is_dir():
        pytest.skip(f"no real records: {RECORDS_ENV}={folder} is not a folder")
    return folder


def real_record_path(name: str) -> Path:
    """A file of the records folder, or skip the test saying why."""
    path = real_records() / name
    if not path.is_file():
        pytest.skip(f"{name} is not in the records folder {path.parent}")
    return path
