"""The spectra a campaign's report shows: PSA target against achieved for each controller's worst and median run.

A run's result depends on its inputs only, so these runs are played again
here (:func:`shaketable.campaign.worker.replay`) rather than keeping every run's histories. The
runs are picked among each controller's finished runs by the first
criterion's metric: the worst (lowest for ``>=``, highest for ``<=``) and
the one nearest the median.
"""

from __future__ import annotations

import numpy as np

from ..metrics import psa_pair
from .worker import RunTask, Shared, design, replay


def picked_runs(results, criterion: dict) -> list[tuple[str, str]]:
    """``(label, run id)`` of the worst and the median finished run of each controller by ``criterion``."""
    metric, out = criterion["metric"], []
    for controller, group in results[results["status"] == "ok"].groupby("controller", sort=False):
        values = group[metric].astype(float)
        values = values[np.isfinite(values)]
        if values.empty:
            continue
        worst = values.idxmin() if criterion["op"] == ">=" else values.idxmax()
        median = (values - values.median()).abs().idxmin()
        for what, at in (("worst", worst), ("median", median)):
            row = group.loc[at]
            out.append((f"{controller}, {row['g_level']:g} g, {row['record']}: {what} {metric} {values[at]:.3g}",
                        row["run_id"]))
    return out


def report_spectra(shared: Shared, tasks: dict[str, RunTask], design_tasks: dict, results) -> list[dict]:
    """PSA target and achieved (m/s², 5 % damped, over the band the runs were scored on) of the :func:`picked_runs`.

    ``shared.designs`` holds the designs made; any other the runs need is made here.
    """
    if not shared.spec.criteria:
        return []
    out = []
    for label, run_id in picked_runs(results, shared.spec.criteria[0]):
        task = tasks[run_id]
        if task.design_key not in shared.designs:
            shared.designs[task.design_key] = design(design_tasks[task.design_key])
        ref, _, runs = replay(shared, task, shared.designs[task.design_key])
        periods, target, achieved = psa_pair(ref.acceleration_m_s2, runs[-1].acceleration_m_s2, ref.dt_s,
                                             ref.scored_band_hz)
        out.append({"label": label, "run_id": run_id, "period_s": periods, "target": target, "achieved": achieved})
    return out
