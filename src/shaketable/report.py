"""The study's output layer: Markdown tables (ours beside the paper's, with verdicts), CSV, figures, summary.json.

It reads the results of :mod:`shaketable.study` (never the reverse):
:func:`render_tables` makes the Markdown in memory and :func:`write_study`
writes every file of a :class:`~shaketable.study.StudyResult`, its figures
drawn (:mod:`shaketable.figures.study`) from the histories the study kept. It
runs nothing.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Callable, Mapping
from pathlib import Path

from .capacity import limit_text, verdict_text
from .figures.study import draw_figure5, draw_figure6
from .metrics import METRICS, shown_metrics
from .motion import PAPER_EARTHQUAKES
from .output import write_text
from .serialization import dumps
from .study.paper import StudyResult
from .study.paper_data import PAPER_INDEX, TABLES, TITLES
from .study.paper_data import PAPER_CONTROLLERS as CONTROLLERS
from .study.presets import SCORES as PRESET_SCORES

def _cell(rows, column, controller):
    return next((r for r in rows if r["column"] == column and r["controller"] == controller), None)


def capacity_text(row: dict) -> str:
    """The cell's capacity verdict (:func:`shaketable.capacity.check_capacity`), rendered as every command renders
    it (:func:`shaketable.capacity.verdict_text`)."""
    if row.get("capacity_binding") is None:
        return "n/a"
    return verdict_text(row["capacity_feasible"], row["capacity_binding"], row["capacity_utilisation"],
                        bool(row.get("friction_limited")))


def _outside(rows: list[dict], column: str) -> str | None:
    """Why both paper controllers fail a column (outside capacity, or NRMSE > 0.4), None if one does not."""
    cells = [_cell(rows, column, k) for k in CONTROLLERS]
    if any(c is None for c in cells):
        return None
    if all(c.get("capacity_feasible") is False for c in cells):
        return "both controllers are outside the machine's capacity there (" + "; ".join(
            f"{k.upper()} {limit_text(c['capacity_binding'], c['capacity_utilisation'])}"
            for k, c in zip(CONTROLLERS, cells)) + ")"
    if all((c.get("nrmse") or 0.0) > 0.4 for c in cells):
        return "both controllers fail there (NRMSE " + ", ".join(f"{c['nrmse']:.2f}" for c in cells) + " > 0.4)"
    return None


def verdicts(table: str, rows: list[dict]) -> list[str]:
    """Whether our results keep the paper's orderings in ``table`` (one sentence each)."""
    cols = list(PAPER_INDEX[table])
    ours: dict[tuple[str, str], float] = {(r["column"], r["controller"]): r["index_eq17"] for r in rows
                                          if r.get("index_eq17") is not None}
    paper = {(c, k): PAPER_INDEX[table][c][k] for c in cols for k in CONTROLLERS}
    out = []
    avail = [c for c in cols if all((c, k) in ours for k in CONTROLLERS)]
    for c in avail:
        p_win = min(CONTROLLERS, key=lambda k: paper[(c, k)])
        o_win = min(CONTROLLERS, key=lambda k: ours[(c, k)])
        line = f"{c}: paper's better controller {p_win.upper()}, ours {o_win.upper()} — "
        why_not = _outside(rows, c)
        if why_not:
            out.append(line + f"no ranking: {why_not}.")
            continue
        out.append(line + ("ordering kept." if p_win == o_win else "ordering NOT kept: " + _why(rows, c, o_win)))
    if table == "table2":
        for c in avail:
            tv = {k: _cell(rows, c, k)["command_tv_a"] for k in CONTROLLERS}
            busier = tv["lqg-ltr"] > tv["gpc-rst"]
            out.append(f"{c}: the paper finds LQG-LTR's control signal busier (Fig. 5); total variation of ours "
                       f"{tv['lqg-ltr']:.3g} A (LQG-LTR) against {tv['gpc-rst']:.3g} A (GPC-RST) — "
                       + ("kept." if busier else "NOT kept."))
    if table in ("table3", "table4"):
        trend = cols if table == "table3" else cols[:2]
        for k in CONTROLLERS:
            if not all((c, k) in ours for c in trend):
                continue
            seq = [ours[(c, k)] for c in trend]
            p_up = all(paper[(a, k)] < paper[(b, k)] for a, b in zip(trend, trend[1:]))
            o_up = all(x < y for x, y in zip(seq, seq[1:]))
            out.append(f"{k.upper()}: the index {'grows' if p_up else 'does not grow'} from {trend[0]} to {trend[-1]} "
                       f"in the paper, ours {'grows' if o_up else 'does not grow'} — "
                       + ("kept." if p_up == o_up else "NOT kept."))
    if table == "table4":
        for k in CONTROLLERS:
            a, b = ours.get((cols[1], k)), ours.get((cols[2], k))
            if a is None or b is None:
                continue
            out.append(f"{k.upper()}: dither lowers the index in the paper ({paper[(cols[1], k)]:.3g} → "
                       f"{paper[(cols[2], k)]:.3g}); ours {a:.3g} → {b:.3g} — " + ("kept." if b < a else "NOT kept."))
    return out


def _why(rows: list[dict], column: str, winner: str) -> str:
    """Why our eq. 17 winner differs from the paper's, from the other metrics of the same cells."""
    cell = {k: _cell(rows, column, k) for k in CONTROLLERS}
    other = next(k for k in CONTROLLERS if k != winner)
    w, o = cell[winner], cell[other]
    if o["nrmse"] < w["nrmse"]:
        return (f"eq. 17 compares spectral magnitudes only, so {winner.upper()}'s delay "
                f"({w['delay_s'] * 1e3:.3g} ms against {o['delay_s'] * 1e3:.3g} ms) costs it nothing there; "
                f"in the time domain {other.upper()} tracks better (NRMSE {o['nrmse']:.3g} against {w['nrmse']:.3g}).")
    bw = {k: cell[k].get("closed_loop_bandwidth_hz") for k in CONTROLLERS}
    bw_text = "" if None in bw.values() else (
        f", with closed-loop bandwidths {bw[winner]:.3g} Hz against {bw[other]:.3g} Hz")
    return (f"our {winner.upper()} design is also better in the time domain (NRMSE {w['nrmse']:.3g} against "
            f"{o['nrmse']:.3g}){bw_text}; the paper's designs are not given in enough detail to match.")


def _name(controller: str) -> str:
    """A controller's label in the tables: the paper's two as they are, any other marked."""
    return controller.upper() + ("" if controller in CONTROLLERS else " (beyond the paper)")


def markdown_table(table: str, rows: list[dict], bench: str = "") -> str:
    """One table of the study as Markdown: eq. 17 index (paper | ours), extra metrics, verdicts.

    The extra columns are the metrics of the catalogue's "study" view
    (:func:`shaketable.metrics.shown_metrics`): the metrics the paper lacks
    and the control effort. The acceleration columns score the plant's table
    acceleration against the target's
    (:func:`shaketable.metrics.acceleration_scores`); "PSA ratio" is the
    displacement-side mean ratio (``rs_ratio``).

    ``bench`` names a further bench the rows ran on (added to the title).
    """
    cols = list(PAPER_INDEX[table])
    lines = [f"## {TITLES[table]}" + (f", on the {bench} bench" if bench else ""), ""]
    head = "| Controller | " + " | ".join(f"{_label(rows, c)} paper | ours" for c in cols) + " |"
    lines += [head, "|" + "---|" * (1 + 2 * len(cols))]
    for k in dict.fromkeys(r["controller"] for r in rows):
        cells = []
        for c in cols:
            r = _cell(rows, c, k)
            published = PAPER_INDEX[table][c].get(k)
            cells += ["—" if published is None else f"{published:.4g}",
                      METRICS["index_eq17"].show(r and r.get("index_eq17"))]
        lines.append(f"| {_name(k)} | " + " | ".join(cells) + " |")
    lines += ["", "Eq. 17 index in m² s (our reading of its symbols: `shaketable.metrics.index_eq17`). "
              "Absolute values are not comparable with the paper's, whose amplitudes and FFT scaling are "
              "unknown; orderings are.", ""]
    extra = shown_metrics("study")
    lines += ["| Case | Controller | " + " | ".join(m.heading for m in extra) + " | capacity (binding) | stroke |",
              "|" + "---|" * (4 + len(extra))]
    for r in rows:
        if r.get("index_eq17") is None:
            lines.append(f"| {r['column']} | {_name(r['controller'])} | " + " | ".join("n/a" for _ in extra + ("", ""))
                         + " |")
            continue
        vals = [m.show(r.get(m.name)) for m in extra]
        stroke = "EXCEEDED" if r.get("stroke_exceeded") else "within"
        lines.append(f"| {r['column']} | {_name(r['controller'])} | " + " | ".join(vals)
                     + f" | {capacity_text(r)} | {stroke} |")
    lines += ["", "Orderings:", ""] + [f"- {v}" for v in verdicts(table, rows)]
    notes = sorted({r["note"] for r in rows if r.get("note")})
    if notes:
        lines += [""] + [f"- {n}" for n in notes]
    return "\n".join(lines) + "\n"


def markdown_beyond(summary: dict) -> str:
    """Our controllers with the offline inverse compensation, beside the paper's set-up, every cell."""
    extra = {(r["table"], r["column"], r["controller"]): r for r in summary.get("beyond_paper", [])}
    if not extra:
        return ""
    lines = ["## Beyond the paper: the same cells with offline inverse compensation of the reference", "",
             "The record is known before the test, so the drive can be corrected offline by the limited "
             "inverse of the closed loop's reference response (`shaketable.drive.inverse`). Scored "
             "against the same desired motion.", "",
             "| Table | Case | Controller | NRMSE | NRMSE, compensated | eq. 17 | eq. 17, compensated | "
             "delay (ms) | delay, compensated (ms) |", "|" + "---|" * 9]
    for table in ("table2", "table3", "table4"):
        for r in summary[table]:
            e = extra.get((table, r["column"], r["controller"]))
            if e is None or r.get("index_eq17") is None:
                continue
            lines.append(f"| {table[-1]} | {r['column']} | {r['controller'].upper()} | {r['nrmse']:.3g} | "
                         f"{e['nrmse']:.3g} | {r['index_eq17']:.3g} | {e['index_eq17']:.3g} | "
                         f"{r['delay_s'] * 1e3:.3g} | {e['delay_s'] * 1e3:.3g} |")
    pairs = [(r, extra[(t, r["column"], r["controller"])]) for t in ("table2", "table3", "table4")
             for r in summary[t] if (t, r["column"], r["controller"]) in extra and r.get("nrmse") is not None]
    better = sum(e["nrmse"] < r["nrmse"] for r, e in pairs)
    lines += ["", f"The compensation lowers the NRMSE in {better} of the {len(pairs)} cells run."]
    return "\n".join(lines) + "\n"


def iterated_run_text(row: dict) -> str:
    """The run of an iterated row: its number (0: the record itself), marked where its correction went back to
    the best run; n/a for a case that could not be run."""
    if row.get("iteration") is None:
        return "n/a"
    return str(row["iteration"]) + (" (back to best)" if row.get("reverted") else "")


def iterated_notes(rows: list[dict]) -> list[str]:
    """Why each iterated case that could not be run was not (its ``note``), record and g-level first."""
    return [f"{r['record_label']}, {r['g_level']:g} g: {r['note']}" for r in rows if r.get("note")]


def markdown_iterated(summary: dict) -> str:
    """The "beyond the paper" table: drive iteration on a further bench, run by run
    (:func:`~shaketable.study.paper.run_iterated`)."""
    rows = summary.get("iterated", [])
    if not rows:
        return ""
    first = rows[0]
    n = summary.get("settings", {}).get("iterations")
    lines = [f"## Beyond the paper: drive iteration on the {first['bench']} bench", "",
             f"Each of the paper's records at Table 1 similitude (time and displacement ÷ N, not normalised), "
             f"{first['controller'].upper()}, friction on with the study's dither: run 0 plays the record, runs 1-{n} "
             "the drive corrected by the inverse of the machine's identified closed loop (`shaketable.drive.iteration`). "
             "Scored over the prototype's 0.1-10 Hz × N within the record's band (the band that matters to the soil); "
             "the capacity column gives the reference's binding limit on the machine simulated (`shaketable.capacity`).",
             "",
             "| Record | g | run | " + " | ".join(m.heading for m in shown_metrics("iterated")) + " | capacity |",
             "|" + "---|" * (4 + len(shown_metrics("iterated")))]
    for r in rows:
        vals = [m.show(r.get(m.name)) for m in shown_metrics("iterated")]
        lines.append(f"| {r['record_label']} | {r['g_level']:g} | {iterated_run_text(r)} | " + " | ".join(vals)
                     + f" | {capacity_text(r)} |")
    notes = iterated_notes(rows)
    if notes:
        lines += [""] + [f"- {note}" for note in notes]
    return "\n".join(lines) + "\n"


def presets_text(section: dict) -> str:
    """What the presets section played and how (the Markdown's and the HTML report's paragraph)."""
    gs = " and ".join(f"{g:g}" for g in section["g_levels"])
    return (f"{section['record_label']} ({section['record']}) at {gs} g on each machine preset (`--machine`), "
            f"{section['controller'].upper()} designed on the preset at the g-level, at Table 1 similitude: the "
            f"machine's closed loop identified, then {section['iterations']} corrections of the drive on the "
            f"{section['bench']} bench, friction on with the study's dither (`shaketable paper --presets`, "
            "`shaketable.study.presets`). The final run scored acceleration-true over the prototype's 0.1-10 Hz × N; "
            "capacity: the reference's binding limit on the machine simulated; refused: why the machine cannot "
            "play it.")


def markdown_presets(summary: dict) -> str:
    """The machine presets played (summary key ``presets``, :mod:`shaketable.study.presets`): a row per preset and
    g-level, the refused ones with their reason."""
    section = summary["presets"]
    lines = ["## The machine presets played", "", presets_text(section), ""]
    if section["note"]:
        lines += [f"**{section['record_label']}**: {section['note']}", ""]
    if not section["rows"]:
        return "\n".join(lines)
    shown = [METRICS[k] for k in PRESET_SCORES]
    lines += ["| preset | g | " + " | ".join(m.heading for m in shown) + " | capacity |",
              "|" + "---|" * (3 + len(shown))]
    for r in section["rows"]:
        if r.get("iteration") is None:
            values = [f"refused: {r['note']}".replace("|", "\\|")] + [""] * (len(shown) - 1)
        else:
            values = [m.show(r.get(m.name)) for m in shown]
        lines.append(f"| {r['preset']} | {r['g_level']:g} | " + " | ".join(values) + f" | {capacity_text(r)} |")
    return "\n".join(lines) + "\n"


def _label(rows, column):
    r = next((r for r in rows if r["column"] == column), None)
    return PAPER_EARTHQUAKES[column].label if r and r["table"] == "table2" else column


def render_tables(summary: dict) -> str:
    """The whole ``tables.md`` of a study summary, as text."""
    parts = ["# The paper's study, reproduced by shaketable", ""]
    settings = summary.get("settings", {})
    parts.append(f"Every reference is normalised to a peak displacement of "
                 f"{settings.get('peak_displacement_m', float('nan')) * 1e3:g} mm (the paper: \"the same magnitude "
                 f"in all cases\"); plant model: {settings.get('model')}; records: {settings.get('records')}.")
    for name, note in summary.get("notes", {}).items():
        parts.append(f"\n**{PAPER_EARTHQUAKES[name].label}**: {note}")
    parts.append("")
    parts += [markdown_table(table, summary[table]) for table in TABLES]
    parts.append(markdown_beyond(summary))
    parts.append(markdown_iterated(summary))
    if "presets" in summary:
        parts.append(markdown_presets(summary))
    benches = {b["name"]: b for b in settings.get("benches", [])}
    for name, tables in summary.get("benches", {}).items():
        parts.append(f"# The same tables on the {name} bench\n\n{_bench_text(benches.get(name))}\n")
        parts += [markdown_table(table, tables[table], bench=name) for table in TABLES]
    return "\n".join(parts)


def _bench_text(bench: dict | None) -> str:
    """One sentence on what a bench changes against the design model (:mod:`shaketable.machine`)."""
    if bench is None:
        return ""
    s = bench["sensors"]
    return (f"The simulated machine is not the design model: bulk modulus × {bench['bulk_modulus_factor']:g}, "
            f"moving mass × {bench['mass_factor']:g}, valve rated flow × {bench['rated_flow_factor']:g}, "
            f"plant model {bench['model']}; sensor noise RMS {s['displacement_m'] * 1e6:g} µm, "
            f"{s['acceleration_m_s2']:g} m/s², {s['load_pressure_pa'] * 1e-3:g} kPa; computation delay "
            f"{s['delay_samples']} controller sample(s) (`shaketable.machine`). The controllers are designed on the "
            "model as before.")


def _csv_text(rows: list[dict]) -> str:
    buf = io.StringIO(newline="")
    writer = csv.DictWriter(buf, fieldnames=sorted({k for r in rows for k in r}))
    writer.writeheader()
    writer.writerows(rows)
    return buf.getvalue()


#: The study's figures with their CSV files (:func:`write_study`), by name: each draws the kept histories into a folder.
STUDY_FIGURES: dict[str, Callable[[dict, Path], list[Path]]] = {"figure5": draw_figure5, "figure6": draw_figure6}


def write_study(result: StudyResult, out_dir: Path, *, drawn: Mapping[str, Callable[[], list[Path]]] | None = None
                ) -> list[Path]:
    """Write ``tables.md``, one CSV per table (and ``iterated.csv``, ``presets.csv``), figures 5-6 with their CSV,
    and ``summary.json`` (last).

    ``drawn``: figures of :data:`STUDY_FIGURES` drawn into ``out_dir`` elsewhere (by other processes meanwhile, as
    ``shaketable paper`` does), by name, each a function that returns its files once written (a future's
    ``result``); the others are drawn here.

    Returns the files written.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    summary = result.summary
    md = out_dir / "tables.md"
    write_text(md, render_tables(summary))
    files = [md]
    for table in TABLES:
        path = out_dir / f"{table}.csv"
        write_text(path, _csv_text(summary[table]))
        files.append(path)
        for name, tables in summary.get("benches", {}).items():
            path = out_dir / f"{table}_{name}.csv"
            write_text(path, _csv_text(tables[table]))
            files.append(path)
    for name, rows in (("iterated", summary.get("iterated")), ("presets", summary.get("presets", {}).get("rows"))):
        if rows:
            path = out_dir / f"{name}.csv"
            write_text(path, _csv_text(rows))
            files.append(path)
    for name, draw in STUDY_FIGURES.items():
        files += drawn[name]() if drawn is not None and name in drawn else draw(result.histories, out_dir)
    path = out_dir / "summary.json"
    write_text(path, dumps({**summary, "files": [str(f) for f in files + [path]]}))
    return files + [path]

