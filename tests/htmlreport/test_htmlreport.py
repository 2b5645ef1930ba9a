"""The HTML reports: built from real runs, parsed without a browser, and rendered in headless Chromium.

The browser tests drive Debian's ``chromium`` with Playwright; they skip with
the reason when either is absent, except under ``CI=true``, where they fail.
Screenshots go to the folder of ``SHAKETABLE_ARTEFACTS`` (default: the test's
``tmp_path``).
"""

from __future__ import annotations

import base64
import dataclasses
import functools
import json
import os
import warnings
import struct
import sys
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from shaketable.machine import BENCHES
from shaketable.controllers import design_controller
from shaketable.errors import ShaketableError
from shaketable.figures.style import png_bytes
from shaketable.htmlreport import (MAX_RUN_ROWS, HtmlDocument, ReportError, write_campaign_report,
                                   write_paper_report)
from shaketable.htmlreport.paper import report_figure
from shaketable.metrics import psa_pair
from shaketable.motion import prepare_reference, process, synthetic_record
from shaketable.params import default_parameters
from shaketable.simulate import simulate
from shaketable.study import StudySettings, load_motions, run_paper_study
from shaketable.study.paper_data import PAPER_CONTROLLERS, TABLES

pd = pytest.importorskip("pandas")

CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync"]
DT_S = 2e-4
METRICS = ("nrmse", "acc_nrmse", "psa_within_10pct", "psa_ratio_min", "pga_ratio")
CRITERIA = [dict(metric="psa_within_10pct", op=">=", threshold=0.8, label="PSA within ±10 % at 80 % of the periods"),
            dict(metric="nrmse", op="<=", threshold=0.1, label="displacement NRMSE at most 0.1")]


class Page(HTMLParser):
    """What a report holds: its tables (header and rows of cells with their data-sort), images, links, scripts."""

    def __init__(self, text: str):
        super().__init__()
        self.tables, self.images, self.urls, self.scripts, self.figures = [], [], [], 0, 0
        self._cell, self._in_head = None, False
        self.feed(text)
        self.close()

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        self.urls += [v for k, v in attrs if k in ("src", "href", "action", "data") and v is not None]
        if tag == "table":
            self.tables.append({"class": a.get("class"), "head": [], "rows": []})
        elif tag in ("thead", "tbody"):
            self._in_head = tag == "thead"
        elif tag == "tr" and not self._in_head:
            self.tables[-1]["rows"].append([])
        elif tag in ("th", "td"):
            self._cell = [a.get("data-sort"), ""]
        elif tag == "img":
            self.images.append(a.get("src", ""))
        elif tag == "script":
            self.scripts += 1
            assert "src" not in a, "an external script"
        elif tag == "link":
            raise AssertionError(f"a linked resource: {a}")
        elif tag == "figure":
            self.figures += 1

    def handle_data(self, data):
        if self._cell is not None:
            self._cell[1] += data

    def handle_endtag(self, tag):
        if tag in ("th", "td") and self._cell is not None:
            sort, text = self._cell
            if self._in_head:
                self.tables[-1]["head"].append(text)
            else:
                self.tables[-1]["rows"][-1].append((text, sort))
            self._cell = None


def _png_size(src: str) -> tuple[int, int]:
    assert src.startswith("data:image/png;base64,"), src[:40]
    data = base64.b64decode(src.split(",", 1)[1], validate=True)
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", data[16:24])


def check_self_contained(text: str) -> Page:
    """The report parses, fetches nothing, and embeds its figures as PNG."""
    page = Page(text)
    assert text.startswith("<!DOCTYPE html>")
    assert page.scripts == 1 and page.figures == len(page.images) > 0
    assert all(u.startswith("data:") for u in page.urls), [u[:40] for u in page.urls if not u.startswith("data:")]
    for src in page.images:
        width, height = _png_size(src)
        assert width > 100 and height > 100
    assert "http://" not in text and "https://" not in text
    assert all(t["class"] == "sortable" and t["head"] and t["rows"] for t in page.tables)
    return page


# ------------------------------------------------------------------------------------------- the inputs, real runs


@pytest.fixture(scope="module")
def study():
    """A small paper study on the synthetic motions (the paper's two controllers, its bench only)."""
    settings = StudySettings(synthetic_duration_s=2.0, controllers=PAPER_CONTROLLERS, beyond_paper=False)
    motions, notes = load_motions(None, None, settings)
    return run_paper_study(default_parameters(), motions, notes, settings=settings, jobs=1)


def _robustness_tables(runs):
    """The robustness tables of a run set, computed here with pandas and scipy (the campaign's own are its module's)."""
    params = [c for c in runs.columns if c.startswith("param.")]
    prob, worst, sens = [], [], []
    for (controller, g), part in runs.groupby(["controller", "g_level"]):
        met = {c["label"]: float(np.mean(part[c["metric"]] >= c["threshold"] if c["op"] == ">="
                                         else part[c["metric"]] <= c["threshold"])) for c in CRITERIA}
        prob += [{"controller": controller, "g_level": g, "criterion": k, "probability": v} for k, v in met.items()]
        w = part.loc[part["nrmse"].idxmax()]
        worst.append({"controller": controller, "g_level": g, "metric": "nrmse", "value": w["nrmse"],
                      "run_id": w["run_id"], **{p: w[p] for p in params}})
        for metric in METRICS:
            for p in params:
                with warnings.catch_warnings():  # a metric constant over the runs: no correlation (NaN)
                    warnings.simplefilter("ignore", stats.ConstantInputWarning)
                    rho = stats.spearmanr(part[p], part[metric]).statistic
                sens.append({"controller": controller, "g_level": g, "metric": metric, "parameter": p,
                             "spearman": rho})
    instab = runs.groupby(["controller", "g_level"])["status"].apply(lambda s: int((s != "ok").sum()))
    return {"probability": pd.DataFrame(prob), "worst_case": pd.DataFrame(worst), "sensitivity": pd.DataFrame(sens),
            "instabilities": instab.rename("not ok").reset_index()}


@pytest.fixture(scope="module")
def campaign():
    """A handful of real closed-loop runs: 2 controllers × 2 g-levels × 3 machines (bulk modulus, mass)."""
    params = default_parameters()
    motion = process(synthetic_record(seed=3, duration_s=3.0))
    draws = ((0.6, 1.3), (1.0, 0.8), (1.5, 1.0))
    rows, spectra = [], []
    for controller in PAPER_CONTROLLERS:
        for g in (1.0, 10.0):
            p = params.at_g(g)
            ctrl = design_controller(controller, p)
            ref = prepare_reference(motion, g_level=g, length_scale=1.0, amplitude_scale=0.005 / motion.peak_displacement_m,
                                    sample_time_s=DT_S)
            for k, (e_factor, m_factor) in enumerate(draws):
                bench = dataclasses.replace(BENCHES["ideal"], bulk_modulus_factor=e_factor, mass_factor=m_factor)
                machine = bench.machine(p)
                res = simulate(bench.plant(p, friction=False), ctrl, ref.channels(), sample_time_s=DT_S)
                m = res.metrics(ref.band_hz, desired_acceleration_m_s2=ref.acceleration_m_s2)
                run_id = f"{controller}-{g:g}g-{k}"
                rows.append({"run_id": run_id, "controller": controller, "g_level": g, "record": "synthetic-3",
                             "bench": "ideal", "status": "unstable" if res.stroke_exceeded else "ok",
                             "param.actuator.bulk_modulus": machine.actuator.bulk_modulus,
                             "param.table.table_mass": machine.table.table_mass, **{x: m[x] for x in METRICS}})
                if k == 0:
                    period, target, achieved = psa_pair(ref.acceleration_m_s2, res.acceleration_m_s2, DT_S,
                                                        (m["psa_band_lo_hz"], m["psa_band_hi_hz"]))
                    spectra.append({"label": run_id, "period_s": period, "target": target, "achieved": achieved})
    runs = pd.DataFrame(rows)
    return runs, _robustness_tables(runs), spectra


@pytest.fixture(scope="module")
def reports(study, campaign, tmp_path_factory):
    out = tmp_path_factory.mktemp("reports")
    runs, tables, spectra = campaign
    return {"paper": write_paper_report(out / "paper.html", study, params=default_parameters()),
            "campaign": write_campaign_report(out / "campaign.html", runs, tables, title="A small campaign",
                                              criteria=CRITERIA, spectra=spectra)}


# ----------------------------------------------------------------------------------------- without a browser


def test_the_paper_report_holds_every_cell_and_its_figures(study, reports):
    page = check_self_contained(reports["paper"].read_text(encoding="utf-8"))
    cells = [r for t in TABLES for r in study.summary[t]]
    assert sum(len(t["rows"]) for t in page.tables) == len(cells)
    assert [len(t["rows"]) for t in page.tables] == [len(study.summary[t]) for t in TABLES]
    nrmse = page.tables[0]["head"].index("NRMSE")
    for row, cell in zip(page.tables[0]["rows"], study.summary["table2"]):
        assert float(row[nrmse][1]) == cell["nrmse"]  # the raw value behind the formatted one
    # Figures: the kept cells' PSA, the capacity verdicts, the machine's envelope.
    assert len(page.images) == 3 and len(study.histories) > 0


def test_the_paper_report_has_a_section_for_the_compensated_cells_and_each_further_bench(study, tmp_path):
    # Layout only: the fixture's own rows stand in for another bench's and for compensated cells.
    rows = {t: study.summary[t] for t in TABLES}
    summary = {**study.summary, "benches": {"other": rows}, "beyond_paper": [r for t in TABLES for r in rows[t]]}
    text = write_paper_report(tmp_path / "r.html", dataclasses.replace(study, summary=summary)).read_text()
    page = check_self_contained(text)
    assert [len(t["rows"]) for t in page.tables] == [len(rows[t]) for t in TABLES] * 3
    assert "on the other bench" in text and "offline inverse compensation" in text


def test_a_study_summary_without_its_tables_is_a_clear_error(study, tmp_path):
    summary = {k: v for k, v in study.summary.items() if k != "table3"}
    with pytest.raises(ReportError, match="study summary: missing table.* table3"):
        write_paper_report(tmp_path / "r.html", dataclasses.replace(study, summary=summary))


#: The folder where :func:`_figure_noting_its_process` notes which process drew each figure of the report.
_DRAWN_BY = None


def _figure_noting_its_process(name, *args, **kwargs):
    """:func:`report_figure`, noting which process drew figure ``name`` (module level: the command may pickle it)."""
    (_DRAWN_BY / name).write_text(str(os.getpid()))
    return report_figure(name, *args, **kwargs)


def _study_figure_noting_its_process(name, draw, *args):
    """A figure of :data:`shaketable.report.STUDY_FIGURES` (``draw``), noting which process drew it."""
    (_DRAWN_BY / name).write_text(str(os.getpid()))
    return draw(*args)


@pytest.mark.parametrize("jobs", [[], ["--jobs", "1"]], ids=["figures-in-other-processes", "one-process"])
def test_shaketable_paper_writes_report_html_beside_its_other_outputs(study, reports, tmp_path, monkeypatch, jobs):
    """Issue 27: the command draws the report's figures in processes of their own while it writes the other outputs
    (one process with --jobs 1 or one core): the same report, byte for byte."""
    from click.testing import CliRunner

    import shaketable.htmlreport.paper as html
    import shaketable.study as study_package
    from shaketable.cli import main
    from shaketable.cli.paper import DRAWING_ORDER
    from shaketable.report import STUDY_FIGURES, write_study

    # The command's own study is 70 s: it is handed the fixture's (real, smaller) one instead.
    monkeypatch.setattr(study_package, "run_paper_study", lambda *args, **kwargs: study)
    drawn_by = tmp_path / "pids"
    drawn_by.mkdir()
    monkeypatch.setattr(sys.modules[__name__], "_DRAWN_BY", drawn_by)
    monkeypatch.setattr(html, "report_figure", _figure_noting_its_process)
    for name, draw in list(STUDY_FIGURES.items()):
        monkeypatch.setitem(STUDY_FIGURES, name, functools.partial(_study_figure_noting_its_process, name, draw))
    (tmp_path / "records").mkdir()
    res = CliRunner().invoke(main, ["paper", "--records", str(tmp_path / "records"), "--out", str(tmp_path / "out"),
                                    "--no-progress", "--no-benches", "--json", *jobs])
    assert res.exit_code == 0, res.output
    report = tmp_path / "out" / "report.html"
    assert str(report) in json.loads(res.stdout)["files"] and (tmp_path / "out" / "tables.md").is_file()
    assert report.read_text(encoding="utf-8") == reports["paper"].read_text(encoding="utf-8")
    other_processes = not jobs and len(os.sched_getaffinity(0)) > 1
    assert sorted(DRAWING_ORDER) == sorted([*html.REPORT_FIGURES, *STUDY_FIGURES])
    pids = {name: int((drawn_by / name).read_text()) for name in DRAWING_ORDER}
    assert all((pid != os.getpid()) == other_processes for pid in pids.values()), pids
    alone = write_study(study, tmp_path / "alone")  # the study's files written by this process alone
    figures = [f.name for f in alone if f.name.startswith("figure")]
    assert figures and all((tmp_path / "out" / n).read_bytes() == (tmp_path / "alone" / n).read_bytes() for n in figures)


def test_the_campaign_report_holds_every_run_table_and_figure(campaign, reports):
    runs, tables, spectra = campaign
    page = check_self_contained(reports["campaign"].read_text(encoding="utf-8"))
    heads = [t["head"] for t in page.tables]
    assert heads[0] == ["controller", "g-level", "ok", "unstable", "error"]
    status = {(r[0][0], float(r[1][1])): [int(c[0]) for c in r[2:]] for r in page.tables[0]["rows"]}
    for (controller, g), part in runs.groupby(["controller", "g_level"]):
        assert status[(controller, g)] == [int((part["status"] == s).sum()) for s in ("ok", "unstable", "error")]
    for name, frame in tables.items():
        assert [str(c) for c in frame.columns] in heads, name
    assert heads[-1] == list(runs.columns) and len(page.tables[-1]["rows"]) == len(runs)
    n_metrics = tables["sensitivity"]["metric"].nunique()
    assert len(page.images) == len(CRITERIA) + n_metrics + 1  # criteria, sensitivity bars, spectra


def test_a_large_run_set_is_listed_in_part_and_says_so(campaign, tmp_path):
    runs, tables, _ = campaign
    many = pd.concat([runs.assign(run_id=runs["run_id"] + f"-{j}") for j in range(MAX_RUN_ROWS // len(runs) + 1)])
    text = write_campaign_report(tmp_path / "r.html", many, {}, title="many", criteria=[]).read_text()
    page = Page(text)
    assert len(page.tables[-1]["rows"]) == MAX_RUN_ROWS
    assert f"The first {MAX_RUN_ROWS} runs of {len(many)}" in text


def test_the_builder_embeds_figures_carries_numbers_for_sorting_and_escapes_text(tmp_path):
    from matplotlib.figure import Figure

    doc = HtmlDocument("a <title> & more")
    doc.table(["name", "value", "share"], [["<b>x</b>", 2.5, ("50 %", 0.5)], ["y", float("nan"), None],
                                            ["z", np.int64(3), (True, 1.0)], ["w", np.bool_(True), "text"],
                                            ["v", -np.inf, ("big", np.float32(np.inf))]])
    fig = Figure(figsize=(3, 2))
    fig.subplots().plot([0, 1], [1, 0])
    doc.figure(png_bytes(fig), "a <line>")
    text = doc.write(tmp_path / "doc.html").read_text(encoding="utf-8")
    assert text == doc.render()
    page = check_self_contained(text)
    rows = page.tables[0]["rows"]
    assert rows[0] == [("<b>x</b>", None), ("2.5", "2.5"), ("50 %", "0.5")]
    assert rows[1] == [("y", None), ("n/a", ""), ("n/a", "")]
    assert rows[2][1] == ("3", "3.0") and rows[3][1] == ("yes", "1")
    assert rows[4][1:] == [("-inf", "-Infinity"), ("big", "Infinity")]  # as JavaScript's Number() reads them
    assert "&lt;title&gt; &amp; more" in text and "a &lt;line&gt;" in text


@pytest.mark.parametrize("change, match", [
    (lambda r, t, c: (r.drop(columns="status"), t, c), "runs: missing column.*status"),
    (lambda r, t, c: (r.assign(status="crashed"), t, c), "status 'crashed' is not one of"),
    (lambda r, t, c: (r.iloc[:0], t, c), "no runs"),
    (lambda r, t, c: ([1, 2], t, c), "runs: expected a pandas DataFrame"),
    (lambda r, t, c: (r, {"sensitivity": t["sensitivity"].drop(columns="spearman")}, c),
     r"tables\['sensitivity'\]: missing column.*spearman"),
    (lambda r, t, c: (r, {"probability": {"a": 1}}, c), r"tables\['probability'\]: expected a pandas DataFrame"),
    (lambda r, t, c: (r, t, [{**c[0], "metric": "nope"}]), r"criteria\[0\].*no metric column 'nope'"),
    (lambda r, t, c: (r, t, [{**c[0], "op": ">"}]), r"criteria\[0\].*op '>' is not one of >=, <="),
    (lambda r, t, c: (r, t, [{**c[0], "threshold": "high"}]), r"criteria\[0\].*threshold 'high' is not a finite"),
    (lambda r, t, c: (r, t, [{"metric": "nrmse"}]), r"criteria\[0\]: missing key\(s\) op, threshold, label"),
    (lambda r, t, c: (r.assign(nrmse="low"), t, c), r"criteria\[1\].*column 'nrmse' must hold numbers"),
    (lambda r, t, c: (r.assign(g_level="ten"), t, c), r"runs: column 'g_level' must hold numbers"),
    (lambda r, t, c: (r, {"sensitivity": t["sensitivity"].assign(spearman="strong")}, c),
     r"tables\['sensitivity'\]: column 'spearman' must hold numbers"),
])
def test_malformed_campaign_input_is_a_clear_error(campaign, tmp_path, change, match):
    runs, tables, _ = campaign
    r, t, c = change(runs, tables, CRITERIA)
    with pytest.raises(ReportError, match=match):
        write_campaign_report(tmp_path / "r.html", r, t, title="x", criteria=c)
    assert not (tmp_path / "r.html").exists()
    assert issubclass(ReportError, ShaketableError)


@pytest.mark.parametrize("spectrum, match", [
    ({"label": "a", "period_s": [1.0, 2.0], "target": [1.0, 2.0]}, r"spectra\[0\]: missing key\(s\) achieved"),
    ({"label": "a", "period_s": [1.0, 2.0], "target": [1.0], "achieved": [1.0, 2.0]}, "1-D arrays of one length"),
    ({"label": "a", "period_s": [0.0, 2.0], "target": [1.0, 2.0], "achieved": [1.0, 2.0]}, "periods must be positive"),
])
def test_malformed_spectra_are_a_clear_error(campaign, tmp_path, spectrum, match):
    runs, _, _ = campaign
    with pytest.raises(ReportError, match=match):
        write_campaign_report(tmp_path / "r.html", runs, {}, title="x", criteria=[], spectra=[spectrum])


# ----------------------------------------------------------------------------------------- in headless Chromium


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    """A Chromium page driven by Playwright (a fresh profile), or a skip (a failure under CI=true) saying why not."""
    reason = None
    if not CHROMIUM.is_file():
        reason = f"{CHROMIUM} is not installed (Debian: apt-get install chromium)"
    else:
        try:
            from playwright.sync_api import sync_playwright
        except ImportError:
            reason = "playwright is not installed (pip install -e '.[test]')"
    if reason:
        if os.environ.get("CI") == "true":
            pytest.fail(f"{reason}; CI=true requires the browser test")
        pytest.skip(reason)
    with sync_playwright() as pw:
        context = pw.chromium.launch_persistent_context(
            str(tmp_path_factory.mktemp("chromium-profile")), executable_path=str(CHROMIUM), headless=True,
            args=CHROMIUM_ARGS, viewport={"width": 1280, "height": 900})
        yield context
        context.close()


def _artefacts(tmp_path: Path) -> Path:
    folder = Path(os.environ.get("SHAKETABLE_ARTEFACTS") or tmp_path)
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def _column(page, table: int, column: int) -> list[str]:
    return page.evaluate("([t, c]) => Array.from(document.querySelectorAll('table.sortable')[t].tBodies[0].rows)"
                         ".map(r => r.cells[c].getAttribute('data-sort') ?? r.cells[c].textContent)", [table, column])


def _order(page, table: int) -> list[str]:
    return page.evaluate("t => Array.from(document.querySelectorAll('table.sortable')[t].tBodies[0].rows)"
                         ".map(r => r.textContent)", table)


def _numeric_key(values: list[str]) -> list[float]:
    return [float(v) for v in values if v != ""]


@pytest.mark.parametrize("which", ["paper", "campaign"])
def test_the_report_renders_in_chromium(browser, reports, which, tmp_path):
    path = reports[which]
    expected = Page(path.read_text(encoding="utf-8"))
    page = browser.new_page()
    errors, requests = [], []
    page.on("console", lambda m: errors.append(f"console {m.type}: {m.text}") if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(f"page error: {e}"))
    page.on("request", lambda r: requests.append(r.url))
    page.goto(path.as_uri(), wait_until="load")
    assert errors == []
    assert all(u.startswith(("file:", "data:")) for u in requests), requests

    sizes = page.eval_on_selector_all("img, svg", "els => els.map(e => [e.tagName, e.naturalWidth ?? 1, "
                                      "e.getBoundingClientRect().width, e.getBoundingClientRect().height])")
    assert len(sizes) == len(expected.images) > 0
    assert all(n > 0 and w > 0 and h > 0 for _, n, w, h in sizes), sizes
    n_tables = page.eval_on_selector_all("table.sortable", "els => els.length")
    assert n_tables == len(expected.tables) > 0

    # Sort the last table (the cells, or the runs) by a numeric column: ascending, then descending.
    table = len(expected.tables) - 1
    head = expected.tables[table]["head"]
    column = head.index("NRMSE" if which == "paper" else "nrmse")
    before = _order(page, table)
    header = page.locator("table.sortable").nth(table).locator("th").nth(column)
    header.click()
    up = _numeric_key(_column(page, table, column))
    assert up == sorted(up) and len(set(up)) > 1
    assert header.get_attribute("aria-sort") == "ascending"
    ascending = _order(page, table)
    header.click()
    down = _numeric_key(_column(page, table, column))
    assert down == sorted(down, reverse=True)
    assert _order(page, table) != ascending and sorted(ascending) == sorted(before)
    # A text column sorts as text.
    page.locator("table.sortable").nth(table).locator("th").nth(1).click()
    text = _column(page, table, 1)
    assert text == sorted(text, key=str.lower)

    shot = _artefacts(tmp_path) / f"{which}_report.png"
    page.screenshot(path=str(shot), full_page=True)
    assert shot.stat().st_size > 10_000
    assert errors == []
    page.close()


#: In a fresh process: the paper command's progress callback at the study's first result, then a later one.
READYING = ("import sys\nfrom shaketable.cli.paper import _readying_outputs\nseen = []\n"
            "readying = _readying_outputs(lambda done, total: seen.append(done))\n"
            "before = 'matplotlib.pyplot' in sys.modules\nreadying(1, 3)\nreadying(2, 3)\n"
            "print(before, 'matplotlib.pyplot' in sys.modules, 'shaketable.htmlreport.paper' in sys.modules,\n"
            "      'numba' in sys.modules, seen)\n")


def test_shaketable_paper_readies_the_report_s_imports_while_the_study_computes():
    """Issue 27: ``shaketable paper`` imports matplotlib's pyplot and the report's modules at the study's first
    result, while the workers compute, so that the figures' workers it forks after the study inherit them (each of
    the two imported pyplot after the study, 1.5 s), and not numba: the study's CSV files are Python's text
    (textformat.COMPILED_NUMBERS); the progress callback is still called."""
    import subprocess

    run = subprocess.run([sys.executable, "-c", READYING], capture_output=True, text=True, check=True,
                         env=os.environ | {"MPLBACKEND": "Agg"})
    assert run.stdout.split() == ["False", "True", "True", "False", "[1,", "2]"]
