"""Golden vectors: what the simulator's controller read and answered over a run, and a ``main.c`` that replays them.

:func:`golden_run` runs the closed loop (:func:`shaketable.simulate.simulate`)
and takes, at every controller sample, its inputs (:func:`~shaketable.simulate.controller_inputs`:
the reference channels with their preview, the measurements with their sensor
error), its command (the ``command_a`` history: after the nonlinear steps,
before the delay) and the valve current the exported code must give: the
command plus the dither at the controller's instants, limited to ± the
design's current limit. :func:`write_golden` writes them as ``golden.csv``
(17 significant digits: they read back exactly) and ``main.c``, which feeds
each row to ``st_command`` and ``st_valve_current`` and exits 1 when an output
differs from the file's by more than the tolerance times the record's peak of
that output (1e-12 in double, 1e-5 in single), 2 when the file cannot be read.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..controllers.base import DiscreteController
from ..controllers.dither import Dither
from ..sensors import Sensors

#: Largest difference of the exported code's outputs from the simulator's, over the record's peak of each.
TOLERANCE = {"double": 1e-12, "single": 1e-5}


@dataclass(frozen=True)
class Golden:
    """A run's controller inputs and outputs (module docstring).

    Attributes
    ----------
    inputs : ndarray
        N × (p + q): ``[references, measurements]`` per controller sample.
    command_a, valve_current_a, feedforward_gain : ndarray
        Per controller sample: the command (A), the valve current the code gives (A), θ.
    record_power_m2 : float
        Mean square of the displacement reference (m²), where the adaptation's power starts.
    """

    inputs: np.ndarray
    command_a: np.ndarray
    valve_current_a: np.ndarray
    feedforward_gain: np.ndarray
    record_power_m2: float


def golden_run(controller: DiscreteController, plant, reference: np.ndarray, *, sample_time_s: float,
               dither: Dither | None = None, sensors: Sensors = Sensors()) -> Golden:
    """The closed loop of ``controller`` on ``plant`` tracking ``reference`` (m, on a grid of ``sample_time_s``),
    read at the controller's samples (module docstring)."""
    from ..simulate import controller_inputs, simulate

    dither = dither or Dither()
    run = simulate(plant, controller, reference, sample_time_s=sample_time_s, sensors=sensors,
                   dither=dither if dither.amplitude_a > 0.0 else None)
    inputs, k = controller_inputs(plant, controller, reference, run, sample_time_s=sample_time_s, sensors=sensors)
    command = run.command_a[k]
    t = np.arange(k.size) * controller.Ts_s
    limit = controller.current_limit_a
    current = np.clip(command + dither.current(t), -limit, limit)
    gain = np.ones(k.size) if run.feedforward_gain is None else run.feedforward_gain[k]
    return Golden(inputs, command, current, gain, float(np.mean(np.asarray(reference, dtype=float) ** 2)))


def write_golden(controller: DiscreteController, golden: Golden, folder: Path, stem: str, precision: str) -> list[Path]:
    """``golden.csv`` and ``main.c`` in ``folder`` (module docstring); their paths."""
    p = len(controller.references)
    path = folder / "golden.csv"
    names = [f"measured_{m}" for m in controller.measurements] + [f"reference_{r}" for r in controller.references]
    with path.open("w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(names + ["command_a", "valve_current_a"])
        for v, c, i in zip(golden.inputs, golden.command_a, golden.valve_current_a):
            w.writerow([f"{x:.17g}" for x in (*v[p:], *v[:p], c, i)])
    main = folder / "main.c"
    main.write_text(_MAIN.format(stem=stem, tolerance=f"{TOLERANCE[precision]:g}",
                                 command=f"{max(np.max(np.abs(golden.command_a)), 1e-300):.17g}",
                                 current=f"{max(np.max(np.abs(golden.valve_current_a)), 1e-300):.17g}",
                                 power=f"{golden.record_power_m2:.17g}", name=controller.name), encoding="utf-8")
    return [path, main]


_MAIN = """/* Replays the golden vectors of {name} (golden.csv: the measurements, the references, then the
 * simulator's command and valve current per sample) through the exported code; exit status 1 on a mismatch
 * beyond TOLERANCE times the record's peak of the output, 2 when the file cannot be read.
 * Build: cc -std=c99 -O2 main.c {stem}.c -lm && ./a.out golden.csv */
#include <math.h>
#include <stdio.h>
#include "{stem}.h"

#define TOLERANCE {tolerance}
#define PEAK_COMMAND_A {command}
#define PEAK_CURRENT_A {current}
#define RECORD_POWER_M2 {power}

int main(int argc, char **argv)
{{
    const char *path = argc > 1 ? argv[1] : "golden.csv";
    FILE *f = fopen(path, "r");
    if (f == NULL) {{
        fprintf(stderr, "%s: cannot open\\n", path);
        return 2;
    }}
    int ch;
    while ((ch = fgetc(f)) != EOF && ch != '\\n') {{
    }}
    st_state s;
    st_reset(&s);
    st_set_record_power(&s, RECORD_POWER_M2);
    double worst_command = 0.0, worst_current = 0.0;
    long n = 0;
    for (;;) {{
        double row[ST_N_MEASUREMENTS + ST_N_REFERENCES + 2];
        int c = 0;
        while (c < ST_N_MEASUREMENTS + ST_N_REFERENCES + 2 && fscanf(f, c ? " ,%lf" : " %lf", &row[c]) == 1) {{
            c++;
        }}
        if (c == 0 && feof(f)) {{
            break;
        }}
        if (c < ST_N_MEASUREMENTS + ST_N_REFERENCES + 2) {{
            fprintf(stderr, "%s: line %ld: %d numbers, expected %d\\n", path, n + 2, c,
                    ST_N_MEASUREMENTS + ST_N_REFERENCES + 2);
            fclose(f);
            return 2;
        }}
        double y[ST_N_MEASUREMENTS], r[ST_N_REFERENCES];
        for (int j = 0; j < ST_N_MEASUREMENTS; j++) {{
            y[j] = row[j];
        }}
        for (int j = 0; j < ST_N_REFERENCES; j++) {{
            r[j] = row[ST_N_MEASUREMENTS + j];
        }}
        const double command = st_command(&s, y, r);
        const double current = st_valve_current(&s, command);
        const double e_command = fabs(command - row[ST_N_MEASUREMENTS + ST_N_REFERENCES]) / PEAK_COMMAND_A;
        const double e_current = fabs(current - row[ST_N_MEASUREMENTS + ST_N_REFERENCES + 1]) / PEAK_CURRENT_A;
        worst_command = e_command > worst_command ? e_command : worst_command;
        worst_current = e_current > worst_current ? e_current : worst_current;
        n++;
    }}
    fclose(f);
    printf("%ld samples: largest difference %.3g of the peak command, %.3g of the peak valve current "
           "(tolerance %.0e)\\n", n, worst_command, worst_current, TOLERANCE);
    return (n > 0 && worst_command <= TOLERANCE && worst_current <= TOLERANCE) ? 0 : 1;
}}
"""
