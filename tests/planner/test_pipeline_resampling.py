"""Step 4: ruckig resampling gives setpoints within speed, acceleration and jerk limits at every sample,
continuous, ending exactly at the last knot at rest, and close to the knots it follows."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from planner.smoothing import DofLimits, resample

LIMITS = DofLimits(np.array([0.135, 0.135, 0.2]), np.array([0.25, 0.25, 1.0]), np.array([2.5, 2.5, 50.0]))


def _knots(seed: int, count: int = 60, period: float = 0.1):
    """A smooth random motion within 80 % of the speed and acceleration limits, sampled as knots."""
    rng = np.random.default_rng(seed)
    t = np.arange(count + 1) * period
    phases = rng.uniform(0, 2 * np.pi, 3)
    frequency = rng.uniform(0.1, 0.23, 3)  # 0.8 v_max 2 pi f stays below 0.8 a_max
    envelope = np.sin(np.pi * t / t[-1]) ** 2
    velocity = 0.8 * LIMITS.max_velocity * envelope[:, None] * np.sin(2 * np.pi * frequency * t[:, None] + phases)
    acceleration = np.gradient(velocity, t, axis=0)
    position = np.concatenate([np.zeros((1, 3)), np.cumsum(0.5 * (velocity[1:] + velocity[:-1]) * period, axis=0)])
    return t, position, velocity, acceleration


def _check(setpoints, knots_t, positions):
    dt = 1.0 / setpoints.rate_hz
    assert np.all(np.abs(setpoints.velocity) <= LIMITS.max_velocity * (1 + 1e-9))
    assert np.all(np.abs(setpoints.acceleration) <= LIMITS.max_acceleration * (1 + 1e-9))
    # Acceleration is continuous with |da/dt| <= j, so every sampled difference obeys the bound too.
    assert np.all(np.abs(np.diff(setpoints.acceleration, axis=0)) / dt <= LIMITS.max_jerk * (1 + 1e-6))
    # Positions and speeds are continuous: their steps are bounded by the speed and acceleration limits.
    assert np.all(np.abs(np.diff(setpoints.position, axis=0)) <= LIMITS.max_velocity * dt * (1 + 1e-6))
    assert np.all(np.abs(np.diff(setpoints.velocity, axis=0)) <= LIMITS.max_acceleration * dt * (1 + 1e-6))
    assert np.allclose(setpoints.position[-1], positions[-1], atol=1e-9)
    assert np.allclose(setpoints.velocity[-1], 0.0, atol=1e-9) and np.allclose(setpoints.acceleration[-1], 0.0, atol=1e-9)


@pytest.mark.parametrize("seed", range(3))
def test_setpoints_respect_every_limit_at_every_sample_and_follow_the_knots(seed):
    t, p, v, a = _knots(seed)
    setpoints = resample(t, p, v, a, LIMITS, 1000.0)
    _check(setpoints, t, p)
    planned = np.stack([np.interp(setpoints.times_s, t, p[:, d]) for d in range(3)], axis=1)
    assert setpoints.lateness_s < 0.2
    assert np.abs(setpoints.position - planned).max() < 5e-3


@settings(max_examples=15, deadline=None)
@given(st.lists(st.floats(-0.3, 0.3), min_size=3, max_size=8), st.integers(0, 1000))
@example(jumps=[0.25, -0.25, 0.0, 0.0, 0.0], seed=528)  # a synchronised velocity segment overshot its speed
def test_even_inconsistent_knots_give_limited_setpoints(jumps, seed):
    """Knots whose speeds jump (beyond what the acceleration allows) still give setpoints inside the
    limits, ending at the last knot at rest: ruckig takes the time it needs."""
    rng = np.random.default_rng(seed)
    count = len(jumps)
    t = np.arange(count + 1) * 0.1
    velocity = np.clip(np.outer(np.concatenate([[0.0], jumps]), [1.0, -0.5, 0.3]), -0.2, 0.2)
    velocity[-1] = 0.0
    position = np.cumsum(velocity * 0.1, axis=0) + rng.normal(0, 1e-3, velocity.shape)
    acceleration = rng.normal(0, 0.5, velocity.shape)
    setpoints = resample(t, position, velocity, acceleration, LIMITS, 500.0)
    _check(setpoints, t, position)


def test_offsets_overshooting_the_usable_box_are_scaled_back_into_it():
    """An offset motion that pokes 0.2 mm out of the trap model's box is scaled about zero to fit,
    keeping its shape (so its acceleration and jerk only shrink) and the wheels untouched."""
    from types import SimpleNamespace

    from planner.pipeline import keep_offsets_in_box
    from planner.smoothing import Setpoints

    t = np.linspace(0.0, 2.0, 2001)
    offset = 0.0102 * np.sin(np.pi * t / 2.0) ** 2
    wheel = 0.1 * t
    position = np.column_stack([wheel, wheel, offset, 0 * t, -offset])
    setpoints = Setpoints(t, position, np.gradient(position, t, axis=0), np.gradient(np.gradient(position, t, axis=0), t, axis=0), 1000.0, 0.0)
    box = SimpleNamespace(offset_low_m=np.full(3, -0.01), offset_high_m=np.full(3, 0.01))
    fitted = keep_offsets_in_box(setpoints, box, 2)
    assert fitted.position[:, 2].max() == pytest.approx(0.01) and fitted.position[:, 4].min() == pytest.approx(-0.01)
    assert np.all(fitted.position[:, 2:] <= 0.01 + 1e-15) and np.all(fitted.position[:, 2:] >= -0.01 - 1e-15)
    assert np.array_equal(fitted.position[:, :2], position[:, :2])
    assert np.allclose(fitted.position[:, 2] / 0.01, offset / 0.0102)
    assert np.abs(fitted.acceleration[:, 2:]).max() <= np.abs(setpoints.acceleration[:, 2:]).max()
