"""The paper study's HTML report (:func:`write_paper_report`): the tables of ``tables.md``, sortable, and its figures.

It renders what the study computed (:class:`~shaketable.study.StudyResult`,
:func:`shaketable.study.psa_spectra`); the figures are drawn by
:mod:`shaketable.figures`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path

from ..errors import ReportError
from ..figures.capacity import study_envelope_figure, utilisation_figure
from ..figures.spectra import spectra_figure
from ..figures.style import png_bytes
from ..metrics import METRICS, PSA_TOLERANCE, shown_metrics
from ..params import ShakerParameters
from ..report import PRESET_SCORES, _name, capacity_text, iterated_notes, iterated_run_text, presets_text, verdicts
from ..study.paper import StudyResult, psa_spectra
from ..study.paper_data import PAPER_INDEX, TABLES, TITLES
from .document import HtmlDocument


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


def _presets_table(doc: HtmlDocument, section: dict) -> None:
    """The machine presets played (:func:`shaketable.report.markdown_presets`), the refused cases' reasons below."""
    doc.heading("The machine presets played")
    doc.paragraph(presets_text(section))
    doc.items([f"{section['record_label']}: {section['note']}"] if section["note"] else [])
    shown = [METRICS[k] for k in PRESET_SCORES]
    rows = section["rows"]
    if rows:
        doc.table(["preset", "g"] + [m.heading for m in shown] + ["capacity"],
                  [[r["preset"], r["g_level"], *[(m.show(r.get(m.name)), m.scaled(r.get(m.name))) for m in shown],
                    (capacity_text(r), r.get("capacity_utilisation"))] for r in rows])
    doc.items([f"{r['preset']}, {r['g_level']:g} g: refused: {r['note']}" for r in rows if r.get("note")])


#: The report's figures (:func:`report_figure`).
REPORT_FIGURES = ("envelope", "spectra", "utilisation")


def report_figure(name: str, result: StudyResult, params: ShakerParameters | None = None) -> bytes | None:
    """The PNG of the report's figure ``name`` (:data:`REPORT_FIGURES`; :func:`write_paper_report`), or None where the
    study has nothing for it: no kept histories (``"spectra"``), no capacity verdict (``"utilisation"``), no
    ``params`` (``"envelope"``).

    Each is seconds of plotting: ``shaketable paper`` draws them in processes of their own while it writes the other
    outputs (issue 27).
    """
    if name == "spectra":
        spectra = psa_spectra(result)
        return png_bytes(spectra_figure(spectra)) if spectra else None
    if name == "utilisation":
        rows = [r for t in TABLES for r in result.summary[t] if r.get("capacity_utilisation") is not None]
        return png_bytes(utilisation_figure(rows)) if rows else None
    if name == "envelope":
        if params is None:
            return None
        return png_bytes(study_envelope_figure(params, [r for t in TABLES for r in result.summary[t]],
                                               result.histories, result.envelopes, result.demands()))
    raise ReportError(f"report figure: {name!r} is none of {', '.join(REPORT_FIGURES)}")


def write_paper_report(path: Path, result: StudyResult, *, params: ShakerParameters | None = None,
                       title: str = "The paper's study, reproduced by shaketable",
                       figures: Mapping[str, bytes | None] | None = None) -> Path:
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
    figures : mapping, optional
        Figures of :data:`REPORT_FIGURES` drawn already (:func:`report_figure`'s, of the same ``result`` and
        ``params``: e.g. in other processes meanwhile), by name; the others are drawn here.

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
    if "presets" in summary:
        _presets_table(doc, summary["presets"])
    for name, tables in summary.get("benches", {}).items():
        doc.heading(f"The same tables on the {name} bench")
        _study_tables(doc, tables, bench=name)
    drawn = {name: figures[name] if figures is not None and name in figures else report_figure(name, result, params)
             for name in REPORT_FIGURES}
    if drawn["spectra"] is not None:
        doc.heading("Response spectra: target against achieved")
        doc.figure(drawn["spectra"],
                   "5 %-damped PSA of the target and of the table's motion, from the displacement histories "
                   f"(second differences), over each cell's scored band; shaded: target ±{PSA_TOLERANCE:.0%}.")
    if drawn["utilisation"] is not None:
        doc.heading("Capacity: how close each cell is to the machine's envelope")
        doc.figure(drawn["utilisation"],
                   "Utilisation of each cell's binding limit (shaketable.capacity.check_capacity): above 1 "
                   "(dashed) the reference is outside the machine's envelope at that g-level; red: does not fit.")
    if drawn["envelope"] is not None:
        doc.figure(drawn["envelope"],
                   "The machine's sine performance curve at each g-level of the cells (largest peak acceleration of "
                   "a steady sine: stroke, velocity, flow, force and current limits) and, for the cells whose "
                   "histories the study keeps, the reference's demand as equivalent sines (peak per 1/3 octave); "
                   "a demand above the curve does not fit.")
    return doc.write(path)

