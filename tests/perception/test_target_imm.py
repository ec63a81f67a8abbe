"""The IMM filter of the target (perception/target_imm.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from aerial_vantage.perception import Perception, TrackerState
from aerial_vantage.perception.config import PerceptionConfig
from aerial_vantage.perception.target_filter import KalmanTargetFilter
from aerial_vantage.perception.target_imm import (
    ImmTargetFilter,
    gaussian_log_likelihood,
    mix,
    mode_transition,
)

IMM = PerceptionConfig(target_filter="imm")


def test_mode_transition_is_the_continuous_time_chain():
    """Pi over dt: the diagonal exp(-dt / tau_j), rows summing to 1; no time, no switch."""
    Pi = mode_transition(0.1, (5.0, 1.0))
    assert Pi[0, 0] == pytest.approx(math.exp(-0.02))
    assert Pi[1, 1] == pytest.approx(math.exp(-0.1))
    assert np.allclose(Pi.sum(axis=1), 1.0)
    assert np.array_equal(mode_transition(0.0, (5.0, 1.0)), np.eye(2))
    three = mode_transition(0.5, (1.0, 2.0, 4.0))
    assert np.allclose(three.sum(axis=1), 1.0)
    assert three[0, 1] == pytest.approx(three[0, 2])


def test_mix_matches_the_mixtures_moments():
    """Two 1-D Gaussians N(-1, 1) and N(+1, 1) at equal weight: mean 0, variance 1 + 1 (the
    spread of the means); a single component is returned as it is."""
    xs = np.array([[-1.0], [1.0]])
    Ps = np.array([[[1.0]], [[1.0]]])
    x, P = mix(xs, Ps, np.array([0.5, 0.5]))
    assert x == pytest.approx([0.0]) and P[0, 0] == pytest.approx(2.0)
    x, P = mix(xs, Ps, np.array([1.0, 0.0]))
    assert x == pytest.approx([-1.0]) and P[0, 0] == pytest.approx(1.0)


def test_log_likelihood_is_the_normal_density():
    S = np.diag([0.5, 2.0])
    y = np.array([0.3, -1.0])
    expected = -0.5 * (0.09 / 0.5 + 1.0 / 2.0) - math.log(2 * math.pi) - 0.5 * math.log(1.0)
    assert gaussian_log_likelihood(y, S) == pytest.approx(expected)


def _fly(raycast, estimator, turn_at: int, steps: int, rng):
    """A sphere target at 2 m/s turning through 90 deg at step ``turn_at`` (0.1 s steps),
    seen with 3 cm range noise; the velocity errors and, for the IMM, the manoeuvre's
    probability, per step."""
    c, v = np.array([8.0, -4.0, 5.0]), np.array([0.0, 2.0, 0.0])
    errors, mu = [], []
    for k in range(steps):
        if k == turn_at:
            v = np.array([2.0, 0.0, 0.0])
        c = c + v * 0.1
        scan = raycast((0.0, 0.0, 5.0), ground=False, target=(c, 0.5), noise_sigma=0.03, rng=rng)
        est = estimator.update(scan, 0.1 * k)
        errors.append(float(np.linalg.norm(est.velocity - v)))
        if isinstance(estimator, ImmTargetFilter):
            mu.append(float(estimator.mode_probabilities[1]))
    return np.asarray(errors), np.asarray(mu)


def test_the_manoeuvre_model_takes_over_at_a_turn_and_hands_back(raycast):
    """On the straight the quiet model holds (its probability above 0.8 after 3 s); the turn
    raises the manoeuvre's probability within 0.5 s; 2 s after the turn the quiet model
    holds again."""
    imm = ImmTargetFilter(IMM)
    _, mu = _fly(raycast, imm, 40, 70, np.random.default_rng(4))
    assert np.all(mu[30:40] < 0.2)
    assert mu[40:46].max() > 0.8
    assert mu[-5:].max() < 0.2


def test_the_imm_follows_a_turn_faster_than_the_quiet_filter(raycast):
    """The IMM's velocity error over the second after the turn is below the quiet
    constant-velocity filter's (no manoeuvre switch), and on the straight before it no
    worse than 0.1 m/s above it."""
    quiet = dataclass_replace(IMM, target_filter="kalman", target_maneuver_accel_sigma=0.0)
    e_imm, _ = _fly(raycast, ImmTargetFilter(IMM), 40, 60, np.random.default_rng(5))
    e_kf, _ = _fly(raycast, KalmanTargetFilter(quiet), 40, 60, np.random.default_rng(5))
    assert e_imm[41:51].mean() < 0.6 * e_kf[41:51].mean()
    assert np.median(e_imm[30:40]) < np.median(e_kf[30:40]) + 0.1


def dataclass_replace(config: PerceptionConfig, **changes) -> PerceptionConfig:
    import dataclasses

    return dataclasses.replace(config, **changes)


def test_imm_keeps_the_filters_gap_and_loss_rules(raycast):
    """Through missed scans the estimate is predicted (and tracked for target_hold_steps);
    then lost; the next detection starts a new track at rest."""
    cfg = dataclass_replace(IMM, target_hold_steps=3)
    imm = ImmTargetFilter(cfg)
    o = (0.0, 0.0, 5.0)
    v = np.array([1.0, 0.0, 0.0])
    for k in range(30):
        last = imm.update(
            raycast(o, ground=False, target=(np.array([8.0, 0, 5]) + v * 0.1 * k, 0.5)), 0.1 * k
        )
    assert np.linalg.norm(last.velocity - v) < 0.1
    empty = raycast(o, ground=False)
    for m in range(1, 5):
        est = imm.update(empty, 2.9 + 0.1 * m)
        assert est.tracked == (m <= 3) and not est.detected
        if est.tracked:
            assert np.allclose(est.position, last.position + last.velocity * 0.1 * m, atol=0.02)
    again = imm.update(raycast(o, ground=False, target=((20.0, 0, 5.0), 0.5)), 3.5)
    assert again.detected and np.all(again.velocity == 0)


def test_perception_builds_the_imm_and_checks_its_keys(raycast):
    scan = raycast((0.0, 0.0, 5.0), ground=False, target=((6.0, 1.0, 5.0), 0.5))
    state = TrackerState(np.array([0.0, 0.0, 5.0]), np.zeros(3))
    perception = Perception(IMM)
    assert isinstance(perception.target, ImmTargetFilter)
    scene = perception(scan, state)
    est = scene.target
    assert est.covariance is not None and est.covariance.shape == (6, 6)
    # the target's size perception assumes travels with the scene (fov_whole_target)
    assert scene.target_radius == IMM.target_radius > 0
    with pytest.raises(ValueError, match="target_maneuver_accel_sigma"):
        PerceptionConfig(target_filter="imm", target_maneuver_accel_sigma=0.0)
    with pytest.raises(ValueError, match="target_imm_quiet_time"):
        PerceptionConfig(target_imm_quiet_time=0.0)


def test_a_mode_of_no_probability_does_not_break_the_prediction():
    """mu = (1, 0) and no time to the scan (dt = 0, Pi = I, c_1 = 0): the prediction is the
    quiet model's, finite."""
    imm = ImmTargetFilter(IMM)
    imm._start(np.array([1.0, 2.0, 3.0]), 0.01 * np.eye(3))
    imm._mu = np.array([1.0, 0.0])
    x, P = imm._predicted(0.0)
    assert np.all(np.isfinite(x)) and np.all(np.isfinite(P))
    np.testing.assert_allclose(x[:3], [1.0, 2.0, 3.0])
