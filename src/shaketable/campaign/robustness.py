"""What a campaign says of each controller: how often it meets each criterion, its worst case, what matters.

All tables are per group of runs sharing controller, g-level and bench
(:data:`GROUP`), from the one-row-per-run results (:mod:`shaketable.campaign.store`):

``probability``
    For each acceptance criterion, the share of the group's runs meeting it.
    A run that is unstable or failed counts as not meeting it: the
    probability is over every run made, never over the good ones only.
``worst_case``
    For each criterion's metric, the worst value among the group's finished
    runs (the lowest for a ``>=`` criterion, the highest for ``<=``), with
    that run's id, record and drawn parameters.
``sensitivity``
    Spearman's rank correlation of each metric with each varied parameter
    over the group's finished runs (NaN where either does not vary).
``instabilities``
    Runs, finished, unstable and failed runs of the group, and the first
    message of each kind.
"""

from __future__ import annotations

import numpy as np

#: The columns that make a group of runs.
GROUP = ["controller", "g_level", "bench"]


def _meets(values, op: str, threshold: float):
    return values >= threshold if op == ">=" else values <= threshold


def robustness_tables(runs, criteria: list[dict], metrics: list[str]) -> dict:
    """The robustness tables of a campaign's results (module docstring) as pandas DataFrames."""
    import pandas as pd

    params = [c for c in runs.columns if c.startswith("param.") and runs[c].nunique() > 1]
    prob, worst, sens, unstable = [], [], [], []
    for keys, group in runs.groupby(GROUP, sort=True):
        case = dict(zip(GROUP, keys))
        ok = group[group["status"] == "ok"]
        for c in criteria:
            met = int((_meets(group[c["metric"]], c["op"], c["threshold"]) & (group["status"] == "ok")).sum())
            prob.append({**case, "criterion": c["label"], "metric": c["metric"], "op": c["op"],
                         "threshold": c["threshold"], "runs": len(group), "met": met,
                         "probability": met / len(group)})
            finite = ok[np.isfinite(ok[c["metric"]])]
            if len(finite):
                at = finite[c["metric"]].idxmin() if c["op"] == ">=" else finite[c["metric"]].idxmax()
                row = finite.loc[at]
                worst.append({**case, "criterion": c["label"], "metric": c["metric"], "worst": row[c["metric"]],
                              "run_id": row["run_id"], "record": row["record"], **{p: row[p] for p in params}})
        for metric in metrics:
            for p in params:
                pair = ok[[p, metric]].astype(float).dropna()
                rho = pair.corr(method="spearman").iloc[0, 1] if len(pair) > 2 else np.nan
                sens.append({**case, "metric": metric, "parameter": p.removeprefix("param."),
                             "spearman": float(rho), "runs": len(pair)})
        counts = group["status"].value_counts()
        first = {s: group.loc[group["status"] == s, "message"].iloc[0] if counts.get(s, 0) else ""
                 for s in ("unstable", "error")}
        unstable.append({**case, "runs": len(group), "ok": int(counts.get("ok", 0)),
                         "unstable": int(counts.get("unstable", 0)), "error": int(counts.get("error", 0)),
                         "first_unstable": first["unstable"], "first_error": first["error"]})
    return {"probability": pd.DataFrame(prob), "worst_case": pd.DataFrame(worst),
            "sensitivity": pd.DataFrame(sens, columns=[*GROUP, "metric", "parameter", "spearman", "runs"]),
            "instabilities": pd.DataFrame(unstable)}
