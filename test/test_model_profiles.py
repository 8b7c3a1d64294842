"""Motion profiles: limits reached, travel time derived, l(t) the integral of v(t)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import cumulative_trapezoid

from hoist_rig_sim.model import (
    ConstantLength,
    ParameterError,
    RigParameters,
    SCurveProfile,
    TrapezoidalProfile,
    paper_down,
    paper_up,
)


def _dense(profile, rest=1.0, points=200_001):
    t = np.linspace(-rest, profile.duration + rest, points)
    return (t, *profile.sample_many(t))


def test_paper_down_reaches_the_limits_and_takes_8_65_s():
    profile = paper_down(RigParameters())
    _, length, speed, accel, _ = _dense(profile)
    assert speed.max() == pytest.approx(0.55, rel=1e-12)
    assert accel.max() == pytest.approx(0.4, rel=1e-12)
    assert accel.min() == pytest.approx(-0.4, rel=1e-12)
    # 2 v/a + (D - v^2/a) / v; Table 1 says 8 s, which these limits cannot reach
    expected = 2 * 0.55 / 0.4 + (4.0 - 0.55**2 / 0.4) / 0.55
    assert profile.duration == pytest.approx(expected, rel=1e-12)
    assert profile.duration == pytest.approx(8.648, abs=1e-3)
    assert length[0] == 0.8
    assert length[-1] == 4.8
    assert np.all(speed >= 0.0)


def test_paper_up_mirrors_the_down_run():
    params = RigParameters()
    down, up = paper_down(params), paper_up(params)
    t = np.linspace(0.0, down.duration, 1001)
    l_down, v_down, a_down, _ = down.sample_many(t)
    l_up, v_up, a_up, _ = up.sample_many(t)
    np.testing.assert_allclose(l_up, 4.8 + 0.8 - l_down, atol=1e-12)
    np.testing.assert_allclose(v_up, -v_down, atol=1e-12)
    np.testing.assert_allclose(a_up, -a_down, atol=1e-12)


@pytest.mark.parametrize(
    'profile',
    [
        TrapezoidalProfile(0.8, 4.8, 0.55, 0.4),
        TrapezoidalProfile(4.8, 0.8, 0.55, 0.4),
        TrapezoidalProfile(1.0, 1.2, 0.55, 0.4),  # triangular: v_max not reached
        SCurveProfile(0.8, 4.8, 0.55, 0.4, 2.0),
        SCurveProfile(4.8, 1.0, 0.55, 0.4, 0.5),
        SCurveProfile(1.0, 1.02, 0.55, 0.4, 2.0),  # neither v_max nor a_max reached
    ],
)
def test_length_is_the_integral_of_speed_and_speed_of_acceleration(profile):
    t, length, speed, accel, _ = _dense(profile)
    np.testing.assert_allclose(
        length, length[0] + cumulative_trapezoid(speed, t, initial=0.0), atol=1e-8
    )
    np.testing.assert_allclose(
        speed, cumulative_trapezoid(accel, t, initial=0.0), atol=2 * 0.4 * (t[1] - t[0])
    )
    assert length[-1] == profile.end_length
    assert speed[-1] == 0.0


@pytest.mark.parametrize(
    'profile',
    [TrapezoidalProfile(0.8, 4.8, 0.55, 0.4), SCurveProfile(4.8, 1.0, 0.55, 0.4, 0.5)],
)
def test_scalar_sample_equals_the_vectorised_one(profile):
    times = np.concatenate([np.linspace(-1.0, profile.duration + 1.0, 997), profile.breakpoints])
    length, speed, accel, jerk = profile.sample_many(times)
    for k, t in enumerate(times):
        sample = profile.sample(float(t))
        assert sample.length == pytest.approx(length[k], rel=1e-15)
        assert sample.speed == pytest.approx(speed[k], rel=1e-14, abs=1e-15)
        assert sample.acceleration == pytest.approx(accel[k], rel=1e-14, abs=1e-15)
        assert sample.jerk == jerk[k]


def test_triangular_trapezoid_peaks_at_sqrt_distance_times_acceleration():
    profile = TrapezoidalProfile(1.0, 1.2, 0.55, 0.4)
    _, _, speed, _, _ = _dense(profile)
    assert speed.max() == pytest.approx(np.sqrt(0.2 * 0.4), rel=1e-6)
    assert profile.duration == pytest.approx(2 * np.sqrt(0.2 / 0.4), rel=1e-12)


def test_s_curve_respects_jerk_acceleration_and_speed_limits():
    profile = SCurveProfile(0.8, 4.8, 0.55, 0.4, 2.0)
    t, _, speed, accel, jerk = _dense(profile)
    assert speed.max() == pytest.approx(0.55, rel=1e-9)
    assert accel.max() == pytest.approx(0.4, rel=1e-9)
    assert np.abs(jerk).max() == pytest.approx(2.0, rel=1e-12)
    # continuous acceleration: no jump larger than jerk limit times the sample spacing
    assert np.abs(np.diff(accel)).max() <= 2.0 * (t[1] - t[0]) * (1 + 1e-9)
    np.testing.assert_allclose(
        accel, cumulative_trapezoid(jerk, t, initial=0.0), atol=4 * 2.0 * (t[1] - t[0])
    )
    # each of the four jerk phases lasts a/j: the S-curve is a/j longer than the trapezoid
    trapezoid = TrapezoidalProfile(0.8, 4.8, 0.55, 0.4)
    assert profile.duration == pytest.approx(trapezoid.duration + 0.4 / 2.0, rel=1e-12)


def test_short_s_curve_lowers_its_peak_to_cover_the_distance():
    profile = SCurveProfile(1.0, 1.02, 0.55, 0.4, 2.0)
    _, length, speed, accel, _ = _dense(profile)
    assert speed.max() < 0.55
    assert accel.max() < 0.4
    assert length.max() == pytest.approx(1.02, abs=1e-12)


def test_at_rest_outside_the_motion():
    profile = paper_down(RigParameters())
    for t in (-3.0, 0.0 - 1e-9, profile.duration, profile.duration + 5.0):
        sample = profile.sample(t)
        assert sample.speed == 0.0
        assert sample.acceleration == 0.0
    assert profile.sample(-1.0).length == 0.8
    assert profile.sample(profile.duration + 1.0).length == 4.8


def test_constant_length_is_at_rest():
    profile = ConstantLength(2.0)
    length, speed, accel, jerk = profile.sample_many(np.linspace(0, 3, 7))
    assert profile.duration == 0.0
    assert np.all(length == 2.0)
    assert not np.any(speed) and not np.any(accel) and not np.any(jerk)


@pytest.mark.parametrize(
    ('build', 'name'),
    [
        (lambda: TrapezoidalProfile(-0.8, 4.8, 0.55, 0.4), 'start_length'),
        (lambda: TrapezoidalProfile(0.8, 4.8, 0.0, 0.4), 'max_speed'),
        (lambda: TrapezoidalProfile(0.8, 4.8, 0.55, float('nan')), 'max_acceleration'),
        (lambda: SCurveProfile(0.8, 4.8, 0.55, 0.4, 0.0), 'max_jerk'),
        (lambda: ConstantLength(0.0), 'length'),
    ],
)
def test_bad_profile_arguments_are_named(build, name):
    with pytest.raises(ParameterError) as caught:
        build()
    assert caught.value.name == name


def test_non_finite_sample_time_is_refused():
    with pytest.raises(ParameterError):
        paper_down(RigParameters()).sample_many(np.array([0.0, np.nan]))
