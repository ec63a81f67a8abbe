"""The SDE baseline (section 3.4.3) lifted to 3-D planes."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import planes_from_edges
from hypothesis import given, settings
from hypothesis import strategies as st

from aerial_vantage.errors import UserError
from aerial_vantage.perception.scene import (
    LocalScene,
    OcclusionPlanes,
    RangeSurface,
    TargetEstimate,
    TrackerState,
)
from aerial_vantage.tracking.base import MODE_RECOVER, MODE_TRACK, Tracker
from aerial_vantage.tracking.registry import TrackerContext, make_tracker
from aerial_vantage.tracking.sde3d import SDETracker, sde_gradients
from aerial_vantage.tracking.vantage3d import plane_geometry

CTX = TrackerContext(max_speed=5.0)
NONE = RangeSurface(np.zeros((2, 2), bool), np.zeros((0, 3)), 0.0, 60.0)
ORIGIN = np.zeros(3)
PLANE_H = planes_from_edges(
    ORIGIN, [(10.0, -5.0, 0.0)], [(10.0, 5.0, 0.0)], hidden=(10.0, 0.0, -1.0)
)


def scene(q, v=(0.0, 0.0, 0.0), planes=PLANE_H, x=ORIGIN, tracked=True) -> LocalScene:
    q = np.asarray(q, dtype=float)
    est = TargetEstimate(tracked, tracked, q, np.asarray(v, float), 0.3, 0 if tracked else 3, q)
    return LocalScene(
        TrackerState(np.asarray(x, float), np.zeros(3)), planes, NONE, np.zeros((0, 3)), est
    )


def test_interface_and_parameters():
    tracker = make_tracker("sde", CTX, {"gain": 30.0})
    assert isinstance(tracker, SDETracker) and isinstance(tracker, Tracker)
    assert tracker.name == "sde" and tracker.planar is False and tracker.params.gain == 30.0
    with pytest.raises(UserError, match="unknown parameter"):
        make_tracker("sde", CTX, {"sigma": 0.3})
    with pytest.raises(UserError, match="gain"):
        make_tracker("sde", CTX, {"gain": -1.0})


def test_risk_is_r_over_e_and_its_gradient():
    g = plane_geometry(PLANE_H, np.array([14.0, 0.0, 2.0]))
    phi, descent, sde = sde_gradients(g, 0.1)
    assert phi[0] == pytest.approx(10.0 / 2.0)
    # -∇φ = (1/E) r̂ + (r/E²) n̂ with r̂ = x, n̂ = z
    np.testing.assert_allclose(descent[0], [0.5, 0.0, 2.5])
    assert sde[0] == pytest.approx(2.0)


def test_ignores_r_prime_unlike_vantage():
    """Two targets at the same e = 2 but levers r' = 1 and 30: same SDE action."""
    near = make_tracker("sde", CTX).act(scene((11.0, 0.0, 2.0)), 0.1)
    far = make_tracker("sde", CTX).act(scene((40.0, 0.0, 2.0)), 0.1)
    np.testing.assert_allclose(near.terms.planes.action, far.terms.planes.action)
    v_near = make_tracker("vantage", CTX).act(scene((11.0, 0.0, 2.0)), 0.1).terms.planes.action
    v_far = make_tracker("vantage", CTX).act(scene((40.0, 0.0, 2.0)), 0.1).terms.planes.action
    assert not np.allclose(v_near / np.linalg.norm(v_near), v_far / np.linalg.norm(v_far))


def test_swings_harder_when_the_target_is_close_to_g():
    """Section 3.4.3: small e gives a motion more towards v_n (v_n / v_r = r / E)."""
    for e in (0.5, 2.0, 8.0):
        action = make_tracker("sde", CTX).act(scene((14.0, 0.0, e)), 0.1).terms.planes.action[0]
        assert action[2] / action[0] == pytest.approx(10.0 / e)


def test_weights_are_proportional_to_sde_and_no_velocity_prediction():
    second = planes_from_edges(
        ORIGIN, [(-8.0, 10.0, -5.0)], [(-8.0, 10.0, 5.0)], hidden=(-9.0, 11.0, 0.0)
    )
    both = OcclusionPlanes.concatenate(PLANE_H, second)
    q = np.array([6.0, 4.0, 1.0])
    out = make_tracker("sde", CTX).act(scene(q, planes=both), 0.1)
    d = out.terms
    e = plane_geometry(both, q).sde
    e_range = 60.0 - np.linalg.norm(q)
    np.testing.assert_allclose(d.planes.prob, e / (e.sum() + e_range))
    assert d.range.prob == pytest.approx(e_range / (e.sum() + e_range))
    np.testing.assert_allclose(
        d.constraint.request,
        d.planes.prob @ d.planes.action + d.range.prob * d.range.action,
    )
    moving = make_tracker("sde", CTX).act(scene(q, v=(3.0, -2.0, 1.0), planes=both), 0.1)
    np.testing.assert_array_equal(moving.velocity, out.velocity)


def test_shares_the_emergency_actions():
    tracker = make_tracker("sde", CTX, {"recovery_steps": 1})
    q = np.array([14.0, 0.0, 2.0])
    assert tracker.act(scene(q), 0.1).mode == MODE_TRACK
    lost = tracker.act(scene(q, tracked=False), 0.1)
    assert lost.mode == MODE_RECOVER and lost.terms.recovery.phase == "swing"
    x = np.array([0.0, 0.0, 2.1])
    low = make_tracker("sde", CTX).act(scene((14.0, 0.0, -10.0), x=x), 0.1)
    assert 2.1 + 0.1 * low.velocity[2] >= 2.0 - 1e-9


coord = st.floats(-30, 30, allow_nan=False)


@settings(max_examples=40, deadline=None)
@given(
    edges=st.lists(
        st.tuples(st.tuples(coord, coord, coord), st.tuples(coord, coord, coord)),
        min_size=0,
        max_size=5,
    ),
    q=st.tuples(coord, coord, coord),
    coincident=st.booleans(),
)
def test_degenerate_scenes_are_finite(edges, q, coincident):
    x = np.array([0.0, 0.0, 5.0])
    if edges:
        a = np.array([e[0] for e in edges], float)
        b = np.array([e[1] for e in edges], float)
        planes = planes_from_edges(x, a, b, hidden=a - 1.0)
    else:
        planes = OcclusionPlanes.empty(x)
    q = x if coincident else np.array(q, float)
    out = make_tracker("sde", CTX, {"ground_clearance": 0.0}).act(scene(q, planes=planes, x=x), 0.1)
    assert np.all(np.isfinite(out.velocity)) and np.linalg.norm(out.velocity) <= 5.0 + 1e-9
    assert np.all(np.isfinite(out.terms.planes.action)) and np.isfinite(out.terms.risk)
