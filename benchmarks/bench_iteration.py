"""Benchmark: drive iteration and one-shot feedforward on a bench that is not the design model.

The machine is the realistic bench of :mod:`shaketable.machine` (bulk
modulus, moving mass and valve rated flow off the design model, 20-plate
laminar payload, noisy transducers, one sample of computation delay), its
departures multiplied by ``--mismatch``, valve friction on. For each record and g-level (Table 1 similitude), the
closed loop's response is identified on the machine
(:func:`shaketable.drive.identification.identify`), then the record is played
``--iterations`` times corrected by :class:`shaketable.drive.iteration.IterativeDrive`,
and once with :class:`shaketable.drive.iteration.IdentifiedInverseDrive`. Prints the scores
of every run and the wall time of a correction and of a run.

Usage: ``python benchmarks/bench_iteration.py [--records mexico,...] [--g 10,20] [--mismatch 1|2]``
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time

from shaketable import default_parameters, design_controller, paper_record, prepare_reference
from shaketable.machine import bench_preset
from shaketable.capacity import check_capacity
from shaketable.controllers import friction_dither
from shaketable.errors import ShaketableError
from shaketable.drive.friction import friction_compensation
from shaketable.drive.identification import identify_for_reference
from shaketable.drive.iteration import IdentifiedInverseDrive, IterativeDrive, iterate
from shaketable.motion import load_record, process


def bench(mismatch: float):
    """The realistic bench with its departures from the design model multiplied ``mismatch`` times."""
    real = bench_preset("realistic")
    far = {k: 1.0 + mismatch * (getattr(real, k) - 1.0) for k in ("bulk_modulus_factor", "mass_factor",
                                                                 "rated_flow_factor")}
    return dataclasses.replace(real, name=f"realistic x{mismatch:g}", **far)


def record(name: str):
    """A paper earthquake by name, or a record file."""
    return paper_record(name) if name in ("mexico", "mammoth", "umbria") else load_record(name)


def case(plant, ctrl, ref, params, dither, sensors, args) -> dict:
    """Identification, iteration and one-shot feedforward of one record and g-level (``params`` the machine's, its
    limits), scores and timings."""
    start = time.perf_counter()
    frf = identify_for_reference(plant, ctrl, ref, sensors=sensors, safety=args.safety,
                                 dither=dither(ref.displacement_m) if callable(dither) else dither)
    t_ident = time.perf_counter() - start
    shaper = IterativeDrive(frf, params, ref, gain=args.gain, domain=args.domain, sensors=sensors, model=plant.model)
    band = {"band_hz": ref.band_hz, "f_max_hz": args.f_max}  # the README's band: the record's up to --f-max
    run = iterate(plant, ctrl, ref, shaper, args.iterations, sensors=sensors, dither=dither, **band)
    ff = iterate(plant, ctrl, ref, IdentifiedInverseDrive(frf, params, ref, domain=args.domain, sensors=sensors,
                                                        model=plant.model), 0,
                 sensors=sensors, dither=dither, **band)
    return {"identification_s": t_ident, "iterations": run.scores, "steps": shaper.steps_,
            "reverted": shaper.reverted_, "stiffenings": shaper.stiffenings_,
            "correction_s": run.correction_time_s[1:], "run_s": [r.wall_time_s for r in run.results],
            "feedforward": ff.scores[0]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--records", default="mexico", help="comma-separated paper names or record files")
    ap.add_argument("--g", default="10,20", help="comma-separated g-levels")
    ap.add_argument("--controller", default="lqg-ltr")
    ap.add_argument("--iterations", type=int, default=5)
    ap.add_argument("--gain", type=float, default=1.0)
    ap.add_argument("--domain", default="acceleration", choices=["acceleration", "displacement"])
    ap.add_argument("--mismatch", type=float, default=1.0, help="multiple of the bench's departures (2: doubled)")
    ap.add_argument("--friction", choices=["none", "dither", "feedforward"], default="dither",
                    help="remedy against the valve friction: the dither sized at the g-level, or the feedforward")
    ap.add_argument("--safety", type=float, default=0.5, help="identification level (fraction of stroke, velocity)")
    ap.add_argument("--f-max", type=float, default=50.0, help="top of the scored band, Hz")
    ap.add_argument("--amplitude", type=float, default=1.0, help="factor on the Table 1 reference")
    ap.add_argument("--dt", type=float, default=2e-4, help="sample time of reference and histories, s")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    machine = bench(args.mismatch)
    sensors = machine.sensors
    out = []
    for name in args.records.split(","):
        motion = process(record(name))
        for g in (float(x) for x in args.g.split(",")):
            params = default_parameters().at_g(g)
            ctrl = design_controller(args.controller, params)
            plant = machine.plant(params, friction=True)
            ref = prepare_reference(motion, g_level=g, amplitude_scale=args.amplitude, sample_time_s=args.dt)
            simulated = machine.machine(params)  # its capacity, dither and limits; params only designs
            cap = check_capacity(simulated, ref, controllers={}, search_g_level=False)
            dither = {"none": None, "dither": friction_dither(simulated, args.dt),
                      "feedforward": lambda drive, p=simulated: friction_compensation(p, drive, args.dt)}[args.friction]
            try:
                row = case(plant, ctrl, ref, simulated, dither, sensors, args)
            except ShaketableError as exc:  # the machine itself cannot play the case: say which limit
                row = {"error": str(exc)}
            row = {"record": name, "g": g, "controller": args.controller, "mismatch": args.mismatch,
                   "friction": args.friction, "amplitude": args.amplitude, "feasible": cap.feasible,
                   "binding": cap.binding, "binding_utilisation": cap.utilisation[cap.binding], **row}
            out.append(row)
            if not args.json:
                print(f"{name} {g:g} g {args.controller} mismatch x{args.mismatch:g} {args.friction}: capacity "
                      f"{'feasible' if cap.feasible else 'INFEASIBLE'}, binding {cap.binding} "
                      f"{cap.utilisation[cap.binding]:.2f}; " + (f"the machine: {row['error']}" if "error" in row else
                      f"identification {row['identification_s']:.1f} s, run {row['run_s'][-1]:.2f} s, correction "
                      f"{max(row['correction_s'] or [0.0]):.2f} s"))
                for k, s in enumerate(row.get("iterations", [])):
                    print(f"  it {k}: " + " ".join(f"{key} {v:.4g}" for key, v in s.items()))
                if "feedforward" in row:
                    print("  ff:   " + " ".join(f"{key} {v:.4g}" for key, v in row["feedforward"].items()))
    if args.json:
        print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
