"""``shaketable records fetch`` / ``verify``: pinned downloads from a local HTTP server on 127.0.0.1."""

from __future__ import annotations

import functools
import hashlib
import http.server
import importlib.util
import shutil
import threading

import pytest
from click.testing import CliRunner
from records_helper import real_record_path

from shaketable.cli import main
from shaketable.errors import RecordError
from shaketable.motion import catalog
from shaketable.motion.catalog import RECORDS_ENV, records_dir
from shaketable.motion.fetch import (
    PINNED_RECORDS,
    default_destination,
    fetch_records,
    pinned_records,
    require_paper_records,
    verify_records,
)
from shaketable.motion.paper import PAPER_EARTHQUAKES, paper_record

needs_records_extra = pytest.mark.skipif(
    importlib.util.find_spec("pooch") is None or importlib.util.find_spec("platformdirs") is None,
    reason="records fetch needs the records extra (pooch, platformdirs)",
)

MEXICO, MAMMOTH = "sct190985.txt", "RSN245_MAMMOTH.K_K-LUL000.AT2"


class _QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, format, *args):  # noqa: A002 - the base class's signature
        pass


@pytest.fixture
def served(tmp_path):
    """``(folder, base_url)``: a local HTTP server serving a temporary folder."""
    folder = tmp_path / "served"
    folder.mkdir()
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0),
                                             functools.partial(_QuietHandler, directory=str(folder)))
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield folder, f"http://127.0.0.1:{server.server_address[1]}/"
    server.shutdown()
    server.server_close()
    thread.join()


def _only_the_user_data_folder(tmp_path, monkeypatch):
    """No setting and no repository checkout: the user's data folder is the only place left."""
    monkeypatch.delenv(RECORDS_ENV, raising=False)
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "xdg"))
    monkeypatch.setattr(catalog, "_repo_root", lambda: None)
    return tmp_path / "xdg" / "shaketable" / "records"


def _serve_real_copies(folder):
    for name in PINNED_RECORDS:
        shutil.copyfile(real_record_path(name), folder / name)


def _sha256(path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_pins_match_the_shared_copies():
    for record in PINNED_RECORDS.values():
        assert _sha256(real_record_path(record.file)) == record.sha256, record.file


def test_pins_cover_the_paper_earthquakes_that_have_a_file():
    files = {q.file for q in PAPER_EARTHQUAKES.values() if q.file is not None}
    assert files == set(PINNED_RECORDS)
    assert PINNED_RECORDS[MEXICO].url == (
        "https://raw.githubusercontent.com/GeorgePapazafeiropoulos/OpenSeismoMatlab/"
        "9998e97ed2f2c4ca5e3ff6d1853a8f5c6695efb0/lib/input/sct190985.txt"
    )


def test_names_select_pins():
    assert [r.file for r in pinned_records(["Mexico", MAMMOTH, "mexico"])] == [MEXICO, MAMMOTH]
    with pytest.raises(RecordError, match=r"umbria: .*no known public copy.*ITACA.*ESM.*--umbria FILE"):
        pinned_records(["mammoth", "umbria"])
    with pytest.raises(RecordError, match="unknown record 'kobe'; use one of umbria, mammoth, mexico"):
        pinned_records(["kobe"])


@needs_records_extra
def test_fetch_from_a_mirror_then_verify(served, tmp_path):
    folder, url = served
    _serve_real_copies(folder)
    dest = tmp_path / "dest"
    dest.mkdir()
    (dest / MEXICO).write_text("a stale copy\n")  # another hash: downloaded again
    paths = fetch_records(None, dest, url)
    assert paths == [dest / name for name in PINNED_RECORDS]
    for path in paths:
        assert path.read_bytes() == (folder / path.name).read_bytes()
    assert [c.status for c in verify_records(dest)] == ["ok", "ok"]
    # files already there with the pinned hash are kept: nothing is downloaded again
    for path in folder.iterdir():
        path.unlink()
    assert fetch_records(["mexico"], dest, url) == [dest / MEXICO]


@needs_records_extra
def test_a_corrupted_download_is_refused(served, tmp_path):
    folder, url = served
    (folder / MEXICO).write_text("0.02 0.1 0.2 0.3\n")
    actual = _sha256(folder / MEXICO)
    dest = tmp_path / "dest"
    with pytest.raises(RecordError, match=rf"sct190985\.txt: download from {url}sct190985\.txt refused: "
                                          rf".*expected sha256:{PINNED_RECORDS[MEXICO].sha256} but got {actual}"):
        fetch_records(["mexico"], dest, url)
    assert not (dest / MEXICO).exists()


@needs_records_extra
def test_a_failed_download_names_the_file_and_url(served, tmp_path):
    _, url = served  # an empty folder: 404
    with pytest.raises(RecordError, match=rf"{MAMMOTH}: download from {url}{MAMMOTH} failed: 404"):
        fetch_records(["mammoth"], tmp_path / "dest", url)


def test_verify_reports_missing_and_corrupted(tmp_path):
    (tmp_path / MEXICO).write_text("not the record\n")
    checks = {c.record.file: c for c in verify_records(tmp_path)}
    assert checks[MEXICO].status == "corrupted" and checks[MEXICO].sha256 == _sha256(tmp_path / MEXICO)
    assert checks[MAMMOTH].status == "missing" and checks[MAMMOTH].sha256 is None


@needs_records_extra
def test_the_study_finds_fetched_records_with_no_configuration(served, tmp_path, monkeypatch):
    folder, url = served
    _serve_real_copies(folder)
    user_data_only = _only_the_user_data_folder(tmp_path, monkeypatch)
    assert records_dir() is None  # the user's data folder holds nothing yet
    assert default_destination() == user_data_only
    fetch_records(None, None, url)
    assert records_dir() == user_data_only
    assert require_paper_records(records_dir()) == user_data_only
    assert paper_record("mammoth").station == paper_record("mammoth", path=folder / MAMMOTH).station


def test_the_setting_is_the_default_destination_and_wins(tmp_path, monkeypatch):
    monkeypatch.setenv(RECORDS_ENV, str(tmp_path))
    assert default_destination() == tmp_path == records_dir()


def test_require_paper_records(tmp_path):
    with pytest.raises(RecordError, match=r"no records folder: set SHAKETABLE_RECORDS or run `shaketable records fetch`"):
        require_paper_records(None)
    with pytest.raises(RecordError, match="is not a folder"):
        require_paper_records(tmp_path / "absent")
    (tmp_path / MEXICO).write_text("")
    with pytest.raises(RecordError, match=rf"lacks {MAMMOTH}; run `shaketable records fetch --dest "):
        require_paper_records(tmp_path)


@needs_records_extra
def test_cli_fetch_and_verify(served, tmp_path):
    folder, url = served
    _serve_real_copies(folder)
    dest = tmp_path / "dest"
    runner = CliRunner()
    fetched = runner.invoke(main, ["records", "fetch", "--base-url", url, "--dest", str(dest), "mammoth"])
    assert fetched.exit_code == 0, fetched.output
    assert fetched.stdout.splitlines() == [str(dest / MAMMOTH)]
    verified = runner.invoke(main, ["records", "verify", "--dest", str(dest)])
    assert verified.exit_code == 1
    assert f"{MAMMOTH}  ok" in verified.stdout and "sct190985.txt" in verified.stdout
    assert "missing" in verified.stdout
    assert "shaketable: error: " in verified.stderr and "1 of 2 pinned records missing or corrupted" in verified.stderr
    (dest / MEXICO).write_text("corrupted\n")
    corrupted = runner.invoke(main, ["records", "verify", "--dest", str(dest)])
    assert f"corrupted: sha256 {_sha256(dest / MEXICO)}, expected {PINNED_RECORDS[MEXICO].sha256}" in corrupted.stdout
    umbria = runner.invoke(main, ["records", "fetch", "umbria", "--dest", str(dest)])
    assert umbria.exit_code == 1 and "ITACA" in umbria.stderr and "Traceback" not in umbria.output
