"""The command line writes figures to files whatever MPLBACKEND the user's environment holds."""

from __future__ import annotations

import os
import subprocess
import sys


def test_a_bogus_mplbackend_does_not_stop_a_figure_command(tmp_path):
    env = {**os.environ, "MPLBACKEND": "bogus"}
    bare = subprocess.run([sys.executable, "-c", "import matplotlib"], env=env, capture_output=True, text=True)
    assert bare.returncode != 0 and "bogus" in bare.stderr  # what the environment would do on its own
    run = subprocess.run([sys.executable, "-m", "shaketable", "figure", "2", "--out", str(tmp_path)], env=env,
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    assert (tmp_path / "figure2.png").stat().st_size > 0
