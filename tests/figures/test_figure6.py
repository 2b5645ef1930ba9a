"""Figure 6 of the study (shaketable.figures.study.draw_figure6): the spectra it draws and writes."""

import math

import numpy as np
import pytest
from scipy import fft as sfft

from shaketable.figures.study import FIGURE6_POINTS_PER_DECADE, draw_figure6, drawn_bins


@pytest.mark.parametrize("n_bins, df", [(170_000, 0.0059), (300, 1.0), (5, 0.1)])
def test_drawn_bins_are_log_spaced_where_the_bins_are_dense_and_every_bin_where_not(n_bins, df):
    f = df * np.arange(1, n_bins + 1)
    idx = drawn_bins(f)
    assert idx[0] == 0 and idx[-1] == n_bins - 1 and np.all(np.diff(idx) > 0)
    step = 10.0 ** (1.0 / FIGURE6_POINTS_PER_DECADE)
    ratio = f[idx[1:]] / f[idx[:-1]]
    # a gap of more than one bin only where the log grid is that sparse; never wider than a log step and a bin
    wide = np.diff(idx) > 1
    assert np.all(ratio[wide] <= step * (1.0 + 1.0 / idx[:-1][wide].clip(1)) + 1e-12)
    decades = math.log10(f[-1] / f[0])
    assert idx.size <= min(n_bins, math.ceil(decades * FIGURE6_POINTS_PER_DECADE) + 1)


def test_figure6_writes_the_smoothed_padded_spectra_at_its_drawn_bins(tmp_path):
    # a record of a slow FFT length (prime): its spectra are taken on the bins of the next fast length, as the scores'
    # fourier_ratio; each written amplitude is the 1/6-octave mean of those bins, recomputed here by brute force (at
    # 5 kHz: the windows of the last rows, below 1 kHz, reach above it)
    pytest.importorskip("matplotlib")
    n, dt = 20011, 2e-4
    t = dt * np.arange(n)
    rng = np.random.default_rng(3)
    w = np.convolve(rng.standard_normal(n), np.hanning(40), mode="same") * 1e-3
    y = 0.9 * np.roll(w, 4)
    hists = {("table3", "w(t) ap=5g", "lqg-ltr"): {"t_s": t, "reference_m": w, "displacement_m": y}}
    paths = draw_figure6(hists, tmp_path)
    assert [p.name for p in paths] == ["figure6.png", "figure6_1_w_t_ap_5g.csv"]
    table = np.loadtxt(paths[1], delimiter=",", skiprows=1)
    m = sfft.next_fast_len(n, real=True)
    f_all = np.fft.rfftfreq(m, dt)
    for col, x in ((1, w), (2, y)):
        amp = dt * np.abs(np.fft.rfft(x, m))
        for f0, written in zip(table[[*range(0, len(table), 97), -1], 0], table[[*range(0, len(table), 97), -1], col]):
            within = (f_all >= f0 / 2 ** (1 / 12)) & (f_all <= f0 * 2 ** (1 / 12))
            assert written == pytest.approx(amp[within].mean(), rel=1e-7)  # the CSV's 9 digits
    # from the first bin to the last at or below 1 kHz, at drawn_bins'
    np.testing.assert_allclose(table[:, 0], f_all[1:][drawn_bins(f_all[1:][f_all[1:] <= 1000.0])], rtol=1e-7)
