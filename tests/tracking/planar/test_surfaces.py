"""Section 3.4.2 (planar.surfaces): the range and FoV edges against hand-computed values."""

from __future__ import annotations

import math

import numpy as np

from aerial_vantage.tracking.planar.surfaces import centring_yaw_rate, fov_risk, range_risk

# The fig. 3.7 frame used by the hand computations: tracker at the origin, O_v = (4, 0), the
# hidden region counter-clockwise of G (side +1), so n_hat = (0, -1) points to the visible side.
X = np.zeros(2)
OV = np.array([[4.0, 0.0]])
SIDE = np.array([1])


def rotation(a: float) -> np.ndarray:
    return np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])


def test_range_edges_eqs_3_18_3_19_by_hand():
    # Target 6 m ahead receding at 1 m/s, tracker following at 0.5 m/s, D_max = 8:
    # e = 2, v_eff = 0.5, t_esc = 4, grad = e / v_eff^2 = 8 along +x; D_min = 2: e = 4, the
    # target does not close on it.
    rr = range_risk([0, 0], [6, 0], [1, 0], [0.5, 0], max_range=8.0, min_range=2.0)
    np.testing.assert_allclose(rr.e, [2.0, 4.0])
    np.testing.assert_allclose(rr.v_eff, [0.5, -0.5])
    np.testing.assert_allclose(rr.t_esc, [4.0, np.inf])
    np.testing.assert_allclose(rr.gradient, [[8.0, 0.0], [0.0, 0.0]])
    np.testing.assert_allclose(rr.push, [[1.0, 0.0], [-1.0, 0.0]])


def test_min_range_edge_backs_away():
    rr = range_risk([0, 0], [3, 0], [-1, 0], [0, 0], max_range=8.0, min_range=2.0)
    np.testing.assert_allclose(rr.t_esc, [np.inf, 1.0])
    assert rr.gradient[1, 0] < 0


def test_fov_edges_eqs_3_16_3_17_by_hand():
    # 180 deg FoV facing +x, target at bearing 45 deg moving with omega_T = (d x v)/|d|^2 = 1.
    # With the body turning at 0.25 rad/s: left edge delta = pi/4, omega_eff = 0.75.
    f = fov_risk([0, 0], 0.0, math.pi, [1, 1], [-1, 1], [0, 0], yaw_rate=0.25)
    np.testing.assert_allclose(f.delta_theta, [3 * math.pi / 4, math.pi / 4])
    np.testing.assert_allclose(f.omega_eff, [-0.75, 0.75])
    np.testing.assert_allclose(f.t_esc, [np.inf, (math.pi / 4) / 0.75])
    np.testing.assert_allclose(f.yaw_gradient, [0.0, (math.pi / 4) / 0.75**2])


def test_omnidirectional_sensor_has_no_fov_edges():
    f = fov_risk([0, 0], 0.0, 2 * math.pi, [1, 1], [-1, 1], [0, 0])
    assert np.all(np.isinf(f.t_esc))
    np.testing.assert_array_equal(f.yaw_gradient, [0.0, 0.0])


def test_centring_yaw_turns_with_the_target_and_centres_it():
    # 180 deg FoV facing +x; target at bearing 30 deg, 2 m away, moving at omega_T = 0.2 rad/s.
    d = 2.0 * np.array([math.cos(math.pi / 6), math.sin(math.pi / 6)])
    perp = np.array([-d[1], d[0]]) / 2.0
    f = fov_risk([0, 0], 0.0, math.pi, d, 0.2 * 2.0 * perp, [0, 0])
    np.testing.assert_allclose(centring_yaw_rate(f, 1.0, 1.5), 0.2 + math.pi / 6)
    np.testing.assert_allclose(centring_yaw_rate(f, 0.3, 1.5), 1.5)  # clipped
    # Centred and still: no turn; the mirror image turns the other way.
    still = fov_risk([0, 0], 0.0, math.pi, [2.0, 0.0], [0.0, 0.0], [0, 0])
    assert centring_yaw_rate(still, 0.3, 1.5) == 0.0
    mirror = fov_risk([0, 0], 0.0, math.pi, d * [1, -1], -0.2 * 2.0 * perp * [-1, 1], [0, 0])
    np.testing.assert_allclose(centring_yaw_rate(mirror, 1.0, 1.5), -(0.2 + math.pi / 6))
    omni = fov_risk([0, 0], 0.0, 2 * math.pi, d, [0.0, 1.0], [0, 0])
    assert centring_yaw_rate(omni, 0.3, 1.5) == 0.0
