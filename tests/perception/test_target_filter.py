"""The constant-velocity Kalman filter of the target (perception/target_filter.py)."""

from __future__ import annotations

import numpy as np
import pytest

from aerial_vantage.perception import Perception, TrackerState
from aerial_vantage.perception.config import PerceptionConfig
from aerial_vantage.perception.target import TargetTracker, target_centroid
from aerial_vantage.perception.target_filter import (
    KalmanTargetFilter,
    corrected_centroid,
    measurement_noise,
    motion_model,
    predict,
    process_noise,
    target_hits,
    update,
)

KALMAN = PerceptionConfig(target_filter="kalman")


def test_process_noise_is_the_white_acceleration_model():
    """Q = sigma_a^2 G G^T with G = (dt^2/2, dt): by hand for one axis."""
    dt, s = 0.1, 2.0
    Q = process_noise(dt, s)
    assert Q[0, 0] == pytest.approx(s * s * dt**4 / 4)
    assert Q[0, 3] == pytest.approx(s * s * dt**3 / 2)
    assert Q[3, 3] == pytest.approx(s * s * dt**2)
    assert Q[0, 1] == 0.0 and Q[0, 4] == 0.0
    F = motion_model(dt)
    assert np.array_equal(F @ np.array([1.0, 2, 3, 4, 5, 6]), [1.4, 2.5, 3.6, 4, 5, 6])


def test_update_is_symmetric_and_shrinks_the_covariance():
    rng = np.random.default_rng(0)
    A = rng.normal(size=(6, 6))
    P = A @ A.T + np.eye(6)
    R = np.diag([0.1, 0.2, 0.3])
    x, P2 = update(np.zeros(6), P, np.ones(3), R)
    assert np.array_equal(P2, P2.T)
    assert np.all(np.linalg.eigvalsh(P - P2) > -1e-12)  # P - P+ is positive semi-definite
    assert np.all(np.linalg.eigvalsh(P2) > 0)


def test_bias_correction_pushes_the_centroid_away_from_the_sensor(raycast):
    """The hits lie on the near side of a sphere: the raw centroid is biased towards the
    sensor; the corrected one is moved along the line of sight, away from the sensor, and
    lands nearer the centre."""
    o = np.array([0.0, 0.0, 5.0])
    for c in (np.array([4.0, 1.0, 5.5]), np.array([8.0, -3.0, 3.0]), np.array([-12.0, 5, 8])):
        scan = raycast(o, ground=False, target=(c, 0.5))
        raw = target_centroid(scan)
        assert raw is not None
        points, origins, _ = target_hits(scan)
        z, u = corrected_centroid(points, origins, KALMAN.target_depth_fraction * 0.5)
        los = (raw - o) / np.linalg.norm(raw - o)
        assert np.allclose(u, los)
        shift = z - raw
        assert shift @ los == pytest.approx(0.5 * 2.0 / 3.0)  # away from the sensor
        assert np.linalg.norm(np.cross(shift, los)) < 1e-12  # along the line of sight
        assert np.linalg.norm(z - c) < 0.5 * np.linalg.norm(raw - c)
        assert np.linalg.norm(z - c) < 0.12


def test_measurement_noise_shrinks_with_more_rays():
    u = np.array([1.0, 0.0, 0.0])
    cfg = PerceptionConfig(range_noise_sigma=0.05)
    R1 = measurement_noise(u, 1, 10.0, np.deg2rad(1.0), cfg)
    R9 = measurement_noise(u, 9, 10.0, np.deg2rad(1.0), cfg)
    assert np.all(np.linalg.eigvalsh(R1 - R9) > 0)
    # Across the line of sight the silhouette spread dominates the depth spread.
    assert R1[1, 1] > R1[0, 0]
    assert np.min(np.linalg.eigvalsh(R9)) >= cfg.target_position_sigma**2


def test_converges_on_a_constant_velocity_target_with_noisy_measurements():
    """Measurements of x'(t) = x0 + v t with 0.2 m noise every 0.1 s: after 10 s the
    velocity is within 0.15 m/s and the error is within 3 sigma of the filter's covariance."""
    rng = np.random.default_rng(3)
    x0, v = np.array([5.0, -2.0, 6.0]), np.array([1.5, -0.8, 0.3])
    dt, s = 0.1, 0.2
    R = s * s * np.eye(3)
    x = np.concatenate([x0 + rng.normal(0, s, 3), np.zeros(3)])
    P = np.diag([s * s] * 3 + [9.0] * 3)
    for k in range(1, 101):
        x, P = predict(x, P, dt, 0.2)
        x, P = update(x, P, x0 + v * k * dt + rng.normal(0, s, 3), R)
    err = x[3:] - v
    assert np.linalg.norm(err) < 0.15
    assert np.all(np.abs(err) < 3 * np.sqrt(np.diag(P)[3:]))


def test_kalman_on_scans_beats_the_centroid(raycast):
    """A sphere target at 1 m/s seen with 3 cm range noise: the filter's velocity error after
    four seconds is below the quadratic fit's."""
    rng = np.random.default_rng(1)
    o = (0.0, 0.0, 5.0)
    v = np.array([1.0, 0.5, 0.0])
    cfg = PerceptionConfig(target_filter="kalman", range_noise_sigma=0.03)
    kf, tt = KalmanTargetFilter(cfg), TargetTracker(cfg)
    ek, ec = [], []
    for k in range(40):
        c = np.array([8.0, -2.0, 5.0]) + v * 0.1 * k
        scan = raycast(o, ground=False, target=(c, 0.5), noise_sigma=0.03, rng=rng)
        a, b = kf.update(scan, 0.1 * k), tt.update(scan, 0.1 * k)
        if k >= 20:
            ek.append(np.linalg.norm(a.velocity - v))
            ec.append(np.linalg.norm(b.velocity - v))
            assert a.covariance is not None and b.covariance is None
            assert np.linalg.norm(a.position - c) < 0.2
    assert np.median(ek) < 0.5 * np.median(ec)
    assert np.median(ek) < 0.2


def test_predicts_through_a_gap_then_loses_the_target(raycast):
    """Missed scans: the position is predicted at the filter's velocity (up to the horizon),
    the covariance grows, the target stays tracked for target_hold_steps, then is lost and
    the next detection starts a new track."""
    cfg = PerceptionConfig(target_filter="kalman", target_hold_steps=4, target_predict_horizon=0.3)
    kf = KalmanTargetFilter(cfg)
    o = (0.0, 0.0, 5.0)
    v = np.array([1.0, 0.0, 0.0])
    for k in range(30):
        c = np.array([8.0, 0.0, 5.0]) + v * 0.1 * k
        last = kf.update(raycast(o, ground=False, target=(c, 0.5)), 0.1 * k)
    assert np.linalg.norm(last.velocity - v) < 0.05
    empty = raycast(o, ground=False)
    t0 = 2.9
    traces = [np.trace(last.position_covariance)]
    for m in range(1, 6):
        est = kf.update(empty, t0 + 0.1 * m)
        assert not est.detected and est.steps_since_seen == m
        assert est.tracked == (m <= 4)
        dt = min(0.1 * m, 0.3)
        assert np.allclose(est.position, last.position + last.velocity * dt, atol=1e-9)
        assert np.array_equal(est.last_seen_position, last.position)
        if est.tracked:
            traces.append(np.trace(est.position_covariance))
        else:  # lost: the velocity is unknown
            assert np.all(est.velocity == 0) and est.covariance is None
    assert all(b > a for a, b in zip(traces[:3], traces[1:4], strict=True))  # grows
    assert traces[3] == pytest.approx(traces[4], rel=1e-12)  # the horizon: no further
    again = kf.update(raycast(o, ground=False, target=((20.0, 0, 5.0), 0.5)), 3.5)
    assert again.detected and np.all(again.velocity == 0)  # a new track


def test_perception_picks_the_estimator_by_config(raycast):
    scan = raycast((0.0, 0.0, 5.0), ground=False, target=((6.0, 1.0, 5.0), 0.5))
    state = TrackerState(np.array([0.0, 0.0, 5.0]), np.zeros(3))
    assert Perception()(scan, state).target.covariance is None
    est = Perception(KALMAN)(scan, state).target
    assert est.covariance is not None and est.covariance.shape == (6, 6)
    with pytest.raises(ValueError, match="target_filter"):
        PerceptionConfig(target_filter="particle")
    with pytest.raises(ValueError, match="target_accel_sigma"):
        PerceptionConfig(target_accel_sigma=float("inf"))


def test_measurement_is_taken_at_the_hits_cast_time(raycast):
    """The sweep saw the target 0.05 s before the scan's time: the estimate handed on is
    predicted to the scan's time, 0.05 s * v ahead of a filter told the hits are current."""
    import dataclasses

    # One process noise, large enough to converge within the 4 s from rest.
    cv = dataclasses.replace(KALMAN, target_accel_sigma=2.0, target_maneuver_accel_sigma=0.0)
    early, current = KalmanTargetFilter(cv), KalmanTargetFilter(cv)
    v = np.array([2.0, 0.0, 0.0])
    for k in range(40):
        t = 0.1 * k
        c_seen = np.array([8.0, 0.0, 5.0]) + v * (t - 0.05)
        scan = raycast((0.0, 0.0, 5.0), ground=False, target=(c_seen, 0.5), time=t)
        a = early.update(dataclasses.replace(scan, times=np.full(scan.azimuths.size, t - 0.05)), t)
        b = current.update(scan, t)
    assert np.linalg.norm(a.velocity - v) < 0.05
    assert np.allclose(a.position - b.position, v * 0.05, atol=0.01)


def test_depth_sigma_widens_the_measurement_noise_along_the_line_of_sight_only():
    u = np.array([0.6, 0.8, 0.0])
    base = PerceptionConfig(target_depth_sigma=0.0)
    R0 = measurement_noise(u, 20, 8.0, np.deg2rad(1.0), base)
    R1 = measurement_noise(u, 20, 8.0, np.deg2rad(1.0), PerceptionConfig(target_depth_sigma=0.2))
    assert np.allclose(R1 - R0, 0.04 * np.outer(u, u))


def test_a_manoeuvre_is_followed_faster_with_the_adjustable_process_noise(raycast):
    """A sphere target at 2 m/s turns through 90 deg: with the manoeuvre's process noise
    switched on by the innovation, the velocity error 1 s after the turn is smaller than with
    the quiet process noise alone; on the straight before it both are small."""
    quiet = PerceptionConfig(target_accel_sigma=0.5, target_maneuver_accel_sigma=0.0)
    both = PerceptionConfig(target_accel_sigma=0.5, target_maneuver_accel_sigma=4.0)
    errors: dict[str, float] = {}
    for name, cfg in (("quiet", quiet), ("both", both)):
        kf = KalmanTargetFilter(cfg)
        c, v = np.array([8.0, -4.0, 5.0]), np.array([0.0, 2.0, 0.0])
        for k in range(50):
            if k == 40:
                v = np.array([-2.0, 0.0, 0.0])
            c = c + 0.1 * v
            est = kf.update(raycast((0.0, 0.0, 5.0), ground=False, target=(c, 0.5)), 0.1 * k)
            if k == 39:
                errors[name + "_straight"] = float(np.linalg.norm(est.velocity - v))
        errors[name] = float(np.linalg.norm(est.velocity - v))
    assert errors["both"] < 0.5 * errors["quiet"]
    assert errors["both_straight"] < 0.2 and errors["quiet_straight"] < 0.2
