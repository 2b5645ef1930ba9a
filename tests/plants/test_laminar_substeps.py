"""The laminar box's default substeps are converged on a noise-driven run (issue 27).

One substep a 5 kHz sample left the realistic bench's acceleration scores up to 44 % from
converged: the oil and the plates exchange the piston force once per ETDRK4 stage, so the
modes both take part in (up to about 900 Hz for 20 plates) must be resolved by the substep
(:data:`shaketable.simulate.STEP_COUPLING`).
"""

from __future__ import annotations

import pytest

import shaketable as st
from designs_helper import fast_lqg_ltr
from shaketable.machine import BENCHES

#: Metrics compared: the tracking and the acceleration scores of the study's tables.
KEYS = ("nrmse", "acc_nrmse", "pga_ratio", "psa_ratio_min", "psa_ratio_max", "fourier_ratio")


@pytest.fixture(scope="module")
def noise_driven_runs():
    """LQG-LTR at 0 g on the realistic bench (20 plates, sensor noise) on a 1 s synthetic record (padded), at one
    substep, the default and four times the default: the table's acceleration is dominated by the noise."""
    bench = BENCHES.entry("realistic")
    params = st.default_parameters().at_g(0.0)
    motion = st.process(st.synthetic_record(seed=0, duration_s=1.0))
    ref = st.prepare_reference(motion, g_level=1.0, length_scale=1.0,
                               amplitude_scale=0.005 / motion.peak_displacement_m, sample_time_s=2e-4)
    r, acc = ref.displacement_m, ref.acceleration_m_s2
    plant, ctrl = bench.plant(params, friction=False), fast_lqg_ltr(params)
    default = st.simulate(plant, ctrl, r, sensors=bench.sensors)
    runs = {"default": default, "one": st.simulate(plant, ctrl, r, sensors=bench.sensors, substeps=1),
            "fine": st.simulate(plant, ctrl, r, sensors=bench.sensors, substeps=4 * default.info["substeps"])}
    return {name: res.metrics(desired_acceleration_m_s2=acc) for name, res in runs.items()}, default.info["substeps"]


def _worst(a, b):
    return max(abs(a[k] - b[k]) / abs(b[k]) for k in KEYS if k in b)


def test_default_substeps_are_within_one_percent_of_four_times_finer(noise_driven_runs):
    metrics, nsub = noise_driven_runs
    assert nsub > 1
    assert _worst(metrics["default"], metrics["fine"]) < 0.01


def test_one_substep_was_not(noise_driven_runs):
    """The old default, on the same run: the case can tell a converged default from it."""
    metrics, _ = noise_driven_runs
    assert _worst(metrics["one"], metrics["fine"]) > 0.01
