"""``shaketable figure 2``: PNG and CSV of the open-loop step responses (paper Fig. 2)."""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner

from shaketable.cli import main
from shaketable.linearize import derived_quantities
from shaketable.params import default_parameters


def test_figure2_writes_png_and_csv(tmp_path):
    result = CliRunner().invoke(main, ["figure", "2", "--out", str(tmp_path)])
    assert result.exit_code == 0, result.stderr
    png, csv = tmp_path / "figure2.png", tmp_path / "figure2.csv"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    header = csv.read_text().splitlines()[0].split(",")
    assert header[0] == "t_s" and {"rigid_velocity_m_s", "laminar_velocity_m_s"} <= set(header)
    data = np.loadtxt(csv, delimiter=",", skiprows=1)
    t, v_rigid, v_lam = data[:, 0], data[:, header.index("rigid_velocity_m_s")], data[:, header.index("laminar_velocity_m_s")]
    assert t[0] == 0.0 and v_rigid[0] == 0.0 and v_lam[0] == 0.0
    # 100 % step at 0 g: the velocity rings about the no-load velocity of a fully open valve
    p = default_parameters().at_g(0)
    v_max = derived_quantities(p)["max_velocity_m_s"]
    assert np.mean(v_rigid[t > 0.5 * t[-1]]) == pytest.approx(v_max, rel=0.1)
    assert np.mean(v_lam[t > 0.5 * t[-1]]) == pytest.approx(v_max, rel=0.1)
    assert str(png) in result.stdout and str(csv) in result.stdout


def test_unknown_figure_is_refused(tmp_path):
    result = CliRunner().invoke(main, ["figure", "7", "--out", str(tmp_path)])
    assert result.exit_code != 0 and "Traceback" not in result.stderr


def test_every_paper_figure_is_drawn_by_the_figures_package():
    """``shaketable figure N`` draws from ``shaketable.figures`` only: no report or controller module plots (issue 23)."""
    from shaketable.figures import FIGURES, figure_function

    for number in FIGURES:
        draw = figure_function(number)
        assert callable(draw) and draw.__module__.startswith("shaketable.figures."), (number, draw.__module__)
