"""Preview channels: the reference's future at the controller's rate, and GPC-RST using it."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from designs_helper import FAST_GPC
from records_helper import real_record_path
from shaketable.controllers import GpcSettings, design_gpc_rst
from shaketable.controllers.analysis import frequency_grid, loop_systems, reference_weights
from shaketable.controllers.base import preview_channel
from shaketable.errors import DesignError
from shaketable.plants import build_plant
from shaketable.simulate import reference_channels, reference_sources, simulate
from shaketable.study.paper import StudySettings, load_motions, run_case
from shaketable.study.paper_data import StudyCase


def test_preview_channel_reads_k_controller_samples_ahead_held_at_the_end():
    d = np.arange(10.0)
    refs, r = reference_channels(d, ("displacement_m", "displacement_m+2", "velocity_m_s+1"), 0.1, preview_step=3)
    np.testing.assert_array_equal(r, d)
    np.testing.assert_array_equal(refs[:, 0], d)
    np.testing.assert_array_equal(refs[:, 1], np.concatenate([d[6:], [9.0] * 6]))
    np.testing.assert_allclose(refs[:, 2], np.concatenate([np.gradient(d, 0.1)[3:], [10.0] * 3]))
    assert preview_channel("acceleration_m_s2+12") == ("acceleration_m_s2", 12)
    # channels in any order, runs of consecutive previews and gaps, a preview beyond the record
    names = ("displacement_m+3", "displacement_m+4", "velocity_m_s", "displacement_m+1", "displacement_m+2",
             "displacement_m+12", "displacement_m")
    refs, _ = reference_channels({"displacement_m": d, "velocity_m_s": d**2}, names, 0.1)
    for j, name in enumerate(names):
        base, ahead = preview_channel(name) if "+" in name else (name, 0)
        col = d if base == "displacement_m" else d**2
        np.testing.assert_array_equal(refs[:, j], [col[min(k + ahead, 9)] for k in range(10)])
    sources = reference_sources({"displacement_m": d, "velocity_m_s": d**2}, names, 0.1, 2)
    assert sources.held.shape == (2, 10 + 24)  # two histories, held for the longest preview: 12 samples of 2
    full, _ = reference_channels({"displacement_m": d, "velocity_m_s": d**2}, names, 0.1, 2)
    for k in range(10):  # what the compiled loop reads at sample k
        np.testing.assert_array_equal(sources.row(k), full[k])
    for bad in ("displacement_m+0", "displacement_m+x", "force_n+1", "velocity_m_s-1"):
        with pytest.raises(DesignError, match="reference channel"):
            preview_channel(bad)


def test_preview_is_z_to_the_k_in_the_analysis(default):
    ctrl = design_gpc_rst(default)
    w = frequency_grid(ctrl.Ts_s, n=50)
    h = reference_weights(ctrl.references, ctrl.Ts_s, w)
    ks = [preview_channel(r)[1] for r in ctrl.references]
    np.testing.assert_allclose(h, np.exp(1j * np.outer(w, ks) * ctrl.Ts_s), rtol=1e-14)
    # with a constant future reference, T_ry is the same loop's without the advance
    flat = design_gpc_rst(default, GpcSettings(preview=False))
    loops_p, loops_c = loop_systems(ctrl, default, 1), loop_systems(flat, default, 1)
    np.testing.assert_allclose(loops_p.L(w), loops_c.L(w), rtol=1e-9)  # same R and S: same feedback


def test_preview_removes_gpcs_lag(default):
    """A smooth 1 Hz motion at 0 g: with preview the tracking error falls by more than five times."""
    p = default.at_g(0.0)
    plant = build_plant(p, friction=False)
    dt = 1e-3
    t = np.arange(int(4.0 / dt)) * dt
    ref = 2e-3 * (1 - np.cos(2 * np.pi * 1.0 * t)) * np.sin(np.pi * t / t[-1]) ** 2
    err = {}
    for preview in (False, True):
        ctrl = design_gpc_rst(p, GpcSettings(preview=preview))
        res = simulate(plant, ctrl, ref, sample_time_s=dt)
        err[preview] = np.sqrt(np.mean((res.displacement_m - ref) ** 2)) / np.sqrt(np.mean(ref**2))
    assert err[True] < 0.2 * err[False], err


def test_preview_removes_the_lag_of_the_papers_gpc_on_mexico_city_at_0g(default):
    """Issue 10: GPC-RST's 16 ms lag costs NRMSE 0.042 on Table 2's Mexico City case; the preview removes it."""
    folder = real_record_path("sct190985.txt").parent
    motions, _ = load_motions(folder, None, StudySettings())
    case = StudyCase("table2", "mexico", "gpc-rst", "mexico", 0.0, 1.0, True, False, None)
    nrmse = {}
    for preview in (False, True):
        settings = StudySettings(controller_settings=(("gpc-rst", dataclasses.replace(FAST_GPC, preview=preview)),))
        nrmse[preview] = run_case(case, default, motions["mexico"], settings)[0]["nrmse"]
    assert nrmse[False] > 0.03 and nrmse[True] < 0.001, nrmse  # measured 0.0417 and 0.0001
