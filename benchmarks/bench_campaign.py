"""Benchmark: a 1,000-run campaign on this machine, on a local Dask cluster and on a ``dask scheduler`` with two
``dask worker`` processes on localhost.

The campaign: rigid plant (the ideal bench, its bulk modulus, moving mass, valve friction and displacement noise
drawn), one synthetic 20 s motion at Table 1 similitude, LQG-LTR and GPC-RST at 10 and 20 g, ``--samples`` draws
(default 250: 2 x 2 x 250 = 1,000 runs), keeping the metrics a lab accepts a shake on (:data:`ACCEPTANCE_METRICS`),
then the same keeping every metric. Prints, per run, the kernel's time (the compiled closed loop), the
scoring's (the metrics), and the rest (scheduling, transfers, parameter checks, plant set-up, writing; split into
what a run's own wall time holds besides its kernel and scoring, and what lies between runs), each as a
ratio to the kernel's (worker-seconds of the run stage per run), the run stage's throughput, the design stage's
and the cluster start's times, and whether the two clusters gave identical results.

Usage: ``python benchmarks/bench_campaign.py [--samples 250] [--workers 2] [--out DIR] [--skip-scheduler]
[--skip-all-metrics]``
"""

from __future__ import annotations

import argparse
import json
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


def measure(label: str, spec, out: Path, workers: int, scheduler: str | None = None) -> dict:
    """Run the campaign on one cluster; the wall time and the per-run split."""
    start = time.perf_counter()
    with dask_executor(scheduler, workers) as executor:
        ready = time.perf_counter()
        result = run_campaign(spec, out, executor=executor, workers=workers)
    wall = time.perf_counter() - start
    t = result.timing
    runs = len(t)
    per_run = result.stages_s["runs"] * workers / runs  # worker-seconds per run in the run stage
    kernel, metrics, whole = float(t["kernel_s"].mean()), float(t["metrics_s"].mean()), float(t["run_s"].mean())
    row = {"cluster": label, "runs": runs, "workers": workers, "wall_s": wall, "cluster_start_s": ready - start,
           "design_stage_s": result.stages_s["designs"], "run_stage_s": result.stages_s["runs"],
           "throughput_runs_s": runs / result.stages_s["runs"], "kernel_ms": 1e3 * kernel,
           "metrics_ms": 1e3 * metrics, "rest_ms": 1e3 * (per_run - kernel - metrics),
           "rest_in_run_ms": 1e3 * (whole - kernel - metrics), "rest_between_runs_ms": 1e3 * (per_run - whole),
           "overhead_over_kernel": (per_run - kernel) / kernel,
           "overhead_but_metrics_over_kernel": (per_run - kernel - metrics) / kernel,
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
    local, local_results = measure("LocalCluster", spec, folder / "local", args.workers)
    rows.append(local)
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


if __name__ == "__main__":
    main()
