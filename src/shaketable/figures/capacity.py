"""Capacity figures: the shaker's sine performance curve with a record's demand, and bandwidth versus g.

* :func:`draw_performance_curve`: peak acceleration against frequency, the
  envelope of the machine at each g-level asked for (stroke, velocity, force
  asymptotes and the full envelope of :func:`~shaketable.capacity.sine_capacity_m_s2`),
  each controller's closed-loop bandwidth, and the record's model-scale
  demand as equivalent sines (:func:`~shaketable.capacity.equivalent_sine_m_s2`);
* :func:`draw_bandwidth_vs_g`: closed-loop bandwidth and margins of each
  controller from 0 to 80 g (the paper's "bandwidth limits"), with the
  model-scale band of each available paper record under Table 1 similitude;
* :func:`utilisation_figure` and :func:`study_envelope_figure`: the paper
  study's cells against the machine's capacity, for its HTML report.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import numpy as np

from ..capacity import (CURVE_FREQUENCIES_HZ, G_LEVEL_MAX, CapacityReport, controller_analyses, displacement_demand_m_s2,
                        equivalent_sine_m_s2, reference_bands_hz, sine_capacity_m_s2)
from ..errors import RecordError
from ..motion import Reference
from ..params import ShakerParameters
from .style import panel_grid, save_csv, save_figure

#: g-levels of the bandwidth-vs-g figure.
BANDWIDTH_G_LEVELS = np.arange(0.0, G_LEVEL_MAX + 1.0, 5.0)


def draw_performance_curve(params: ShakerParameters, reports: list[tuple[Reference, CapacityReport]],
                           out_dir: Path) -> list[Path]:
    """Sine envelope of the shaker at each report's g-level with the record's demand over it.

    ``reports`` pairs each reference with its :func:`~shaketable.capacity.check_capacity`
    report (whose controllers' bandwidths are drawn).
    """
    import matplotlib.pyplot as plt

    f = CURVE_FREQUENCIES_HZ
    w = 2.0 * math.pi * f
    fig, ax = plt.subplots(figsize=(11, 6))
    data, files = {"f_hz": f}, []
    for j, (ref, rep) in enumerate(reports):
        color, g, cap = f"C{j}", rep.g_level, rep.capacity
        p = params.at_g(g)
        envelope = sine_capacity_m_s2(p, f)
        data[f"envelope_{g:g}g_m_s2"] = envelope
        ax.loglog(f, envelope, color=color, lw=2, label=f"{g:g} g: machine envelope")
        force_bound = (cap.stall_force_n - cap.static_load_n) / p.moving_mass
        if force_bound > 0:
            ax.axhline(force_bound, color=color, lw=0.6, ls="--")
        for k, (name, bw) in enumerate(cap.closed_loop_bandwidth_hz.items()):
            if math.isfinite(bw):
                ax.axvline(bw, color=color, lw=1.0, ls=("--", ":", "-.")[k % 3], alpha=0.7)
                if j == 0:  # the bandwidth hardly moves with g: one label a controller
                    ax.text(bw, 1.2e-2, f" {name}", rotation=90, fontsize=7, va="bottom")
        fc, a_eq = equivalent_sine_m_s2(ref.acceleration_m_s2, ref.dt_s)
        files.append(save_csv(out_dir / f"capacity_demand_{g:g}g.csv", {"f_hz": fc, "peak_acceleration_m_s2": a_eq}))
        keep = a_eq > 0
        ax.loglog(fc[keep], a_eq[keep], color=color, marker="o", ms=3, lw=0.8, ls="-",
                  label=f"{g:g} g: record demand (peak per 1/3 octave)")
        ax.plot([], [], " ", label=f"{g:g} g: {rep.text}")  # the verdict as every command prints it
    ax.loglog(f, reports[0][1].capacity.half_stroke_m * w**2, "k:", lw=0.8, label="stroke bound")
    ax.loglog(f, reports[0][1].capacity.no_load_velocity_m_s * w, "k-.", lw=0.8, label="no-load velocity bound")
    ax.plot([], [], "k--", lw=0.6, label="force bound (stall - static load)")
    ax.set_xlim(f[0], f[-1])
    ax.set_ylim(1e-2, 1e4)
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("peak acceleration (m/s²)")
    ax.set_title("Sine performance curve and the record's model-scale demand (vertical: closed-loop bandwidth)",
                 fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return [save_figure(fig, out_dir / "capacity_performance.png"),
            save_csv(out_dir / "capacity_performance.csv", data), *files]


def paper_record_bands_hz() -> dict[str, float]:
    """Prototype-scale band (Hz, :func:`~shaketable.capacity.reference_bands_hz`) of each available paper record."""
    from ..motion import PAPER_EARTHQUAKES, paper_record, process

    bands = {}
    for name in PAPER_EARTHQUAKES:
        try:
            motion = process(paper_record(name))
        except RecordError:
            continue
        bands[name] = max(reference_bands_hz(motion))
    return bands


def draw_bandwidth_vs_g(params: ShakerParameters, out_dir: Path,
                        controllers: Mapping[str, Callable] | None = None) -> list[Path]:
    """Closed-loop bandwidth and margins of each controller from 0 to 80 g, with the paper records' bands."""
    import matplotlib.pyplot as plt

    g = BANDWIDTH_G_LEVELS
    analyses = [controller_analyses(params.at_g(n), controllers) for n in g]
    data = {"g_level": g}
    fig, (ax, axm) = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    for k, name in enumerate(analyses[0]):
        for key in ("closed_loop_bandwidth_hz", "gain_margin_db", "phase_margin_deg"):
            data[f"{name}_{key}"] = np.array([a[name].get(key, math.nan) for a in analyses], dtype=float)
        ax.plot(g, data[f"{name}_closed_loop_bandwidth_hz"], f"C{k}o-", label=f"{name} closed-loop bandwidth")
        axm.plot(g, data[f"{name}_gain_margin_db"], f"C{k}o-", label=f"{name} gain margin (dB)")
        axm.plot(g, data[f"{name}_phase_margin_deg"], f"C{k}s--", label=f"{name} phase margin (deg)")
    for k, (name, band) in enumerate(paper_record_bands_hz().items()):
        data[f"{name}_band_hz"] = band * np.maximum(g, 1.0)  # Table 1: model frequency = N x prototype
        ax.plot(g, data[f"{name}_band_hz"], f"C{k + 2}-", lw=2, label=f"{name}: model-scale band (95 % energy)")
    stall_g = _stall_g_level(params)
    for a in (ax, axm):
        if stall_g <= g[-1]:
            a.axvspan(stall_g, g[-1], color="0.85", zorder=0)
        a.grid(True, alpha=0.3)
        a.legend(fontsize=7, loc="upper left")
    if stall_g <= g[-1]:
        ax.text(stall_g, ax.get_ylim()[1] * 0.95, f" static load > stall force ({stall_g:.3g} g)", fontsize=8,
                va="top")
    ax.set_ylabel("frequency (Hz)")
    ax.set_title("Bandwidth limits: closed-loop bandwidth per controller vs g, records under Table 1 similitude",
                 fontsize=9)
    axm.set_ylabel("margin")
    axm.set_xlabel("g-level N")
    return [save_figure(fig, out_dir / "capacity_bandwidth_vs_g.png"),
            save_csv(out_dir / "capacity_bandwidth_vs_g.csv", data)]


def _stall_g_level(params: ShakerParameters) -> float:
    """g-level at which the static centrifugal load equals the stall force (inf on a circumferential axis)."""
    from ..units import STANDARD_GRAVITY

    if params.centrifuge.axis != "radial":
        return math.inf
    s = params.supply
    return params.actuator.piston_area * (s.supply_pressure - s.tank_pressure) / (params.moving_mass * STANDARD_GRAVITY)


def utilisation_figure(rows: Sequence[Mapping]):
    """Utilisation of each study cell's binding limit (> 1: outside the machine's envelope), one bar a row.

    Each row carries ``capacity_utilisation``, ``capacity_feasible``,
    ``capacity_binding``, ``table``, ``column`` and ``controller`` (the
    study's rows, :func:`shaketable.capacity.check_capacity`'s verdict).
    """
    fig, (ax,) = panel_grid(1, panel_height_in=max(2.5, 0.22 * len(rows) + 1.0), columns=1)
    y = np.arange(len(rows))
    util = np.array([r["capacity_utilisation"] for r in rows], dtype=float)
    colors = ["C0" if r["capacity_feasible"] else "C3" for r in rows]
    ax.barh(y, util, color=colors)
    ax.axvline(1.0, color="k", lw=1, ls="--")
    ax.set_yticks(y, [f"{r['table']}, {r['column']}, {r['controller'].upper()} ({r['capacity_binding']})"
                      for r in rows], fontsize=7)
    ax.invert_yaxis()
    ax.set_xscale("log")
    ax.set_xlabel("utilisation of the binding limit (demand / capacity)")
    ax.grid(True, axis="x", which="both", alpha=0.3)
    return fig


def study_envelope_figure(params: ShakerParameters, rows: Sequence[Mapping],
                          histories: Mapping[tuple[str, str, str], Mapping[str, np.ndarray]],
                          envelopes: Mapping[float, np.ndarray] | None = None,
                          demands: Mapping[tuple[str, str, str], tuple[np.ndarray, np.ndarray]] | None = None):
    """The machine's sine envelope at each g-level of the study's cells, with the demand of the cells kept.

    ``rows`` are the study's cells (``table``, ``column``, ``g_level``);
    ``histories`` the histories it kept (:attr:`shaketable.study.StudyResult.histories`),
    whose reference displacement gives each cell's demand as equivalent
    sines (:func:`~shaketable.capacity.displacement_demand_m_s2`); ``envelopes`` and ``demands`` those computed
    already (:attr:`shaketable.study.StudyResult.envelopes`: g-level -> the curve at
    :data:`~shaketable.capacity.CURVE_FREQUENCIES_HZ`; :attr:`shaketable.study.StudyResult.demands`: a kept cell's
    key -> its demand), the others computed here.
    """
    g_of = {(r["table"], r["column"]): float(r["g_level"]) for r in rows}
    # one reference a cell: every controller of the cell was given the same
    references: dict[tuple[str, str], tuple[tuple[str, str, str], Mapping[str, np.ndarray]]] = {}
    for key, h in histories.items():
        references.setdefault(key[:2], (key, h))
    g_levels = sorted(set(g_of.values()))
    fig, axes = panel_grid(len(g_levels), panel_height_in=3.6)
    f = CURVE_FREQUENCIES_HZ
    for ax, g in zip(axes, g_levels):
        envelope = envelopes[g] if envelopes and g in envelopes else sine_capacity_m_s2(params.at_g(g), f)
        ax.loglog(f, envelope, "k", lw=2, label="machine envelope (steady sines)")
        cells = [(cell, h) for cell, h in references.items() if g_of.get(cell) == g]
        for j, ((table, column), (key, h)) in enumerate(cells):
            fc, demand = (demands[key] if demands and key in demands
                          else displacement_demand_m_s2(h["reference_m"], float(h["t_s"][1] - h["t_s"][0])))
            keep = (demand > 0) & (fc >= f[0]) & (fc <= f[-1])
            ax.loglog(fc[keep], demand[keep], color=f"C{j}", marker="o", ms=3, lw=0.8,
                      label=f"{table}, {column}: demand")
        ax.set_xlim(f[0], f[-1])
        ax.set_ylim(bottom=envelope.min() * 1e-2)  # a demand far below the machine's reach is not worth the decades
        ax.set_title(f"{g:g} g", fontsize=9)
        ax.set_xlabel("frequency (Hz)")
        ax.set_ylabel("peak acceleration (m/s²)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7, loc="lower right")
    return fig

