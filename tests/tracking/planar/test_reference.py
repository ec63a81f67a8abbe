"""occlusion_risk, which works in the world frame, against eqs. 3.6-3.11 as printed
(aerial_vantage.tracking.planar.reference): the same risk, V_eff and action to rounding."""

from __future__ import annotations

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from aerial_vantage.numerics import cross2
from aerial_vantage.tracking.planar.occlusion import (
    EDGE_VANTAGE,
    occlusion_geometry,
    occlusion_risk,
    vantage_optimum,
)
from aerial_vantage.tracking.planar.reference import (
    effective_velocity,
    vantage_conditions,
    vantage_gradient,
    vantage_time,
)

coord = st.floats(-20.0, 20.0, allow_nan=False)
speed = st.floats(-3.0, 3.0, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(
    vertex=st.tuples(coord, coord),
    side=st.sampled_from([-1, 1]),
    target=st.tuples(coord, coord),
    velocity=st.tuples(speed, speed),
    max_speed=st.floats(0.5, 5.0),
    eta=st.floats(0.5, 1.5),
)
def test_occlusion_risk_is_eqs_3_6_to_3_11(vertex, side, target, velocity, max_speed, eta):
    x = np.array([0.3, -0.7])
    geom = occlusion_geometry(x, [vertex], [side], target, velocity)
    assume(geom.r[0] > 0.5)
    risk = occlusion_risk(geom, max_speed, dt=0.1, eta=eta, guard=False)
    assume(risk.mode[0] == EDGE_VANTAGE)
    v, _ = vantage_optimum(geom, max_speed, eta)
    v_r, v_n = v @ geom.r_hat[0], v @ geom.n_hat[0]
    args = (geom.r, geom.e, geom.r_prime, v_r, v_n, geom.v_e)
    v_eff = effective_velocity(v_r, v_n, geom.r, geom.r_prime, geom.v_e)
    assume(abs(v_eff[0]) > 1e-3)
    np.testing.assert_allclose(risk.v_eff, v_eff, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(risk.phi, vantage_time(*args, eta=eta), rtol=1e-10, atol=1e-12)
    gains, conservative = vantage_conditions(*args, eta=eta)
    assert gains[0]
    # at the optimum's chord the conservative condition is met with equality (to rounding)
    slack = geom.e * v_r + eta * (v_n * geom.r_prime - geom.r * geom.v_e)
    assert conservative[0] or abs(slack[0]) < 1e-9 * max(1.0, float(geom.r[0] * max_speed))
    w = geom.r_hat + (geom.r_prime / geom.r)[:, None] * geom.n_hat
    free = abs(float(cross2(v[0], w[0]))) < 1e-12 * float(np.linalg.norm(w[0])) * max_speed
    if free:  # the unconstrained optimum: the action is -∇φ of eq. 3.8 (eq. 3.11 in D_R)
        grad = vantage_gradient(risk.phi, risk.v_eff, geom.r, geom.r_prime, geom.r_hat, geom.n_hat)
        np.testing.assert_allclose(risk.action, grad, rtol=1e-10, atol=1e-12)
