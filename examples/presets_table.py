"""The machine presets (issue 28): each one's published envelope against the model's, and, with ``--played``, one
record played at 20 and 50 g on each preset with the acceleration-true scores over the prototype band scaled.

Run: ``python examples/presets_table.py`` (the envelopes, seconds) or ``python examples/presets_table.py --played``
(the README's table: six closed-loop runs of ``shaketable simulate RECORD --g N --iterate 5 --bench realistic
--machine NAME``, some minutes; RECORD is Northridge, Lake Hughes #12A, 180, from SHAKETABLE_RECORDS).
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path

from shaketable.motion import records_dir
from shaketable.presets import envelope_rows, machine_presets

RECORD = "H12180.AT2"
G_LEVELS = (20.0, 50.0)
SCORES = ("psa_within_10pct", "psa_ratio_min", "psa_ratio_max", "pga_ratio", "acc_nrmse")


def envelopes() -> None:
    print("| preset | figure | published | model | model / published |")
    print("| --- | --- | --- | --- | --- |")
    for name, preset in machine_presets().items():
        for r in envelope_rows(preset):
            at = "" if r.figure.at_hz is None else f" at {r.figure.at_hz:g} Hz"
            print(f"| {name} | {r.figure.quantity}{at} | {r.figure.shown()} | {r.figure.shown(r.model)} | "
                  f"{r.ratio:.3f} |")


def played() -> None:
    folder = records_dir()
    record = None if folder is None else folder / RECORD
    if record is None or not record.is_file():
        sys.exit(f"{RECORD} is not in the records folder (SHAKETABLE_RECORDS)")
    print(f"{RECORD} at 20 and 50 g, simulate --iterate 5 --bench realistic (three-variable), scores over the "
          "prototype 0.1-10 Hz x N:")
    print("| preset | g | " + " | ".join(SCORES) + " |")
    print("| --- | --- | " + " | ".join("---" for _ in SCORES) + " |")
    with tempfile.TemporaryDirectory() as tmp:
        for name in machine_presets():
            for g in G_LEVELS:
                run = subprocess.run([sys.executable, "-m", "shaketable", "simulate", str(record), "--g", f"{g:g}",
                                      "--iterate", "5", "--bench", "realistic", "--machine", name, "--json",
                                      "--out", str(Path(tmp) / f"{name}-{g:g}")], capture_output=True, text=True)
                if run.returncode != 0:
                    error = run.stderr.strip().splitlines()[-1].replace("|", "\\|")
                    print(f"| {name} | {g:g} | refused: {error} |")
                    continue
                m = json.loads(run.stdout)["metrics"]
                print(f"| {name} | {g:g} | " + " | ".join(f"{m[k]:.3g}" for k in SCORES) + " |")


if __name__ == "__main__":
    played() if "--played" in sys.argv[1:] else envelopes()
