"""One motion type (issue 23): a record, a processed motion and a reference are each a :class:`Motion`, with one name
a peak, and the capacity check and the drive limits read any motion, with no reference faked around a drive."""

from __future__ import annotations

import numpy as np
import pytest

import shaketable
from shaketable.capacity import utilisation
from shaketable.drive.iteration import DRIVE_LIMITS, drive_utilisation
from shaketable.errors import ParameterError
from shaketable.motion import Motion, prepare_reference, process, synthetic_record
from shaketable.params import default_parameters


@pytest.fixture(scope="module")
def motions():
    record = synthetic_record(4, duration_s=6.0, dt_s=0.01)
    processed = process(record)
    reference = prepare_reference(processed, g_level=10.0, length_scale=1.0,
                                  amplitude_scale=3e-3 / processed.peak_displacement_m, sample_time_s=1e-3)
    return record, processed, reference


def test_record_processed_motion_and_reference_are_one_motion(motions):
    assert shaketable.Motion is Motion
    for motion in motions:
        assert isinstance(motion, Motion)
        channels = motion.channels()
        assert list(channels) == ["displacement_m", "velocity_m_s", "acceleration_m_s2"]
        for name, peak in (("displacement_m", motion.peak_displacement_m), ("velocity_m_s", motion.peak_velocity_m_s),
                           ("acceleration_m_s2", motion.peak_acceleration_m_s2)):
            assert channels[name] is getattr(motion, name) and channels[name].size == motion.npts
            assert peak == np.max(np.abs(channels[name])) > 0.0
        assert motion.time_s[-1] - motion.time_s[0] == pytest.approx(motion.duration_s, rel=1e-12)
    record, processed, reference = motions
    assert record.time_s[0] == record.t0_s and reference.time_s[0] == 0.0
    # the record's velocity and displacement: the exact integrals of its acceleration from rest (they drift)
    acc, dt = record.acceleration_m_s2, record.dt_s
    assert record.velocity_m_s[0] == record.displacement_m[0] == 0.0
    assert record.velocity_m_s[-1] == pytest.approx(np.trapezoid(acc, dx=dt), rel=1e-9, abs=1e-9 * record.peak_velocity_m_s)
    assert not record.displacement_m.flags.writeable and not record.velocity_m_s.flags.writeable
    # the reference: the processed motion at model scale (3 mm peak, 10 g, length scale 1)
    assert reference.peak_displacement_m == pytest.approx(3e-3, rel=2e-3)
    assert reference.processed is processed


def test_a_motion_refuses_channels_of_different_lengths():
    with pytest.raises(ParameterError, match="one length"):
        Motion(1e-3, np.zeros(10), np.zeros(10), np.zeros(9))


def test_the_capacity_check_reads_any_motion_alike(motions):
    """A plain motion holding the reference's arrays is checked as the reference; a drive displacement is played as
    a motion (velocity and acceleration by differences), not as a reference with its arrays swapped."""
    *_, reference = motions
    params = default_parameters().at_g(reference.g_level)
    plain = Motion(reference.dt_s, reference.displacement_m, reference.velocity_m_s, reference.acceleration_m_s2)
    assert utilisation(params, plain, bandwidths_hz={"x": 100.0}) == utilisation(params, reference,
                                                                               bandwidths_hz={"x": 100.0})
    drive = Motion.from_displacement(reference.displacement_m, reference.dt_s)
    np.testing.assert_array_equal(drive.velocity_m_s, np.gradient(reference.displacement_m, reference.dt_s))
    util = drive_utilisation(params, drive)
    assert set(util) == set(DRIVE_LIMITS)
    assert util == {name: utilisation(params, drive)[name] for name in DRIVE_LIMITS}
    half = drive_utilisation(params, drive.scaled(0.5))
    assert half["stroke"] == pytest.approx(0.5 * util["stroke"], rel=1e-12)
