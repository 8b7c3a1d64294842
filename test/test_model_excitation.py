"""Excitation at the rope's top: e(t) and consistent derivatives."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hoist_rig_sim.model import NoExcitation, ParameterError, SineExcitation


def test_defaults_are_the_papers_5e_4_sin_pi_t():
    excitation = SineExcitation()
    for t in (0.1, 0.7, 1.3):
        assert excitation.sample(t).displacement == pytest.approx(5e-4 * math.sin(math.pi * t))


def test_derivatives_match_finite_differences():
    excitation = SineExcitation(amplitude=1e-3, frequency=3.7)
    t = np.linspace(0.0, 2.0, 40_001)
    e, e_dot, e_ddot = excitation.sample_many(t)
    np.testing.assert_allclose(np.gradient(e, t), e_dot, atol=1e-3 * 1e-3 * (2 * np.pi * 3.7) ** 3)
    np.testing.assert_allclose(
        np.gradient(e_dot, t), e_ddot, atol=1e-3 * 1e-2 * (2 * np.pi * 3.7) ** 3
    )
    assert np.abs(e_ddot).max() == pytest.approx(1e-3 * (2 * np.pi * 3.7) ** 2, rel=1e-6)


def test_scalar_and_vector_samples_agree():
    excitation = SineExcitation(amplitude=2e-4, frequency=11.0)
    t = np.array([0.013, 0.4, 1.9])
    e, e_dot, e_ddot = excitation.sample_many(t)
    for k, tk in enumerate(t):
        sample = excitation.sample(float(tk))
        assert (sample.displacement, sample.velocity, sample.acceleration) == pytest.approx(
            (e[k], e_dot[k], e_ddot[k]), rel=1e-14, abs=1e-18
        )


def test_no_excitation_is_zero():
    sample = NoExcitation().sample(1.0)
    assert (sample.displacement, sample.velocity, sample.acceleration) == (0.0, 0.0, 0.0)
    assert all(not np.any(part) for part in NoExcitation().sample_many(np.arange(5.0)))


def test_bad_excitation_is_named():
    with pytest.raises(ParameterError, match=r'excitation\.frequency'):
        SineExcitation(frequency=-1.0)
    with pytest.raises(ParameterError, match=r'excitation\.amplitude'):
        SineExcitation(amplitude=float('nan'))
