"""The 3-D vantage tracker on hand-made LocalScenes: fig. 5.12 cases, terms, safety."""

from __future__ import annotations

from dataclasses import replace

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
from aerial_vantage.tracking.base import MODE_IDLE, MODE_RECOVER, MODE_TRACK, Tracker
from aerial_vantage.tracking.recovery import recovery_velocity
from aerial_vantage.tracking.registry import TrackerContext, make_tracker
from aerial_vantage.tracking.vantage3d import (
    VantageTracker,
    plane_geometry,
    to_plane_frame,
)
from aerial_vantage.tracking.vantage3d.params import FULL_SPEED_HORIZON, VantageParams
from aerial_vantage.tracking.vantage3d.surfaces import fov_action, range_action

CTX = TrackerContext(max_speed=5.0, max_accel=8.0, radius=0.6, dt=0.1, max_range=60.0)
OMNI = TrackerContext(
    max_speed=5.0,
    max_accel=8.0,
    radius=0.6,
    dt=0.1,
    max_range=60.0,
    elevation_min=-np.pi / 2,
    elevation_max=np.pi / 2,
)
"""An omnidirectional sensor, as chapter 5 assumes (section 5.1.2): no elevation FoV surface."""
NO_SKY = RangeSurface(np.zeros((4, 8), dtype=bool), np.zeros((0, 3)), 0.0, 60.0)


def sky(max_range: float = 60.0) -> RangeSurface:
    """No returns above 10 deg elevation on a 1-degree grid."""
    el = np.radians(np.arange(-60, 31))
    az = np.radians(np.arange(0, 360))
    mask = np.broadcast_to((el > np.radians(10))[:, None], (el.size, az.size)).copy()
    e, a = np.meshgrid(el[el > np.radians(10)][::4], az[::8], indexing="ij")
    d = np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)], axis=-1).reshape(-1, 3)
    return RangeSurface(mask, d, float(mask.mean()), max_range)


def target(q, v=(0.0, 0.0, 0.0), sigma=float("inf"), tracked=True) -> TargetEstimate:
    q = np.asarray(q, dtype=float)
    return TargetEstimate(
        tracked, tracked, q, np.asarray(v, dtype=float), sigma, 0 if tracked else 5, q
    )


def wall_scene(
    x, q, v=(0.0, 0.0, 0.0), sigma=float("inf"), surface=NO_SKY, obstacles=None
) -> LocalScene:
    """Fig. 5.12: a wall with its top edge from (-10, 10, 3) to (10, 10, 3); only the plane
    through the top edge is kept (the thesis turns the others off)."""
    planes = planes_from_edges(
        x, [(-10.0, 10.0, 3.0)], [(10.0, 10.0, 3.0)], hidden=(0.0, 10.0, 0.0)
    )
    pts = np.zeros((0, 3)) if obstacles is None else np.asarray(obstacles, dtype=float)
    return LocalScene(
        TrackerState(np.asarray(x, float), np.zeros(3)), planes, surface, pts, target(q, v, sigma)
    )


def plane_components(scene: LocalScene, v) -> np.ndarray:
    g = plane_geometry(scene.planes, scene.target.position)
    return to_plane_frame(np.asarray(v)[None], g)[0]


def test_is_a_tracker_and_registered():
    tracker = make_tracker("vantage", CTX)
    assert isinstance(tracker, VantageTracker)
    assert isinstance(tracker, Tracker)
    assert tracker.name == "vantage" and tracker.planar is False


def test_unknown_and_bad_parameters_are_user_errors():
    with pytest.raises(UserError, match="unknown parameter 'sigmaa'"):
        make_tracker("vantage", CTX, {"sigmaa": 0.3})
    with pytest.raises(UserError, match="azimuth"):
        make_tracker("vantage", CTX, {"azimuth": "cauchy"})
    with pytest.raises(UserError, match="horizon"):
        make_tracker("vantage", CTX, {"horizon": 0.0})
    tracker = make_tracker("vantage", CTX, {"sigma": 0.2, "newton_steps": 5, "ceiling": 80.0})
    assert tracker.params.newton_steps == 5 and tracker.params.ceiling == 80.0


def test_case_i_target_in_front_of_the_wall_moves_radially():
    """Fig. 5.12a: target in front of the wall, below the plane: pure v_r towards B_e."""
    scene = wall_scene((0.0, 0.0, 2.0), (0.0, 5.0, 1.5))
    out = make_tracker("vantage", OMNI).act(scene, 0.1)
    comp = plane_components(scene, out.velocity)
    speed = np.linalg.norm(comp)
    assert out.mode == MODE_TRACK and speed > 0.5
    assert comp[0] > 0
    assert abs(comp[1]) < 0.2 * speed and abs(comp[2]) < 0.2 * speed


def test_case_ii_target_above_the_middle_swings_and_approaches():
    """Fig. 5.12b: target above the middle of the wall: v_n and v_r, no v_p."""
    scene = wall_scene((0.0, 0.0, 2.0), (0.0, 14.0, 5.0))
    out = make_tracker("vantage", OMNI).act(scene, 0.1)
    comp = plane_components(scene, out.velocity)
    speed = np.linalg.norm(comp)
    assert comp[0] > 0.2 * speed and comp[1] > 0.2 * speed
    assert abs(comp[2]) < 0.05 * speed
    # moving along +n̂ here means climbing: the tracker rises over the wall top
    assert out.velocity[2] > 0


def test_case_iii_target_near_one_end_shifts_the_plane_laterally():
    """Fig. 5.12c: target above the wall near its +x end (its nearest point of G on O_e):
    a lateral component v_p towards that end, besides v_n and v_r."""
    scene = wall_scene((0.0, 0.0, 2.0), (14.5, 14.0, 3.6))
    assert plane_geometry(scene.planes, scene.target.position).region[0] == 1
    # The lateral v_p is the occlusion plane's own action (eq. 5.7's D_L direction), not the
    # range surface's: with the lateral shift off and no Newton steps it is still there, and
    # the range action weighs nothing in v*.
    for params in ({}, {"lateral_zone": 0.0, "newton_steps": 0}, {"preset": "thesis"}):
        out = make_tracker("vantage", OMNI, params).act(scene, 0.1)
        plane = plane_components(scene, out.terms.planes.action[0])
        speed = np.linalg.norm(plane)
        assert plane[2] > 0.2 * speed, params  # towards the end the target is near
        assert plane[1] > 0.2 * speed, params
        assert out.terms.range.weight == 0.0 and out.terms.fov.weight == 0.0
        np.testing.assert_allclose(plane_components(scene, out.velocity), plane, atol=1e-9)


def busy_scene():
    """Twelve random planes, sky and a moving target: every kind of escape surface."""
    rng = np.random.default_rng(4)
    x = np.array([0.0, 0.0, 8.0])
    centres = x + rng.uniform(-25, 25, size=(12, 3))
    along = rng.normal(size=(12, 3))
    planes = planes_from_edges(
        x, centres - 4 * along, centres + 4 * along, hidden=centres + rng.normal(size=(12, 3))
    )
    q = x + np.array([9.0, 2.0, -1.0])
    return LocalScene(
        TrackerState(x, np.zeros(3)),
        planes,
        sky(),
        np.zeros((0, 3)),
        target(q, (2.0, 1.0, 0.5), 0.4),
    )


def surface_terms(d):
    """(k,) probabilities, (k,) weights, (k, 3) actions, (k,) risks of planes, range, FoV."""
    prob = np.concatenate([d.planes.prob, [d.range.prob, d.fov.prob]])
    weight = np.concatenate([d.planes.weight, [d.range.weight, d.fov.weight]])
    actions = np.concatenate([d.planes.action, d.range.action[None], d.fov.action[None]])
    risk = np.concatenate([d.planes.risk, [d.range.risk, d.fov.risk]])
    return prob, weight, actions, risk


@pytest.mark.parametrize("combination", ["urgency", "probability"])
def test_combined_action_is_exactly_the_weighted_sum(combination):
    scene = busy_scene()
    params = {
        "combination": combination,
        "combined_speed": "norm",
        "fov_constraint": False,
        "range_constraint": False,
    }
    out = make_tracker("vantage", CTX, params).act(scene, 0.1)
    d = out.terms
    prob, weight, actions, risk = surface_terms(d)
    np.testing.assert_allclose(d.constraint.request, weight @ actions, rtol=0, atol=1e-12)
    assert prob.sum() == pytest.approx(1.0)
    assert d.fov.prob > 0 and d.range.prob > 0
    speed = np.linalg.norm(actions, axis=1)
    if combination == "probability":
        np.testing.assert_array_equal(weight, prob)  # eq. 3.20 as printed
    else:
        np.testing.assert_allclose(weight, prob * speed / (prob @ speed), rtol=1e-12)
    assert d.risk == pytest.approx(prob @ risk)  # Φ = Σ p_i φ_i
    x, q, planes = scene.tracker.position, scene.target.position, scene.planes
    rank = d.planes.weight if d.planes.weight.max() > 0 else d.planes.prob
    assert d.dominant == int(np.argmax(rank))
    g = plane_geometry(planes, q)
    k = d.dominant
    comp = [
        d.planes.action[k] @ g.r_hat[k],
        d.planes.action[k] @ g.n_hat[k],
        d.planes.action[k] @ g.p_hat[k],
    ]
    np.testing.assert_allclose(d.components, comp)
    assert d.sde == pytest.approx(min(g.sde.min(), 60.0 - np.linalg.norm(q - x)))
    if not d.constraint.constrained:
        np.testing.assert_allclose(out.velocity, d.constraint.request)


def test_surfaces_asking_for_no_action_do_not_dilute_the_others():
    """Urgency weights: a surface with zero action gets zero weight; one surface's action is
    v* itself; the weights are continuous as an action grows from zero."""
    from aerial_vantage.tracking.vantage3d import combination_weights

    a = np.array([[3.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    np.testing.assert_allclose(combination_weights([0.1, 0.9], a) @ a, [3.0, 0.0, 0.0])
    np.testing.assert_allclose(
        combination_weights([0.1, 0.9], a, "probability") @ a, [0.3, 0.0, 0.0]
    )
    b = np.array([[3.0, 0.0, 0.0], [0.0, 1e-9, 0.0]])
    np.testing.assert_allclose(combination_weights([0.1, 0.9], b) @ b, [3.0, 0.0, 0.0], atol=1e-8)
    np.testing.assert_array_equal(combination_weights([0.5, 0.5], np.zeros((2, 3))), [0.0, 0.0])
    with pytest.raises(UserError, match="combination"):
        make_tracker("vantage", CTX, {"combination": "max"})


def test_constraints_are_reported_when_they_change_the_action():
    """A wall of obstacle points right in front of the tracker, in the direction of v*."""
    x = np.array([0.0, 0.0, 2.0])
    free = make_tracker("vantage", CTX).act(wall_scene(x, (0.0, 14.0, 5.0)), 0.1)
    assert not free.terms.constraint.constrained and free.terms.constraint.active == ()
    direction = free.velocity / np.linalg.norm(free.velocity)
    ys, zs = np.meshgrid(np.linspace(-3, 3, 13), np.linspace(-3, 3, 13))
    basis = np.linalg.svd(direction[None])[2][1:]
    wall = x + 1.8 * direction + ys.reshape(-1, 1) * basis[0] + zs.reshape(-1, 1) * basis[1]
    out = make_tracker("vantage", CTX).act(wall_scene(x, (0.0, 14.0, 5.0), obstacles=wall), 0.1)
    d = out.terms
    assert d.constraint.constrained and "clearance" in d.constraint.active
    np.testing.assert_allclose(d.constraint.request, free.velocity)
    assert not np.allclose(out.velocity, d.constraint.request)
    assert out.velocity @ direction < free.velocity @ direction


def test_ground_clearance_is_reported():
    scene = wall_scene((0.0, 0.0, 2.05), (0.0, 5.0, 0.5))
    out = make_tracker("vantage", CTX, {"ground_clearance": 2.0}).act(scene, 0.1)
    assert out.velocity[2] * 0.1 + 2.05 >= 2.0 - 1e-9


def test_closed_room_stays_put_and_range_surface_pursues():
    """Fig. 3.11: no escape surface (a closed room), no action; the range surface alone gives
    visual-servo pursuit (section 5.3.2)."""
    x = np.zeros(3)
    empty = OcclusionPlanes.empty(x)
    still = LocalScene(
        TrackerState(x, np.zeros(3)), empty, NO_SKY, np.zeros((0, 3)), target((10.0, 0.0, 0.0))
    )
    out = make_tracker("vantage", OMNI).act(still, 0.1)
    np.testing.assert_allclose(out.velocity, 0.0, atol=1e-12)
    fleeing = LocalScene(
        TrackerState(x, np.zeros(3)),
        empty,
        sky(),
        np.zeros((0, 3)),
        target((50.0, 0.0, 0.0), (3.0, 0.0, 0.0), 0.3),
    )
    out = make_tracker("vantage", OMNI).act(fleeing, 0.1)
    np.testing.assert_allclose(out.velocity, [5.0, 0.0, 0.0], atol=1e-12)  # 3 + 44 / 2, clipped
    near = LocalScene(
        TrackerState(x, np.zeros(3)),
        empty,
        sky(),
        np.zeros((0, 3)),
        target((10.0, 0.0, 0.0), (1.0, 0.0, 0.0), 0.3),
    )
    out = make_tracker("vantage", OMNI).act(near, 0.1)
    # v_r = v'_r + (e - D_min) / τ = 1 + (10 - 6) / 2: servo-like pursuit to the stand-off
    np.testing.assert_allclose(out.velocity, [3.0, 0.0, 0.0], atol=1e-12)
    close = LocalScene(
        TrackerState(x, np.zeros(3)), empty, sky(), np.zeros((0, 3)), target((2.0, 0.0, 0.0))
    )
    assert (
        make_tracker("vantage", OMNI).act(close, 0.1).velocity[0] < 0
    )  # inside the stand-off: back off


def test_fov_surface_keeps_a_climbing_target_in_the_scanned_band():
    """Section 3.4.2 with the laser's elevation band [-60, +30] deg: a target climbing
    steeply above the tracker escapes through the upper limit; the tracker moves along ê
    (up and away from the line of sight) to lower its elevation."""
    x = np.zeros(3)
    q = np.array([10.0, 0.0, 5.0])  # 26.6 deg up, 3.4 deg below the upper limit
    empty = OcclusionPlanes.empty(x)
    scene = LocalScene(
        TrackerState(x, np.zeros(3)), empty, NO_SKY, np.zeros((0, 3)), target(q, (0, 0, 2.0), 0.2)
    )
    # The tracker is at z = 0 and climbs: a zero ground clearance leaves the move free. (The
    # range constraint, off here, would add the target's radial speed along r̂.)
    params = {"ground_clearance": 0.0, "range_constraint": False}
    out = make_tracker("vantage", CTX, params).act(scene, 0.1)
    d = out.terms
    assert d.fov.prob == pytest.approx(1.0)  # the only escape surface left
    e_hat = np.array([-5.0, 0.0, 10.0]) / np.sqrt(125.0)
    np.testing.assert_allclose(d.fov.action / np.linalg.norm(d.fov.action), e_hat, atol=1e-12)
    np.testing.assert_allclose(out.velocity, d.fov.action)
    assert out.velocity[2] > 0


def test_the_fov_surface_keeps_the_whole_target_in_the_band():
    """A still target 2.8 m from the tracker with its centre at -55 deg: a point inside the
    band [-60, +30] deg, but a body of radius 0.5 m (the scene's target_radius) astride its
    lower limit. With fov_whole_target the FoV term moves the tracker along -ê (raising the
    target's elevation) until the whole body is inside; as a point target, nothing."""
    x = np.array([0.0, 0.0, 10.0])
    el = np.radians(-55.0)
    q = x + 2.8 * np.array([np.cos(el), 0.0, np.sin(el)])
    scene = LocalScene(
        TrackerState(x, np.zeros(3)),
        OcclusionPlanes.empty(x),
        NO_SKY,
        np.zeros((0, 3)),
        target(q, (0, 0, 0), 0.2),
        target_radius=0.5,
    )
    params = {"range_constraint": False, "target_clearance": 0.0}
    whole = make_tracker("vantage", CTX, params).act(scene, 0.1).terms.fov
    point = make_tracker("vantage", CTX, {**params, "fov_whole_target": False}).act(scene, 0.1)
    e_hat = np.array([-np.sin(el), 0.0, np.cos(el)])  # the line of sight's upward normal
    below = CTX.elevation_min + np.arcsin(0.5 / 2.8) - el  # how far the body is outside
    assert below > 0
    assert whole.action @ e_hat == pytest.approx(-below * 2.8 / VantageParams().fov_horizon)
    np.testing.assert_allclose(point.terms.fov.action, 0.0)


def test_recovery_after_loss_and_back_to_tracking():
    tracker = make_tracker("vantage", CTX, {"recovery_steps": 2})
    x = np.array([0.0, 0.0, 2.0])
    q = np.array([0.0, 12.0, 3.4])
    seen = wall_scene(x, q)
    assert tracker.act(seen, 0.1).mode == MODE_TRACK
    lost = LocalScene(
        seen.tracker,
        seen.planes,
        seen.range_surface,
        seen.obstacle_points,
        target(q, tracked=False),
    )
    outs = [tracker.act(lost, 0.1) for _ in range(3)]
    assert all(o.mode == MODE_RECOVER for o in outs)
    assert [o.terms.recovery.phase for o in outs] == ["swing", "swing", "last_seen"]
    o_point = np.array([0.0, 10.0, 3.0])  # nearest point of B_e to the last seen position
    expected = recovery_velocity(
        x, o_point, seen.planes.n_hat[0], np.linalg.norm(q - o_point), CTX.max_speed
    )
    np.testing.assert_allclose(outs[0].velocity, expected)
    assert tracker.act(seen, 0.1).mode == MODE_TRACK
    assert make_tracker("vantage", CTX).act(lost, 0.1).mode == MODE_RECOVER
    never = LocalScene(
        seen.tracker,
        seen.planes,
        seen.range_surface,
        seen.obstacle_points,
        TargetEstimate.unknown(),
    )
    out = make_tracker("vantage", CTX).act(never, 0.1)
    assert out.mode == MODE_IDLE
    np.testing.assert_allclose(out.velocity, 0.0)


def test_warm_start_matches_planes_by_edge_midpoint():
    tracker = make_tracker("vantage", CTX)
    scene = wall_scene((0.0, 0.0, 2.0), (14.5, 14.0, 3.6))
    tracker.act(scene, 0.1)
    moved = planes_from_edges(
        (0.0, 0.0, 2.0), [(-10.0, 10.5, 3.0)], [(10.0, 10.5, 3.0)], hidden=(0.0, 10.0, 0.0)
    )
    far = planes_from_edges(
        (0.0, 0.0, 2.0), [(-10.0, 20.0, 3.0)], [(10.0, 20.0, 3.0)], hidden=(0.0, 10.0, 0.0)
    )
    rows = np.array([0])
    np.testing.assert_allclose(tracker._warm_start(moved, rows)[0], tracker._prev_dir[0])
    assert np.all(np.isnan(tracker._warm_start(far, rows)))
    tracker.reset()
    assert np.all(np.isnan(tracker._warm_start(moved, rows)))


def test_same_inputs_same_outputs():
    scene = wall_scene(
        (0.0, 0.0, 2.0), (14.5, 14.0, 3.6), v=(0.5, 0.0, -0.5), sigma=0.3, surface=sky()
    )
    a, b = make_tracker("vantage", CTX), make_tracker("vantage", CTX)
    for _ in range(3):
        va, vb = a.act(scene, 0.1).velocity, b.act(scene, 0.1).velocity
        np.testing.assert_array_equal(va, vb)


def test_hundreds_of_planes():
    rng = np.random.default_rng(5)
    x = np.array([0.0, 0.0, 10.0])
    c = x + rng.uniform(-40, 40, size=(400, 3))
    along = rng.normal(size=(400, 3))
    planes = planes_from_edges(x, c - along, c + along, hidden=c + rng.normal(size=(400, 3)))
    scene = LocalScene(
        TrackerState(x, np.zeros(3)), planes, sky(), c, target(x + (6.0, 0.0, 0.0), (1, 0, 0), 0.5)
    )
    out = make_tracker("vantage", CTX).act(scene, 0.1)
    assert (
        np.all(np.isfinite(out.velocity)) and np.linalg.norm(out.velocity) <= CTX.max_speed + 1e-9
    )
    assert out.terms.planes.prob.shape == (400,)


coord = st.floats(-30, 30, allow_nan=False)
point = st.tuples(coord, coord, coord)


@settings(max_examples=40, deadline=None)
@given(
    edges=st.lists(st.tuples(point, point, point), min_size=0, max_size=6),
    q=point,
    v=st.tuples(st.floats(-8, 8), st.floats(-8, 8), st.floats(-8, 8)),
    sigma=st.sampled_from([0.0, 0.2, float("inf")]),
    on_plane=st.booleans(),
    coincident=st.booleans(),
)
def test_degenerate_scenes_give_finite_bounded_outputs(edges, q, v, sigma, on_plane, coincident):
    """Edges through the tracker (r = 0), zero-length edges, a target on a plane (e = 0) or at
    the tracker, zero or unknown velocity: finite outputs within the speed bound."""
    x = np.array([0.0, 0.0, 5.0])
    if edges:
        a = np.array([e[0] for e in edges], dtype=float)
        b = np.array([e[1] for e in edges], dtype=float)
        h = np.array([e[2] for e in edges], dtype=float)
        planes = planes_from_edges(x, a, b, hidden=h)
    else:
        planes = OcclusionPlanes.empty(x)
    q = np.array(q, dtype=float)
    if on_plane and edges:
        q = planes.edge_start[0] + 3.0 * (planes.far_start[0] - planes.edge_start[0]) / 60.0
    if coincident:
        q = x.copy()
    scene = LocalScene(
        TrackerState(x, np.zeros(3)), planes, sky(), np.zeros((0, 3)), target(q, v, sigma)
    )
    out = make_tracker("vantage", CTX, {"ground_clearance": 0.0}).act(scene, 0.1)
    assert np.all(np.isfinite(out.velocity))
    assert np.linalg.norm(out.velocity) <= CTX.max_speed + 1e-9
    d = out.terms
    for name, value in (
        ("risk", d.planes.risk),
        ("prob", d.planes.prob),
        ("action", d.planes.action),
        ("request", d.constraint.request),
        ("components", d.components),
    ):
        assert np.all(np.isfinite(value)), name
    assert np.all((d.planes.prob >= 0) & (d.planes.prob <= 1))
    assert np.all(np.abs(d.planes.risk) <= 100.0)
    assert np.isfinite(d.risk) and np.isfinite(d.sde)


def test_heading_accel_widens_the_heading_over_the_horizon():
    """heading_accel a_h: the zenith sigma is that of the velocity over the horizon tau,
    atan2(hypot(velocity_sigma, a_h tau), |v'|); 0 (the default) leaves eq. 5.11's sigma."""
    scene = wall_scene((0.0, 0.0, 2.0), (0.0, 14.0, 5.0), v=(2.0, 0.0, 0.0), sigma=0.1)
    plain = make_tracker("vantage", OMNI).act(scene, 0.1)
    assert plain.terms.sigma == pytest.approx(0.35)  # the floor sigma_min
    wide = make_tracker("vantage", OMNI, {"heading_accel": 1.0, "horizon": 2.0}).act(scene, 0.1)
    assert wide.terms.sigma == pytest.approx(np.arctan2(np.hypot(0.1, 2.0), 2.0))
    with pytest.raises(UserError, match="heading_accel"):
        make_tracker("vantage", OMNI, {"heading_accel": -1.0})


def test_the_thesis_preset_stands_for_the_thesis_rules():
    ctx = TrackerContext(max_speed=5.0, min_range=0.5)
    thesis = make_tracker("vantage", ctx, {"preset": "thesis"}).params
    assert (thesis.combination, thesis.lateral_zone) == ("probability", 0.0)
    assert thesis.horizon == FULL_SPEED_HORIZON
    assert thesis.standoff == 0.5, "D_min is the tracker's own sensor minimum range"
    # v* as the combination gives it, no band recovery; the FoV surfaces seen from the
    # target as sec. 3.5.1 says (the default's too)
    assert (thesis.combined_speed, thesis.fov_constraint) == ("norm", False)
    assert not thesis.range_constraint
    assert thesis.fov_margin == 0.0 and thesis.fov_view == "target"
    assert thesis.target_clearance == 0.0 and not thesis.fov_whole_target
    assert thesis.mover_clearance == 0.0, "eq. 3.24 in a mover's moving frame is ours"
    # Everything else, and the default preset itself, is the default.
    default = VantageParams()
    assert make_tracker("vantage", ctx, {"preset": "default"}).params == default
    changed = {k for k in vars(default) if getattr(default, k) != getattr(thesis, k)}
    assert changed == {
        "preset",
        "combination",
        "lateral_zone",
        "horizon",
        "standoff",
        "combined_speed",
        "fov_constraint",
        "fov_margin",
        "fov_whole_target",
        "range_constraint",
        "target_clearance",
        "mover_clearance",
    }
    # A parameter given beside the preset applies over it.
    assert make_tracker("vantage", ctx, {"preset": "thesis", "lateral_zone": 1.5}).params == (
        replace(thesis, lateral_zone=1.5)
    )
    with pytest.raises(UserError, match="'preset' must be one of default, thesis, got 'paper'"):
        make_tracker("vantage", ctx, {"preset": "paper"})


def test_the_thesis_preset_moves_a_plane_s_action_at_full_speed():
    """CASE I (fig. 5.12a): the default pushes the target out of D with the least speed that
    does it within the horizon; the thesis' action moves at V (sec. 5.3.1)."""
    scene = wall_scene((0.0, 0.0, 2.0), (0.0, 5.0, 1.5))
    speeds = {}
    for preset in ("default", "thesis"):
        out = make_tracker("vantage", OMNI, {"preset": preset}).act(scene, 0.1)
        speeds[preset] = float(np.linalg.norm(out.terms.planes.action[0]))
    assert speeds["thesis"] == pytest.approx(OMNI.max_speed, rel=1e-9)
    assert 0.0 < speeds["default"] < 0.5 * OMNI.max_speed


def test_the_default_combined_speed_is_the_weighted_speed_along_the_combination():
    """combined_speed = "weighted": v* points along Σ w_i v_i* with the speed Σ w_i |v_i*|,
    so actions pulling apart keep the speed they each ask for; "norm" is the sum itself."""
    scene = busy_scene()
    base = {"fov_constraint": False}
    norm = make_tracker("vantage", CTX, {**base, "combined_speed": "norm"}).act(scene, 0.1)
    out = make_tracker("vantage", CTX, base).act(scene, 0.1)
    _, weight, actions, _ = surface_terms(out.terms)
    summed = weight @ actions
    request = out.terms.constraint.request
    np.testing.assert_allclose(norm.terms.constraint.request, summed, atol=1e-12)
    speed = float(weight @ np.linalg.norm(actions, axis=1))
    assert np.linalg.norm(request) == pytest.approx(speed)
    assert speed > np.linalg.norm(summed) + 0.01, "the case must have actions pulling apart"
    np.testing.assert_allclose(request / speed, summed / np.linalg.norm(summed), atol=1e-12)
    with pytest.raises(UserError, match="'combined_speed' must be one of weighted, norm"):
        make_tracker("vantage", CTX, {"combined_speed": "max"})


def test_the_fov_constraint_keeps_other_terms_from_pushing_the_target_out_of_the_band():
    """A still target 1 deg above the band's lower limit, under the tracker beside a wall:
    the FoV term asks for nothing (the target does not move), the plane term moves along ê.
    With the FoV constraint v*'s component along ê stays in the FoV action's interval
    [lo, hi], so the target is kept in the band for the FoV horizon; without it, v* is the
    combination and takes the target out of the band."""
    x = np.array([0.0, 4.0, 12.0])
    drop = 6.0
    q = x + np.array([0.0, drop / np.tan(np.radians(59.0)), -drop])  # at -59 deg
    scene = wall_scene(x, q)
    fov = fov_action(
        x,
        q,
        np.zeros(3),
        elevation_min=CTX.elevation_min,
        elevation_max=CTX.elevation_max,
        max_speed=CTX.max_speed,
        horizon=VantageParams().fov_horizon,
    )
    lo, hi = fov.bounds
    free = make_tracker("vantage", CTX, {"fov_constraint": False}).act(scene, 0.1)
    kept = make_tracker("vantage", CTX).act(scene, 0.1)
    assert np.linalg.norm(fov.action) == 0.0, "the FoV term itself asks for nothing"
    assert not lo <= free.terms.constraint.request @ fov.e_hat <= hi
    v_e = kept.terms.constraint.request @ fov.e_hat
    assert lo - 1e-9 <= v_e <= hi + 1e-9
    # only the component along ê changed
    removed = free.terms.constraint.request - kept.terms.constraint.request
    np.testing.assert_allclose(removed - (removed @ fov.e_hat) * fov.e_hat, 0.0, atol=1e-9)


def test_the_range_constraint_keeps_the_tracker_from_falling_behind_beyond_the_standoff():
    """Beyond the stand-off v*'s radial component is at least the target's radial speed
    (eq. 5.10's t_esc does not fall); the other components are left as they were; inside
    the stand-off nothing is held."""
    x = np.array([0.0, 0.0, 8.0])
    v_t = np.array([2.0, 1.5, 0.0])  # moving away and sideways
    kw = dict(max_range=60.0, standoff=6.0, max_speed=5.0, horizon=2.0)
    far = range_action(x, x + np.array([12.0, 0.0, 0.0]), v_t, **kw)
    assert tuple(far.bounds) == (2.0, np.inf)
    slow = np.array([0.5, -1.0, 0.3])  # radial 0.5 < 2: lifted to 2
    fast = np.array([4.0, -1.0, 0.3])  # radial 4 >= 2: untouched
    np.testing.assert_allclose(far.constrain(slow), [2.0, -1.0, 0.3])
    np.testing.assert_array_equal(far.constrain(fast), fast)
    near = range_action(x, x + np.array([3.0, 0.0, 0.0]), v_t, **kw)
    assert tuple(near.bounds) == (-np.inf, np.inf)
    np.testing.assert_array_equal(near.constrain(slow), slow)
    # In the tracker: twelve random planes pull the combination apart and the target, 9 m
    # off, runs away at about the tracker's speed bound (3 m/s): without the constraint the
    # request falls behind; with it its radial component is v'_r, and only that changed.
    rng = np.random.default_rng(1)
    centres = x + rng.uniform(-20, 20, size=(12, 3))
    along = rng.normal(size=(12, 3))
    planes = planes_from_edges(
        x, centres - 4 * along, centres + 4 * along, hidden=centres + rng.normal(size=(12, 3))
    )
    q = x + rng.uniform(-12, 12, 3)
    q[2] = x[2] + rng.uniform(-2, 2)
    r_hat = (q - x) / np.linalg.norm(q - x)
    v_t = 2.8 * r_hat + rng.normal(size=3) * 0.8
    scene = LocalScene(
        TrackerState(x, np.zeros(3)), planes, sky(), np.zeros((0, 3)), target(q, v_t, 0.3)
    )
    ctx = replace(CTX, max_speed=3.0)
    free = make_tracker("vantage", ctx, {"range_constraint": False}).act(scene, 0.1)
    held = make_tracker("vantage", ctx).act(scene, 0.1)
    before, after = free.terms.constraint.request, held.terms.constraint.request
    assert before @ r_hat < v_t @ r_hat - 1.0, "the case must fall behind without it"
    assert after @ r_hat == pytest.approx(v_t @ r_hat)
    moved = after - before
    np.testing.assert_allclose(moved - (moved @ r_hat) * r_hat, 0.0, atol=1e-9)
