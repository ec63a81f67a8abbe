"""Constraints (sections 3.6-3.6.2): speed bound, clearance eq. 3.24 in 3-D, altitude band,
and the constrained choice by linearised risk (eq. 3.23)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from aerial_vantage.tracking.constraints import (
    EmergencyParams,
    altitude_feasible,
    braking_distance,
    candidate_velocities,
    choose_action,
    obstacle_feasible,
    speed_limit,
    target_feasible,
)

PARAMS = EmergencyParams(clearance=1.0, ground_clearance=2.0, ceiling=50.0)


def choose(v, x, pts, params=PARAMS, **kw):
    return choose_action(
        v, x, pts, max_speed=5.0, max_accel=8.0, radius=0.6, params=params, dt=0.1, **kw
    )


def test_speed_limit_and_braking():
    np.testing.assert_allclose(speed_limit([3.0, 4.0, 0.0], 2.5), [1.5, 2.0, 0.0])
    np.testing.assert_allclose(
        speed_limit([[0.3, 0.4, 0.0], [np.nan, 1, 1]], 2.5), [[0.3, 0.4, 0.0], [0, 0, 0]]
    )
    assert braking_distance(4.0, 8.0) == pytest.approx(1.0)  # v² / 2a
    assert braking_distance(-4.0, 8.0) == 0.0


def test_obstacle_region_hand_cases():
    """Point 2 m ahead, s_r = 1.6 m, a = 8 m/s², dt = 0.1 s."""
    pts = np.array([[2.0, 0.0, 0.0]])
    cand = np.array([[5.0, 0, 0], [-5.0, 0, 0], [0, 5.0, 0], [1.0, 0, 0], [3.0, 0, 0]])
    ok = obstacle_feasible(cand, np.zeros(3), pts, 1.6, 8.0, 0.1)
    # 5 m/s: ends 1.5 m away, already inside s_r + s_b = 1.6 + 25/16 -> may not get closer than 2
    # sideways: 2.06 m >= s_r; 1 m/s: 1.9 m >= 1.6 + 1/16; 3 m/s: 1.7 m < min(1.6 + 9/16, 2)
    np.testing.assert_array_equal(ok, [False, True, True, True, False])


def test_altitude_band_with_braking():
    cand = np.array([[0, 0, -5.0], [0, 0, -1.0], [0, 0, 5.0], [0, 0, 0.0]])
    ground, ceiling = altitude_feasible(cand, 3.0, 2.0, 50.0, 8.0, 0.1)
    # descending at 5: 2.5 - 25/16 < 2; at 1: 2.9 - 1/16 >= 2
    np.testing.assert_array_equal(ground, [False, True, True, True])
    assert np.all(ceiling)
    ground, _ = altitude_feasible(cand, 1.0, 2.0, 50.0, 8.0, 0.1)  # below the band: no lower
    np.testing.assert_array_equal(ground, [False, False, True, True])
    _, ceiling = altitude_feasible(cand, 49.9, 2.0, 50.0, 8.0, 0.1)
    np.testing.assert_array_equal(ceiling, [True, True, False, True])


def test_candidates_never_exceed_the_request():
    v = np.array([1.0, 2.0, -2.0])
    cand = candidate_velocities(v)
    assert cand.shape == (305, 3)
    np.testing.assert_array_equal(cand[0], v)
    np.testing.assert_array_equal(cand[-1], 0.0)
    assert np.all(np.linalg.norm(cand, axis=1) <= np.linalg.norm(v) + 1e-12)


def test_feasible_request_is_returned_unchanged():
    out = choose([1.0, 0.0, 0.5], np.array([0.0, 0.0, 10.0]), np.array([[30.0, 0, 10]]))
    np.testing.assert_array_equal(out.velocity, [1.0, 0.0, 0.5])
    assert not out.constrained and out.active == ()


def test_speed_bound_is_reported():
    out = choose([30.0, 40.0, 0.0], np.array([0.0, 0.0, 10.0]), np.zeros((0, 3)))
    np.testing.assert_allclose(out.velocity, [3.0, 4.0, 0.0])
    assert out.active == ("speed",)
    np.testing.assert_array_equal(out.unconstrained, [30.0, 40.0, 0.0])


def test_blocked_request_takes_the_best_feasible_candidate():
    """Eq. 3.23: among feasible candidates, the largest progress along v* (∇Φ ≈ -v*)."""
    x = np.array([0.0, 0.0, 10.0])
    ys, zs = np.meshgrid(np.linspace(-4, 4, 17), np.linspace(6, 14, 17))
    wall = np.stack([np.full(ys.size, 2.0), ys.ravel(), zs.ravel()], axis=1)
    v = np.array([5.0, 1.0, 0.0])
    out = choose(v, x, wall)
    assert out.active == ("speed", "clearance")
    v = speed_limit(v, 5.0)
    cand = candidate_velocities(v)
    ok = obstacle_feasible(cand, x, wall, 1.6, 8.0, 0.1)
    assert obstacle_feasible(out.velocity[None], x, wall, 1.6, 8.0, 0.1)[0]
    assert out.velocity @ v == pytest.approx(np.max(cand[ok] @ v))
    assert out.velocity @ v > 0  # slides along the wall rather than stopping


def test_ground_and_ceiling_are_reported():
    out = choose([0.0, 0.0, -5.0], np.array([0.0, 0.0, 2.2]), np.zeros((0, 3)))
    assert out.active == ("ground",)
    assert 2.2 + out.velocity[2] * 0.1 - braking_distance(-out.velocity[2], 8.0) >= 2.0 - 1e-9
    out = choose([0.0, 0.0, 5.0], np.array([0.0, 0.0, 49.95]), np.zeros((0, 3)))
    assert out.active == ("ceiling",)


def test_custom_risk_gradient():
    """With ∇Φ pointing along +x the lowest linearised risk is full speed along -x."""
    out = choose(
        [0.0, 0.0, 3.0], np.array([0.0, 0.0, 49.95]), np.zeros((0, 3)), risk_gradient=[1.0, 0, 0]
    )
    assert out.velocity[0] < -2.5


coord = st.floats(-6, 6, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(
    pts=st.lists(st.tuples(coord, coord, st.floats(0, 12)), min_size=0, max_size=30),
    x=st.tuples(coord, coord, st.floats(0, 12)),
    v=st.tuples(st.floats(-20, 20), st.floats(-20, 20), st.floats(-20, 20)),
)
def test_chosen_action_is_always_feasible(pts, x, v):
    x = np.array(x)
    pts = np.array(pts, dtype=float).reshape(-1, 3)
    out = choose(np.array(v), x, pts)
    assert np.linalg.norm(out.velocity) <= 5.0 + 1e-9
    assert obstacle_feasible(out.velocity[None], x, pts, 1.6, 8.0, 0.1)[0]
    ground, ceiling = altitude_feasible(out.velocity[None], float(x[2]), 2.0, 50.0, 8.0, 0.1)
    assert ground[0] and ceiling[0]
    assert obstacle_feasible(np.zeros((1, 3)), x, pts, 1.6, 8.0, 0.1)[0]  # hovering always is


def test_target_clearance_is_the_obstacle_region_in_the_target_s_moving_frame():
    """Eq. 3.24 around the target, in its frame: the step of v - v_T and the braking of the
    approach speed relative to it decide. Following a target at its own velocity keeps the
    distance; closing in on a still target inside the clearance does not."""
    x, q = np.zeros(3), np.array([2.3, 0.0, 0.0])
    v_t = np.array([2.0, 0.0, 0.0])
    follow = np.array([[2.0, 0.0, 0.0]])  # at the target's velocity: relative zero
    assert target_feasible(follow, x, q, v_t, 2.0, 8.0, 0.1)[0]
    # towards a still target: 2.1 m after the step, under 2 m + s_b(2 m/s) = 2.25 m
    assert not target_feasible(follow, x, q, np.zeros(3), 2.0, 8.0, 0.1)[0]
    np.testing.assert_array_equal(
        target_feasible(follow, x, q, v_t, 2.0, 8.0, 0.1),
        obstacle_feasible(follow - v_t, x, q[None], 2.0, 8.0, 0.1),
    )


def test_a_target_coming_at_the_tracker_is_backed_away_from_at_full_speed():
    """The target 2.5 m off comes at 2.5 m/s while the tracker asks for 0.5 m/s towards it:
    the request is refused ("target") and the tracker gets out of the way at up to V, faster
    than it asked (here it dodges sideways, the feasible move nearest to the request); without
    a clearance, the request."""
    x = np.array([0.0, 0.0, 10.0])
    q, v_t = np.array([2.5, 0.0, 10.0]), np.array([-2.5, 0.0, 0.0])
    request = np.array([0.5, 0.0, 0.0])
    out = choose(request, x, np.zeros((0, 3)), target=(q, v_t))
    assert "target" in out.active
    assert target_feasible(out.velocity[None], x, q, v_t, 2.0, 8.0, 0.1)[0]
    assert np.linalg.norm(out.velocity) > 2.0 > np.linalg.norm(request)
    # the moves within the request's speed that keep the clearance all back away (eq. 3.23
    # scores them lower than the dodge at full speed)
    slow = candidate_velocities(request)
    kept = slow[target_feasible(slow, x, q, v_t, 2.0, 8.0, 0.1)]
    assert len(kept) and np.all(kept @ request < out.velocity @ request)
    assert np.linalg.norm(out.velocity) <= 5.0 + 1e-9
    off = EmergencyParams(clearance=1.0, ground_clearance=2.0, ceiling=50.0, target_clearance=0)
    plain = choose(request, x, np.zeros((0, 3)), params=off, target=(q, v_t))
    np.testing.assert_array_equal(plain.velocity, request)
    # a target estimate not known (NaN) constrains nothing
    unknown = choose(request, x, np.zeros((0, 3)), target=(np.full(3, np.nan), v_t))
    np.testing.assert_array_equal(unknown.velocity, request)
