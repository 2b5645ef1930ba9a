"""The bench: the simulated machine against the design model."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from shaketable.machine import BENCHES, Bench, bench_preset
from shaketable.errors import ParameterError
from shaketable.linearize import hydraulic_natural_frequency_hz
from shaketable.params import default_parameters
from shaketable.plants import build_plant


def test_ideal_bench_is_the_design_model():
    p = default_parameters().at_g(10.0)
    bench = bench_preset("ideal")
    assert bench.machine(p) is p
    np.testing.assert_array_equal(bench.plant(p).coeffs, build_plant(p).coeffs)
    assert bench.sensors.as_dict() == dataclasses.asdict(bench.sensors)
    assert all(v == 0 for k, v in bench.sensors.as_dict().items() if k != "seed")


def test_realistic_bench_applies_its_factors():
    p = default_parameters().at_g(10.0)
    bench = BENCHES["realistic"]
    m = bench.machine(p)
    assert m.moving_mass == pytest.approx(1.2 * p.moving_mass, rel=1e-12)
    assert m.actuator.bulk_modulus == pytest.approx(0.8 * p.actuator.bulk_modulus, rel=1e-12)
    assert m.valve.rated_flow == pytest.approx(0.9 * p.valve.rated_flow, rel=1e-12)
    # the sand keeps its wave velocity: the box's shear stiffness grows with its mass, its modes stay
    assert m.laminar_box.shear_stiffness / m.laminar_box.layer_mass == pytest.approx(
        p.laminar_box.shear_stiffness / p.laminar_box.layer_mass, rel=1e-12)
    assert m.centrifuge.g_level == 10.0 and bench.plant(p).definition.name == "laminar"
    # the oil-column frequency falls by sqrt(0.8 / 1.2)
    ratio = hydraulic_natural_frequency_hz(m) / hydraulic_natural_frequency_hz(p)
    assert ratio == pytest.approx(math.sqrt(0.8 / 1.2), rel=1e-9)
    s = bench.sensors
    assert (s.displacement_m, s.acceleration_m_s2, s.load_pressure_pa, s.delay_samples) == (2e-6, 0.05, 20e3, 1)


def test_own_parameter_set_is_taken_at_the_design_g_level():
    p = default_parameters().at_g(20.0)
    own = dataclasses.replace(default_parameters(), table=dataclasses.replace(p.table, table_mass=30.0))
    m = Bench("mine", params=own).machine(p)
    assert (m.table.table_mass, m.centrifuge.g_level) == (30.0, 20.0)


@pytest.mark.parametrize("kwargs, words", [({"mass_factor": 0.0}, "mass_factor"),
                                           ({"bulk_modulus_factor": float("nan")}, "bulk_modulus_factor"),
                                           ({"model": "nope"}, "Bench.model: must be one of rigid")])
def test_bad_bench_is_refused(kwargs, words):
    with pytest.raises(ParameterError, match=words):
        Bench("bad", **kwargs)
    with pytest.raises(ParameterError, match="unknown bench 'perfect'; registered: ideal, realistic"):
        bench_preset("perfect")
