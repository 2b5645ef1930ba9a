"""A campaign's folder: results as they come (for resuming), then the final tables.

Layout of ``DIR``:

``runs/<run id>.parquet``
    One file per finished chunk (named by its first run), written atomically
    as the chunk completes: what a resumed campaign finds done.
``histories/<run id>.npz``
    The kept histories of a run (written before its chunk's file).
``results.parquet`` (and ``results.csv`` up to :data:`CSV_MAX_RUNS` runs)
    One row per run of the campaign, in the order of its plan, without
    timings: an interrupted campaign resumed gives the same file's data as
    an uninterrupted one.
``timing.parquet``
    Wall times per run, s: the compiled loop, the scoring, the whole run, and the CPU times of the compiled loop and
    of the whole run in the worker's thread (they differ from run to run).
``tables/<name>.csv``
    The robustness tables (:mod:`shaketable.campaign.robustness`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..output import atomic_path

#: Largest campaign that also gets a CSV copy of its results.
CSV_MAX_RUNS = 20_000

#: Columns of a chunk file that are not results.
TIMING_COLUMNS = ("kernel_s", "metrics_s", "run_s", "kernel_cpu_s", "cpu_s")


class Store:
    """Reading and writing one campaign folder (module docstring)."""

    def __init__(self, folder: Path) -> None:
        self.folder = Path(folder)
        self.runs = self.folder / "runs"
        self.histories = self.folder / "histories"

    def chunk_files(self) -> list[Path]:
        """The saved chunks (not the temporary file of one being written, nor one left by a killed run)."""
        if not self.runs.is_dir():
            return []
        return sorted(p for p in self.runs.glob("*.parquet") if not p.name.startswith("."))

    def has_runs(self) -> bool:
        """Whether the folder already holds finished runs."""
        return bool(self.chunk_files())

    def write_chunk(self, outputs: list[dict]) -> None:
        """Save a finished chunk: its histories, then its rows (atomically, each file whole or absent).

        The rows go to Arrow as they are, not through a DataFrame: pandas' conversion was 32 of a chunk's 48 ms of
        writing (profiled on the campaign benchmark, a loaded machine), in the process that also schedules the
        workers. :func:`finished` reads the file back as it read pandas' (the result files are the same bytes).
        """
        import pyarrow as pa
        import pyarrow.parquet as pq

        for out in outputs:
            if out["histories"] is not None:
                with atomic_path(self.histories / f"{out['row']['run_id']}.npz") as tmp:
                    np.savez(tmp, **out["histories"])
        table = pa.Table.from_pylist([{**out["row"], **{k: out[k] for k in TIMING_COLUMNS}} for out in outputs])
        with atomic_path(self.runs / f"{outputs[0]['row']['run_id']}.parquet") as tmp:
            pq.write_table(table, tmp)

    def finished(self):
        """Every saved row (a DataFrame, timings included; empty when none)."""
        import pandas as pd

        frames = [pd.read_parquet(p) for p in self.chunk_files()]
        if not frames:
            return pd.DataFrame(columns=["run_id"])
        return pd.concat(frames, ignore_index=True).drop_duplicates("run_id", keep="last")

    def done_ids(self) -> set[str]:
        """Run ids already saved."""
        return set(self.finished()["run_id"])

    def collect(self, run_ids: list[str]):
        """``(results, timing)`` of the runs ``run_ids``, in that order (every one must be saved)."""
        frame = self.finished().set_index("run_id").loc[run_ids].reset_index()
        frame["message"] = frame["message"].fillna("").astype(str)
        for column in ("sample",):
            frame[column] = frame[column].astype("int64")
        timing = frame.reindex(columns=["run_id", *TIMING_COLUMNS])  # NaN where a chunk saved before did not time it
        return frame.drop(columns=list(TIMING_COLUMNS), errors="ignore"), timing

    def write_results(self, results, timing, tables: dict) -> list[Path]:
        """Write the results, the timings and the robustness tables; returns the files written."""
        files = [self.folder / "results.parquet", self.folder / "timing.parquet"]
        for frame, path in zip((results, timing), files):
            with atomic_path(path) as tmp:
                frame.to_parquet(tmp, index=False)
        if len(results) <= CSV_MAX_RUNS:
            files.append(self.folder / "results.csv")
            with atomic_path(files[-1]) as tmp:
                results.to_csv(tmp, index=False)
        for name, table in tables.items():
            files.append(self.folder / "tables" / f"{name}.csv")
            with atomic_path(files[-1]) as tmp:
                table.to_csv(tmp, index=False)
        return files
