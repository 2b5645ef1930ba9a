"""The runner of studies and campaigns: results in item order on any executor, and its workers' set-up."""

from __future__ import annotations

import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor

import pytest

from shaketable.errors import SimulationError
from shaketable.study.runner import run_all

# Page faults per round of a run-like pattern (three 4 MB arrays alive at once, then freed), after a few rounds
# (minor faults of this process, Linux).
FAULTS = """
import resource, sys
import numpy as np
if sys.argv[1] == "set-up":
    from shaketable.study.runner import worker_setup
    worker_setup()
def round():
    arrays = [np.ones(500_000) for _ in range(3)]
for _ in range(5):
    round()
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(20):
    round()
print((resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before) / 20)
"""


def _faults_per_array(mode: str) -> float:
    env = {k: v for k, v in os.environ.items() if not k.startswith("MALLOC_")}  # glibc's own defaults
    done = subprocess.run([sys.executable, "-c", FAULTS, mode], env=env, capture_output=True, text=True, check=True)
    return float(done.stdout)


def _square(x: int) -> int:
    return x * x


def test_results_come_in_item_order_with_progress():
    seen = []
    with ThreadPoolExecutor(3) as pool:
        out = run_all(_square, range(10), executor=pool, progress=lambda done, total: seen.append((done, total)))
    assert out == [x * x for x in range(10)]
    assert seen[-1] == (10, 10) and len(seen) == 10
    assert run_all(_square, []) == []
    with pytest.raises(SimulationError, match="jobs"):
        run_all(_square, [1], jobs=0)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the freed-memory setting is glibc's (Linux)")
def test_a_set_up_worker_reuses_the_memory_it_frees():
    # Without the set-up glibc hands most of the freed 12 MB back to the system and the next round faults it
    # in again (1,900 of its 2,900 pages here).
    assert _faults_per_array("plain") > 500
    assert _faults_per_array("set-up") < 10
