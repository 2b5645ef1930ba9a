"""Benchmark: the compiled closed-loop simulator against a solve_ivp RK45 baseline.

Runs, in one process, the same closed loop (LQG-LTR design, synthetic motion
at 10 g, friction on) through

* ``shaketable.simulate`` (numba: RK4 substeps + exact friction split), and
* ``shaketable.simulate_ode`` with ``method="RK45"`` (the analogue of the
  paper's Simulink ODE45; rtol 1e-6),

for the rigid and the 20-plate laminar models, and prints simulated seconds
per wall-clock second for each, their ratio, and the accuracy of the fast path
against a Radau (rtol 1e-8) reference on the same segment.

Usage: ``python benchmarks/bench_simulate.py [--seconds S] [--baseline-seconds S]``
"""

from __future__ import annotations

import argparse

import numpy as np

from shaketable import (build_plant, default_parameters, design_lqg_ltr, prepare_reference, simulate, simulate_ode,
                        synthetic_record)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=8.0, help="simulated model time of the fast runs, s")
    ap.add_argument("--baseline-seconds", type=float, default=0.1, help="simulated time of the solve_ivp runs, s")
    ap.add_argument("--g", type=float, default=10.0, help="g-level")
    args = ap.parse_args()

    params = default_parameters().at_g(args.g)
    ctrl = design_lqg_ltr(params)
    ref = prepare_reference(synthetic_record(), g_level=args.g, sample_time_s=ctrl.Ts_s)
    # Start the window where the motion is strong, so that friction and saturation matter.
    k0 = int(np.argmax(np.abs(ref.vel_m_s))) - int(0.5 * args.baseline_seconds / ctrl.Ts_s)
    k0 = max(k0, 0)
    r_fast = ref.disp_m[: int(args.seconds / ctrl.Ts_s)]
    r_base = ref.disp_m[k0: k0 + int(args.baseline_seconds / ctrl.Ts_s)]
    r_base = r_base - r_base[0]

    print(f"controller LQG-LTR, Ts = {ctrl.Ts_s * 1e3:g} ms, {args.g:g} g, friction on")
    print(f"{'model':8s} {'fast (sim s / wall s)':>22s} {'RK45 (sim s / wall s)':>22s} {'ratio':>8s} "
          f"{'real-time x':>11s} {'max |dy| / peak vs Radau':>25s}")
    for kind in ("rigid", "laminar"):
        plant = build_plant(params, kind)
        simulate(plant, ctrl, r_fast[:100])  # compile / load cache outside the timing
        fast = simulate(plant, ctrl, r_fast)
        base = simulate_ode(plant, ctrl, r_base, method="RK45", rtol=1e-6)
        radau = simulate_ode(plant, ctrl, r_base, method="Radau", rtol=1e-8)
        seg = simulate(plant, ctrl, r_base)
        fast_rate = fast.simulated_time_s / fast.wall_time_s
        base_rate = base.simulated_time_s / base.wall_time_s
        err = float(np.max(np.abs(seg.displacement_m - radau.displacement_m)) / np.max(np.abs(radau.displacement_m)))
        print(f"{kind:8s} {fast_rate:22.1f} {base_rate:22.4f} {fast_rate / base_rate:8.0f} {fast_rate:11.0f} "
              f"{err:25.3g}")


if __name__ == "__main__":
    main()
