"""Benchmark: the cost of one ``st_step`` of every registered controller exported as C (issue 26).

Each controller is designed at ``--g`` (default 10), exported in double and single precision (the auto dither)
and built with the system C compiler (``CC`` or gcc/cc/clang, -O2, no contraction); a timing program steps it
``--steps`` times over its golden vectors (cycled) and prints the nanoseconds per call, against the budget of a
5 kHz loop (200 us per sample, the paper's CompactRIO rate), on this machine's CPU: a real-time target's is
to be measured there (the golden replay's main.c builds on it; this timing program needs only <time.h>'s clock).

Usage: ``python benchmarks/bench_export.py [--g 10] [--steps 2000000]``
"""

from __future__ import annotations

import argparse
import subprocess
import tempfile
from pathlib import Path

from shaketable import CONTROLLERS, default_parameters, design_controller
from shaketable.codegen import compile_c, export_c
from shaketable.controllers import friction_dither

BUDGET_NS = 200e3  # one sample at 5 kHz

TIMER = """#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "{stem}.h"
#define N_COLUMNS (ST_N_MEASUREMENTS + ST_N_REFERENCES + 2)
#define MAX_ROWS 4000
static double ys[MAX_ROWS][ST_N_MEASUREMENTS], rs[MAX_ROWS][ST_N_REFERENCES];

int main(int argc, char **argv)
{{
    FILE *f = fopen(argv[1], "r");
    long steps = atol(argv[2]);
    int ch, n = 0;
    while ((ch = fgetc(f)) != EOF && ch != '\\n') {{
    }}
    while (n < MAX_ROWS) {{
        double row[N_COLUMNS];
        int c = 0;
        while (c < N_COLUMNS && fscanf(f, c ? " ,%lf" : " %lf", &row[c]) == 1) {{
            c++;
        }}
        if (c < N_COLUMNS) {{
            break;
        }}
        for (int j = 0; j < ST_N_MEASUREMENTS; j++) {{
            ys[n][j] = row[j];
        }}
        for (int j = 0; j < ST_N_REFERENCES; j++) {{
            rs[n][j] = row[ST_N_MEASUREMENTS + j];
        }}
        n++;
    }}
    fclose(f);
    st_state s;
    st_reset(&s);
    volatile double sink = 0;
    clock_t start = clock();
    for (long k = 0; k < steps; k++) {{
        sink = st_step(&s, ys[k % n], rs[k % n]);
    }}
    double seconds = (double)(clock() - start) / CLOCKS_PER_SEC;
    (void)sink;
    (void)argc;
    printf("%.1f\\n", seconds / steps * 1e9);
    return 0;
}}
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--g", type=float, default=10.0)
    ap.add_argument("--steps", type=int, default=2_000_000)
    args = ap.parse_args()
    params = default_parameters().at_g(args.g)
    print(f"st_step at {args.g:g} g, {args.steps} calls each; budget {BUDGET_NS / 1e3:g} us per sample (5 kHz)")
    print(f"{'controller':24s} {'precision':9s} {'states':>6s} {'inputs':>6s} {'ns/step':>9s} {'of budget':>10s}")
    with tempfile.TemporaryDirectory() as tmp:
        for name in CONTROLLERS:
            ctrl = design_controller(name, params)
            for precision in ("double", "single"):
                folder = Path(tmp) / f"{name}-{precision}"
                manifest = export_c(ctrl, folder, params, precision=precision,
                                    dither=friction_dither(params, ctrl.Ts_s), golden_samples=2000)
                timer = folder / "timer.c"
                timer.write_text(TIMER.format(stem=manifest["stem"]), encoding="utf-8")
                program = compile_c([timer, folder / f"{manifest['stem']}.c"], folder / "timer", shared=False)
                ns = float(subprocess.run([str(program), str(folder / "golden.csv"), str(args.steps)],
                                          capture_output=True, text=True, check=True).stdout)
                print(f"{name:24s} {precision:9s} {ctrl.n_states:6d} {ctrl.n_inputs:6d} {ns:9.1f} "
                      f"{ns / BUDGET_NS:10.2e}")


if __name__ == "__main__":
    main()
