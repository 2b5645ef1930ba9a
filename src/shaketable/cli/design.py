"""``shaketable design lqg-ltr|gpc-rst``: design a controller and print it with its analysis."""

from __future__ import annotations

import click

from ..controllers import GpcSettings, LqgLtrSettings, design_gpc_rst, design_lqg_ltr
from .options import g_option, json_option, param_file_option, parameters

_D_LQG = LqgLtrSettings()
_D_GPC = GpcSettings()


@click.group("design")
def command() -> None:
    """Design a feedback controller on the linearised plant (paper section "Controllers design")."""


def _fmt(v) -> str:
    if v is None:
        return "inf"
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def _print_summary(ctrl) -> None:
    d = ctrl.design
    a = d["analysis"]
    click.echo(f"{ctrl.name} at {d['g_level']:g} g, Ts = {ctrl.Ts_s * 1e3:.4g} ms "
               f"({ctrl.sample_rate_hz:g} Hz), {ctrl.n_states} controller states, "
               f"current limit {ctrl.current_limit_a * 1e3:g} mA")
    if ctrl.name == "lqg-ltr":
        k = d["kalman_loop"]
        click.echo(f"  Kalman loop: q = {d['q']:.6g}, crossover {k['crossover_hz']:.4g} Hz, "
                   f"bandwidth {k['bandwidth_hz']:.4g} Hz (target {d['target_bandwidth_hz']:g} Hz), "
                   f"PM {k['phase_margin_deg']:.3g} deg")
        click.echo(f"  rho = {d['rho']:g} m^2/A^2, integrator on the {d['integrator']} "
                   f"(pole -{d['settings']['integrator_pole_rad_s']:g} rad/s), {d['discretization']}")
        click.echo("  Kf = " + " ".join(f"{x:.6g}" for x in ctrl.design["Kf"].ravel()))
        click.echo("  Kc = " + " ".join(f"{x:.6g}" for x in ctrl.design["Kc"].ravel()))
    else:
        s = d["settings"]
        click.echo(f"  N1 = {s['n1']}, N2 = {s['n2']}, Nu = {s['nu']}, lambda = {d['lambda_si']:.6g} m^2/A^2 "
                   f"(lam = {s['lam']:g} x tr(G'G)/Nu)" if s["lam_si"] is None else
                   f"  N1 = {s['n1']}, N2 = {s['n2']}, Nu = {s['nu']}, lambda = {d['lambda_si']:.6g} m^2/A^2")
        for key in ("R", "S", "T"):
            click.echo(f"  {key}(z^-1) = " + " ".join(f"{x:.6g}" for x in d[key]))
    click.echo(f"  stable: {a['stable']}, gain margin {_fmt(a['gain_margin_db'])} dB "
               f"(at {_fmt(a['phase_crossover_hz'])} Hz), phase margin {_fmt(a['phase_margin_deg'])} deg "
               f"(crossover {_fmt(a['crossover_hz'])} Hz)")
    click.echo(f"  closed-loop bandwidth {_fmt(a['closed_loop_bandwidth_hz'])} Hz, Ms {_fmt(a['sensitivity_peak'])}, "
               f"Mt {_fmt(a['complementary_sensitivity_peak'])}, max |pole| {a['max_pole_radius']:.6f}")


@command.command("lqg-ltr")
@g_option
@param_file_option
@click.option("--target-bandwidth-hz", type=float, default=_D_LQG.target_bandwidth_hz, show_default=True,
              help="Bandwidth of the Kalman loop that q is tuned to, Hz.")
@click.option("--rho", type=float, default=_D_LQG.rho, show_default=True, help="LQ input weight, m^2/A^2.")
@click.option("--sample-rate-hz", type=float, default=_D_LQG.sample_rate_hz, show_default=True,
              help="Controller sample rate, Hz.")
@click.option("--integrator", type=click.Choice(["input", "paper"]), default=_D_LQG.integrator, show_default=True,
              help="Eq. 11 integrator on the plant input (integral action) or as printed (on the output).")
@click.option("--integrator-pole", "integrator_pole_rad_s", type=float, default=_D_LQG.integrator_pole_rad_s,
              show_default=True, help="Magnitude of the integrator pole of eq. 11, rad/s.")
@click.option("--discretization", type=click.Choice(["tustin", "zoh"]), default=_D_LQG.discretization,
              show_default=True, help="Discretisation of K(s).")
@json_option
def lqg_ltr(g_level, param_file, target_bandwidth_hz, rho, sample_rate_hz, integrator, integrator_pole_rad_s,
            discretization, as_json):
    """LQG-LTR controller (eqs. 11-14): Kalman filter tuned to a bandwidth, then LQ with rho -> 0."""
    settings = LqgLtrSettings(target_bandwidth_hz=target_bandwidth_hz, rho=rho, sample_rate_hz=sample_rate_hz,
                              integrator=integrator, integrator_pole_rad_s=integrator_pole_rad_s,
                              discretization=discretization)
    ctrl = design_lqg_ltr(parameters(param_file, g_level), settings)
    click.echo(ctrl.to_json()) if as_json else _print_summary(ctrl)


@command.command("gpc-rst")
@g_option
@param_file_option
@click.option("--sample-rate-hz", type=float, default=_D_GPC.sample_rate_hz, show_default=True,
              help="GPC sample rate, Hz.")
@click.option("--n1", type=int, default=_D_GPC.n1, show_default=True, help="First sample of the prediction horizon.")
@click.option("--n2", type=int, default=_D_GPC.n2, show_default=True, help="Last sample of the prediction horizon.")
@click.option("--nu", type=int, default=_D_GPC.nu, show_default=True, help="Control horizon, samples.")
@click.option("--lam", type=float, default=_D_GPC.lam, show_default=True,
              help="Relative move weight: lambda = lam x tr(G'G)/Nu.")
@click.option("--lam-si", type=float, default=None, help="Absolute lambda, m^2/A^2 (overrides --lam).")
@json_option
def gpc_rst(g_level, param_file, sample_rate_hz, n1, n2, nu, lam, lam_si, as_json):
    """GPC controller (eq. 15) in RST form (eq. 16) on the CARIMA model of eq. 9."""
    settings = GpcSettings(sample_rate_hz=sample_rate_hz, n1=n1, n2=n2, nu=nu, lam=lam, lam_si=lam_si)
    ctrl = design_gpc_rst(parameters(param_file, g_level), settings)
    click.echo(ctrl.to_json()) if as_json else _print_summary(ctrl)
