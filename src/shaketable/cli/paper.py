"""``shaketable paper``: reproduce the paper's simulation study (Tables 2-4, Figures 5-6)."""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import click

from .. import shipped
from .options import no_cache_option
from .options import RegistryChoice, echo_json, json_option, out_option, param_file_option, parameters, progress_bar


@click.command("paper")
@click.option("--records", "records", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Folder of strong-motion records (default: the SHAKETABLE_RECORDS setting).")
@click.option("--umbria", type=click.Path(dir_okay=False, exists=True, path_type=Path), default=None,
              help="Your own record of Umbria 1984 (none is shipped or found).")
@click.option("--model", type=RegistryChoice(shipped.PLANT_MODELS), default="rigid", show_default=True,
              help="Plant model of the paper's bench (the paper: rigid).")
@click.option("--bench", "benches", type=RegistryChoice(shipped.BENCHES, exclude=("ideal",)), multiple=True,
              default=("realistic",), show_default=True,
              help="Further bench the same tables are run on (repeat for several; see shaketable.machine).")
@click.option("--no-benches", is_flag=True, help="Only the paper's bench.")
@click.option("--peak-mm", type=float, default=5.0, show_default=True, help="Peak displacement of every reference, mm.")
@click.option("--require-records", is_flag=True,
              help="Fail when the paper's records are not found, instead of running on synthetic motions "
                   "(`shaketable records fetch` gets them).")
@click.option("--presets", "play_presets", is_flag=True,
              help="Also play one record (H12180.AT2 of the records folder; without a folder the synthetic motion) "
                   "at 20 and 50 g on each machine preset, three-variable with 5 drive iterations on the realistic "
                   "bench (the README's table; minutes the first time, then read from the design cache).")
@click.option("--jobs", type=click.IntRange(min=1), default=None,
              help="Parallel processes (default and most: one per core).")
@click.option("--no-progress", is_flag=True, help="No progress bar.")
@param_file_option
@out_option
@json_option
@no_cache_option
def command(records, umbria, model, benches, no_benches, peak_mm, require_records, play_presets, jobs, no_progress,
            param_file, out_dir, as_json):
    """Run every case of the paper's Tables 2-4 and write tables, figures, summary.json and report.html to --out.

    Every registered controller runs every cell (the paper's two beside the
    others), on the paper's bench (the design model, perfect sensors) and
    again on each --bench (default realistic: a machine that is not the
    model, noisy sensors, one sample of delay). Falls back to the seeded
    synthetic motion, clearly labelled, when no records folder is found.
    Each cell's result is kept in the design cache: a run again computes
    only the cells whose inputs changed (--no-cache: every one). --presets
    adds the machine presets played (shaketable.study.presets), a section of
    its own.
    """
    from ..output import claim_folder
    from ..machine import BENCHES
    from ..motion import records_dir
    from ..motion.fetch import require_paper_records
    from ..report import render_tables
    from ..study import StudySettings, load_motions, run_paper_study
    from ..study.presets import plan_presets

    params = parameters(param_file)
    folder = records if records is not None else records_dir()
    if records is not None and not records.is_dir():
        raise click.UsageError(f"--records {records}: not a folder")
    if require_records:
        folder = require_paper_records(folder)
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    if jobs is not None and jobs > cores:
        click.echo(f"shaketable: note: --jobs {jobs} is more than the {cores} cores: using {cores}", err=True)
        jobs = cores
    paper_bench = dataclasses.replace(BENCHES["ideal"], model=model)
    others = () if no_benches else tuple(BENCHES[name] for name in dict.fromkeys(benches))
    settings = StudySettings(peak_displacement_m=peak_mm * 1e-3, benches=(paper_bench, *others))
    motions, notes = load_motions(folder, umbria, settings)
    presets = plan_presets(folder, settings) if play_presets else None
    with claim_folder(out_dir):  # writable, and no other run writing there, before hours of computation
        with progress_bar("paper study", "run", disable=no_progress) as progress:
            result = run_paper_study(params, motions, notes, settings=settings, records=folder, jobs=jobs,
                                     progress=_readying_outputs(progress), envelopes=True, presets=presets)
        files = _write_outputs(result, params, out_dir, jobs or cores)
    if as_json:
        echo_json({**result.summary, "files": [str(f) for f in files]})
        return
    click.echo(render_tables(result.summary))
    for f in files:
        click.echo(str(f))


def _readying_outputs(progress):
    """``progress`` that, at the study's first result, also readies in this process what writing the outputs loads:
    matplotlib's pyplot and the report's modules, while the study's workers compute. The figures' workers, forked
    from this one after the study (:func:`_write_outputs`), inherit them: each imported pyplot after the study
    (issue 27: 1.5 s of CPU each)."""
    def readying(done: int, total: int) -> None:
        if done == 1:
            from ..figures.style import import_pyplot
            from ..htmlreport import write_paper_report  # noqa: F401
            from ..report import write_study  # noqa: F401

            import_pyplot()
        if progress is not None:
            progress(done, total)

    return readying


#: The study's result and shaker while :func:`_write_outputs` forks its workers, which inherit them (not pickled).
_OUTPUTS: list = []

#: The figures :func:`_write_outputs` draws in its workers, the longest first (CPU s on the paper's records: 1.7,
#: 1.3, 1.1, 0.5, 0.4): the report's (:data:`~shaketable.htmlreport.paper.REPORT_FIGURES`) and the study's
#: (:data:`~shaketable.report.STUDY_FIGURES`, drawn into its folder).
DRAWING_ORDER = ("envelope", "spectra", "figure6", "utilisation", "figure5")


def _figure(name: str, result, params, out_dir: Path):
    """Figure ``name`` of :data:`DRAWING_ORDER`: a report figure's PNG bytes (or None), or a study figure's files."""
    from ..htmlreport import paper as html
    from ..report import STUDY_FIGURES

    if name in STUDY_FIGURES:
        return STUDY_FIGURES[name](result.histories, out_dir)
    return html.report_figure(name, result, params)


def _inherited_figure(name: str, out_dir: Path):
    """:func:`_figure` of the study :func:`_write_outputs` writes (:data:`_OUTPUTS`, inherited at the fork)."""
    result, params = _OUTPUTS
    return _figure(name, result, params, out_dir)


def _write_outputs(result, params, out_dir: Path, jobs: int | None) -> list[Path]:
    """The tables, figures and summary (:func:`write_study`) and the HTML report, the figures drawn by ``jobs``
    worker processes at most (each is seconds of plotting: issue 27) while this one writes the tables, unless
    ``jobs`` is 1 (then all here).

    Forked where it can be (:data:`~shaketable.study.runner.FORKS`), the workers inherit the study's result rather
    than unpickle it (49 MB, 0.2 s a worker)."""
    from ..htmlreport import paper as html
    from ..report import STUDY_FIGURES, write_study
    from ..study.runner import FORKS, process_pool

    report = out_dir / "report.html"
    if jobs == 1:
        return [*write_study(result, out_dir), html.write_paper_report(report, result, params=params)]
    out_dir.mkdir(parents=True, exist_ok=True)
    _OUTPUTS[:] = [result, params]
    pool = process_pool(jobs, len(DRAWING_ORDER))
    try:
        drawing = {name: pool.submit(_inherited_figure, name, out_dir) if FORKS else
                   pool.submit(_figure, name, result, params, out_dir) for name in DRAWING_ORDER}
        files = write_study(result, out_dir, drawn={name: drawing[name].result for name in STUDY_FIGURES})
        figures = {name: drawing[name].result() for name in html.REPORT_FIGURES}
    finally:  # on an error or Ctrl-C, the figures not started are not drawn
        pool.shutdown(cancel_futures=True)
        _OUTPUTS.clear()
    return [*files, html.write_paper_report(report, result, params=params, figures=figures)]
