"""Thesis chapter 5 formulas of vantage3d against hand-computed values and limiting cases.

The reference plane H: tracker at the origin, B_e from (10, -5, 0) to (10, 5, 0), hidden side
below (z < 0). Then r̂ = x, n̂ = z, p̂ = y, r = 10, and the lateral edges run from the origin
through (10, ±5, 0): d = sqrt(125), β = atan(1/2).
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import planes_from_edges
from hypothesis import given, settings
from hypothesis import strategies as st

from aerial_vantage.tracking.constraints import CANDIDATE_DIRECTIONS
from aerial_vantage.tracking.vantage3d import (
    REGION_L,
    REGION_N,
    REGION_R,
    REGION_V,
    conservative_directions,
    escape_time,
    fov_action,
    newton_directions,
    omega_n,
    omega_p,
    plane_actions,
    plane_geometry,
    rates,
    t_dl,
    t_dn,
    t_dr,
    t_esc_range,
    time_from_rate,
    to_plane_frame,
    vantage_time,
    vantage_time_and_gradient,
)

ORIGIN = np.zeros(3)
SQRT125 = np.sqrt(125.0)


def plane_h(half: float = 5.0):
    return planes_from_edges(
        ORIGIN, [(10.0, -half, 0.0)], [(10.0, half, 0.0)], hidden=(10.0, 0.0, -1.0)
    )


def geom_h(q, half: float = 5.0):
    return plane_geometry(plane_h(half), np.asarray(q, dtype=float))


def test_planes_from_edges_frame():
    planes = plane_h()
    np.testing.assert_allclose(planes.r_hat[0], [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(planes.n_hat[0], [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(planes.p_hat[0], [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(planes.far_end[0]), 60.0)


def test_parameters_over_interior():
    g = geom_h((14.0, 0.0, 2.0))
    assert g.region[0] == REGION_N
    assert g.r[0] == pytest.approx(10.0)
    assert g.e[0] == pytest.approx(2.0)
    assert g.r_prime[0] == pytest.approx(4.0)
    assert g.sde[0] == pytest.approx(2.0)
    assert g.dist[0] == pytest.approx(8.0)  # D_safe - e = r - e
    assert g.d[0] == pytest.approx(SQRT125)
    assert abs(g.beta[0]) == pytest.approx(np.arctan(0.5))
    # 70 / sqrt(125) inside the nearer lateral edge
    assert g.lam[0] == pytest.approx(-70.0 / SQRT125)


def test_parameters_beside_lateral_edge():
    g = geom_h((14.0, 8.0, 1.0))
    assert g.region[0] == REGION_L
    assert g.side[0] == 1
    np.testing.assert_allclose(g.vertex[0], [10, 5, 0])
    assert g.lam[0] == pytest.approx(10.0 / SQRT125)  # λ = ((π - p_b) r - r' p_b) / d
    assert g.d_prime[0] == pytest.approx(55.0 / SQRT125)  # d' = (r' r + (π - p_b) p_b) / d
    assert g.beta[0] == pytest.approx(np.arctan2(5, 10))
    assert g.sde[0] == pytest.approx(np.sqrt(100.0 / 125.0 + 1.0))
    np.testing.assert_allclose(g.i_hat[0], np.array([-5.0, 10.0, 0.0]) / SQRT125)


def test_parameters_in_front_and_at_vertex():
    g = geom_h((5.0, 0.0, 1.0))
    assert g.region[0] == REGION_R
    assert g.sde[0] == pytest.approx(np.sqrt(26.0))
    g = geom_h((8.0, 7.0, 0.5))
    assert g.region[0] == REGION_V
    np.testing.assert_allclose(g.vertex[0], [10, 5, 0])
    assert g.sde[0] == pytest.approx(np.sqrt(8.25))


def test_omegas_hand_values():
    assert omega_n(3.0, 10.0) == pytest.approx(-0.3)
    beta, d = np.arctan2(5, 10), SQRT125
    # (2 cos β - 1 sin β) / d = (4 - 1) / sqrt(5) / sqrt(125) = 3 / 25
    assert omega_p(2.0, 1.0, beta, d) == pytest.approx(0.12)


def test_t_dn_hand_value_and_2d_form():
    # eq. 5.6: (r - e) / (v_r + v_n r'/r - v'_n) = 8 / (3 + 0.4) for v = (3, 1, 2), still target
    assert t_dn(10.0, 2.0, 4.0, 3.0, 1.0, 0.0) == pytest.approx(8.0 / 3.4)
    g = geom_h((14.0, 0.0, 2.0))
    v = np.array([[3.0, 2.0, 1.0]])  # world = (v_r, v_p, v_n) here
    assert vantage_time(g, np.zeros(3), v)[0] == pytest.approx(8.0 / 3.4)
    # a target moving towards G at 1 m/s slows the gain: 8 / 2.4
    assert vantage_time(g, np.array([0.0, 0.0, -1.0]), v)[0] == pytest.approx(8.0 / 2.4)


def test_t_dl_hand_value_is_the_lower_positive_root():
    # beside the lateral edge: x = (λ, e) = (10/sqrt(125), 1), k = d'/d = 0.44, v = 5 n̂
    g = geom_h((14.0, 8.0, 1.0))
    t = vantage_time(g, np.zeros(3), np.array([[0.0, 0.0, 5.0]]))[0]
    # A = 2.2^2, B = e v_z = 2.2, C = λ² + e² - r² = 1.8 - 100
    expected = (-2.2 + np.sqrt(2.2**2 + 2.2**2 * 98.2)) / 2.2**2
    assert t == pytest.approx(expected)
    assert t == pytest.approx(4.07269, abs=1e-5)
    lam, e = 10.0 / SQRT125, 1.0
    # the root puts the target on the shrunken danger-zone cylinder |x + w t| = r - v_r t
    assert np.hypot(lam, e + 2.2 * t) == pytest.approx(10.0)
    assert t_dl(-lam, e, 0.0, 2.2, 10.0, 0.0) == pytest.approx(expected)


def test_t_dl_chooses_lower_root_and_respects_positive_radius():
    # a shrinking zone (v_r > 0) and a still target: exit when the radius reaches |x|
    t = t_dl(0.0, 1.0, 0.0, 0.0, 10.0, 3.0)
    assert t == pytest.approx(3.0)  # 10 - 3 t = 1
    # outside the zone: negative (the margin), never positive
    assert t_dl(0.0, 12.0, 0.0, 0.0, 10.0, 1.0) == pytest.approx(-2.0)


def test_t_dr_and_range_hand_values():
    # eq. 5.9: (r - e) / (v_r - v'_r)
    assert t_dr(10.0, np.sqrt(26.0), 2.0, 0.0) == pytest.approx((10 - np.sqrt(26.0)) / 2.0)
    g = geom_h((5.0, 0.0, 1.0))
    assert vantage_time(g, np.zeros(3), np.array([[2.0, 0.0, 0.0]]))[0] == pytest.approx(
        (10 - np.sqrt(26.0)) / 2.0
    )
    # eq. 5.10: (D_max - e) / (v'_r - v_r)
    assert t_esc_range(60.0, 20.0, 1.0, 3.0) == pytest.approx(20.0)
    assert t_esc_range(60.0, 20.0, 3.0, 1.0, cap=50.0) == pytest.approx(50.0)


def test_fov_action_hand_values():
    """Eq. 3.16 for the elevation band [-60, 30] deg, least effort keeping t_esc >= τ."""
    lo, hi = np.radians(-60.0), np.radians(30.0)
    band = {"elevation_min": lo, "elevation_max": hi, "horizon": 2.0}
    # target 10 m out and 10 m up (45 deg, 15 deg above the band): v·ê = -δθ L / τ > 0
    above = fov_action(ORIGIN, (10.0, 0.0, 10.0), (0, 0, 0), max_speed=50.0, **band)
    speed = np.radians(15.0) * np.sqrt(200.0) / 2.0
    np.testing.assert_allclose(above.action, speed * np.array([-1.0, 0.0, 1.0]) / np.sqrt(2.0))
    assert above.margin == pytest.approx(np.radians(-15.0))
    assert above.t_esc == 0.0
    # well inside the band and still: nothing to do
    inside = fov_action(ORIGIN, (10.0, 0.0, 0.0), (0, 0, 0), max_speed=5.0, **band)
    np.testing.assert_allclose(inside.action, 0.0)
    assert inside.t_esc == pytest.approx(100.0)
    # rising along ê at 4 m/s, 30 deg from the upper limit, 10 m away: v·ê = 4 - (π/6) 10 / 2
    e_hat = np.array([0.0, 0.0, 1.0])
    rising = fov_action(ORIGIN, (10.0, 0.0, 0.0), 4.0 * e_hat, max_speed=5.0, **band)
    np.testing.assert_allclose(rising.action, (4.0 - np.pi / 6 * 10.0 / 2.0) * e_hat)
    assert rising.t_esc == pytest.approx(2.0)  # exactly τ: the least effort meets the bound
    # speed-capped: the target gains (12 - 5) / 10 rad/s on the limit π/6 away
    fast = fov_action(ORIGIN, (10.0, 0.0, 0.0), 12.0 * e_hat, max_speed=5.0, **band)
    assert fast.t_esc == pytest.approx(np.pi / 6 / 0.7)


def test_fov_action_keeps_the_whole_target_in_the_band():
    """A target of radius a = 0.5 m at L = 2.8 m subtends asin(a / L) = 10.3 deg: with its
    centre at -55 deg, inside the band [-60, 30] but its body astride the lower limit, the
    point target needs no action and the whole target has escaped (t = 0) and is moved
    down the band by v·ê < 0 (moving along -ê raises the target's elevation); the limits
    are moved in by exactly the angular radius."""
    lo, hi = np.radians(-60.0), np.radians(30.0)
    band = {"elevation_min": lo, "elevation_max": hi, "horizon": 2.0, "max_speed": 5.0}
    el = np.radians(-55.0)
    q = 2.8 * np.array([np.cos(el), 0.0, np.sin(el)])
    point = fov_action(ORIGIN, q, (0, 0, 0), **band)
    whole = fov_action(ORIGIN, q, (0, 0, 0), target_radius=0.5, **band)
    inset = np.arcsin(0.5 / 2.8)
    np.testing.assert_allclose(point.action, 0.0)
    assert point.t_esc > 2.0
    assert whole.margin == pytest.approx(el - (lo + inset))
    assert whole.t_esc == 0.0
    assert whole.action @ whole.e_hat == pytest.approx(-(lo + inset - el) * 2.8 / 2.0)
    assert whole.bounds[1] < 0 < point.bounds[1]
    # nearer than a radius: both limits meet at the band's middle
    mid = fov_action(ORIGIN, (0.3, 0.0, 0.0), (0, 0, 0), target_radius=0.5, **band)
    assert mid.margin == pytest.approx(-abs(0.0 - 0.5 * (lo + hi)))


def test_time_from_rate_signs_and_bounds():
    np.testing.assert_allclose(
        time_from_rate([4.0, 4.0, -4.0, -4.0], [2.0, -1.0, 2.0, 0.0], cap=30.0),
        [2.0, 30.0, -2.0, -30.0],
    )


def test_radial_action_when_r_prime_is_zero():
    """r' = 0 (target above B_e) gives the purely radial action of eq. 3.11."""
    for q in [(10.0, 0.0, 2.0), (10.0 + 1e-9, 0.0, 2.0)]:
        g = geom_h(q)
        acts = plane_actions(g, np.zeros(3), max_speed=5.0, horizon=1.0)
        comp = to_plane_frame(acts.action, g)[0]
        assert comp[0] > 0
        assert abs(comp[1]) < 1e-6 * comp[0] and abs(comp[2]) < 1e-12


@pytest.mark.parametrize("q", [(14.0, 3.0, 2.0), (25.0, -40.0, 6.0), (11.0, 100.0, 0.5)])
def test_plane_without_lateral_limits_reduces_to_2d(q):
    """A B_e of 20 km: the action is eq. 5.6 = eq. 3.8, along (r r̂ + r' n̂) / sqrt(r² + r'²)."""
    g = geom_h(q, half=1e4)
    assert g.region[0] == REGION_N
    r, rp = g.r[0], g.r_prime[0]
    acts = plane_actions(g, np.zeros(3), max_speed=5.0, horizon=1.0)
    direction = to_plane_frame(acts.direction, g)[0]
    np.testing.assert_allclose(direction, np.array([r, rp, 0.0]) / np.hypot(r, rp), atol=1e-12)
    v = np.array([[1.0, 0.5, 2.0]])
    comp = to_plane_frame(v, g)[0]
    assert vantage_time(g, np.zeros(3), v)[0] == pytest.approx(
        (r - g.e[0]) / (comp[0] + comp[1] * rp / r)
    )


def test_conservative_condition_is_eq_3_7_over_the_interior():
    """Over O_p, g·v > h is e v_r + v_n r' - r v'_e > 0, i.e. t_r.v < t_esc (section 3.4.1)."""
    rng = np.random.default_rng(1)
    q = np.array([14.0, 0.0, 2.0])
    vt = np.array([0.3, 0.2, -1.5])  # towards G at v'_e = 1.5
    g = geom_h(q)
    e, rp, r, ve = 2.0, 4.0, 10.0, 1.5
    for _ in range(200):
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        v = 5.0 * u
        fixed, changed, infeasible = conservative_directions(g, vt, u[None], 5.0)
        eq37 = e * v[0] + v[2] * rp - r * ve > 0
        assert changed[0] == (not eq37)
        assert not infeasible[0]
        vf = 5.0 * fixed[0]
        assert e * vf[0] + vf[2] * rp - r * ve > -1e-6
        a, c, b = rates(g, vt)
        v_eff, recede = a[0] @ v + c[0], -c[0] - b[0] @ v
        if v_eff > 0 and recede > 0:
            t_rv = vantage_time(g, vt, v[None])[0]
            t_esc = escape_time(g, vt, v[None])[0]
            assert (t_rv < t_esc) == eq37


def test_gradient_matches_finite_differences():
    rng = np.random.default_rng(2)
    vt = np.array([0.4, -0.3, -0.6])
    for q in [
        (14.0, 0.0, 2.0),
        (14.0, 8.0, 1.0),
        (5.0, 0.0, 1.0),
        (8.0, 7.0, 0.5),
        (13.0, 6.2, 0.4),
    ]:
        g = geom_h(q)
        for _ in range(10):
            v = rng.normal(size=(1, 3)) * 3.0
            grad = vantage_time_and_gradient(g, vt, v)[1][0]
            h = 1e-6
            fd = np.array(
                [
                    (vantage_time(g, vt, v + h * ei)[0] - vantage_time(g, vt, v - h * ei)[0])
                    / (2 * h)
                    for ei in np.eye(3)
                ]
            )
            np.testing.assert_allclose(grad, fd, rtol=1e-4, atol=1e-6)


def test_newton_reaches_the_best_direction_from_a_poor_start():
    g = geom_h((13.0, 7.2, 0.6))
    assert g.region[0] == REGION_L
    vt = np.array([0.0, 0.5, -0.5])
    speed = 5.0
    dense = np.concatenate([CANDIDATE_DIRECTIONS, -CANDIDATE_DIRECTIONS])
    best = vantage_time(g, vt, speed * dense[None])[0].min()
    start = np.array([[0.0, -1.0, 0.0]])
    t0 = vantage_time(g, vt, speed * start)[0]
    u = newton_directions(g, vt, start, speed, steps=8)
    t = vantage_time(g, vt, speed * u)[0]
    assert t < t0
    assert t <= best + 1e-3
    np.testing.assert_allclose(np.linalg.norm(u), 1.0)


def test_newton_never_worse_than_warm_start():
    rng = np.random.default_rng(3)
    g = geom_h((14.0, 8.0, 1.0))
    for _ in range(20):
        u0 = rng.normal(size=(1, 3))
        u0 /= np.linalg.norm(u0)
        vt = rng.normal(size=3)
        t0 = vantage_time(g, vt, 4.0 * u0)[0]
        u = newton_directions(g, vt, u0, 4.0, steps=3)
        assert vantage_time(g, vt, 4.0 * u)[0] <= t0 + 1e-12


def test_moving_along_n_hat_swings_g_away_from_a_visible_target():
    """+n̂ lowers t_r.v for a target on the visible side beyond B_e (fig. 5.4b)."""
    g = geom_h((14.0, 0.0, 2.0))
    t_up = vantage_time(g, np.zeros(3), np.array([[3.0, 0.0, 1.0]]))[0]
    t_down = vantage_time(g, np.zeros(3), np.array([[3.0, 0.0, -1.0]]))[0]
    assert t_up < t_down
    assert (
        escape_time(g, np.array([0, 0, -1.0]), np.array([[0.0, 0.0, 1.0]]))[0]
        > escape_time(g, np.array([0, 0, -1.0]), np.array([[0.0, 0.0, 0.0]]))[0]
    )


finite = st.floats(-50, 50, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(
    q=st.tuples(finite, finite, finite),
    vt=st.tuples(finite, finite, finite),
    half=st.floats(0.0, 30.0),
    speed=st.floats(0.0, 20.0),
)
def test_times_and_actions_are_finite_and_bounded(q, vt, half, speed):
    planes = planes_from_edges(
        ORIGIN, [(10.0, -half - 1e-3, 0.0)], [(10.0, half, 0.0)], hidden=(10.0, 0.0, -1.0)
    )
    g = plane_geometry(planes, np.array(q))
    assert g.region[0] in (REGION_N, REGION_L, REGION_R, REGION_V)
    acts = plane_actions(g, np.array(vt), max_speed=speed, horizon=1.5, newton_steps=3, cap=50.0)
    for arr in (acts.t_rv, acts.t_esc, acts.risk, acts.action, acts.direction):
        assert np.all(np.isfinite(arr))
    assert np.all(np.abs(acts.risk) <= 50.0)
    assert np.linalg.norm(acts.action[0]) <= speed + 1e-9


def test_valid_planes_skips_only_the_marked_planes():
    from dataclasses import fields, replace

    from aerial_vantage.perception.scene import OcclusionPlanes
    from aerial_vantage.tracking.vantage3d import valid_planes

    starts = np.array([[10.0, -2.0, 0.0], [10.0, 3.0, 0.0]])
    planes = planes_from_edges(np.zeros(3), starts, starts + [0.0, 0.0, 4.0], [20.0, 0.0, 0.0])
    bad = replace(planes, n_hat=planes.n_hat * [[1.0], [np.nan]])
    assert not bad.validated
    assert valid_planes(bad).tolist() == [True, False]
    bad = OcclusionPlanes.trusted(**{f.name: getattr(bad, f.name) for f in fields(bad) if f.init})
    assert bad.validated
    assert not bad.n_hat.flags.writeable  # frozen, so that they stay as marked
    assert valid_planes(bad).tolist() == [True, True]  # taken on trust, as perception's
    # planes derived from marked ones are new objects, checked again
    assert valid_planes(bad.subset([1])).tolist() == [False]
    assert valid_planes(replace(bad, support=bad.support)).tolist() == [True, False]
    # the origin is always checked
    assert valid_planes(replace(bad, origin=np.full(3, np.nan))).tolist() == [False, False]
