"""The target estimate (thesis 3.1.2: quadratic fit; 3.8: hold before loss)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from aerial_vantage.perception.config import PerceptionConfig
from aerial_vantage.perception.target import (
    TargetTracker,
    quadratic_velocity,
    target_centroid,
    velocity_weights,
)


@settings(max_examples=50, deadline=None)
@given(
    st.lists(st.floats(-5.0, 5.0), min_size=9, max_size=9),
    st.floats(0.0, 100.0),
    st.floats(0.05, 0.5),
    st.floats(0.05, 0.5),
)
def test_quadratic_fit_is_exact_on_a_quadratic_trajectory(coef, t0, dt1, dt2):
    """x'(t) = a + b t + c t^2 per axis: the fit through three samples gives x''s derivative
    b + 2 c t at the latest time exactly (up to rounding)."""
    a, b, c = (np.array(coef[i::3]) for i in range(3))
    t = np.array([t0, t0 + dt1, t0 + dt1 + dt2])
    tau = t - t0
    x = a + b * tau[:, None] + c * tau[:, None] ** 2
    v, _ = quadratic_velocity(t, x, 0.1)
    assert np.allclose(v, b + 2 * c * tau[-1], atol=1e-7)


def test_velocity_weights_by_hand():
    # Even spacing dt: v = (x0 - 4 x1 + 3 x2) / (2 dt); two samples: the finite difference.
    assert np.allclose(velocity_weights(np.array([0.0, 0.1, 0.2])), [5.0, -20.0, 15.0])
    assert np.allclose(velocity_weights(np.array([1.0, 1.5])), [-2.0, 2.0])
    assert np.allclose(velocity_weights(np.array([3.0])), [0.0])
    with pytest.raises(ValueError):
        velocity_weights(np.array([0.0, 0.0, 0.1]))
    with pytest.raises(ValueError):
        velocity_weights(np.zeros(0))


def test_velocity_sigma_from_position_noise_and_spacing():
    sigma_p, dt = 0.1, 0.1
    _, s3 = quadratic_velocity(np.array([0.0, dt, 2 * dt]), np.zeros((3, 3)), sigma_p)
    assert s3 == pytest.approx(np.sqrt(6.5) * sigma_p / dt)
    _, s2 = quadratic_velocity(np.array([0.0, dt]), np.zeros((2, 3)), sigma_p)
    assert s2 == pytest.approx(np.sqrt(2.0) * sigma_p / dt)
    v1, s1 = quadratic_velocity(np.array([0.0]), np.ones((1, 3)), sigma_p)
    assert np.all(v1 == 0) and s1 == float("inf")


def test_centroid_of_a_sphere_target(raycast):
    c = np.array([6.0, 2.0, 5.0])
    scan = raycast((0.0, 0.0, 5.0), ground=False, target=(c, 0.5))
    x = target_centroid(scan)
    # The hits cover the near half of the sphere: the centroid is within the radius of the
    # centre, on the tracker's side.
    assert np.linalg.norm(x - c) < 0.5
    assert np.linalg.norm(x) < np.linalg.norm(c)
    assert target_centroid(raycast((0.0, 0.0, 5.0), ground=False)) is None


def test_tracker_velocity_then_hold_then_lost(raycast):
    """A target moving at (1, 0.5, 0) m/s: exact velocity from the third detection on
    (within the centroid's jitter); missed for three steps it stays tracked, the fourth
    miss loses it; a re-detection starts afresh."""
    tt = TargetTracker(PerceptionConfig(target_hold_steps=3))
    v_true = np.array([1.0, 0.5, 0.0])
    est = None
    for k in range(4):
        c = np.array([8.0, 0.0, 5.0]) + v_true * 0.1 * k
        est = tt.update(raycast((0.0, 0.0, 5.0), ground=False, target=(c, 0.5)), 0.1 * k)
        assert est.detected and est.tracked and est.steps_since_seen == 0
        if k == 0:
            assert np.all(est.velocity == 0) and est.velocity_sigma == float("inf")
    # The centroid of the pixelated near half-sphere jitters by centimetres between steps.
    assert np.allclose(est.velocity, v_true, atol=0.5)
    assert est.velocity_sigma == pytest.approx(np.sqrt(6.5) * 0.1 / 0.1)
    last = est.position.copy()
    empty = raycast((0.0, 0.0, 5.0), ground=False)
    for miss in range(1, 5):
        est = tt.update(empty, 0.1 * (3 + miss))
        assert not est.detected and est.steps_since_seen == miss
        assert np.array_equal(est.position, last) and np.array_equal(est.last_seen_position, last)
        if miss <= 3:
            assert est.tracked and np.allclose(est.velocity, v_true, atol=0.5)
        else:
            assert not est.tracked
            assert np.all(est.velocity == 0) and est.velocity_sigma == float("inf")
    est = tt.update(raycast((0.0, 0.0, 5.0), ground=False, target=((9.0, 1.0, 5.0), 0.5)), 0.9)
    assert est.detected and est.tracked and est.velocity_sigma == float("inf")


def test_never_seen_and_reset_and_time_order(raycast):
    tt = TargetTracker()
    empty = raycast((0.0, 0.0, 5.0), ground=False)
    est = tt.update(empty, 0.0)
    assert not est.detected and not est.tracked and np.all(np.isnan(est.position))
    seen = raycast((0.0, 0.0, 5.0), ground=False, target=((6.0, 0.0, 5.0), 0.5))
    assert tt.update(seen, 0.1).detected
    with pytest.raises(ValueError, match="decrease"):
        tt.update(seen, 0.05)
    tt.reset()
    est = tt.update(empty, 0.0)
    assert not est.tracked and np.all(np.isnan(est.last_seen_position))
