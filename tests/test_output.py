"""Results are written whole or not at all, into a folder one run owns, checked before computing."""

from __future__ import annotations

import os
import socket
import subprocess
import sys

import numpy as np
import pytest
from click.testing import CliRunner

from shaketable.cli import main
from shaketable.errors import OutputError
from shaketable.output import LOCK_NAME, atomic_path, claim_folder, write_text


def test_an_interrupted_write_leaves_the_old_file_and_no_partial_one(tmp_path):
    path = write_text(tmp_path / "tables.md", "old")
    with pytest.raises(KeyboardInterrupt):
        with atomic_path(path) as tmp:
            tmp.write_text("half a tab")
            raise KeyboardInterrupt
    assert path.read_text() == "old" and sorted(p.name for p in tmp_path.iterdir()) == ["tables.md"]


def test_a_folder_in_use_is_refused_and_freed_afterwards(tmp_path):
    with claim_folder(tmp_path / "out") as folder:
        assert (folder / LOCK_NAME).read_text() == f"{socket.gethostname()} pid {os.getpid()}"
        with pytest.raises(OutputError, match="another shaketable run"):
            with claim_folder(folder):
                pass
    assert not (tmp_path / "out" / LOCK_NAME).exists()


def test_a_lock_left_by_a_killed_run_is_taken_over(tmp_path):
    """SIGKILL (a batch system's time limit) leaves the lock; its process is gone, so a resume may go on."""
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()
    folder = tmp_path / "out"
    folder.mkdir()
    (folder / LOCK_NAME).write_text(f"{socket.gethostname()} pid {gone.pid}")
    with claim_folder(folder):
        assert (folder / LOCK_NAME).read_text() == f"{socket.gethostname()} pid {os.getpid()}"
    # a lock of another host, or of a live process, still refuses
    for owner in (f"elsewhere.example pid {gone.pid}", f"{socket.gethostname()} pid {os.getpid()}"):
        (folder / LOCK_NAME).write_text(owner)
        with pytest.raises(OutputError, match="another shaketable run"):
            with claim_folder(folder):
                pass


def test_a_folder_that_cannot_be_made_is_refused_before_computing(tmp_path):
    (tmp_path / "a_file").write_text("")
    with pytest.raises(OutputError, match="cannot write"):
        with claim_folder(tmp_path / "a_file" / "out"):
            pass
    res = CliRunner().invoke(main, ["paper", "--out", str(tmp_path / "a_file" / "out"), "--no-progress"])
    assert res.exit_code == 1 and "cannot write" in res.output


def test_simulate_refuses_a_folder_in_use_at_once_and_writes_mat(tmp_path):
    (tmp_path / LOCK_NAME).write_text("elsewhere.example pid 12345")
    res = CliRunner().invoke(main, ["simulate", "synthetic", "--g", "1", "--peak-mm", "3", "--out", str(tmp_path)])
    assert res.exit_code == 1 and "pid 12345" in res.output and not (tmp_path / "simulation.csv").exists()
    (tmp_path / LOCK_NAME).unlink()
    res = CliRunner().invoke(main, ["simulate", "synthetic", "--g", "1", "--peak-mm", "3", "--format", "mat",
                                    "--decimate", "10", "--compensate", "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    from scipy.io import loadmat

    data = loadmat(tmp_path / "simulation.mat")
    assert {"t_s", "displacement_m", "acceleration_m_s2", "desired_acceleration_m_s2"} <= set(data)
    np.testing.assert_allclose(np.diff(data["t_s"].ravel())[:5], 10 * 2e-4, rtol=1e-9)
    assert set(loadmat(tmp_path / "drive.mat")) >= {"t_s", "drive_displacement_m"}
    assert not (tmp_path / LOCK_NAME).exists()


def test_paper_refuses_a_user_file_it_cannot_read(tmp_path):
    bad = tmp_path / "umbria.AT2"
    bad.write_text("not a record\n")
    res = CliRunner().invoke(main, ["paper", "--umbria", str(bad), "--out", str(tmp_path / "out"), "--no-progress"])
    assert res.exit_code == 1 and str(bad) in res.output


def test_an_interrupted_study_write_leaves_whole_files_and_no_summary(tmp_path, monkeypatch):
    """Ctrl-C while the figures are drawn: the tables written so far are whole, summary.json (last) absent."""
    import shaketable.report as report
    from shaketable.params import default_parameters
    from shaketable.study import StudySettings, load_motions, run_paper_study

    settings = StudySettings(synthetic_duration_s=3.0, controllers=("lqg-ltr", "gpc-rst"), beyond_paper=False)
    motions, notes = load_motions(None, None, settings)
    result = run_paper_study(default_parameters(), motions, notes, settings=settings, jobs=1)

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setitem(report.STUDY_FIGURES, "figure6", interrupted)
    with pytest.raises(KeyboardInterrupt):
        report.write_study(result, tmp_path)
    names = sorted(p.name for p in tmp_path.iterdir())
    assert "summary.json" not in names and not any(n.endswith(".part") or ".part." in n for n in names)
    assert (tmp_path / "tables.md").read_text() == report.render_tables(result.summary)


@pytest.fixture
def umask():
    """``umask(mask)`` sets the process's umask for the test; the old one is restored afterwards."""
    old = os.umask(0o022)
    try:
        yield os.umask
    finally:
        os.umask(old)


@pytest.mark.parametrize("mask, mode", [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_every_output_file_follows_the_umask(tmp_path, umask, mask, mode):
    """A colleague on a shared drive reads the results as they read any file the user makes (not always 0600)."""
    umask(mask)
    with claim_folder(tmp_path / "out") as folder:
        assert (folder / LOCK_NAME).stat().st_mode & 0o777 == mode
        write_text(folder / "tables.md", "x")
        with atomic_path(folder / "sub" / "h.npz") as tmp:
            np.savez(tmp, x=np.zeros(3))
    written = [p for p in (tmp_path / "out").rglob("*") if p.is_file()]
    assert sorted(p.name for p in written) == ["h.npz", "tables.md"]
    assert all(p.stat().st_mode & 0o777 == mode for p in written), [(p.name, oct(p.stat().st_mode)) for p in written]

