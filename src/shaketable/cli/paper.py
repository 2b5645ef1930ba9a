"""``shaketable paper``: reproduce the paper's simulation study (Tables 2-4, Figures 5-6)."""

from __future__ import annotations

from pathlib import Path

import click

from ..motion import records_dir
from ..study import StudySettings, run_study
from .options import echo_json, json_option, out_option, param_file_option, parameters


@click.command("paper")
@click.option("--records", "records", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Folder of strong-motion records (default: the SHAKETABLE_RECORDS setting).")
@click.option("--umbria", type=click.Path(dir_okay=False, exists=True, path_type=Path), default=None,
              help="Your own record of Umbria 1984 (none is shipped or found).")
@click.option("--model", "kind", type=click.Choice(["rigid", "laminar"]), default="rigid", show_default=True)
@click.option("--peak-mm", type=float, default=5.0, show_default=True, help="Peak displacement of every reference, mm.")
@click.option("--jobs", type=click.IntRange(min=1), default=None, help="Parallel processes (default: one per core).")
@click.option("--no-progress", is_flag=True, help="No progress bar.")
@param_file_option
@out_option
@json_option
def command(records, umbria, kind, peak_mm, jobs, no_progress, param_file, out_dir, as_json):
    """Run every case of the paper's Tables 2-4 and write tables, figures and summary.json to --out.

    Falls back to the seeded synthetic motion, clearly labelled, when no
    records folder is found.
    """
    params = parameters(param_file)
    folder = records if records is not None else records_dir()
    if records is not None and not records.is_dir():
        raise click.UsageError(f"--records {records}: not a folder")
    settings = StudySettings(peak_displacement_m=peak_mm * 1e-3, model=kind)
    summary = run_study(params, folder, out_dir, umbria=umbria, settings=settings, jobs=jobs,
                        progress=not no_progress)
    if as_json:
        echo_json(summary)
        return
    click.echo((out_dir / "tables.md").read_text())
    for f in summary["files"]:
        click.echo(f)
