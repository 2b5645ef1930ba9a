"""Self-contained HTML reports: the paper study's (:func:`write_paper_report`) and a campaign's (:func:`write_campaign_report`).

One file, readable offline: the figures are PNG images embedded as
``data:`` URLs (drawn with matplotlib's object API, no pyplot state), the
style sheet and a small script are inline, and nothing is fetched from the
network. Every table is sortable: a click on a column header sorts the rows
by that column (numbers as numbers, by the raw value each cell carries in
``data-sort``; text case-insensitively; missing values last), a second click
reverses the order.

:class:`HtmlDocument` is the builder both reports use: headings,
paragraphs, lists, sortable tables and figures, rendered in order.
"""

from __future__ import annotations

import base64
import html
import io
import math
import numbers
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from scipy.fft import next_fast_len

from .capacity import equivalent_sine_m_s2, sine_capacity_m_s2
from .errors import ReportError
from .figures.capacity import CURVE_FREQUENCIES_HZ
from .metrics import PSA_TOLERANCE, acceleration_from_displacement, psa_pair, shown_metrics
from .output import write_text
from .params import ShakerParameters
from .report import _name, capacity_text, iterated_notes, iterated_run_text, verdicts
from .study.paper import StudyResult
from .study.paper_data import PAPER_INDEX, TABLES, TITLES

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

#: Resolution of the embedded figures, dots per inch.
FIGURE_DPI = 110

_CSS = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1200px; padding: 0 1em; color: #222; }
h1 { font-size: 1.6em; } h2 { font-size: 1.3em; margin-top: 2em; } h3 { font-size: 1.1em; }
.scroll { overflow-x: auto; margin: 1em 0; }
table.sortable { border-collapse: collapse; font-size: 0.85em; }
table.sortable caption { caption-side: top; text-align: left; font-weight: bold; padding: 0.3em 0; }
table.sortable th, table.sortable td { border: 1px solid #ccc; padding: 0.25em 0.5em; text-align: right; }
table.sortable td:not([data-sort]), table.sortable th:first-child { text-align: left; }
table.sortable th { background: #eee; cursor: pointer; user-select: none; position: sticky; top: 0; }
table.sortable th[aria-sort="ascending"]::after { content: " \\25B2"; }
table.sortable th[aria-sort="descending"]::after { content: " \\25BC"; }
table.sortable tbody tr:nth-child(even) { background: #f7f7f7; }
figure { margin: 1.5em 0; } figure img { max-width: 100%; height: auto; border: 1px solid #ddd; }
figcaption { font-size: 0.9em; color: #444; margin-top: 0.3em; }
"""

# Sorting: numbers by value, text case-insensitively, empty cells last whatever the direction.
_JS = """
(function () {
  "use strict";
  function key(cell) {
    var raw = cell.hasAttribute("data-sort") ? cell.getAttribute("data-sort") : cell.textContent;
    raw = raw.trim();
    if (raw === "") { return {kind: 2, value: 0}; }
    var n = Number(raw);
    return isNaN(n) ? {kind: 1, value: raw.toLowerCase()} : {kind: 0, value: n};
  }
  function compare(a, b) {
    if (a.kind !== b.kind) { return a.kind - b.kind; }
    return a.value < b.value ? -1 : (a.value > b.value ? 1 : 0);
  }
  function sortBy(table, column, th) {
    var body = table.tBodies[0];
    var descending = th.getAttribute("aria-sort") === "ascending";
    var rows = Array.prototype.slice.call(body.rows).map(function (row, i) {
      return {row: row, key: key(row.cells[column]), index: i};
    });
    rows.sort(function (a, b) {
      var c = compare(a.key, b.key);
      if (descending && a.key.kind === b.key.kind) { c = -c; }
      return c !== 0 ? c : a.index - b.index;
    });
    rows.forEach(function (r) { body.appendChild(r.row); });
    Array.prototype.forEach.call(table.tHead.rows[0].cells, function (h) { h.removeAttribute("aria-sort"); });
    th.setAttribute("aria-sort", descending ? "descending" : "ascending");
  }
  document.querySelectorAll("table.sortable").forEach(function (table) {
    Array.prototype.forEach.call(table.tHead.rows[0].cells, function (th, column) {
      th.tabIndex = 0;
      th.title = "sort by this column";
      th.addEventListener("click", function () { sortBy(table, column, th); });
      th.addEventListener("keydown", function (e) { if (e.key === "Enter") { sortBy(table, column, th); } });
    });
  });
}());
"""



def _sort_value(x) -> str:
    """A number as the script reads it back (``Number(...)``); empty for None and NaN, which sort last."""
    if x is None or math.isnan(float(x)):
        return ""
    x = float(x)
    return repr(x) if math.isfinite(x) else ("Infinity" if x > 0 else "-Infinity")


def _cell(value) -> str:
    """One ``<td>``: a number shown to 4 significant digits with its raw value in ``data-sort``; ``(text, number)``
    pairs show the text and sort by the number; None and NaN show "n/a" and sort last."""
    if isinstance(value, tuple):
        text, raw = value
        return f'<td data-sort="{_sort_value(raw)}">{html.escape(str(text))}</td>'
    if isinstance(value, (bool, np.bool_)):
        return f'<td data-sort="{int(value)}">{"yes" if value else "no"}</td>'
    if value is None or isinstance(value, numbers.Real):
        text = "n/a" if value is None or math.isnan(value) else f"{float(value):.4g}"
        return f'<td data-sort="{_sort_value(value)}">{text}</td>'
    return f"<td>{html.escape(str(value))}</td>"


class HtmlDocument:
    """A self-contained HTML page built in order: headings, text, sortable tables, embedded figures.

    Parameters
    ----------
    title : str
        The page's title and first heading.
    """

    def __init__(self, title: str):
        self.title = title
        self._parts: list[str] = [f"<h1>{html.escape(title)}</h1>"]

    def heading(self, text: str, level: int = 2) -> None:
        """A section heading (``level`` 2 or 3)."""
        self._parts.append(f"<h{level}>{html.escape(text)}</h{level}>")

    def paragraph(self, text: str) -> None:
        """A paragraph of plain text."""
        self._parts.append(f"<p>{html.escape(text)}</p>")

    def items(self, lines: Sequence[str]) -> None:
        """A bulleted list (nothing when ``lines`` is empty)."""
        if lines:
            self._parts.append("<ul>" + "".join(f"<li>{html.escape(s)}</li>" for s in lines) + "</ul>")

    def table(self, columns: Sequence[str], rows: Sequence[Sequence], caption: str | None = None) -> None:
        """A sortable table; each value a number, text, None or a ``(text, number)`` pair (see :func:`_cell`)."""
        head = "".join(f'<th scope="col">{html.escape(str(c))}</th>' for c in columns)
        body = "".join("<tr>" + "".join(_cell(v) for v in row) + "</tr>" for row in rows)
        cap = f"<caption>{html.escape(caption)}</caption>" if caption else ""
        self._parts.append(f'<div class="scroll"><table class="sortable">{cap}<thead><tr>{head}</tr></thead>'
                           f"<tbody>{body}</tbody></table></div>")

    def frame(self, frame, caption: str | None = None) -> None:
        """A pandas DataFrame as a sortable table (its index left out)."""
        self.table([str(c) for c in frame.columns], list(frame.itertuples(index=False, name=None)), caption)

    def figure(self, fig, caption: str) -> None:
        """A matplotlib figure, embedded as a base64 PNG with its caption."""
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=FIGURE_DPI)
        data = base64.b64encode(buf.getvalue()).decode("ascii")
        alt = html.escape(caption, quote=True)
        self._parts.append(f'<figure><img src="data:image/png;base64,{data}" alt="{alt}">'
                           f"<figcaption>{html.escape(caption)}</figcaption></figure>")

    def render(self) -> str:
        """The whole page as text."""
        return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
                "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
                f"<title>{html.escape(self.title)}</title><style>{_CSS}</style></head><body>\n"
                + "\n".join(self._parts) + f"\n<script>{_JS}</script>\n</body></html>\n")

    def write(self, path: Path) -> Path:
        """Write the page to ``path`` atomically (:func:`shaketable.output.write_text`); returns the path."""
        return write_text(Path(path), self.render())


def _new_figure(n_panels: int, width_in: float = 11.0, panel_height_in: float = 3.0, columns: int = 2):
    """A matplotlib figure (no pyplot) with ``n_panels`` axes in a grid of ``columns``; returns (figure, axes)."""
    from matplotlib.figure import Figure

    ncols = max(1, min(columns, n_panels))
    nrows = math.ceil(n_panels / ncols)
    fig = Figure(figsize=(width_in, panel_height_in * nrows), layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False).ravel()
    for ax in axes[n_panels:]:
        ax.set_visible(False)
    return fig, axes[:n_panels]


def spectra_figure(spectra: Sequence[Mapping]):
    """PSA target against achieved, one panel per spectrum, the target's ±10 % band shaded.

    Each spectrum is a mapping with ``label``, ``period_s``, ``target`` and
    ``achieved`` (PSA, m/s²).
    """
    fig, axes = _new_figure(len(spectra))
    for ax, s in zip(axes, spectra):
        period, target, achieved = (np.asarray(s[k], dtype=float) for k in ("period_s", "target", "achieved"))
        ax.fill_between(period, target * (1 - PSA_TOLERANCE), target * (1 + PSA_TOLERANCE), color="0.85",
                        label=f"target ±{PSA_TOLERANCE:.0%}")
        ax.loglog(period, target, "k", lw=1.2, label="target")
        ax.loglog(period, achieved, "C1", lw=1.0, marker=".", ms=3, label="achieved")
        ax.set_title(str(s["label"]), fontsize=9)
        ax.set_xlabel("period (s)")
        ax.set_ylabel("PSA, 5 % damped (m/s²)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7, loc="lower left")
    return fig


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


# ---------------------------------------------------------------------------------------------- the paper study


def _study_columns() -> list[str]:
    return (["Case", "Controller", "eq. 17 paper (m² s)", "eq. 17 ours (m² s)"]
            + [m.heading for m in shown_metrics("study")] + ["capacity (binding)", "stroke"])


def _study_row(table: str, r: dict) -> list:
    """One cell of the study as a table row: the metrics of the catalogue's "study" view in their shown units."""
    published = PAPER_INDEX.get(table, {}).get(r["column"], {}).get(r["controller"])
    values = [(m.show(r.get(m.name)), m.scaled(r.get(m.name))) for m in shown_metrics("study")]
    if r.get("index_eq17") is None:
        stroke = "n/a"
    else:
        stroke = "EXCEEDED" if r.get("stroke_exceeded") else "within"
    capacity = (capacity_text(r), r.get("capacity_utilisation"))
    return [r["column"], _name(r["controller"]), published, r.get("index_eq17"), *values, capacity, stroke]


def _study_tables(doc: HtmlDocument, tables: dict, bench: str = "") -> None:
    for table in TABLES:
        rows = tables[table]
        doc.heading(TITLES[table] + (f", on the {bench} bench" if bench else ""), level=3)
        doc.table(_study_columns(), [_study_row(table, r) for r in rows])
        doc.items(verdicts(table, rows))
        doc.items(sorted({r["note"] for r in rows if r.get("note")}))


def _iterated_table(doc: HtmlDocument, rows: list[dict]) -> None:
    """The "beyond the paper" drive-iteration table (:func:`shaketable.report.markdown_iterated`)."""
    doc.heading(f"Beyond the paper: drive iteration on the {rows[0]['bench']} bench")
    doc.paragraph(f"Each of the paper's records at Table 1 similitude, {rows[0]['controller'].upper()}, friction on: run "
                  "0 plays the record, each further run the drive corrected by the inverse of the machine's "
                  "identified closed loop (shaketable.drive.iteration); capacity: the reference's binding limit.")
    doc.table(["Record", "g", "run"] + [m.heading for m in shown_metrics("iterated")] + ["capacity"],
              [[r["record_label"], r["g_level"], (iterated_run_text(r), r.get("iteration")),
                *[(m.show(r.get(m.name)), m.scaled(r.get(m.name))) for m in shown_metrics("iterated")],
                (capacity_text(r), r.get("capacity_utilisation"))] for r in rows])
    doc.items(iterated_notes(rows))


def _psa_spectra(result: StudyResult) -> list[dict]:
    """PSA of the target and of the achieved motion of each cell whose histories the study kept."""
    rows = {(t, r["column"], r["controller"]): r for t in TABLES for r in result.summary[t]}
    spectra = []
    for key, h in result.histories.items():
        row = rows.get(key)
        if row is None or row.get("index_eq17") is None:
            continue
        dt = float(h["t_s"][1] - h["t_s"][0])
        band = (row.get("psa_band_lo_hz", row["band_lo_hz"]), row.get("psa_band_hi_hz", row["band_hi_hz"]))
        period, target, achieved = psa_pair(acceleration_from_displacement(h["reference_m"], dt),
                                            acceleration_from_displacement(h["displacement_m"], dt), dt, band)
        spectra.append({"label": f"{key[0]}, {key[1]}, {key[2].upper()}", "period_s": period, "target": target,
                        "achieved": achieved})
    return spectra


def _capacity_figure(rows: list[dict]):
    """Utilisation of each cell's binding limit (> 1: outside the machine's envelope)."""
    fig, (ax,) = _new_figure(1, panel_height_in=max(2.5, 0.22 * len(rows) + 1.0), columns=1)
    y = np.arange(len(rows))
    util = np.array([r["capacity_utilisation"] for r in rows], dtype=float)
    colors = ["C0" if r["capacity_feasible"] else "C3" for r in rows]
    ax.barh(y, util, color=colors)
    ax.axvline(1.0, color="k", lw=1, ls="--")
    ax.set_yticks(y, [f"{r['table']}, {r['column']}, {r['controller'].upper()} ({r['capacity_binding']})"
                      for r in rows], fontsize=7)
    ax.invert_yaxis()
    ax.set_xscale("log")
    ax.set_xlabel("utilisation of the binding limit (demand / capacity)")
    ax.grid(True, axis="x", which="both", alpha=0.3)
    return fig


def _envelope_figure(params: ShakerParameters, result: StudyResult):
    """The machine's sine envelope at each g-level of the study's cells, with the demand of the cells kept."""
    g_of = {(t, r["column"]): float(r["g_level"]) for t in TABLES for r in result.summary[t]}
    # one reference a cell: every controller of the cell was given the same
    references: dict[tuple[str, str], dict[str, np.ndarray]] = {}
    for (table, column, _), h in result.histories.items():
        references.setdefault((table, column), h)
    g_levels = sorted(set(g_of.values()))
    fig, axes = _new_figure(len(g_levels), panel_height_in=3.6)
    f = CURVE_FREQUENCIES_HZ
    for ax, g in zip(axes, g_levels):
        envelope = sine_capacity_m_s2(params.at_g(g), f)
        ax.loglog(f, envelope, "k", lw=2, label="machine envelope (steady sines)")
        cells = [(cell, h) for cell, h in references.items() if g_of.get(cell) == g]
        for j, ((table, column), h) in enumerate(cells):
            dt = float(h["t_s"][1] - h["t_s"][0])
            acc = acceleration_from_displacement(h["reference_m"], dt)
            # Zeros after the end to a fast FFT length: the same demand, 20-30 times sooner on a long record.
            acc = np.pad(acc, (0, next_fast_len(acc.size, real=True) - acc.size))
            fc, demand = equivalent_sine_m_s2(acc, dt)
            keep = (demand > 0) & (fc >= f[0]) & (fc <= f[-1])
            ax.loglog(fc[keep], demand[keep], color=f"C{j}", marker="o", ms=3, lw=0.8,
                      label=f"{table}, {column}: demand")
        ax.set_xlim(f[0], f[-1])
        ax.set_ylim(bottom=envelope.min() * 1e-2)  # a demand far below the machine's reach is not worth the decades
        ax.set_title(f"{g:g} g", fontsize=9)
        ax.set_xlabel("frequency (Hz)")
        ax.set_ylabel("peak acceleration (m/s²)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7, loc="lower right")
    return fig


def write_paper_report(path: Path, result: StudyResult, *, params: ShakerParameters | None = None,
                       title: str = "The paper's study, reproduced by shaketable") -> Path:
    """Write the paper study's HTML report: its tables (sortable), PSA and capacity figures, notes.

    Parameters
    ----------
    path : Path
        The HTML file to write (atomically).
    result : StudyResult
        What :func:`shaketable.study.run_paper_study` returned.
    params : ShakerParameters, optional
        The shaker the study ran (each cell at its g-level); with it, the
        machine's sine envelope (:func:`shaketable.capacity.sine_capacity_m_s2`)
        is drawn at each g-level of the cells, with the demand of the kept
        cells' references as equivalent sines
        (:func:`shaketable.capacity.equivalent_sine_m_s2`).
    title : str
        The page's title.

    Returns
    -------
    Path
        ``path``.

    Notes
    -----
    The tables are those of ``tables.md`` (:func:`shaketable.report.render_tables`):
    eq. 17 (the paper's and ours), NRMSE, the acceleration scores, the
    control effort and each cell's capacity verdict, then the same for the
    compensated cells and each further bench. The PSA figure is drawn for
    the cells whose histories the study keeps (those of Figures 5 and 6),
    from their displacement histories (second differences), over each cell's
    scored band. The capacity figures show each cell's binding utilisation and, given ``params``, the
    machine's envelope.
    """
    summary = result.summary
    missing = [t for t in TABLES if t not in summary]
    if missing:
        raise ReportError(f"study summary: missing table(s) {', '.join(missing)}")
    doc = HtmlDocument(title)
    s = summary.get("settings", {})
    doc.paragraph(f"Every reference is normalised to a peak displacement of "
                  f"{s.get('peak_displacement_m', math.nan) * 1e3:g} mm; plant model: {s.get('model')}; records: "
                  f"{s.get('records')}; controllers: {', '.join(s.get('controllers', []))}. Click a column header "
                  "to sort a table by it.")
    doc.items([f"{name}: {note}" for name, note in summary.get("notes", {}).items()])
    doc.heading("The paper's tables")
    _study_tables(doc, summary)
    if summary.get("beyond_paper"):
        doc.heading("Beyond the paper: the same cells with offline inverse compensation of the reference")
        for table in TABLES:
            rows = [r for r in summary["beyond_paper"] if r["table"] == table]
            if rows:
                doc.table(_study_columns(), [_study_row(table, r) for r in rows], caption=TITLES[table])
    if summary.get("iterated"):
        _iterated_table(doc, summary["iterated"])
    for name, tables in summary.get("benches", {}).items():
        doc.heading(f"The same tables on the {name} bench")
        _study_tables(doc, tables, bench=name)
    spectra = _psa_spectra(result)
    if spectra:
        doc.heading("Response spectra: target against achieved")
        doc.figure(spectra_figure(spectra),
                   "5 %-damped PSA of the target and of the table's motion, from the displacement histories "
                   f"(second differences), over each cell's scored band; shaded: target ±{PSA_TOLERANCE:.0%}.")
    verdict_rows = [r for t in TABLES for r in summary[t] if r.get("capacity_utilisation") is not None]
    if verdict_rows:
        doc.heading("Capacity: how close each cell is to the machine's envelope")
        doc.figure(_capacity_figure(verdict_rows),
                   "Utilisation of each cell's binding limit (shaketable.capacity.check_capacity): above 1 "
                   "(dashed) the reference is outside the machine's envelope at that g-level; red: does not fit.")
    if params is not None:
        doc.figure(_envelope_figure(params, result),
                   "The machine's sine performance curve at each g-level of the cells (largest peak acceleration of "
                   "a steady sine: stroke, velocity, flow, force and current limits) and, for the cells whose "
                   "histories the study keeps, the reference's demand as equivalent sines (peak per 1/3 octave); "
                   "a demand above the curve does not fit.")
    return doc.write(path)


# ---------------------------------------------------------------------------------------------- campaigns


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


def _criterion_figure(runs, criterion: dict):
    """ECDF of the criterion's metric per controller, one panel per g-level, with the threshold line."""
    controllers, g_levels = _cases(runs)
    fig, axes = _new_figure(len(g_levels), panel_height_in=3.2)
    metric = criterion["metric"]
    for ax, g in zip(axes, g_levels):
        for k, name in enumerate(controllers):
            sel = runs[(runs["controller"] == name) & (runs["g_level"] == g)]
            x = np.sort(sel[metric].to_numpy(dtype=float))
            finite = x[np.isfinite(x)]
            lost = x.size - finite.size
            label = f"{name} ({finite.size} runs" + (f", {lost} without a value)" if lost else ")")
            if finite.size:
                ax.step(finite, np.arange(1, finite.size + 1) / x.size, where="post", color=f"C{k}", label=label)
            else:
                ax.plot([], [], color=f"C{k}", label=label)
        ax.axvline(criterion["threshold"], color="k", ls="--", lw=1,
                   label=f"{criterion['op']} {criterion['threshold']:g}")
        ax.set_ylim(0, 1.02)
        ax.set_title(f"{g:g} g", fontsize=9)
        ax.set_xlabel(metric)
        ax.set_ylabel("share of the runs ≤ x")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    return fig


def _sensitivity_figure(sensitivity, metric: str):
    """Spearman rank correlation of ``metric`` with each varied parameter: one panel per (controller, g-level)."""
    sel = sensitivity[sensitivity["metric"] == metric]
    cases = sorted({(str(c), float(g)) for c, g in zip(sel["controller"], sel["g_level"])})
    parameters = sorted(sel["parameter"].astype(str).unique())
    fig, axes = _new_figure(len(cases), panel_height_in=max(2.2, 0.3 * len(parameters) + 1.2))
    y = np.arange(len(parameters))
    for ax, (name, g) in zip(axes, cases):
        part = sel[(sel["controller"] == name) & (sel["g_level"] == g)]
        rho = dict(zip(part["parameter"].astype(str), part["spearman"].to_numpy(dtype=float)))
        values = np.array([rho.get(p, math.nan) for p in parameters])
        ax.barh(y, np.nan_to_num(values), color=["C3" if v < 0 else "C0" for v in np.nan_to_num(values)])
        for yy, v in zip(y, values):
            ax.text(0.0, yy, " n/a" if math.isnan(v) else f" {v:+.2f}", va="center", fontsize=7)
        ax.set_yticks(y, parameters, fontsize=7)
        ax.invert_yaxis()
        ax.set_xlim(-1.05, 1.05)
        ax.axvline(0.0, color="k", lw=0.8)
        ax.set_title(f"{name}, {g:g} g", fontsize=9)
        ax.set_xlabel(f"Spearman correlation with {metric}")
        ax.grid(True, axis="x", alpha=0.3)
    return fig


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
            doc.figure(_criterion_figure(runs, c),
                       f"{c['label']}: {c['metric']} {c['op']} {c['threshold']:g} (dashed). Empirical distribution "
                       "per controller over all its runs at the g-level; runs without a finite value (unstable, "
                       "failed) are counted in the total but not drawn, so a curve ends below 1 by their share.")
    for name, frame in tables.items():
        doc.heading(f"Robustness: {name}")
        doc.frame(frame)
        if name == "sensitivity" and len(frame):
            for metric in sorted(frame["metric"].astype(str).unique()):
                doc.figure(_sensitivity_figure(frame, metric),
                           f"Sensitivity of {metric} to each varied parameter (Spearman rank correlation over the "
                           "runs of each controller and g-level; n/a: not computable, e.g. a parameter held fixed).")
    if spectra:
        doc.heading("Response spectra: target against achieved")
        doc.figure(spectra_figure(spectra), f"5 %-damped PSA; shaded: target ±{PSA_TOLERANCE:.0%}.")
    doc.heading("Runs")
    shown = runs.sort_values("run_id").head(MAX_RUN_ROWS)
    if len(runs) > len(shown):
        doc.paragraph(f"The first {len(shown)} runs of {len(runs)} by run id; every run is in the campaign's "
                      "results (Parquet).")
    doc.frame(shown)
    return doc.write(path)
