"""Unit conversion (shaketable.units): factors from their definitions, round trips, refusals."""

from __future__ import annotations

import math

import pytest

from shaketable.errors import UnitError
from shaketable.units import STANDARD_GRAVITY, UNITS, si_unit, to_si

# Factors recomputed from the definitions of the units (not copied from the module).
POUND_KG = 0.45359237  # international pound, exact
INCH_M = 0.0254  # international inch, exact


def test_standard_gravity_is_the_cgpm_value():
    assert STANDARD_GRAVITY == 9.80665


def test_psi_from_pound_force_per_square_inch():
    psi = POUND_KG * 9.80665 / INCH_M**2
    assert to_si(1.0, "psi", "pressure") == pytest.approx(psi, rel=1e-14)
    # The paper's supply, 3000 psi, is 20.68 MPa.
    assert to_si(3000.0, "psi", "pressure") == pytest.approx(20.684e6, rel=1e-4)


@pytest.mark.parametrize(
    "value, unit, dimension, si",
    [
        (1.0, "bar", "pressure", 1e5),
        (7.0, "MPa", "pressure", 7e6),
        (0.689476, "GPa", "pressure", 6.89476e8),
        (60.0, "L/min", "flow", 1e-3),
        (2.0, "L/s", "flow", 2e-3),
        (10.0, "cm^2", "area", 1e-3),
        (200.0, "cm^3", "volume", 2e-4),
        (1.0, "L", "volume", 1e-3),
        (100.0, "mm", "length", 0.1),
        (1.0, "g", "acceleration", 9.80665),
        (1.0, "g", "mass", 1e-3),
        (40.0, "mA", "current", 0.04),
        (1.0, "kHz", "frequency", 1000.0),
        (1.6, "g/cm^3", "density", 1600.0),
        (150.0, "cm/s", "velocity", 1.5),
        (2.0, "kN", "force", 2000.0),
        (5.0, "ms", "time", 5e-3),
    ],
)
def test_conversion_factors(value, unit, dimension, si):
    assert to_si(value, unit, dimension) == pytest.approx(si, rel=1e-13)


@pytest.mark.parametrize("dimension", list(UNITS))
def test_si_unit_has_factor_one(dimension):
    unit = si_unit(dimension)
    assert UNITS[dimension][unit] == 1.0
    assert to_si(2.5, unit, dimension) == 2.5


def test_unit_of_another_dimension_is_refused_with_the_accepted_ones():
    with pytest.raises(UnitError) as err:
        to_si(3000.0, "m", "pressure")
    msg = str(err.value)
    assert "'m'" in msg and "pressure" in msg
    for accepted in ("Pa", "psi", "bar", "MPa"):
        assert repr(accepted) in msg


def test_unknown_unit_is_refused_and_is_a_value_error():
    with pytest.raises(ValueError):
        to_si(1.0, "furlong", "length")
    with pytest.raises(UnitError):
        to_si(1.0, "psi", "flow")


def test_conversion_is_linear():
    a, b = to_si(1.0, "psi", "pressure"), to_si(2500.0, "psi", "pressure")
    assert math.isclose(b, 2500.0 * a, rel_tol=1e-15)
