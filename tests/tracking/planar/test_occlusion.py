"""Section 3.4.1 (planar.occlusion): the occlusion edges' geometry, risk and actions against
hand-computed values and geometric properties."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from aerial_vantage.tracking.planar.heading import (
    action_velocity,
)
from aerial_vantage.tracking.planar.occlusion import (
    EDGE_ESCAPE,
    EDGE_GUARD,
    EDGE_SAFE,
    EDGE_VANTAGE,
    escape_action,
    occlusion_escape_time,
    occlusion_geometry,
    occlusion_risk,
    vantage_optimum,
)
from aerial_vantage.tracking.planar.reference import (
    vantage_conditions,
    vantage_gradient,
    vantage_time,
)

# The fig. 3.7 frame used by the hand computations: tracker at the origin, O_v = (4, 0), the
# hidden region counter-clockwise of G (side +1), so n_hat = (0, -1) points to the visible side.
X = np.zeros(2)
OV = np.array([[4.0, 0.0]])
SIDE = np.array([1])


def rotation(a: float) -> np.ndarray:
    return np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])


def test_geometry_in_dn_by_hand():
    # Target at (7, -2) moving +y: 3 m past O_v along G, 2 m from it, closing at 1 m/s.
    g = occlusion_geometry(X, OV, SIDE, [7.0, -2.0], [0.0, 1.0])
    assert g.in_dn[0]
    np.testing.assert_allclose(g.r, [4.0])
    np.testing.assert_allclose(g.r_hat, [[1.0, 0.0]])
    np.testing.assert_allclose(g.n_hat, [[0.0, -1.0]])
    np.testing.assert_allclose(g.e, [2.0])
    np.testing.assert_allclose(g.r_prime, [3.0])
    np.testing.assert_allclose(g.v_e, [1.0])


def test_geometry_in_dr_by_hand():
    # Target at (2, -1), behind O_v: the nearest point of G is O_v, e = sqrt(5), r' = 0.
    g = occlusion_geometry(X, OV, SIDE, [2.0, -1.0], [1.0, 0.0])
    assert not g.in_dn[0]
    np.testing.assert_allclose(g.e, [math.sqrt(5.0)])
    np.testing.assert_allclose(g.r_prime, [0.0])
    np.testing.assert_allclose(g.v_e, [2.0 / math.sqrt(5.0)])  # v' . (O_v - x') / |O_v - x'|


def test_eq_3_6_vantage_time_and_constraints_by_hand():
    # r = 4, e = 2, r' = 3, v_e' = 1; the tracker moves with v_r = 1, v_n = 2.
    # V_eff = 2 * 3 / 4 + 1 - 1 = 1.5, phi = (4 - 2) / 1.5.
    np.testing.assert_allclose(vantage_time(4.0, 2.0, 3.0, 1.0, 2.0, 1.0), 4.0 / 3.0)
    # t_esc = e / (v_e' - v_n r'/r) = 2 / (1 - 1.5) < 0 -> the target cannot close: inf.
    assert np.isinf(occlusion_escape_time(2.0, 4.0, 3.0, 2.0, 1.0))
    np.testing.assert_allclose(occlusion_escape_time(2.0, 4.0, 3.0, 0.0, 1.0), 2.0)
    # eq. 3.7: v_n r' + v_r r - v_e' r = 6 > 0; e v_r + v_n r' - r v_e' = 4 > 0.
    gains, conservative = vantage_conditions(np.array([4.0]), [2.0], [3.0], [1.0], [2.0], [1.0])
    assert gains[0] and conservative[0]
    gains, conservative = vantage_conditions(np.array([4.0]), [2.0], [3.0], [0.1], [0.1], [1.0])
    assert not gains[0] and not conservative[0]


def test_eq_3_9_is_eq_3_6_without_lever():
    np.testing.assert_allclose(
        vantage_time(4.0, 1.0, 0.0, 2.0, 5.0, 0.5), (4.0 - 1.0) / (2.0 - 0.5)
    )


def test_eq_3_8_gradient_by_hand():
    # -grad phi = phi / v_eff (r'/r n_hat + r_hat) = (4/3) / 1.5 * ((0.75)(0, -1) + (1, 0)).
    g = vantage_gradient([4.0 / 3.0], [1.5], [4.0], [3.0], [[1.0, 0.0]], [[0.0, -1.0]])
    np.testing.assert_allclose(g, [[8.0 / 9.0, -2.0 / 3.0]])


def test_occlusion_risk_in_dn_by_hand():
    # V = 2: the optimum of eq. 3.7 has r'/r = 0.75, |(1, 0.75)| = 1.25, v_r = 1.6, v_n = 1.2,
    # V_eff = 2 * 1.25 - 1 = 1.5, phi = (4 - 2) / 1.5; both constraints hold -> vantage mode.
    g = occlusion_geometry(X, OV, SIDE, [7.0, -2.0], [0.0, 1.0])
    risk = occlusion_risk(g, max_speed=2.0, dt=0.1)
    assert risk.mode[0] == EDGE_VANTAGE
    np.testing.assert_allclose(risk.v_eff, [1.5])
    np.testing.assert_allclose(risk.phi, [4.0 / 3.0])
    np.testing.assert_allclose(risk.action, [[8.0 / 9.0, -2.0 / 3.0]])
    np.testing.assert_allclose(risk.t_esc, [2.0])


def test_occlusion_risk_in_dr_by_hand():
    # e = sqrt 5, v_e' = 2/sqrt 5, V = 2: phi = (4 - sqrt 5) / (2 - 2/sqrt 5), action along r_hat.
    g = occlusion_geometry(X, OV, SIDE, [2.0, -1.0], [1.0, 0.0])
    risk = occlusion_risk(g, max_speed=2.0, dt=0.1)
    s5 = math.sqrt(5.0)
    phi = (4.0 - s5) / (2.0 - 2.0 / s5)
    assert risk.mode[0] == EDGE_VANTAGE
    np.testing.assert_allclose(risk.phi, [phi])
    np.testing.assert_allclose(risk.action, [[phi / (2.0 - 2.0 / s5), 0.0]])


def test_conservative_switch_to_escape_time():
    # Target 0.2 m from G, racing at it at 2 m/s = V: e v_r + v_n r' - r v_e' = 0.32 + 3.6 - 8 < 0,
    # so the escape cannot be prevented: t_esc = 0.2 / 2 is maximised by swinging along n_hat
    # with the lever r'/r = 0.75, sized by the escape rate: (dt / V)(tau / t_esc) * 0.75.
    g = occlusion_geometry(X, OV, SIDE, [7.0, -0.2], [0.0, 2.0])
    risk = occlusion_risk(g, max_speed=2.0, dt=0.1, horizon=3.0)
    assert risk.mode[0] == EDGE_ESCAPE
    np.testing.assert_allclose(risk.t_esc, [0.1])
    np.testing.assert_allclose(risk.action, [[0.0, -(0.1 / 2.0) * (3.0 / 0.1) * 0.75]])


def test_target_outside_danger_zone_moving_away_is_safe():
    g = occlusion_geometry(X, OV, SIDE, [1.0, -5.0], [0.0, -1.0])
    risk = occlusion_risk(g, max_speed=2.0, dt=0.1)
    assert risk.mode[0] == EDGE_SAFE
    assert risk.phi[0] < 0
    assert np.isinf(risk.t_esc[0])
    np.testing.assert_array_equal(risk.action, [[0.0, 0.0]])


def test_target_outside_danger_zone_closing_is_guarded():
    # Target at (1, -5) in D_R, outside D: e = sqrt 34 > r = 4. Moving +y it closes on O_v at
    # v_e' = 5 / sqrt 34, t_esc = 34 / 5 = 6.8 s. Theorem 1's action (eq. 3.13 with r' = 0) is
    # r_hat, sized by the escape rate (dt / V)(tau / t_esc) = (0.1 / 2)(3 / 6.8).
    g = occlusion_geometry(X, OV, SIDE, [1.0, -5.0], [0.0, 1.0])
    risk = occlusion_risk(g, max_speed=2.0, dt=0.1, horizon=3.0)
    assert risk.mode[0] == EDGE_GUARD
    assert risk.phi[0] < 0
    np.testing.assert_allclose(risk.t_esc, [6.8])
    np.testing.assert_allclose(risk.action, [[(0.1 / 2.0) * (3.0 / 6.8), 0.0]])
    # Without the guard a target outside D asks for nothing.
    unguarded = occlusion_risk(g, max_speed=2.0, dt=0.1, horizon=3.0, guard=False)
    assert unguarded.mode[0] == EDGE_SAFE
    np.testing.assert_array_equal(unguarded.action, [[0.0, 0.0]])


@pytest.mark.parametrize("in_dn", [True, False])
def test_action_continuous_across_the_danger_zone_boundary(in_dn):
    # Just inside and just outside dD (e = r = 4 -/+ 1e-7): EDGE_VANTAGE on one side, EDGE_GUARD
    # on the other, the same action. In D_N (r' = 3, closing at 1 m/s) both are the escape
    # rate (0.1 / 2)(3 / 4) along eq. 3.13's direction (4, -3) / 5.
    def target(e):
        if in_dn:
            return [7.0, -e]
        a = math.radians(250.0)  # behind O_v: D_R
        return [4.0 + e * math.cos(a), e * math.sin(a)]

    out = []
    for e in (4.0 - 1e-7, 4.0 + 1e-7):
        q = np.asarray(target(e))
        v = [0.0, 1.0] if in_dn else list((OV[0] - q) / np.linalg.norm(OV[0] - q))
        out.append(occlusion_risk(occlusion_geometry(X, OV, SIDE, q, v), 2.0, 0.1))
    assert out[0].mode[0] == EDGE_VANTAGE and out[1].mode[0] == EDGE_GUARD
    np.testing.assert_allclose(out[0].action, out[1].action, atol=1e-8)
    if in_dn:
        np.testing.assert_allclose(out[1].action, [[0.0375 * 0.8, -0.0375 * 0.6]])


@settings(max_examples=60, deadline=None)
@given(
    r=st.floats(1.0, 20.0),
    e_frac=st.floats(0.05, 0.9),
    speed=st.floats(0.0, 1.0),
    heading=st.floats(-math.pi, math.pi),
    frame=st.floats(-math.pi, math.pi),
    shift=st.tuples(st.floats(-50, 50), st.floats(-50, 50)),
    side=st.sampled_from([-1, 1]),
)
def test_action_continuous_across_dn_dr(r, e_frac, speed, heading, frame, shift, side):
    """Remark after eq. 3.11: the action is continuous across the D_N / D_R boundary."""
    R = rotation(frame)
    x = np.array(shift)
    ov = x + R @ np.array([r, 0.0])
    r_hat = R @ np.array([1.0, 0.0])
    n_hat = -side * (R @ np.array([0.0, 1.0]))
    e = e_frac * r
    v = speed * np.array([math.cos(heading), math.sin(heading)])
    eps = 1e-6
    out = []
    for along in (eps, -eps):
        target = ov + along * r_hat + e * n_hat
        g = occlusion_geometry(x, ov[None], [side], target, v)
        out.append(occlusion_risk(g, max_speed=2.0, dt=0.1))
    assert out[0].mode[0] == out[1].mode[0] or abs(out[0].phi[0] - out[1].phi[0]) < 1e-4
    if out[0].mode[0] == out[1].mode[0]:
        np.testing.assert_allclose(out[0].action, out[1].action, atol=1e-4)
        np.testing.assert_allclose(out[0].phi, out[1].phi, atol=1e-4)


@settings(max_examples=40, deadline=None)
@given(
    frame=st.floats(-math.pi, math.pi),
    shift=st.tuples(st.floats(-100, 100), st.floats(-100, 100)),
    target=st.tuples(st.floats(-8, 8), st.floats(-8, 8)),
    v=st.tuples(st.floats(-1.5, 1.5), st.floats(-1.5, 1.5)),
)
def test_occlusion_risk_is_frame_invariant(frame, shift, target, v):
    """Analytic truth in random frames: φ is invariant and the action rotates with the frame."""
    R = rotation(frame)
    s = np.array(shift)
    geom = occlusion_geometry(X, OV, SIDE, target, v)
    assume(abs(geom.r[0] - geom.e[0]) > 1e-6)  # not on the boundary of D, where rounding decides
    # Nor on the boundary of eq. 3.7's conservative half-plane v.c > beta (t_r.v = t_esc) at
    # the unconstrained optimum or at the disc's edge: there rounding decides between the
    # vantage and the escape mode (e.g. r = 4, e = 2, r' = 0, v_e' = 1: v.c = beta = 4).
    r, e, rp = geom.r[0], geom.e[0], geom.r_prime[0]
    w = geom.r_hat[0] + (rp / r) * geom.n_hat[0]
    c = e * geom.r_hat[0] + rp * geom.n_hat[0]
    beta = r * geom.v_e[0]
    assume(abs(2.0 * (w @ c) / np.linalg.norm(w) - beta) > 1e-6)
    assume(abs(2.0 * np.linalg.norm(c) - beta) > 1e-6)
    base = occlusion_risk(geom, 2.0, 0.1)
    moved = occlusion_risk(
        occlusion_geometry(
            s, (R @ OV[0] + s)[None], SIDE, R @ np.array(target) + s, R @ np.array(v)
        ),
        2.0,
        0.1,
    )
    np.testing.assert_array_equal(base.mode, moved.mode)
    finite = np.isfinite(base.phi)
    np.testing.assert_allclose(base.phi[finite], moved.phi[finite], rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(base.action @ R.T, moved.action, rtol=1e-6, atol=1e-6)


def test_escape_action_by_hand():
    # (dt / V)(tau / t_esc): 0.1 / 2 * 3 / 1.5 = 0.1; no action for t_esc = inf.
    out = escape_action(np.array([1.5, np.inf]), np.array([[1.0, 0.0], [0.0, 1.0]]), 2.0, 0.1, 3.0)
    np.testing.assert_allclose(out, [[0.1, 0.0], [0.0, 0.0]])
    # ... which action_velocity turns into V tau / t_esc = 4 m/s, clipped to V = 2.
    np.testing.assert_allclose(action_velocity(out[0], 2.0, 0.1), [2.0, 0.0])


def test_eq_3_7_conservative_constraint_binds_on_the_chord():
    # r = 4, r' = 1, e = 0.5, v_e' = 0.4, V = 2: the direction of eq. 3.8 violates
    # e v_r + v_n r' - r v_e' > 0 (1.455 < 1.6), but the half-plane v.c >= 1.6 with
    # c = (e, r') in (r_hat, n_hat) still cuts the speed disc (2 |c| = 2.24): the optimum of
    # eq. 3.7 is the end of that chord with the larger V_eff, and the edge stays in vantage mode.
    g = occlusion_geometry(X, OV, SIDE, [5.0, -0.5], [0.0, 0.4])
    np.testing.assert_allclose([g.r[0], g.e[0], g.r_prime[0], g.v_e[0]], [4.0, 0.5, 1.0, 0.4])
    w = np.array([1.0, -0.25])  # r_hat + (r'/r) n_hat
    c = np.array([0.5, -1.0])  # e r_hat + r' n_hat
    free = 2.0 * w / np.linalg.norm(w)
    assert free @ c < 1.6
    v, feasible = vantage_optimum(g, max_speed=2.0)
    assert feasible[0]
    np.testing.assert_allclose(np.linalg.norm(v[0]), 2.0)
    np.testing.assert_allclose(v[0] @ c, 1.6)
    # The other end of the chord has the smaller V_eff.
    foot = 1.6 * c / (c @ c)
    other = 2.0 * foot - v[0]
    assert v[0] @ w > other @ w
    risk = occlusion_risk(g, max_speed=2.0, dt=0.1)
    assert risk.mode[0] == EDGE_VANTAGE
    v_eff = v[0] @ w - 0.4
    np.testing.assert_allclose(risk.v_eff, [v_eff])
    np.testing.assert_allclose(risk.phi, [3.5 / v_eff])
    np.testing.assert_allclose(risk.action[0], (3.5 / v_eff) / v_eff * np.linalg.norm(w) * v[0] / 2)


@settings(max_examples=60, deadline=None)
@given(
    target=st.tuples(st.floats(-8, 12), st.floats(-8, 8)),
    v=st.tuples(st.floats(-2, 2), st.floats(-2, 2)),
    frame=st.floats(-math.pi, math.pi),
    eta=st.sampled_from([0.75, 1.0]),
)
def test_vantage_optimum_beats_every_feasible_velocity(target, v, frame, eta):
    """The velocity of eq. 3.7 is feasible and no sampled feasible velocity has a larger V_eff."""
    R = rotation(frame)
    g = occlusion_geometry(X, (R @ OV[0])[None], SIDE, R @ np.array(target), R @ np.array(v))
    opt, feasible = vantage_optimum(g, max_speed=2.0, eta=eta)
    w = g.r_hat[0] + g.r_prime[0] / g.r[0] * g.n_hat[0]
    c = g.e[0] * g.r_hat[0] + eta * g.r_prime[0] * g.n_hat[0]
    beta = eta * g.r[0] * g.v_e[0]
    a = np.linspace(-math.pi, math.pi, 721)
    samples = np.concatenate([s * np.column_stack([np.cos(a), np.sin(a)]) for s in (0.5, 1.0, 2.0)])
    ok = samples @ c > beta
    if not feasible[0]:
        assert not ok.any()
        np.testing.assert_array_equal(opt[0], [0.0, 0.0])
        return
    assert np.linalg.norm(opt[0]) <= 2.0 + 1e-9
    assert opt[0] @ c >= beta - 1e-9
    if ok.any():
        assert opt[0] @ w >= (samples[ok] @ w).max() - 1e-9


def test_escape_in_dr_heads_for_the_vertex():
    # Target in D_R racing at O_v at V: t_r.v cannot be brought below t_esc (eq. 3.10 is
    # infeasible), and t_esc = e / v_e' does not depend on the action. The swing has no lever
    # (r' = 0), so the whole speed goes to the secondary objective t_r.v: along r_hat, at
    # unit gain the full speed V.
    q = np.array([2.0, -1.0])
    v = 2.0 * (OV[0] - q) / np.linalg.norm(OV[0] - q)
    g = occlusion_geometry(X, OV, SIDE, q, v)
    assert not g.in_dn[0]
    risk = occlusion_risk(g, max_speed=2.0, dt=0.1)
    assert risk.mode[0] == EDGE_ESCAPE
    np.testing.assert_allclose(risk.t_esc, [math.sqrt(5.0) / 2.0])
    np.testing.assert_allclose(risk.action, [[0.1 / 2.0, 0.0]])
    np.testing.assert_allclose(action_velocity(risk.action[0], 2.0, 0.1), [2.0, 0.0])


def test_escape_swing_leaves_the_rest_of_the_speed_to_t_rv():
    # D_N with a short lever (r = 4, r' = 0.5, e = 2) and the target closing at 1.2 m/s: eq. 3.7
    # is infeasible (r v_e' = 4.8 > V sqrt(e^2 + r'^2) = 4.12). t_esc = 2 / 1.2 s; the swing asks
    # for V (tau / t_esc) (r'/r) = 0.45 m/s at unit gain, and the rest of V goes along eq. 3.8's
    # direction (r r_hat + r' n_hat) / |.|.
    g = occlusion_geometry(X, OV, SIDE, [4.5, -2.0], [0.0, 1.2])
    np.testing.assert_allclose([g.e[0], g.r_prime[0], g.v_e[0]], [2.0, 0.5, 1.2])
    risk = occlusion_risk(g, max_speed=2.0, dt=0.1, horizon=3.0)
    assert risk.mode[0] == EDGE_ESCAPE
    np.testing.assert_allclose(risk.t_esc, [2.0 / 1.2])
    swing = (0.1 / 2.0) * (3.0 * 1.2 / 2.0) * 0.125 * np.array([0.0, -1.0])
    np.testing.assert_allclose(np.linalg.norm(swing) * 2.0**2 / 0.1, 0.45)
    towards = np.array([4.0, -0.5]) / math.hypot(4.0, 0.5)
    np.testing.assert_allclose(risk.action[0], swing + (1.0 - 0.45 / 2.0) * (0.1 / 2.0) * towards)
    assert np.linalg.norm(action_velocity(risk.action[0], 2.0, 0.1)) <= 2.0
