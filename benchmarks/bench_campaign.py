"""Benchmark: a 1,000-run campaign on this machine, on a local Dask cluster of one worker and of ``--workers``, and on
a ``dask scheduler`` with two ``dask worker`` processes on localhost.

The campaign: rigid plant (the ideal bench, its bulk modulus, moving mass, valve friction and displacement noise
drawn), one synthetic 20 s motion at Table 1 similitude, LQG-LTR and GPC-RST at 10 and 20 g, ``--samples`` draws
(default 250: 2 x 2 x 250 = 1,000 runs), keeping the metrics a lab accepts a shake on (:data:`ACCEPTANCE_METRICS`),
then the same keeping every metric. Prints, per run, the kernel's time (the compiled closed loop), the scoring's (the
metrics), and the rest (scheduling, transfers, parameter checks, plant set-up, writing; split into what a run's own
wall time holds besides its kernel and scoring, and what lies between runs), each as a ratio to the kernel's
(worker-seconds of the run stage per run), a run's CPU and its kernel's in the worker's thread, the run stage's
throughput, the design stage's and the cluster start's times, and whether the two clusters gave identical results.
Then the scaling: the run stage's throughput on ``--workers`` local workers against one worker's, the same spec in the
same run (issue 27: two workers at least 1.8 times one's), with the load average of the machine before and after
(other jobs on its cores lower the ratio: the cores are shared), and what it would be on idle cores from the CPU per
run of the workers and of this process in the run stage (the client, the saving of the chunks, the local cluster's
scheduler and nannies), with the workers' CPU per run of the two or of the one worker (what the two lose to each
other).

Measured (2 cores, ``--samples 50 --skip-scheduler --skip-all-metrics``, load average 6.3-8.1 from other jobs): 16.7
runs/s on one worker, 17.7 on two (1.06x: the cores were taken); a worker's CPU 19.4 ms a run, this process's 1.8 ms
a run between its first and last chunk, so 2 x 19.4 / (19.4 + 1.8) = 1.83x on two idle cores, the results identical.
Again at load 1.7-2.8: 38.1 and 29.6 runs/s (0.78x: a worker's kernel 13.2 ms a run alone, 32.7 ms beside the other
jobs), CPU 18.4 and 1.56 ms a run: 1.84x on idle cores. The workers' CPU is counted over the whole campaign, its
design stage included (the second cluster finds the designs in the design cache: 0.07 s).
Quiet (load 1.3-1.7, the same options): 54.8 runs/s on one worker, 87 on two, 1.59x; by the CPU per run (a worker
21 ms, this process 1.66 ms) 1.85x on idle cores: the two workers' kernel 9.0 -> 10.8 ms a run and their rest 5.7 ->
7.9 ms, the two sharing the machine's memory and the parent's scheduler, is what the ratio loses.
Then the chunks written by Arrow from their rows (not through a DataFrame) and each chunk sending where its runs
start and stop in the scattered plan (not its RunTasks, tokenised and pickled at each submit): against main in the
same session, alternating, two rounds each (load 6.3-7.8 from other jobs, so the wall ratios, 0.85-1.37x, say only
the load), this process's CPU on two workers 1.52 and 1.65 ms a run on main, 1.05 and 1.34 here (1.1 and 1.47 ->
0.71 and 0.91 on one worker), the workers' 17.6-19.4 ms on both: by the CPU per run 1.83-1.84x on main, 1.87-1.89x
here; the results identical to main's (results.parquet, .csv and every table byte for byte).
Then (issue 27, the 1.8x target) each hypothesis measured, by a run's CPU in its worker's thread (the timing's
``cpu_s``, ``kernel_cpu_s``) and the processes' CPU over the run stage alone: (a) the memory a run touches is 9
channels x 26,516 samples at 10 g (1.9 MB, not 11), and its compiled loop's CPU on two workers 0-16 % more than on one
(7.9 -> 7.9, 8.2 -> 9.6, 8.0 -> 8.4 ms), the whole run's 1-14 % (15.4 -> 16.1, 16.4 -> 18.6, 15.1 -> 17.2 ms): what
the two lose to each other and to the other jobs, which one worker leaves to the free core and two cannot; (b) of a
run's 15 ms, numba's typing of the loop's arguments twice (shaketable._jit.ready 0.6 ms, the call 0.9 ms) is the
largest part that does not compute, not the campaign's to remove; (c) this process's CPU was ~7 ms a chunk (the
scheduler's round trip, the result, the saving) (6 % of a run's at 50 samples): chunks by factoring (half, not a
quarter, of the remaining runs per worker) make 14 chunks of 200 runs instead of 23, this process 0.96-1.09 ->
0.76-0.89 ms a run at 50 samples (at 200 samples the chunks are 50 runs either way: 0.39-0.49 ms on both); work
stealing off changed nothing (0.64-0.78 ms on, 0.74-0.81 off), the monitors are at 1-2 s already; (d) the last chunks
are of 4 runs or fewer, the workers ending within 6-55 ms of each other (once 1.4 s, a worker held off its core by the
other jobs); (e) Dask's broadcast of what every chunk reads (to one worker, then copied to the other) took 30-70 ms of
the run stage with both workers waiting, now done while they design. Against main, alternating, three rounds each
(other jobs on the machine, load 1.6-2.6 at 50 samples, 2.4-3.3 at 200; the wall ratios are the load's): at
``--samples 50`` main 1.73, 1.71, 1.01x, here 1.76, 1.51, 0.89x (2.09x once at load 2.5, the chunks changed alone), by
the CPU per run on idle cores 1.89-1.90x on main and 1.90-1.92x here, and with one worker's CPU per run 1.75-1.82x on
main, 1.65-1.82x here; at ``--samples 200`` main 1.34, 1.15, 1.93x, here 1.06, 1.18, 1.66x, by the CPU per run
1.94-1.95x on both (one worker's: 1.93-2.01x on main, 1.80-2.30x here); the results identical to main's byte for byte
(results.parquet, .csv, the tables). The target is met when the other jobs leave the cores (1.93x, 2.09x) and missed
when they do not.

The next stop, a quiet machine (load 1.0-1.6; ``--skip-scheduler --skip-all-metrics``): 2.14x and 2.05x at the
default 1,000 runs, 1.99x, 1.97x and 1.96x at ``--samples 200``, 1.74x, 1.92x, 1.63x and 1.77x at ``--samples 50``
(a run stage of 1.6 s on two workers); by the CPU per run 1.91-1.95x in every run. Where the short campaign falls
short, a run's CPU in its worker grew with the other worker running (14.8 -> 15.7, 16.3 -> 18.9 ms; its compiled loop
7.4 -> 7.6, 8.3 -> 9.4 ms). The workers' garbage collector set as the command line's (``shaketable.cli.run``) changed
nothing here (a worker's rest 4.9 -> 5.0 ms a run): not done.

Usage: ``python benchmarks/bench_campaign.py [--samples 250] [--workers 2] [--out DIR] [--skip-scheduler]
[--skip-all-metrics]``
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

from shaketable.campaign import parse_campaign_spec, run_campaign
from shaketable.campaign.executors import dask_executor

SPEC = """
[campaign]
name = "bench"
samples = 250
seed = 1
g_levels = [10, 20]
dither = "auto"
metrics = METRICS

[records]
synthetic_seeds = [0]
synthetic_duration_s = 20.0

[controllers.lqg-ltr]
[controllers.gpc-rst]

[parameters."actuator.bulk_modulus"]
dist = "uniform"
low = 60000
high = 120000
unit = "psi"

[parameters."table.table_mass"]
dist = "normal"
mean = 15.0
std = 2.0
unit = "kg"

[parameters."valve.friction_per_acceleration"]
dist = "lognormal"
median = 0.0005
sigma = 0.5

[parameters."sensors.displacement_m"]
dist = "uniform"
low = 0.0
high = 5e-6
"""


#: What a lab accepts a shake on (the spec's ``campaign.metrics``): displacement NRMSE, the acceleration scores
#: (band-limited NRMSE, PGA and 5 %-damped PSA ratios), the command and the limits. ``--all-metrics`` keeps
#: every metric (eq. 17, the delay, the Fourier and displacement-side spectral ratios as well).
ACCEPTANCE_METRICS = ["nrmse", "acc_nrmse", "pga_ratio", "psa_ratio_min", "psa_ratio_max", "psa_within_10pct",
                      "command_rms_a", "saturated_fraction", "stroke_exceeded"]


def bench_spec(samples: int, metrics: list[str] | None):
    """The benchmark's campaign, keeping ``metrics`` (None: every metric)."""
    text = SPEC.replace("metrics = METRICS\n", "" if metrics is None else f"metrics = {metrics!r}\n")
    return parse_campaign_spec(text, "bench_campaign.py").with_samples(samples)


class _Marked:
    """A Dask client's executor that notes this process's CPU time and its workers' (s) as the first chunk of runs
    is submitted and at :meth:`mark`: the run stage alone, not the designs (every chunk in the stage is counted)."""

    def __init__(self, executor):
        self._executor, self._client, self.marks = executor, executor._client, []

    def mark(self) -> None:
        self.marks.append((time.process_time(), sum(self._client.run(time.process_time).values())))

    def submit(self, fn, *args):
        if fn.__name__ == "run_chunk" and not self.marks:
            self.mark()
        return self._executor.submit(fn, *args)


def measure(label: str, spec, out: Path, workers: int, scheduler: str | None = None) -> dict:
    """Run the campaign on one cluster; the wall time, the per-run split, a run's CPU in its worker (its thread's),
    and the CPU per run of the worker processes and of this process in the run stage (:class:`_Marked`; this
    process: the client, the saving of the chunks and, on a local cluster, the scheduler and the nannies)."""
    start = time.perf_counter()
    with dask_executor(scheduler, workers) as executor:
        ready = time.perf_counter()
        marked = _Marked(executor)
        result = run_campaign(spec, out, executor=marked, workers=workers,
                              progress=lambda done, total: marked.mark() if done == total else None)
    wall = time.perf_counter() - start
    t = result.timing
    runs = len(t)
    per_run = result.stages_s["runs"] * workers / runs  # worker-seconds per run in the run stage
    (parent0, workers0), (parent1, workers1) = marked.marks
    kernel, metrics, whole = float(t["kernel_s"].mean()), float(t["metrics_s"].mean()), float(t["run_s"].mean())
    row = {"cluster": label, "runs": runs, "workers": workers, "wall_s": wall, "cluster_start_s": ready - start,
           "design_stage_s": result.stages_s["designs"], "run_stage_s": result.stages_s["runs"],
           "throughput_runs_s": runs / result.stages_s["runs"], "kernel_ms": 1e3 * kernel,
           "metrics_ms": 1e3 * metrics, "rest_ms": 1e3 * (per_run - kernel - metrics),
           "rest_in_run_ms": 1e3 * (whole - kernel - metrics), "rest_between_runs_ms": 1e3 * (per_run - whole),
           "overhead_over_kernel": (per_run - kernel) / kernel,
           "overhead_but_metrics_over_kernel": (per_run - kernel - metrics) / kernel,
           "run_cpu_ms": 1e3 * float(t["cpu_s"].mean()), "kernel_cpu_ms": 1e3 * float(t["kernel_cpu_s"].mean()),
           "worker_cpu_ms": 1e3 * (workers1 - workers0) / runs, "parent_cpu_ms": 1e3 * (parent1 - parent0) / runs,
           "status": result.results["status"].value_counts().to_dict()}
    return row, result.results


def scheduler_with_workers(folder: Path, workers: int):
    """Start ``dask scheduler`` and ``workers`` ``dask worker`` processes on localhost; returns (address, procs)."""
    info = folder / "scheduler.json"
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    procs = [subprocess.Popen([sys.executable, "-m", "dask", "scheduler", "--host", "127.0.0.1", "--port", "0",
                               "--no-dashboard", "--scheduler-file", str(info)], **quiet)]
    while not info.is_file():
        time.sleep(0.2)
    address = json.loads(info.read_text())["address"]
    procs += [subprocess.Popen([sys.executable, "-m", "dask", "worker", address, "--nthreads", "1", "--no-dashboard"],
                               **quiet) for _ in range(workers)]
    from distributed import Client

    with Client(address) as client:
        client.wait_for_workers(workers, timeout=300)
    return address, procs


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=250, help="draws (runs = 4 x samples)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path, default=None, help="folder of the campaigns (default: a temporary one)")
    ap.add_argument("--skip-scheduler", action="store_true", help="only the local cluster")
    ap.add_argument("--skip-all-metrics", action="store_true",
                    help="not the second local campaign keeping every metric")
    args = ap.parse_args()
    spec = bench_spec(args.samples, ACCEPTANCE_METRICS)
    folder = Path(tempfile.mkdtemp(prefix="bench-campaign-")) if args.out is None else args.out
    rows = []
    load_before = os.getloadavg()
    one, one_results = measure("LocalCluster, 1 worker", spec, folder / "one", 1)
    rows.append(one)
    local, local_results = measure("LocalCluster", spec, folder / "local", args.workers)
    local["identical_to_one_worker"] = bool(local_results.equals(one_results))
    rows.append(local)
    load_after = os.getloadavg()
    if not args.skip_all_metrics:
        rows.append(measure("LocalCluster, every metric", bench_spec(args.samples, None), folder / "every",
                            args.workers)[0])
    if not args.skip_scheduler:
        address, procs = scheduler_with_workers(folder, args.workers)
        try:
            remote, remote_results = measure("dask scheduler + workers", spec, folder / "scheduler", args.workers,
                                             address)
        finally:
            for p in procs:
                p.terminate()
        remote["identical_to_local"] = bool(remote_results.equals(local_results))
        rows.append(remote)
    print(pd.DataFrame(rows).to_string(index=False, float_format=lambda x: f"{x:.3g}"))
    ratio = local["throughput_runs_s"] / one["throughput_runs_s"]
    print(f"scaling: {one['throughput_runs_s']:.3g} runs/s on 1 worker, {local['throughput_runs_s']:.3g} runs/s on "
          f"{args.workers}: {ratio:.2f}x (target 1.8x on 2 workers); load average before "
          f"{' '.join(f'{x:.2f}' for x in load_before)}, after the two {' '.join(f'{x:.2f}' for x in load_after)} "
          f"on {os.cpu_count()} cores")
    # Where the cores are this campaign's alone: one worker has a core to itself (this process on another), and
    # n workers on n cores share them with this process. The first figure takes the workers' CPU per run of the n;
    # the second one worker's, so that it also counts what the n lose to each other (the shared cache and memory)
    # beside what this process takes.
    worker, parent, alone = local["worker_cpu_ms"], local["parent_cpu_ms"], one["worker_cpu_ms"]
    n = args.workers
    print(f"  on {n} idle cores by the CPU per run (worker {worker:.3g} ms, this process {parent:.3g} ms): "
          f"{n} * {worker:.3g} / ({worker:.3g} + {parent:.3g}) = {n * worker / (worker + parent):.2f}x; "
          f"with one worker's {alone:.3g} ms: {n} * {alone:.3g} / ({worker:.3g} + {parent:.3g}) = "
          f"{n * alone / (worker + parent):.2f}x")
    print(f"  a run's CPU in its worker: {one['run_cpu_ms']:.3g} ms on 1 worker, {local['run_cpu_ms']:.3g} on {n} "
          f"(its compiled loop {one['kernel_cpu_ms']:.3g} -> {local['kernel_cpu_ms']:.3g} ms)")

if __name__ == "__main__":
    main()
