"""Benchmark of the waiting time a user feels (issue 27), against a baseline measured in the same run.

Every figure is the median wall time of ``--repeat`` fresh processes (``python -m shaketable ...``), printed with the
baseline ``python -c "import numpy, scipy, numba"`` of the same run, the difference, and the issue's target:

1. ``simulate mexico --g 10 --controller three-variable --bench realistic --json`` warm, repeated: the design, the
   record's filtering and resampling and the run's capacity check cached (target: baseline + 1 s), and not cached,
   ``--no-cache`` (target: baseline + 3 s);
2. ``capacity mexico --g 1,10,20,40`` warm (target: baseline + 2 s) and not cached, ``--no-cache`` (no target: the
   designs it makes, each controller at each asked g-level and at the largest g-level's answer);
3. every command's and sub-command's ``--help`` (``design lqg-ltr``, ``record info``, ...; target: 0.5 s
   each; the slowest is printed, then each);
4. with ``--paper``: ``shaketable paper`` cold, its design cache and numba's cache both empty folders (target 20 s),
   then warm (target 10 s); long, hence opt-in.

"Warm" is numba's cache filled and, where said, the design cache, and Python's compiled modules written (as an
installed package has them, whatever ``PYTHONDONTWRITEBYTECODE`` says): the first process of each figure fills them
and is not counted. The design cache, the compiled modules (``PYTHONPYCACHEPREFIX``) and the outputs are in a
temporary folder (the user's cache and the sources are not touched);
numba's cache is the environment's (``NUMBA_CACHE_DIR``). The paper's records come from ``SHAKETABLE_RECORDS``;
without them the synthetic motion is run instead, and said. The load average of the machine is printed: on a
shared machine the differences to the baseline, not the seconds, are what compares.

Measured (2 cores, the Mexico City record, ``--repeat 1``, load 1.8-2.4; before -> after the tracking response's
Schur-form solve without python-control, numba loaded on first use and the block CSV writer, same machine, minutes
apart): simulate cached baseline + 5.25 -> + 2.94 s (baseline 0.50 / 0.65 s), ``--no-cache`` + 5.7 -> + 5.3-6.5 s
(alternated runs 6.5-7.0 -> 5.3-6.3 s), capacity + 2.8 -> + 3.1 s (alternated 3.5-4.0 -> 3.6-3.7 s: unchanged),
slowest ``--help`` 1.33 -> 1.01 s (``simulate --help`` 1.05 -> 0.68 s). What is left of simulate's: importing
``scipy.signal`` (0.8-1.2 s; the run needs it: the record's processing and resampling, the capacity check's
filters, the feedforward's bilinear transform; no module loads it when imported), loading the kernels' compiled code from numba's
cache (about 0.7 s) and the capacity check's amplitude search (0.4 s); of ``--help`` (then): the commands' modules
imported the package's registries (numpy, scipy.linalg, ...) for their choices.

No ``--help`` imports numpy or scipy (the registries' names and the help's summaries read from
:mod:`shaketable.shipped`, each command importing what it computes with when it runs, the package's version read on
first use): ``python -X importtime -m shaketable simulate --help`` 577 -> 120 modules, 1.83 -> 0.19 s of imports;
each command's ``--help`` against main, medians of 5 alternated processes, load 6.6-8.3 on 2 cores (``import numpy,
scipy, numba`` 1.16-1.24 s there): slowest 2.92 -> 0.39 s (campaign; params 2.23 -> 0.39, simulate 2.07 -> 0.24,
capacity 2.09 -> 0.31, design 2.37 -> 0.29 s), the group's own 0.39 -> 0.28 s.

The largest g-level searched by the amplitude limits, the controllers designed at its answer only (before: at
every step of the search where the amplitude fitted), ``capacity mexico --g 1,10,20,40`` with an empty design
cache (one process, 2 cores, load 0.4-1.0, minutes apart): 51.0 -> 23.5 s, designs 40 -> 20 (the 16 of the asked
g-levels and 4 at the answer, 30.7 g either way, the same output); warm 7.2 -> 6.5 s (the cache read 40 -> 20 times).

Measured again (2 cores, the Mexico City record, alternated runs of main and this round's code minutes apart, load
6-8: wall times are inflated, CPU times, user + sys, compare better): simulate cached 9.1-12.7 -> 4.6-8.0 s wall,
4.7-6.5 -> 2.5-3.1 s CPU (baseline 0.8-1.5 s wall, 0.5 s CPU), of which the record's filtering and resampling and the
run's capacity check computed once (``shaketable.design_cache.cached_arrays`` / ``cached_json``: no scipy.signal, no
python-control, no capacity bisection in a repeated run) 4.7-6.5 -> 2.5-3.2 s CPU, and one BLAS thread a run 8.0 ->
6.8 s wall at load 8.5 (a second thread only waits for a core); ``--no-cache`` unchanged, 15-18 s wall, 6.8-7.3 s CPU
(the three-variable design, python-control with matplotlib, scipy.signal). What is left of a repeated simulate
(CPU, ~2 s in all): the histories' CSV (0.35-0.45 s, 1.3 million numbers), numba's first compiled call (0.2-0.4 s,
whichever kernel), the package's modules (0.3 s), the run itself (0.23 s), its scores (0.15 s) and reading the
record's text (0.06 s). This script at load 6.3-6.9: simulate repeated 3.83 s (baseline 1.25 s: + 2.58 s),
``--no-cache`` 12.09 s (+ 10.84 s).

On the merged tree of that round (the machine quiet: load 0.7-1.8, ``--repeat 1 --paper``, the Mexico City record):
baseline 0.62 s; simulate repeated 2.40 s (+ 1.77 s), ``--no-cache`` 6.19 s (+ 5.56 s); capacity, designs cached
4.03 s (+ 3.41 s), ``--no-cache`` 8.99 s; slowest ``--help`` 0.14 s (identify; every command 0.08-0.14 s);
``paper`` cold 53.1 s, warm 31.2 s.

``capacity mexico --g 1,10,20,40`` warm, the designs cached: + 3.41 s there, the last of the targets missed. The
record's filtering and resampling, the check at each --g and the largest g-level's search are now read from the
design cache too (``shaketable.capacity.kept_report``, ``design_cache.cached_json``: keyed by the machine, the
processed record and its scaling, the controllers, the tracking loop and the model), and neither the capacity
module nor ``shaketable.motion`` imports the controllers (scipy.linalg) or scipy.fft until it computes with them: a
repeated capacity imports neither scipy nor numba. Against main, alternated fresh processes, medians of 5, load 6-8
on 2 cores (CPU, user + sys, over the baseline's 0.46 s; wall over its 1.40 s): main + 2.85 s CPU (+ 6.84 s wall);
the record's processing cached alone + 2.89 s (scipy.signal still loaded by the check's valve filter: nothing
saved); the checks and the search cached, the controllers imported where they design + 0.26 s (+ 0.73 s); scipy.fft
imported where the spectral band is computed + 0.04 s (+ 0.09 s); a second A/B of main and the final code, the same
way: + 3.62 s CPU (+ 7.41 s wall) -> - 0.06 s (- 0.33 s), the baseline's own time.
This script at load 8: capacity, designs cached, 1.42 s (baseline 1.22 s: + 0.20 s); the same output, text and
--json, as main's. ``--no-cache`` unchanged (13.9 -> 14.3 s CPU, alternated, medians of 2).

A repeated simulate, the next round (2 cores, the Mexico City record, load 5.4-7.1 from other work: CPU times, user
+ sys, compare; medians of 5 processes alternated with main's): 2.42-2.49 -> 2.05-2.22 s CPU (baseline 0.50-0.56 s
CPU), of which the histories' CSV by compiled loops (``shaketable.textformat``, the same bytes) 0.38 -> 0.12 s and
the response spectrum's loop loaded once, not again for a cached reference's read-only arrays, 0.04 s. Python's
compiled modules are now kept (``PYTHONPYCACHEPREFIX``) whatever ``PYTHONDONTWRITEBYTECODE`` says, as an installed
package has them: about 0.1 s of a simulate. What is left is mostly numba's (its first compiled call initialises its
compiler's registries, 0.42-0.46 s CPU, which also imports scipy.linalg: no kernel of ours avoids it) and scipy's
subpackages (``scipy._lib`` loads numpy's ``f2py``, ``testing`` and ``ma``); the package's own modules are 0.08 s.
This script then, load 6.3-7.4, ``--repeat 3``: baseline 2.26 s (inflated: ``nice``), simulate repeated + 1.52 s,
``--no-cache`` + 8.31 s, capacity cached + 2.21 s, slowest ``--help`` 0.43 s (score).

``--no-cache`` with the three-variable design computed, this round: the design's gain searches, Tustin's
discretisation (the notch's too) and its analysis on arrays (``controllers.analysis.StateMatrices``, the closed
loop's matrices, scipy.signal's ``cont2discrete`` and ``tf2ss``), so python-control and the matplotlib.pyplot it
imports are not loaded; each plant of the robustness box linearised once (170 -> 5 linearisations a design); the
frequency responses' solve without broadcast copies (the margins' root refinement, 1 700 loop-gain evaluations a
design, 1.3-2x faster). The designs and the run's JSON are bit-identical. Alternated runs against the round's base,
medians of 5, load 3.1-3.7 on 2 cores: wall baseline + 5.48 -> + 4.75 s (no python-control) -> + 3.57 s (the plants
once, the leaner solve; baseline 0.47 s), CPU (user + sys, steadier) + 4.03 -> + 3.35 -> + 3.33 s; medians of 4 at
load 5.0-6.6: CPU + 4.85 -> + 3.92 -> + 3.72 s. What is left (cProfile, load 5-6): the record's filtering, most of
it importing scipy.signal (which imports scipy.stats), 2.3 s; the first compiled call of numba, whichever kernel
(the design's rest state now), 1.6 s; the capacity check 1.2 s; the histories' CSV 0.57 s; the design's own searches
0.55 s (20 margin checks on 5 plants, their crossings refined by Brent's method). This script then (``--repeat 3``,
load 5.1-6.2): baseline 0.48 s, simulate repeated + 4.11 s, ``--no-cache`` + 8.41 s, capacity + 6.37 s: the load's,
not comparable with the quiet figures above.

``--no-cache``, the next round, on what is ours of it (the design's searches and the run's capacity check; the
imports and numba's first call are not): a robust gain search checks a candidate first at the plant where the last
one failed and stops refining crossings at the first that misses (``controllers.analysis.margins_met``); a
crossing is refined from the grid's responses at its bracket's ends and read at the root Brent evaluated last (2
and 1 of about 7 loop-gain evaluations a crossing); the K_p back-off asks the loop's poles and margins alone
(``has_margins``, no bandwidth); the amplitude search takes the force the verdict computed (3 laminar inverse
dynamics, not 4), the laminar box keeps its plates' Tustin filters (their design took as long as the filtering),
the tracking response runs in cache-sized blocks of 8192 bins. Every registered design at 10 and 40 g, the capacity
report and the run's JSON bit-identical to main's. CPU of the design and the check in one process (the numbers of
``simulate``'s), alternated fresh processes, medians of 5, load 2.1-2.9: design 0.48 -> 0.35 s, check 0.71 ->
0.52-0.56 s (each step: design - 0.09 and check - 0.07 s, the search's order and the verdict's force; - 0.04 and
- 0.03 s, the crossings' ends; check - 0.06 s, the filters kept; - 0.06 s, the blocks; the back-off within the
noise, about - 0.03 s). The command against main, alternated, medians of 7, load 1.9-2.2 on 2 cores (baseline 0.40
s wall, 0.44 s CPU): wall + 2.92 -> + 2.74 s, CPU + 2.95 -> + 2.65 s. What is left of the check: the tracking
response's per-channel sum (``np.einsum``, 0.15 s: BLAS's product is 10x faster but not the same numbers, 1e-12
relative in the demand's peaks), the three laminar forces' filtering (0.09 s) and the bisection's 17 histories
(0.09 s); of the design, Brent's loop-gain evaluations (about 1 000, 0.1 s) and the box's five ZOH (0.03 s). No
module of ours imports scipy.stats: scipy.signal does (``_peak_finding``), and the record's processing needs it.

The cold first run, numba's compiling (``shaketable._jit``): the friction laws and the laminar box's ETDRK4 stages
compiled once and inlined by LLVM (numba's ``forceinline``) instead of numba's inlining, which types and lowers them
again at every call site; no kernel copies an array into a slice (numba compiled that copy's shape check with its
error message, 2.2 s of any process that compiles); the first run says so for every kernel it compiles (the text
writer and the response spectrum too); the study's text writer compiled by a worker with the other warm-ups, not
after the runs. Each kernel's first call in a fresh process, an empty numba cache, numba's loading included (CPU,
load 1.5-2.5): rigid closed loop 13.1 -> 7.9 s, laminar 16.3 -> 7.9 s, text writer 5.4 -> 2.5 s, response spectrum
5.6 -> 2.8 s. The kernels' speed unchanged (``bench_simulate``'s runs, main's and these pinned one to each core at
once, swapped, min of 20: rigid 550-567x -> 539-563x real time, laminar 204-211x -> 205-215x; with the valve rows or
the spool's sub-cycle inlined by LLVM too, 2-3 % slower: numba's inlining kept there), the results bit-identical
(``paper --json``'s summary.json, its CSVs and a simulate's JSON, timings aside). Cold, both caches empty, main (the
searches above in it, not yet in this branch) -> this branch, alternated, load 2.5-3.7 on 2 cores: ``simulate mexico
--g 10 --controller three-variable --bench realistic --json`` 25.0 -> 15.5 s wall (24.9 -> 15.3 s CPU); ``paper``
83.5-86.8 -> 41.6-68.0 s wall (87-90 -> 68-71 s CPU); with main merged, load 1.5-2.9: simulate 24.3 -> 15.1 s wall
(24.1 -> 15.0 s CPU), ``paper`` 62.3 -> 63.5 s wall, 81.4 -> 65.0 s CPU (the wall the load's: a core and a half for
the two workers). The 20 s target is still far: the designs are computed too. What a cold simulate still compiles that it
could run as Python: the plants' right-hand sides and Jacobians for the rest state's few Newton steps (about 2 s).

``paper`` cold, the next round (issue 27), profiled per worker (each pool task's wall and CPU seconds, each numba
compile, in the parent and every worker; 2 cores, load 1.1-2.9 from other work: CPU, user + sys, compares better than
wall). Where a cold run's time went on main: the parent alone for 1.4-2.5 s (imports, the records); the first pool
(10.6-12.8 s CPU a worker) compiling the rigid closed loop (5.6-7.2 s CPU) and the laminar one (7.5-9.4 s) on one
worker each, then the response spectrum (1.9-2.1 s), the text writer (1.9-2.3 s), the 17 designs (3.1-3.5 s) and 7
references (0.9-1.0 s), longest first, neither worker idle for more than 0.2 s; the second pool, forked afresh (16.5-
17.9 s CPU a worker, its end within 0.1 s on both): the 4 iterated cases first (9.3-10.8 s, of which their kernels
1.3 s), the 96 cells (20.0-21.4 s, their kernels 12 s), the envelopes and the capacity checks (3.5 s), each worker
loading every kernel from numba's cache again and both compiling the capacity check's loops (0.6 s each); then the
parent's tables, CSVs and Figures 5-6 beside the report's process (9.6 s CPU: 3 figures 6.2 s, the kept cells'
demands as equivalent sines 1.5 s, their PSA 0.8 s, of which 0.6 s loading the response spectrum), both importing
pyplot (1.5 s each): 6.1-7.7 s wall after the pool. Cut here: a plant's rest state, Jacobian and tare outputs run as
plain Python (``shaketable._jit.plain``): a process compiles only its closed loop (rigid 6.1 -> 4.9 s CPU, laminar
7.8 -> 6.3 s, medians of the runs below; alone in a fresh process 5.6 -> 5.0 s and 8.8 -> 7.1 s); the capacity
check's loops among the first pool's warm-ups; the kept cells' spectra computed with their runs in the pool and kept
with them (``study.paper.cell_spectra``); pyplot and the report's modules imported by the parent at the study's first
result, while the workers compute, so that the report's process inherits them. The tail after the pool 6.1-7.7 ->
4.3-4.4 s wall; summary.json, the CSVs but their timings, tables.md, figures and report.html byte-identical; the
kernels' speed unchanged (their code is; ``bench_simulate``, alternated: project / bare loop 1.04-1.06 -> 1.01-1.05).
Main -> this round, alternated fresh runs minutes apart: at load 2.2-3.0, cold 44.2-46.2 -> 52.8-53.2 s wall (the
others' load moved onto this round's second pool: its CPU 17.3 -> 18.2 s a worker) and 68.8-70.9 -> 65.2-69.4 s CPU;
at load 1.1-1.9, cold 36.0-39.3 -> 34.3-38.3 s wall, 68.1-73.5 -> 64.3-71.0 s CPU; warm 7.6-8.8 -> 6.2-6.7 s wall,
11.3-13.4 -> 9.9-11.6 s CPU (the report's spectra read back). The 20 s target is still far, and not by waiting:
the machine's two cores are busy throughout but for the first 1.5-2.5 s and the tail, so a cold run is its CPU over
two, about 32 s; what is left is the work itself: the closed loops' compiling (11 s CPU), the runs (the cells' 23 s
and the iterated cases' 9 s, half of it in their kernels), the figures (about 9 s of matplotlib), the designs (3 s).

A repeated simulate, the same round (2 cores, the Mexico City record, load 1.0-1.5; identical runs spread over 0.5 s
on this machine this round, so fresh processes alternated with the previous stop's code, a8dd21d, medians of 9):
1.95 -> 1.74 s wall (min 1.81 -> 1.56 s), baseline 0.46 s: + 1.49 -> + 1.28 s. Of it: the FFTs numpy's and the fast
lengths ``fftfilter.fast_length``'s (scipy.fft loaded scipy.special and scipy's array-API layer: 0.08-0.13 s of
imports), the record's 33 000 numbers read in one conversion (0.057 -> 0.029 s), the CSV formatted by a thread a core
(0.093-0.103 -> 0.063-0.070 s), the plants' rest state run as plain Python (four kernels fewer to load). What is left
over the baseline: numba's first compiled call (its target's set-up, 0.2-0.3 s, and ``scipy.linalg``, which it
imports to find BLAS: in scipy 1.17 that loads scipy's array-API layer, which reads every attribute of numpy and so
imports ``numpy.f2py``, ``numpy.testing`` and ``numpy.ma``, 0.15-0.25 s), the package's modules (about 0.1 s), the run
(0.14 s), the CSV (0.13 s: formatting, writing 17.5 MB, said as 30 MB that stop, its fsync) and the scores
(0.1 s). ``--no-cache`` the same
(3.23 -> 3.29 s, medians of 5). This script that day: simulate repeated + 1.36, + 1.88 and + 2.07 s in three runs
(baseline 0.47-0.59 s), ``--no-cache`` + 2.92 to + 3.60 s: the machine's spread.

The next stop (2 cores, the Mexico City record, load 0.5-1.8): the program's own entry point,
``shaketable.cli.run``, sets the garbage collector for a command (thresholds (50 000, 20, 20), not (700, 10, 10);
every tracked object frozen at the end). A warm simulate made 276 collections (0.14 s) and spent 0.15-0.3 s in the interpreter's
last ones at its exit, now 20 (0.05 s) and 0.04 s: fresh processes alternated with 94a54f0, medians of 11, 1.66 ->
1.33 s, baseline 0.43 s, + 1.23 -> + 0.90 s; ``--no-cache`` (medians of 7) 3.19 -> 2.79 s. This script that day,
simulate repeated: + 0.84 (``--repeat 5``), + 1.04, + 1.25, + 1.37, + 1.44 s; ``--no-cache`` + 2.04 to + 3.16 s:
the machine's spread, which the alternated medians see past. A process that imports numpy, scipy and numba and then
calls one trivial function from numba's cache takes 0.5-0.6 s more than the baseline: half of the second a simulate
is allowed goes to numba's first call. The laminar box's inverse dynamics in one compiled loop (40 -> 9 ms a force):
``paper`` cold, alternated with the code before it, medians of 3, 36.9 -> 35.1 s wall, 66 -> 62 CPU s; this script
34.5-36.7 s cold, 5.0-6.1 s warm. Sampled (py-spy, all processes) a cold study's 62 CPU s are: compiling 13, the
compiled kernels running 21, matplotlib 8 (the figures 7), the scores' and capacity checks' FFTs 7.5, the capacity
check's histories 2, the loops' frequency responses 2: the kernels' compiling and running alone are 17 s of the
20 s target on two cores.

The stop after (2 cores, the Mexico City record; the host's load swung during it: identical cold studies took 27 s
in its first hour, 34-42 s in its last): ``paper`` cold, this script at its start 28.1 s (warm 4.46 s); each
change measured on its own, the results unchanged (summary.json 0 numbers moved, tables.md, the report and the
figures byte for byte). No C wrapper compiled for any kernel (numba's ``no_cfunc_wrapper``): a fresh process's
rigid closed loop 4.2 -> 4.0 s, the laminar 5.1 -> 4.8 s. A table under 500 000 numbers written by Python's ``%``
(``textformat.COMPILED_NUMBERS``): the study's CSV files (0.2 million numbers) load no numba in the command's
process and the text writer is not compiled among the warm-ups (1.56 CPU s of the set-up; cold 28.4 -> 27.2 s,
one run each). The five figures drawn by two forked workers while the command writes the tables, the report's
HTML then around them (it was one process drawing the report's three while the command drew Figures 5 and 6):
warm 4.66 -> 3.96 s (alternated medians of 5), the tail of a cold study the same. numba imported and its target
set up (its contexts refreshed) once in the command's process before it forks the study's workers
(``_jit.load_numba``): 0.5 s there, 0.6-1.3 s less in each of the four workers' first compiling (a fresh rigid
loop forked after it 4.2 s, without 4.8-5.5 s); cold, alternated with the code before it, medians of 3: numba
imported alone 29.8 -> 28.1 s and 29.1 -> 28.6 s, its contexts refreshed too 36.3 -> 30.2 s (a heavier load).
Against this stop's start, alternated, at the heavy load of its end: 41.7 -> 37.6 s (medians of 3; 34.8-42.6 and
34.4-40.0 s). Left: the command's own start (its imports, the records' processing and numba's set-up, about 2 s on
one core while the other idles) could overlap the closed loops' compiling, about 0.5 s.

Usage: ``python benchmarks/bench_waiting.py [--repeat N] [--paper]``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import click

from shaketable.cli import main as cli


def _wall(args: list[str], env: dict, cwd: Path, repeat: int, warm_up: bool = True) -> float:
    """Median wall time, s, of ``repeat`` runs of ``args`` (after one run not counted when ``warm_up``)."""
    times = []
    for k in range(repeat + int(warm_up)):
        start = time.perf_counter()
        done = subprocess.run(args, env=env, cwd=cwd, capture_output=True, text=True)
        elapsed = time.perf_counter() - start
        if done.returncode != 0:
            raise SystemExit(f"{' '.join(args)} failed:\n{done.stderr[-2000:]}")
        if k >= int(warm_up):
            times.append(elapsed)
    return statistics.median(times)


def _commands() -> list[list[str]]:
    """Every command's and every group's sub-command's words (``["design", "lqg-ltr"]``), the groups too."""
    ctx = click.Context(cli)
    found = []

    def walk(path: list[str], command: click.Command) -> None:
        if path:
            found.append(path)
        if isinstance(command, click.Group):
            for name in command.list_commands(ctx):
                walk([*path, name], command.get_command(ctx, name))

    walk([], cli)
    return found


def _row(what: str, seconds: float, baseline: float, target: str) -> None:
    print(f"  {what:58s} {seconds:7.2f} s  (baseline + {seconds - baseline:5.2f} s)  target {target}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=3, help="fresh processes per figure (median)")
    ap.add_argument("--paper", action="store_true", help="also time `shaketable paper` warm (minutes)")
    opts = ap.parse_args()
    py = sys.executable
    with tempfile.TemporaryDirectory(prefix="bench-waiting-") as tmp:
        cwd = Path(tmp)
        # Python's compiled modules as an installed package has them (PYTHONDONTWRITEBYTECODE would recompile every
        # module of every process: about 0.1 s of a simulate), kept in the temporary folder, not beside the sources.
        env = {**os.environ, "SHAKETABLE_CACHE_DIR": str(cwd / "designs"), "PYTHONPYCACHEPREFIX": str(cwd / "pycache")}
        env.pop("SHAKETABLE_NO_CACHE", None)
        env.pop("PYTHONDONTWRITEBYTECODE", None)
        folder = os.environ.get("SHAKETABLE_RECORDS")
        record = "mexico" if folder and any(Path(folder).glob("*")) else "synthetic"
        print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())} on {os.cpu_count()} cores; "
              f"record {record}" + ("" if record == "mexico" else " (SHAKETABLE_RECORDS not set: the synthetic motion)"))
        baseline = _wall([py, "-c", "import numpy, scipy, numba"], env, cwd, opts.repeat)
        label = 'baseline: python -c "import numpy, scipy, numba"'
        print(f"  {label:58s} {baseline:7.2f} s")
        sim = [py, "-m", "shaketable", "simulate", record, "--g", "10", "--controller", "three-variable",
               "--bench", "realistic", "--json"]
        _row("simulate ... --json, repeated: all cached", _wall(sim, env, cwd, opts.repeat), baseline,
             "baseline + 1 s")
        _row("simulate ... --json --no-cache", _wall([*sim, "--no-cache"], env, cwd, opts.repeat), baseline,
             "baseline + 3 s")
        cap = [py, "-m", "shaketable", "capacity", record, "--g", "1,10,20,40"]
        _row("capacity ... --g 1,10,20,40, designs cached", _wall(cap, env, cwd, opts.repeat), baseline,
             "baseline + 2 s")
        _row("capacity ... --g 1,10,20,40 --no-cache", _wall([*cap, "--no-cache"], env, cwd, opts.repeat), baseline,
             "none (designs each g-level once)")
        helps = {" ".join(path): _wall([py, "-m", "shaketable", *path, "--help"], env, cwd, opts.repeat, warm_up=False)
                 for path in _commands()}
        slowest = max(helps, key=helps.__getitem__)
        _row(f"slowest --help ({slowest})", helps[slowest], baseline, "0.5 s")
        print("    " + ", ".join(f"{name} {t:.2f}" for name, t in helps.items()))
        if opts.paper:
            paper = [py, "-m", "shaketable", "paper", "--out", str(cwd / "paper"), "--json"]
            cold = {**env, "SHAKETABLE_CACHE_DIR": str(cwd / "cold-designs"), "NUMBA_CACHE_DIR": str(cwd / "cold-numba")}
            _row("paper, cold (empty design and numba caches)", _wall(paper, cold, cwd, 1, warm_up=False), baseline,
                 "20 s")
            _row("paper, warm", _wall(paper, env, cwd, 1), baseline, "10 s")
        print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
