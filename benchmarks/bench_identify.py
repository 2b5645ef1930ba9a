"""Time `identify` on two 60 s noise tests of a simulated machine (issue 24: at most 60 s on 2 cores).

Run: ``python benchmarks/bench_identify.py``; prints the wall time and the recovered quantities.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

TESTS = Path(__file__).resolve().parents[1] / "tests"
sys.path[:0] = [str(TESTS / "identify"), str(TESTS)]  # the test's helpers, as pytest's pythonpath has them

from test_identify import G, LEVELS, check_recovery, noise_test, random_machine  # noqa: E402

from shaketable.controllers.registry import design  # noqa: E402
from shaketable.identify import identify_machine  # noqa: E402
from shaketable.params import default_parameters  # noqa: E402


def main() -> None:
    controller = design("three-variable", default_parameters().at_g(G))
    machine = random_machine(np.random.default_rng(1))
    runs = [noise_test(machine, controller, 60.0, level, seed) for seed, level in enumerate(LEVELS, start=1)]
    identify_machine(runs[:1], g_level=G, max_evaluations=1)  # compile once
    start = time.perf_counter()
    ident = identify_machine(runs, g_level=G)
    wall = time.perf_counter() - start
    print(f"identify, two 60 s tests: {wall:.1f} s wall ({ident.evaluations} replays)")
    print({name: round(ratio, 4) for name, ratio in check_recovery(machine, ident).items()})


if __name__ == "__main__":
    main()
