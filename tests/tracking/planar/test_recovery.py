"""Section 3.6.3 (planar.recovery): local target recovery."""

from __future__ import annotations

import math

import numpy as np
import pytest

from aerial_vantage.tracking.planar.recovery import PlanarRecovery, recovery_velocity

# The fig. 3.7 frame used by the hand computations: tracker at the origin, O_v = (4, 0), the
# hidden region counter-clockwise of G (side +1), so n_hat = (0, -1) points to the visible side.
X = np.zeros(2)
OV = np.array([[4.0, 0.0]])
SIDE = np.array([1])


def rotation(a: float) -> np.ndarray:
    return np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])


def test_recovery_velocity_by_hand():
    # x = 0, O = (4, 0), P = (4, 3) (hidden, counter-clockwise): r = 4, r' = 3, n_hat = (0, -1).
    v = recovery_velocity([0, 0], [4, 0], [4, 3], 2.0)
    np.testing.assert_allclose(v, 2.0 * np.array([4.0, -3.0]) / 5.0)
    np.testing.assert_allclose(recovery_velocity([4, 0], [4, 0], [4, 2], 2.0), [0.0, 2.0])


def test_planar_recovery_phases(planar_scene_from_segments):
    segs = np.array([[[20.0, 0.0], [20.0, 15.0]]])
    scene = planar_scene_from_segments(segs, (15.0, 10.0), target=(21.0, 17.0), max_range=40)
    rec = PlanarRecovery(swing_steps=2, arrive_tolerance=0.5)
    rec.observe(scene.planar, [21.0, 17.0])
    np.testing.assert_allclose(rec.vertex, scene.planar.gaps.start[0])
    for _ in range(2):
        v, phase = rec.velocity([15.0, 10.0], 1.0)
        assert phase == "swing"
        np.testing.assert_allclose(v, recovery_velocity([15, 10], rec.vertex, [21, 17], 1.0))
    v, phase = rec.velocity([15.0, 10.0], 1.0)
    assert phase == "last_seen"
    np.testing.assert_allclose(v, np.array([6.0, 7.0]) / math.hypot(6, 7))
    assert rec.velocity([21.2, 17.1], 1.0)[1] == "done"
    # A later scan in which the edge flickered out keeps the remembered vertex.
    vertex = rec.vertex.copy()
    bare = planar_scene_from_segments(np.zeros((0, 2, 2)), (15.0, 10.0), max_range=40)
    rec.observe(bare.planar, [21.5, 17.5])
    np.testing.assert_array_equal(rec.vertex, vertex)
    np.testing.assert_array_equal(rec.last_seen, [21.5, 17.5])


def test_bearing_yaw_rate_by_hand():
    from aerial_vantage.tracking.planar.recovery import bearing_yaw_rate

    # Bearing 0.1 rad off: half of it per 0.1 s step = 0.5 rad/s; large errors saturate.
    point = [math.cos(0.1), math.sin(0.1)]
    assert bearing_yaw_rate([0, 0], 0.0, point, 1.5, 0.1) == pytest.approx(0.5)
    assert bearing_yaw_rate([0, 0], 0.0, [-1.0, -0.1], 1.5, 0.1) == pytest.approx(-1.5)
    assert bearing_yaw_rate([0, 0], 0.0, [0.0, 0.0], 1.5, 0.1) == 0.0
