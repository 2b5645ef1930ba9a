"""Record readers, the catalog, the records folder, the paper's earthquakes and the synthetic motion."""

from __future__ import annotations

import numpy as np
import pytest
from records_helper import SOURCES_PEAK_ACCELERATION_G, real_record_path, real_records

from shaketable.errors import RecordError
from shaketable.motion import (
    PAPER_EARTHQUAKES,
    PAPER_RECORD_NAMES,
    RECORDS_ENV,
    load_record,
    paper_record,
    records_dir,
    synthetic_record,
)
from shaketable.units import STANDARD_GRAVITY as G

# ----------------------------------------------------------------- real records


def _data_files():
    folder = records_dir()
    if folder is None or not folder.is_dir():
        return []
    return sorted(p.name for p in folder.iterdir() if p.is_file() and p.name != "SOURCES.md")


@pytest.mark.parametrize("name", _data_files() or ["(no records folder)"])
def test_every_shared_record_parses_with_its_published_peak_acceleration(name):
    path = real_record_path(name) if name != "(no records folder)" else real_records()
    if name not in SOURCES_PEAK_ACCELERATION_G:
        pytest.skip(f"{name} has no PGA in SOURCES.md known to this test")
    component, peak_g, rounding, npts, dt = SOURCES_PEAK_ACCELERATION_G[name]
    record = load_record(path, component=component)
    assert record.npts == npts
    assert record.dt_s == pytest.approx(dt, rel=1e-12)
    assert record.peak_acceleration_m_s2 / G == pytest.approx(peak_g, abs=rounding * 1.01)
    assert record.source == str(path)


def test_sct_channels_times_and_metadata():
    path = real_record_path("sct190985.txt")
    # SOURCES.md: N-S 0.09953 g at 54.18 s, E-W 0.17117 g at 58.10 s, V 0.03734 g at 61.68 s
    for comp, peak_g, t_peak in (("NS", 0.09953, 54.18), ("EW", 0.17117, 58.10), ("UD", 0.03734, 61.68)):
        record = load_record(path, component=comp)
        assert record.peak_acceleration_m_s2 / G == pytest.approx(peak_g, abs=5e-6)
        assert record.time_s[np.argmax(np.abs(record.acceleration_m_s2))] == pytest.approx(t_peak, abs=1e-9)
        assert record.component == comp
    record = load_record(path, component=2)  # channel numbers do not count the time column
    assert record.component == "EW" and record.t0_s == pytest.approx(0.02)
    assert record.duration_s == pytest.approx(163.40)
    assert record.file_units == "g" and "Mexico" in record.event
    # the done-when figure: PGA of the E-W channel ~ 1.68 m/s²
    assert record.peak_acceleration_m_s2 == pytest.approx(1.68, abs=0.005)
    with pytest.raises(RecordError, match=r"sct190985\.txt.*3 acceleration channels.*NS, EW, UD"):
        load_record(path)


def test_at2_metadata_from_headers():
    west2 = load_record(real_record_path("RSN245_MAMMOTH.K_K-LUL000.AT2"))
    assert west2.event == "Mammoth Lakes-05, 5/26/1980"
    assert west2.station == "Long Valley Dam (Upr L Abut)"
    assert west2.component == "0"
    assert west2.time_s[np.argmax(np.abs(west2.acceleration_m_s2))] == pytest.approx(3.120, abs=0.0051)
    west1 = load_record(real_record_path("B-BAG270.AT2"))
    assert west1.event == "IRPINIA EQ, 11/23/80, 19:35"
    assert west1.station == "BAGNOLI IRPINO" and west1.component == "270"


# ---------------------------------------------------------------- AT2 variants

VALUES = [0.001, -0.002, 0.5, -0.25, 1.0e-4, 0.0, 0.125]


def _at2(tmp_path, header4, values=VALUES, newline="\n", name="x.AT2", per_line=5, units="G"):
    body = [
        "PEER NGA STRONG MOTION DATABASE RECORD",
        "Test Event, 1/2/2003, Some Station, 90",
        f"ACCELERATION TIME SERIES IN UNITS OF {units}",
        header4,
    ]
    for i in range(0, len(values), per_line):
        body.append("".join(f"{v:15.7E}" for v in values[i:i + per_line]) + "   ")
    path = tmp_path / name
    path.write_bytes(newline.join(body).encode() + newline.encode())
    return path


@pytest.mark.parametrize(
    "header, newline",
    [
        ("NPTS=      7, DT=   .0050 SEC,", "\n"),
        ("NPTS=      7, DT=   .0050 SEC", "\n"),
        ("NPTS=      7, DT=   .0050 SEC,", "\r\n"),
        ("NPTS=7, DT=0.005 SEC", "\r\n"),
        ("   7    0.0050    NPTS, DT", "\n"),
        ("   7    0.0050    NPTS, DT", "\r\n"),
    ],
)
def test_at2_header_variants(tmp_path, header, newline):
    record = load_record(_at2(tmp_path, header, newline=newline))
    assert record.dt_s == 0.005 and record.npts == 7
    np.testing.assert_allclose(record.acceleration_m_s2, np.array(VALUES) * G, rtol=1e-7, atol=1e-12)
    assert (record.event, record.station, record.component) == ("Test Event, 1/2/2003", "Some Station", "90")
    assert record.file_units == "g"


def test_at2_component_and_units_checks(tmp_path):
    path = _at2(tmp_path, "NPTS=      7, DT=   .0050 SEC,")
    assert load_record(path, component="90").npts == 7
    assert load_record(path, component=1).npts == 7
    with pytest.raises(RecordError, match="x.AT2.*component 2 does not exist"):
        load_record(path, component=2)
    with pytest.raises(RecordError, match="x.AT2.*holds component '90', not 'EW'"):
        load_record(path, component="EW")
    with pytest.raises(RecordError, match="x.AT2.*units as g, not cm/s2"):
        load_record(path, units="cm/s2")
    with pytest.raises(RecordError, match="x.AT2.*DT = 0.005 s, not the 0.01 s"):
        load_record(path, dt_s=0.01)
    cms = load_record(_at2(tmp_path, "NPTS=      7, DT=   .0050 SEC,", units="CM/S/S", name="c.AT2"))
    np.testing.assert_allclose(cms.acceleration_m_s2, np.array(VALUES) * 0.01, rtol=1e-7, atol=1e-14)


@pytest.mark.parametrize(
    "header, values, pattern",
    [
        ("NPTS=      8, DT=   .0050 SEC,", VALUES, r"x\.AT2: 7 values found but the header \(line 4\) gives NPTS = 8"),
        ("NPTS=      5, DT=   .0050 SEC,", VALUES, r"x\.AT2, line 6: more values than NPTS = 5"),
        ("NPTS=      7, DT=   .0000 SEC,", VALUES, r"x\.AT2, line 4: DT = .0000 must be a positive"),
        ("NPTS=      7, DT=        SEC,", VALUES, r"x\.AT2, line 4: DT is missing"),
        ("NPTS=      7,", VALUES, r"x\.AT2, line 4: DT is missing"),
        ("   7              NPTS, DT", VALUES, r"x\.AT2, line 4: DT is missing"),
        ("   7    0.0000    NPTS, DT", VALUES, r"x\.AT2, line 4: DT = 0.0000 must be a positive"),
        ("NPTS=    7.5, DT=   .0050 SEC,", VALUES, r"x\.AT2, line 4: NPTS '7.5' is not an integer"),
        ("NPTS=      7, DT=   .00x0 SEC,", VALUES, r"x\.AT2, line 4: DT '.00x0' is not a number"),
    ],
)
def test_at2_header_errors(tmp_path, header, values, pattern):
    with pytest.raises(RecordError, match=pattern):
        load_record(_at2(tmp_path, header, values))


def test_at2_bad_tokens(tmp_path):
    path = _at2(tmp_path, "NPTS=      7, DT=   .0050 SEC,")
    lines = path.read_text().splitlines()
    lines[5] = lines[5].replace("1.2500000E-01", "1.25000O0E-01")
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(RecordError, match=r"x\.AT2, line 6: '1\.25000O0E-01' is not a number"):
        load_record(path)
    lines[5] = "            nan"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(RecordError, match=r"x\.AT2, line 6: 'nan' is not a finite number"):
        load_record(path)


def test_the_one_pass_reading_of_the_numbers_is_the_token_by_token_one():
    """The data lines are read in one conversion where every character is one of a decimal's (records._numbers): of
    those strings, Python's float() must read exactly the ones the token-by-token check (records._DECIMAL) accepts."""
    from shaketable.motion.records import _DECIMAL

    rng = np.random.default_rng(17)
    alphabet = np.array(list("0123456789+-.eE"))
    tokens = ["".join(rng.choice(alphabet, size=rng.integers(1, 7))) for _ in range(20000)]
    tokens += ["1e999", "-1E+999", ".5", "5.", "+.5e-3", "1.e5", "e5", ".", "1e", "1e+", "--1", "1+2"]
    for token in tokens:
        try:
            read = float(token)
        except ValueError:
            read = None
        assert (read is not None) == (_DECIMAL.fullmatch(token) is not None), token


def test_the_first_of_two_faults_is_the_one_named(tmp_path):
    """A bad number is named before a later line's wrong column count or extra values, as token by token did."""
    path = tmp_path / "c.txt"
    path.write_text("0.00 1.0\n0.01 BAD\n0.02 1.0\n0.03 1.0 2.0\n")
    with pytest.raises(RecordError, match=r"c\.txt, line 2: 'BAD' is not a number"):
        load_record(path, units="g")
    path.write_text("0.00 1.0\n,,\n")
    with pytest.raises(RecordError, match=r"c\.txt, line 2: a data line of separators only"):
        load_record(path, units="g")
    at2 = _at2(tmp_path, "NPTS=      3, DT=   .0050 SEC,")
    lines = at2.read_text().splitlines()
    lines[4] = lines[4].replace("E-", "X-", 1)
    at2.write_text("\n".join(lines) + "\n")
    with pytest.raises(RecordError, match=r"x\.AT2, line 5: .* is not a number"):
        load_record(at2)


def test_a_bad_token_among_good_ones_is_named_with_its_line(tmp_path):
    good = "\n".join(f"{0.01 * k:.2f} {0.001 * k:.4e}" for k in range(200))
    for bad, word in (("1.5e999", "is not a finite number"), ("1_0", "is not a number"), ("0x10", "is not a number")):
        path = tmp_path / "c.txt"
        path.write_text(good + f"\n2.00 {bad}\n" + good.replace("0.00 ", "2.01 ", 1) + "\n")
        with pytest.raises(RecordError, match=rf"c\.txt, line 201: '{bad}' {word}"):
            load_record(path, units="g")


def test_at2_velocity_series_refused(tmp_path):
    path = _at2(tmp_path, "NPTS=      7, DT=   .0050 SEC,")
    path.write_text(path.read_text().replace("ACCELERATION TIME SERIES IN UNITS OF G",
                                             "VELOCITY TIME SERIES IN UNITS OF CM/S"))
    with pytest.raises(RecordError, match="x.AT2: the header says this is a velocity time series"):
        load_record(path)


# ------------------------------------------------------------------ column files


def _columns(tmp_path, text, name="c.txt"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_time_column_file_and_units(tmp_path):
    text = "# t  a1  a2\n0.10 1.0 10.0\n0.11 2.0 20.0\n0.12 3.0 30.0\n\n"
    path = _columns(tmp_path, text)
    rec = load_record(path, component=2, units="cm/s2")
    assert rec.dt_s == pytest.approx(0.01) and rec.t0_s == pytest.approx(0.10)
    np.testing.assert_allclose(rec.acceleration_m_s2, [0.1, 0.2, 0.3])
    np.testing.assert_allclose(load_record(path, component=1, units="m/s^2").acceleration_m_s2, [1.0, 2.0, 3.0])
    np.testing.assert_allclose(load_record(path, component="1", units="g").acceleration_m_s2, np.array([1, 2, 3]) * G)
    assert load_record(path, component=1, units="gal", dt_s=0.01).npts == 3
    np.testing.assert_allclose(load_record(path, units="g", dt_s=0.5, time_column=False, component=3).acceleration_m_s2,
                               np.array([10.0, 20.0, 30.0]) * G)


def test_single_column_needs_dt(tmp_path):
    path = _columns(tmp_path, "0.1\n-0.2\n0.3\n")
    rec = load_record(path, units="g", dt_s=0.02)
    assert rec.dt_s == 0.02 and rec.npts == 3 and rec.t0_s == 0.0
    with pytest.raises(RecordError, match=r"c\.txt: no time column .* give the time step"):
        load_record(path, units="g")
    with pytest.raises(RecordError, match=r"c\.txt: the time step given must be positive"):
        load_record(path, units="g", dt_s=0.0)


@pytest.mark.parametrize(
    "text, kwargs, pattern",
    [
        ("", {}, r"c\.txt: the file is empty"),
        ("\n  \n", {}, r"c\.txt: the file is empty"),
        ("# only a comment\n", {"units": "g"}, r"c\.txt: the file holds no data lines"),
        ("0.0 1\n0.01 2\n0.03 3\n0.04 4\n", {"units": "g"},
         r"c\.txt, line 3: times are not equally spaced \(step 0\.02 s after t = 0\.01 s"),
        ("0.0 1\n0.01 x2\n", {"units": "g"}, r"c\.txt, line 2: 'x2' is not a number"),
        ("0.0 1 2\n0.01 2\n", {"units": "g", "component": 1}, r"c\.txt, line 2: 2 columns where the first"),
        ("0.0 1\n0.01 2\n", {}, r"c\.txt: the file does not state its units"),
        ("0.0 1\n0.01 2\n", {"units": "furlong"}, r"c\.txt: unknown acceleration unit 'furlong'"),
        ("0.0 1\n0.01 2\n", {"units": "g", "dt_s": 0.02}, r"c\.txt: the time column has a step of 0\.01 s"),
        ("0.0 1 2\n0.01 2 3\n", {"units": "g", "component": 3}, r"c\.txt: component 3 does not exist"),
        ("0.0 1 2\n0.01 2 3\n", {"units": "g", "component": "EW"}, r"c\.txt: channel names are unknown"),
        ("0.0 1 2\n0.01 2 3\n", {"units": "g"}, r"c\.txt: 2 acceleration channels; choose one"),
        ("0.02 1\n0.01 2\n", {"units": "g"}, r"c\.txt: the time column does not increase"),
        ("0.0 1\n", {"units": "g"}, r"c\.txt, line 1: only one sample"),
    ],
)
def test_column_errors(tmp_path, text, kwargs, pattern):
    with pytest.raises(RecordError, match=pattern):
        load_record(_columns(tmp_path, text), **kwargs)


def test_missing_file_is_a_record_error(tmp_path):
    with pytest.raises(RecordError, match=r"nothere\.AT2: cannot read the file"):
        load_record(tmp_path / "nothere.AT2")


def test_sct_catalog_applies_by_name(tmp_path):
    # a file named like the SCT record is read with its channel names and units
    path = _columns(tmp_path, "0.02 0.1 0.2 0.3\n0.04 0.1 -0.4 0.3\n", name="sct190985.txt")
    rec = load_record(path, component="ew")
    np.testing.assert_allclose(rec.acceleration_m_s2, np.array([0.2, -0.4]) * G)
    assert rec.component == "EW" and rec.file_units == "g"
    with pytest.raises(RecordError, match="no channel named 'XY'; the channels are NS, EW, UD"):
        load_record(path, component="XY")


def test_record_is_immutable():
    rec = synthetic_record(1)
    with pytest.raises(ValueError):
        rec.acceleration_m_s2[0] = 1.0
    with pytest.raises(AttributeError):
        rec.dt_s = 1.0  # type: ignore[misc]
    with pytest.raises(RecordError):
        type(rec)(dt_s=0.0, acceleration_m_s2=np.zeros(3))


# ------------------------------------------------------------ folder and paper


def test_records_dir_setting(tmp_path, monkeypatch):
    monkeypatch.setenv(RECORDS_ENV, str(tmp_path))
    assert records_dir() == tmp_path
    with pytest.raises(RecordError, match=r"RSN245_MAMMOTH\.K_K-LUL000\.AT2: the Long Valley-USA 26-05-1980"):
        paper_record("mammoth")
    monkeypatch.delenv(RECORDS_ENV)
    default = records_dir()
    assert default is None or default.name == "records"


def test_paper_names_and_umbria():
    assert PAPER_RECORD_NAMES == ("umbria", "mammoth", "mexico")
    assert PAPER_RECORD_NAMES == tuple(PAPER_EARTHQUAKES)  # the help's names (shaketable.shipped) are the table's
    with pytest.raises(RecordError, match=r"Umbria.*is not available.*pass your own file"):
        paper_record("umbria")
    with pytest.raises(RecordError, match="unknown paper earthquake 'kobe'"):
        paper_record("kobe")


def test_umbria_from_a_user_file(tmp_path):
    path = _columns(tmp_path, "0.0\n0.1\n-0.1\n0.0\n", name="umbria.txt")
    rec = paper_record("Umbria", path=path, units="g", dt_s=0.01)
    assert rec.npts == 4 and rec.peak_acceleration_m_s2 == pytest.approx(0.1 * G)


def test_paper_mexico_and_mammoth():
    folder = real_records()
    mexico = paper_record("mexico", records_dir=folder)
    assert mexico.component == "EW" and mexico.peak_acceleration_m_s2 / G == pytest.approx(0.17117, abs=5e-6)
    mammoth = paper_record("mammoth", records_dir=folder)
    assert mammoth.peak_acceleration_m_s2 / G == pytest.approx(0.1102, abs=5e-5)
    assert "Long Valley Dam" in mammoth.station


# -------------------------------------------------------------------- synthetic


def test_synthetic_record_is_seeded_and_realistic():
    a, b, c = synthetic_record(0), synthetic_record(0), synthetic_record(1)
    np.testing.assert_array_equal(a.acceleration_m_s2, b.acceleration_m_s2)
    assert not np.allclose(a.acceleration_m_s2, c.acceleration_m_s2)
    assert a.dt_s == 0.01 and a.duration_s == pytest.approx(30.0)
    assert a.peak_acceleration_m_s2 == pytest.approx(0.2 * G, rel=1e-12)
    # Saragoni-Hart: the strong part is in the first half, the end is quiet
    acc = np.abs(a.acceleration_m_s2)
    k = acc.size
    assert acc[: k // 2].max() == pytest.approx(a.peak_acceleration_m_s2)
    assert acc[-k // 10:].max() < 0.25 * a.peak_acceleration_m_s2
    other = synthetic_record(3, duration_s=20.0, dt_s=0.005, peak_acceleration_g=0.1)
    assert other.npts == 4001 and other.peak_acceleration_m_s2 == pytest.approx(0.1 * G)


def _at2_lines():
    return [
        "PEER NGA STRONG MOTION DATABASE RECORD",
        "Test event, 1/1/2000, Station, 90",
        "ACCELERATION TIME SERIES IN UNITS OF G",
        "NPTS=      4, DT=   .0100 SEC,",
        "  1.0000000E-01  -2.0000000E-01   3.0000000E-01  -1.0000000E-01",
    ]


def test_at2_units_written_without_in_units_of(tmp_path):
    lines = _at2_lines()
    lines[2] = "ACCELERATION TIME SERIES, CM/S/S"
    path = tmp_path / "cm.AT2"
    path.write_text("\n".join(lines) + "\n")
    record = load_record(path)
    assert record.file_units == "cm/s^2"
    np.testing.assert_allclose(record.acceleration_m_s2, [1e-3, -2e-3, 3e-3, -1e-3])


def test_at2_without_units_needs_them(tmp_path):
    lines = _at2_lines()
    lines[2] = "ACCELERATION TIME SERIES"
    path = tmp_path / "none.AT2"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(RecordError, match="states no units"):
        load_record(path)
    np.testing.assert_allclose(load_record(path, units="g").acceleration_m_s2[0], 0.1 * G)


@pytest.mark.parametrize("token", ["1_000", "\u0661\u0662", "\uff11\uff12", "0x10", "1e5e5"])
def test_only_plain_ascii_numbers(tmp_path, token):
    path = tmp_path / "c.txt"
    path.write_text(f"0.00 {token}\n0.01 0.2\n0.02 0.3\n")
    with pytest.raises(RecordError, match="line 1: .* is not a number"):
        load_record(path, units="g")
    lines = _at2_lines()
    lines[3] = f"NPTS= {token}, DT= .0100 SEC,"
    at2 = tmp_path / "n.AT2"
    at2.write_text("\n".join(lines) + "\n")
    with pytest.raises(RecordError, match="line 4: NPTS .* is not an integer"):
        load_record(at2)


def test_bom_column_file(tmp_path):
    path = tmp_path / "bom.txt"
    path.write_bytes("\ufeff0.00 1\n0.01 2\n0.02 3\n".encode("utf-8"))
    np.testing.assert_allclose(load_record(path, units="cm/s2").acceleration_m_s2, [0.01, 0.02, 0.03])


def test_implausible_records_refused(tmp_path):
    path = tmp_path / "r.txt"
    path.write_text("0.00 0\n0.01 0\n0.02 0\n")
    with pytest.raises(RecordError, match="every acceleration value is zero"):
        load_record(path, units="g")
    path.write_text("0.00 0.1\n0.01 1e200\n0.02 0.3\n")
    with pytest.raises(RecordError, match="line 2: 1e\\+200 g is beyond 50 g"):
        load_record(path, units="g")
    lines = _at2_lines()
    for dt in ("1e-9", "1e300"):
        lines[3] = f"NPTS=      4, DT=   {dt} SEC,"
        at2 = tmp_path / "dt.AT2"
        at2.write_text("\n".join(lines) + "\n")
        with pytest.raises(RecordError, match="line 4: time step .* is outside"):
            load_record(at2)
