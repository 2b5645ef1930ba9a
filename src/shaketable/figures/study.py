"""Figures 5 and 6 of the paper's study.

Figure 5: valve current of both controllers over part of a Table 2 record
(the paper used Umbria; here Umbria when a file is given, otherwise Long
Valley / Mammoth Lakes). Figure 6: spectrum magnitude of the reference and
of the output, Mexico City record, at the g-levels of Table 3 (LQG-LTR).

Both draw from the histories of a study run
(:attr:`shaketable.study.StudyResult.histories`); they run nothing.
:func:`figure5` and :func:`figure6` (``shaketable figure 5|6``) draw them
from the study's runs of just their cells
(:func:`shaketable.study.figure_histories`).
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from ..fftfilter import fast_length
from ..motion import records_dir
from ..motion.spectra import fourier_amplitude, log_spaced_bins, smoothed
from ..params import ShakerParameters
from ..study.paper import figure_histories
from ..study.paper_data import PAPER_CONTROLLERS as CONTROLLERS
from .style import save_csv, save_figure


def draw_figure5(hists: dict, out_dir: Path, window_s: float = 5.0) -> list[Path]:
    """Control signals of both controllers on the first Table 2 record available."""
    import matplotlib.pyplot as plt

    record = next((r for r in ("umbria", "mammoth") if all(("table2", r, k) in hists for k in CONTROLLERS)), None)
    if record is None:
        return []
    first = hists[("table2", record, CONTROLLERS[0])]
    # Window on the strongest part: centred on the reference's peak velocity.
    t, w = first["t_s"], first["reference_m"]
    k_peak = int(np.argmax(np.abs(np.gradient(w))))
    sel = np.abs(t - t[k_peak]) <= window_s / 2
    fig, axes = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    data = {"t_s": t[sel]}
    axes[0].plot(t[sel], w[sel] * 1e3, "k", lw=1, label="reference")
    for k in CONTROLLERS:
        h = hists[("table2", record, k)]
        # Controllers may run at different rates: interpolate onto the first one's samples.
        y = np.interp(t[sel], h["t_s"], h["displacement_m"])
        i = np.interp(t[sel], h["t_s"], h["command_a"])
        axes[0].plot(t[sel], y * 1e3, lw=0.8, label=f"output, {k.upper()}")
        axes[1].plot(t[sel], i * 1e3, lw=0.8, label=k.upper())
        data[f"displacement_{k}_m"] = y
        data[f"command_{k}_a"] = i
    data["reference_m"] = w[sel]
    axes[0].set_ylabel("displacement (mm)")
    axes[1].set_ylabel("controller command (mA)")
    axes[1].set_xlabel("time (s)")
    axes[0].set_title(f"Figure 5: control signal, {record} record, 0 g")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    return [save_figure(fig, out_dir / "figure5.png"), save_csv(out_dir / "figure5.csv", data)]


#: Points a decade of frequency at which Figure 6 draws and writes each spectrum (:func:`drawn_bins`).
FIGURE6_POINTS_PER_DECADE = 400


def drawn_bins(f_hz: np.ndarray, per_decade: int = FIGURE6_POINTS_PER_DECADE) -> np.ndarray:
    """Indices of the bins ``f_hz`` (Hz; positive, increasing, not empty) at ``per_decade`` points a decade (one
    every 1/``per_decade`` decade), every bin where the bins are sparser: a log axis's curve at the eye's resolution
    (1/6-octave smoothed spectra change over 12 %, the points are 0.6 % apart) instead of 170 000 points of a 170 s
    record at 5 kHz."""
    decades = math.log10(f_hz[-1] / f_hz[0]) if f_hz.size > 1 else 0.0
    return log_spaced_bins(f_hz, f_hz[0], f_hz[-1], max(2, math.ceil(decades * per_decade) + 1))


def draw_figure6(hists: dict, out_dir: Path) -> list[Path]:
    """|W(f)| and |Y(f)| of the Table 3 cases (LQG-LTR), one panel a case, 1/6-octave smoothed.

    The amplitudes on the bins of each history zero-padded to a fast FFT length (:func:`~shaketable.fftfilter.fast_length`,
    as the ``fourier_ratio`` of the scores), drawn and written at :func:`drawn_bins` (issue 27: the record's own
    length may be a slow one, 0.3 s a transform of Mexico City at 5 kHz; 1.7 s of plotting every bin).
    """
    import matplotlib.pyplot as plt

    keys = [k for k in hists if k[0] == "table3" and k[2] == "lqg-ltr"]
    if not keys:
        return []
    fig, axes = plt.subplots(len(keys), 1, figsize=(8, 2.6 * len(keys)), sharex=True, squeeze=False)
    paths = []
    for j, (ax, key) in enumerate(zip(axes[:, 0], keys)):
        h = hists[key]
        dt = h["t_s"][1] - h["t_s"][0]
        n_fft = fast_length(h["t_s"].size)
        f, aw = fourier_amplitude(h["reference_m"], dt, n_fft)
        _, ay = fourier_amplitude(h["displacement_m"], dt, n_fft)
        # smoothed over the bins up to half a window above 1 kHz, so that the window of every bin drawn is whole
        near = (f > 0) & (f <= 1000.0 * 2 ** (1 / 12))
        f, aw, ay = f[near], smoothed(f[near], aw[near], 1 / 6), smoothed(f[near], ay[near], 1 / 6)
        drawn = drawn_bins(f[f <= 1000.0])
        f, aw, ay = f[drawn], aw[drawn], ay[drawn]
        ax.loglog(f, aw, "k", lw=1.0, label="reference")
        ax.loglog(f, ay, "C1--", lw=1.0, label="output")
        ax.set_ylim(aw.max() * 1e-6, aw.max() * 3)
        ax.set_title(key[1], fontsize=9)
        ax.set_ylabel("|F{d}| (m s)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8, loc="lower left")
        name = re.sub(r"[^A-Za-z0-9]+", "_", key[1]).strip("_")  # "w(t/5) ap=5g" -> "w_t_5_ap_5g"
        paths.append(save_csv(out_dir / f"figure6_{j + 1}_{name}.csv",
                              {"f_hz": f, "reference_amplitude_m_times_s": aw, "output_amplitude_m_times_s": ay}))
    axes[-1, 0].set_xlabel("frequency (Hz)")
    fig.suptitle("Figure 6: spectrum magnitude of reference and output, Mexico City, LQG-LTR", fontsize=10)
    return [save_figure(fig, out_dir / "figure6.png")] + paths


def figure5(out_dir: Path, params: ShakerParameters) -> list[Path]:
    """Figure 5 (:func:`draw_figure5`) of the study's runs of the Table 2 cells it draws, on the records folder's
    records (:func:`shaketable.motion.records_dir`)."""
    return draw_figure5(figure_histories(params, "figure5", records_dir()), out_dir)


def figure6(out_dir: Path, params: ShakerParameters) -> list[Path]:
    """Figure 6 (:func:`draw_figure6`) of the study's runs of the Table 3 cells it draws, on the records folder's
    records (:func:`shaketable.motion.records_dir`)."""
    return draw_figure6(figure_histories(params, "figure6", records_dir()), out_dir)
