"""A campaign's HTML report (:func:`write_campaign_report`): robustness tables, metric distributions, sensitivity,
spectra and runs, its input checked first.

It renders what the campaign computed; the figures are drawn by
:mod:`shaketable.figures.campaign` and :mod:`shaketable.figures.spectra`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ReportError
from ..figures.campaign import criterion_figure, sensitivity_figure
from ..figures.spectra import spectra_figure
from ..figures.style import png_bytes
from ..metrics import PSA_TOLERANCE
from .document import HtmlDocument

#: Columns every campaign run row must have.
RUN_COLUMNS = ("run_id", "controller", "g_level", "record", "bench", "status")

#: Values of a run's ``status``.
RUN_STATUSES = ("ok", "unstable", "error")

#: Columns of a campaign's ``sensitivity`` table.
SENSITIVITY_COLUMNS = ("controller", "g_level", "metric", "parameter", "spearman")

#: Comparison operators of an acceptance criterion.
CRITERION_OPS = (">=", "<=")

#: Most run rows the campaign report lists (the whole set is in the campaign's Parquet results).
MAX_RUN_ROWS = 2000


def _check_spectra(spectra: Sequence[Mapping]) -> list[dict]:
    out = []
    for j, s in enumerate(spectra):
        missing = [k for k in ("label", "period_s", "target", "achieved") if k not in s]
        if missing:
            raise ReportError(f"spectra[{j}]: missing key(s) {', '.join(missing)}")
        arrays = {k: np.asarray(s[k], dtype=float) for k in ("period_s", "target", "achieved")}
        sizes = {a.shape for a in arrays.values()}
        if len(sizes) != 1 or arrays["period_s"].ndim != 1 or arrays["period_s"].size < 2:
            raise ReportError(f"spectra[{j}] ({s['label']}): period_s, target and achieved must be 1-D arrays of "
                              f"one length, at least 2 (shapes {[a.shape for a in arrays.values()]})")
        if not np.all(arrays["period_s"] > 0):
            raise ReportError(f"spectra[{j}] ({s['label']}): periods must be positive")
        out.append({"label": str(s["label"]), **arrays})
    return out



def _require_columns(frame, columns: Sequence[str], what: str) -> None:
    if not hasattr(frame, "columns") or not hasattr(frame, "itertuples"):
        raise ReportError(f"{what}: expected a pandas DataFrame, got {type(frame).__name__}")
    missing = [c for c in columns if c not in frame.columns]
    if missing:
        raise ReportError(f"{what}: missing column(s) {', '.join(missing)}")


def _require_numbers(frame, column: str, what: str) -> None:
    try:
        frame[column].to_numpy(dtype=float)
    except (TypeError, ValueError):
        raise ReportError(f"{what}: column {column!r} must hold numbers (dtype {frame[column].dtype})") from None


def _check_criteria(criteria: Sequence[Mapping], runs) -> list[dict]:
    out = []
    for j, c in enumerate(criteria):
        missing = [k for k in ("metric", "op", "threshold", "label") if k not in c]
        if missing:
            raise ReportError(f"criteria[{j}]: missing key(s) {', '.join(missing)}")
        if c["metric"] not in runs.columns:
            raise ReportError(f"criteria[{j}] ({c['label']}): no metric column {c['metric']!r} in the runs")
        _require_numbers(runs, c["metric"], f"criteria[{j}] ({c['label']})")
        if c["op"] not in CRITERION_OPS:
            raise ReportError(f"criteria[{j}] ({c['label']}): op {c['op']!r} is not one of {', '.join(CRITERION_OPS)}")
        try:
            threshold = float(c["threshold"])
        except (TypeError, ValueError):
            threshold = math.nan
        if not math.isfinite(threshold):
            raise ReportError(f"criteria[{j}] ({c['label']}): threshold {c['threshold']!r} is not a finite number")
        out.append({**c, "threshold": threshold})
    return out


def _cases(runs) -> tuple[list[str], list[float]]:
    return sorted(runs["controller"].astype(str).unique()), sorted(float(g) for g in runs["g_level"].unique())



def write_campaign_report(path: Path, runs, tables: Mapping[str, Any], *, title: str,
                          criteria: Sequence[Mapping], spectra: Sequence[Mapping] | None = None) -> Path:
    """Write a campaign's HTML report: robustness tables, metric distributions, sensitivity bars, spectra, runs.

    Parameters
    ----------
    path : Path
        The HTML file to write (atomically).
    runs : pandas.DataFrame
        One row per run: ``run_id``, ``controller``, ``g_level``, ``record``,
        ``bench``, ``status`` (one of :data:`RUN_STATUSES`), the sampled
        parameters as ``param.<dotted key>`` (SI) and the metric columns
        (named as :func:`shaketable.metrics.run_metrics` names them).
    tables : dict of str to pandas.DataFrame
        Robustness tables, each shown sortable under its key (e.g.
        ``probability``, ``worst_case``, ``sensitivity``, ``instabilities``);
        ``sensitivity`` (columns :data:`SENSITIVITY_COLUMNS`) is also drawn as
        bar charts, one figure per metric.
    title : str
        The page's title.
    criteria : list of dict
        Acceptance criteria ``dict(metric=, op=">=" or "<=", threshold=, label=)``:
        each metric's distribution (ECDF per controller, a panel per g-level)
        is drawn with the threshold.
    spectra : list of dict, optional
        ``dict(label=, period_s=, target=, achieved=)``: PSA target against
        achieved with the ±10 % band.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ReportError
        A missing column or key, an unknown status, a malformed criterion or spectrum.
    """
    _require_columns(runs, RUN_COLUMNS, "runs")
    if len(runs) == 0:
        raise ReportError("runs: no runs to report")
    unknown = sorted(set(runs["status"].astype(str)) - set(RUN_STATUSES))
    if unknown:
        raise ReportError(f"runs: status {', '.join(map(repr, unknown))} is not one of {', '.join(RUN_STATUSES)}")
    if not isinstance(tables, Mapping):
        raise ReportError(f"tables: expected a dict of DataFrames, got {type(tables).__name__}")
    _require_numbers(runs, "g_level", "runs")
    for name, frame in tables.items():
        _require_columns(frame, SENSITIVITY_COLUMNS if name == "sensitivity" else (), f"tables[{name!r}]")
    if "sensitivity" in tables:
        for column in ("g_level", "spearman"):
            _require_numbers(tables["sensitivity"], column, "tables['sensitivity']")
    checked = _check_criteria(criteria, runs)
    spectra = _check_spectra(spectra or [])

    doc = HtmlDocument(title)
    controllers, g_levels = _cases(runs)
    params = [c for c in runs.columns if str(c).startswith("param.")]
    doc.paragraph(f"{len(runs)} runs: controllers {', '.join(controllers)}; g-levels "
                  f"{', '.join(f'{g:g}' for g in g_levels)}; records {', '.join(sorted(map(str, runs['record'].unique())))}; "
                  f"benches {', '.join(sorted(map(str, runs['bench'].unique())))}; varied parameters "
                  f"{', '.join(p[len('param.'):] for p in params) or 'none'}. Click a column header to sort a table.")
    counts = runs.groupby(["controller", "g_level"])["status"].value_counts().unstack(fill_value=0)
    doc.table(["controller", "g-level", *RUN_STATUSES],
              [[c, g, *(int(counts.loc[(c, g)].get(s, 0)) for s in RUN_STATUSES)] for c, g in counts.index],
              caption="Runs by status (every run counted: unstable and failed runs are never left out)")
    if checked:
        doc.heading("Acceptance criteria: the metric distributions")
        for c in checked:
            doc.figure(png_bytes(criterion_figure(runs, c, controllers, g_levels)),
                       f"{c['label']}: {c['metric']} {c['op']} {c['threshold']:g} (dashed). Empirical distribution "
                       "per controller over all its runs at the g-level; runs without a finite value (unstable, "
                       "failed) are counted in the total but not drawn, so a curve ends below 1 by their share.")
    for name, frame in tables.items():
        doc.heading(f"Robustness: {name}")
        doc.frame(frame)
        if name == "sensitivity" and len(frame):
            for metric in sorted(frame["metric"].astype(str).unique()):
                doc.figure(png_bytes(sensitivity_figure(frame, metric)),
                           f"Sensitivity of {metric} to each varied parameter (Spearman rank correlation over the "
                           "runs of each controller and g-level; n/a: not computable, e.g. a parameter held fixed).")
    if spectra:
        doc.heading("Response spectra: target against achieved")
        doc.figure(png_bytes(spectra_figure(spectra)), f"5 %-damped PSA; shaded: target ±{PSA_TOLERANCE:.0%}.")
    doc.heading("Runs")
    shown = runs.sort_values("run_id").head(MAX_RUN_ROWS)
    if len(runs) > len(shown):
        doc.paragraph(f"The first {len(shown)} runs of {len(runs)} by run id; every run is in the campaign's "
                      "results (Parquet).")
    doc.frame(shown)
    return doc.write(path)

