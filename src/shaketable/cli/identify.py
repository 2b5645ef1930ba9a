"""``shaketable identify``: the machine from its test data (:mod:`shaketable.identify`)."""

from __future__ import annotations

from pathlib import Path

import click

from ..controllers import CONTROLLERS, design_controller
from ..errors import SimulationError
from ..figures.identify import draw_frf, draw_refit
from ..figures.style import drawn
from ..output import claim_folder
from ..plants import PLANT_MODELS
from .options import RegistryChoice, echo_json, g_option, json_option, out_option, param_file_option, parameters
from .simulate import _dither


@click.command()
@click.argument("tests", nargs=-1, required=True, type=click.Path(dir_okay=False, path_type=Path))
@g_option
@click.option("--model", type=RegistryChoice(PLANT_MODELS), default="rigid", show_default=True,
              help="Plant model fitted.")
@click.option("--validate", "validate", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="A held-out run (with reference_m, current_a, load_pressure_pa, displacement_m): predict it "
                   "through --controller with the identified and with the base parameters and score both.")
@click.option("--controller", type=RegistryChoice(CONTROLLERS), default="three-variable", show_default=True,
              help="With --validate: the controller the run went through, designed on the base parameters.")
@click.option("--delay-samples", type=click.IntRange(min=0), default=1, show_default=True,
              help="With --validate: the controller's computation delay, samples (the recorded valve current is "
                   "what the valve received, so the tests cannot tell it).")
@click.option("--dither-ma", "dither_amplitude", default="0", show_default=True,
              help="With --validate: the dither the run had, mA or 'auto'.")
@click.option("--dither-frequency-hz", "dither_frequency", type=float, default=None, help="Dither frequency, Hz.")
@click.option("--dither-waveform", type=click.Choice(["sine", "square", "triangle"]), default="sine",
              show_default=True, help="Dither waveform.")
@click.option("--max-evaluations", type=click.IntRange(min=1), default=None,
              help="Most evaluations of the time-domain fit (a replay of every test each; default: "
                   "shaketable.identify.fit.MAX_EVALUATIONS).")
@param_file_option
@out_option
@json_option
def command(tests, g_level, model, validate, controller, delay_samples, dither_amplitude, dither_frequency,
            dither_waveform, max_evaluations, param_file, out_dir, as_json):
    """Identify the machine that recorded TESTS (lab test files: CSV, .npz or .mat with t_s, current_a,
    displacement_m and acceleration_m_s2 and/or load_pressure_pa).

    Writes OUT/machine.toml, a parameter file for --file and --plant-file, every identified entry's source
    giving its 1-sigma; prints the parameters, derived quantities and refit errors; draws the frequency responses
    and the refitted histories (not with --json alone).
    """
    from ..identify import identify_machine, predict_run
    from ..identify.fit import replay
    from ..labdata import read_lab_file

    base = parameters(param_file, g_level)
    click.get_current_context().with_resource(claim_folder(out_dir))
    runs = [read_lab_file(path, ("current_a", "displacement_m")) for path in tests]
    held = None if validate is None else read_lab_file(validate, ("reference_m", "current_a", "displacement_m"))
    budget = {} if max_evaluations is None else {"max_evaluations": max_evaluations}
    ident = identify_machine(runs, base, model=model, **budget,
                             base_origin=f"{param_file}" if param_file else "the default parameter set")
    if ident.refused:
        raise SimulationError(f"identify: refused: {ident.refused}")
    machine_file = ident.write_toml(out_dir / "machine.toml")
    summary = ident.as_dict()
    summary["machine_file"] = str(machine_file)
    summary["delay"] = {"status": "not identified: the recorded valve current is what the valve received, its "
                                  "computation delay is before it", "validated_with_samples": delay_samples}
    if held is not None:
        ctrl = design_controller(controller, base)
        if abs(ctrl.Ts_s - held.dt_s) > 1e-9 * ctrl.Ts_s:
            raise SimulationError(f"--validate {validate}: sampled every {held.dt_s:g} s, the controller every "
                                  f"{ctrl.Ts_s:g} s")
        dither = _dither(dither_amplitude, dither_waveform, dither_frequency, base, held.dt_s)
        kw = {"model": model, "delay_samples": delay_samples, "dither": dither}
        summary["validation"] = {"file": str(validate), "identified": predict_run(ident.params, held, ctrl, **kw),
                                 "base": predict_run(base, held, ctrl, **kw)}
    files, warnings = [], []
    if not as_json:
        for path, draw, args in ((out_dir / "frf.png", draw_frf, (ident,)),
                                 (out_dir / "refit.png", draw_refit, (runs[0], replay(ident.params, model, runs[0])))):
            made, failed = drawn(path, draw, *args)
            files += made
            warnings += failed
    summary["files"] = [str(machine_file), *map(str, files)]
    summary["warnings"] = warnings
    if as_json:
        echo_json(summary)
        return
    _print(summary)


def _print(summary: dict) -> None:
    click.echo(f"identified from {', '.join(summary['tests'])} ({summary['model']} model):")
    for key, entry in {**summary["parameters"], "moving_mass": summary["moving_mass"]}.items():
        if entry is None:
            continue
        shown = (f"{entry['value']:.5g} +/- {entry['std']:.2g} {entry['unit']}" if entry["value"] is not None
                 else entry["status"])
        click.echo(f"  {key:34s} {shown}")
    for name, entry in summary["derived"].items():
        click.echo(f"  {name:34s} {entry['value']:.5g} +/- {entry['std']:.2g} {entry['unit']}")
    for pair, rho in summary["correlations"].items():
        click.echo(f"  correlation {pair}: {rho:+.2f}")
    for test, scores in summary["fit"].items():
        click.echo(f"  refit NRMSE {test}: " + ", ".join(f"{k} {v:.3g}" for k, v in scores["nrmse"].items()))
    if "validation" in summary:
        v = summary["validation"]
        for which in ("identified", "base"):
            scores = v[which]
            psa = (f", PSA within 10 % at {scores['psa_within_10pct']:.0%} of the periods"
                   if "psa_within_10pct" in scores else "")
            click.echo(f"  validation on {v['file']}, {which} parameters: NRMSE "
                       + ", ".join(f"{k} {x:.3g} (noise {scores['noise_floor'][k]:.2g})"
                                   for k, x in scores["nrmse"].items()) + psa)
    if summary["refused"]:
        click.echo(f"REFUSED: {summary['refused']}")
    for line in summary["warnings"]:
        click.echo(f"warning: {line}")
    click.echo(f"wrote {', '.join(summary['files'])}")
