"""Behaviour of the planar trackers on hand-made scenes (thesis figs. 3.11, 3.12, 3.14, 3.16)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from aerial_vantage.perception.scene import (
    GAP_FOV,
    GAP_OCCLUSION,
    GAP_RANGE,
    GapEdges,
    LocalScene,
    OcclusionPlanes,
    PlanarScene,
    RangeSurface,
    TargetEstimate,
    TrackerState,
)
from aerial_vantage.tracking import TRACKERS, make_tracker
from aerial_vantage.tracking.base import MODE_IDLE, MODE_RECOVER, MODE_TRACK, Tracker
from aerial_vantage.tracking.planar.constraints import sagitta
from aerial_vantage.tracking.planar.heading import combine_actions
from aerial_vantage.tracking.registry import TrackerContext

CTX = TrackerContext(max_speed=1.5, radius=0.6, dt=0.1)
DT = 0.1

# room_with_exit.toml (fig. 3.11): a 12 m room, exit x in [-1.2, 1.2] in the north wall.
ROOM_OPEN = np.array(
    [
        [[-6, -6], [6, -6]],
        [[6, -6], [6, 6]],
        [[-6, 6], [-6, -6]],
        [[-6, 6], [-1.2, 6]],
        [[1.2, 6], [6, 6]],
    ],
    dtype=float,
)
TRACKER_START = (-2.0, -4.0)
TARGET_START = (2.0, -1.0)
TARGET_VELOCITY = (-0.3, 0.95)


def act(name, scene, params=None):
    return make_tracker(name, CTX, params or {}).act(scene, DT)


def unit(v):
    v = np.asarray(v, dtype=float)[:2]
    return v / np.linalg.norm(v)


@pytest.fixture
def room(planar_scene_from_segments, box_sides):
    def build(open_exit: bool, **kw):
        segs = ROOM_OPEN if open_exit else box_sides((-6, -6), (6, 6))
        kw.setdefault("target", TARGET_START)
        kw.setdefault("target_velocity", TARGET_VELOCITY)
        return planar_scene_from_segments(segs, TRACKER_START, max_range=30.0, **kw)

    return build


def test_registry_has_the_planar_trackers():
    for name in ("vantage2d", "sde2d", "servo2d"):
        assert name in TRACKERS
        tracker = make_tracker(name, CTX, {})
        assert isinstance(tracker, Tracker)
        assert tracker.name == name and tracker.planar is True


def test_fig_3_11_closed_exit_vantage_stays_servo_moves(room):
    scene = room(open_exit=False)
    assert len(scene.planar.gaps) == 0
    vantage = act("vantage2d", scene)
    servo = act("servo2d", scene)
    np.testing.assert_allclose(vantage.velocity, 0.0, atol=1e-12)
    assert vantage.mode == MODE_TRACK
    to_target = unit(np.subtract(TARGET_START, TRACKER_START))
    assert np.linalg.norm(servo.velocity) > 1.0
    assert unit(servo.velocity) @ to_target > 0.999


def test_fig_3_11_open_exit_vantage_heads_for_the_exit(room):
    scene = room(open_exit=True)
    assert np.count_nonzero(scene.planar.gaps.kind == GAP_OCCLUSION) == 2
    out = act("vantage2d", scene)
    to_exit = unit(np.subtract((0.0, 6.0), TRACKER_START))
    assert np.linalg.norm(out.velocity) > 1.0
    assert unit(out.velocity) @ to_exit > math.cos(math.radians(15))
    # The visual servo does not see the change (fig. 3.11 d).
    servo_closed = act("servo2d", room(open_exit=False))
    servo_open = act("servo2d", scene)
    np.testing.assert_allclose(servo_open.velocity, servo_closed.velocity)


def test_combined_action_is_the_weighted_sum(room):
    d = act("vantage2d", room(open_exit=True)).terms
    np.testing.assert_array_equal(d.v_star, d.gaps.prob @ d.gaps.action)
    np.testing.assert_array_equal(d.v_star, combine_actions(d.gaps.prob, d.gaps.action))
    assert d.risk > 0
    assert d.gaps.prob_segments.shape == (len(d.gaps.prob), 2, 2)
    lengths = np.linalg.norm(d.gaps.prob_segments[:, 1] - d.gaps.prob_segments[:, 0], axis=1)
    np.testing.assert_allclose(lengths, 5.0 * d.gaps.prob)


@pytest.fixture
def single_edge(planar_scene_from_segments, box_sides):
    """One occlusion edge: a wall stub from the south wall of a closed 40 m room (fig. 3.12)."""
    segs = np.concatenate([box_sides((0, 0), (40, 40)), [[[20.0, 0.0], [20.0, 15.0]]]])
    origin = np.array([15.0, 10.0])
    o_v = np.array([20.0, 15.0])
    r_hat = unit(o_v - origin)
    n_hat = np.array([-r_hat[1], r_hat[0]])  # the visible side (the stub's shadow is clockwise)

    def build(r_prime: float, e: float = 1.0, **kw):
        target = o_v + r_prime * r_hat + e * n_hat
        return planar_scene_from_segments(segs, origin, target=target, max_range=60.0, **kw)

    return build


def test_fig_3_12_moving_along_the_edge_changes_vantage_not_sde(single_edge):
    near, far = single_edge(1.0), single_edge(8.0)
    assert np.count_nonzero(near.planar.gaps.kind == GAP_OCCLUSION) == 1
    assert len(near.planar.gaps) == 1
    v_near, v_far = act("vantage2d", near).velocity, act("vantage2d", far).velocity
    s_near, s_far = act("sde2d", near).velocity, act("sde2d", far).velocity
    np.testing.assert_allclose(s_near, s_far, atol=1e-9)
    assert unit(v_near) @ unit(v_far) < math.cos(math.radians(20))
    # Far along the edge swinging pays: the tangential part grows (fig. 3.12 d).
    r_hat = unit(np.array([5.0, 5.0]))
    assert abs(unit(v_far) @ r_hat) < abs(unit(v_near) @ r_hat)


def test_fig_3_14_heading_raises_the_farther_edge(planar_scene_from_segments, box_sides):
    # A doorway (x in [12, 19]) in a wall y = 15: two occlusion edges. The target is next to
    # the left jamb but heads for the right one.
    segs = np.concatenate(
        [box_sides((0, 0), (30, 30)), [[[0.0, 15.0], [12.0, 15.0]], [[19.0, 15.0], [30.0, 15.0]]]]
    )
    scene = planar_scene_from_segments(
        segs, (15.0, 5.0), target=(13.0, 13.5), target_velocity=(1.2, 0.6), max_range=60.0
    )
    gaps = scene.planar.gaps
    assert np.count_nonzero(gaps.kind == GAP_OCCLUSION) == 2
    right = int(np.argmax(gaps.start[:, 0]))
    left = 1 - right
    target = np.array([13.0, 13.5])
    assert np.linalg.norm(gaps.start[left] - target) < np.linalg.norm(gaps.start[right] - target)
    p_vantage = act("vantage2d", scene).terms.gaps.prob
    p_sde = act("sde2d", scene).terms.gaps.prob
    assert p_vantage[right] > p_vantage[left]
    assert p_sde[left] > p_sde[right]  # SDE weighs the closer edge (fig. 3.14 a)


def test_fov_edge_turns_the_body(planar_scene_from_segments, box_sides):
    # 180 deg FoV facing +x; the target near the left FoV edge moving further left.
    scene = planar_scene_from_segments(
        box_sides((-20, -20), (20, 20)),
        (0.0, 0.0),
        target=(1.0, 4.0),
        target_velocity=(-0.8, 0.0),
        fov=math.pi,
        max_range=8.0,
    )
    assert np.count_nonzero(scene.planar.gaps.kind == GAP_FOV) == 2
    out = act("vantage2d", scene)
    assert 0 < out.yaw_rate <= 1.5
    mirrored = planar_scene_from_segments(
        box_sides((-20, -20), (20, 20)),
        (0.0, 0.0),
        target=(1.0, -4.0),
        target_velocity=(-0.8, 0.0),
        fov=math.pi,
        max_range=8.0,
    )
    assert act("vantage2d", mirrored).yaw_rate == pytest.approx(-out.yaw_rate)


def test_omnidirectional_tracker_never_yaws(room):
    assert act("vantage2d", room(open_exit=True)).yaw_rate == 0.0


def test_range_edge_pulls_towards_a_receding_target(planar_scene_from_segments):
    # Open space: one range gap all round; the target 6 m away receding at 1 m/s, D_max = 8.
    scene = planar_scene_from_segments(
        np.zeros((0, 2, 2)),
        (0.0, 0.0),
        target=(6.0, 0.0),
        target_velocity=(1.0, 0.0),
        max_range=8.0,
    )
    assert list(scene.planar.gaps.kind) == [GAP_RANGE]
    out = act("vantage2d", scene)
    assert out.velocity[0] > 0 and abs(out.velocity[1]) < 1e-9
    still = planar_scene_from_segments(
        np.zeros((0, 2, 2)), (0.0, 0.0), target=(6.0, 0.0), max_range=8.0
    )
    np.testing.assert_allclose(act("vantage2d", still).velocity, 0.0)


def test_obstacle_avoidance_keeps_clearance(planar_scene_from_segments, box_sides):
    # The tracker 0.92 m from the stub tip O_v, the target in D_R: the action along r_hat,
    # straight at O_v, would end 0.77 m from it and is cut by eq. 3.24 (s_r = 0.9 m) to the
    # best vertex of L.
    segs = np.concatenate([box_sides((0, 0), (40, 40)), [[[20.0, 0.0], [20.0, 15.0]]]])
    origin = np.array([19.4, 15.7])
    scene = planar_scene_from_segments(
        segs, origin, target=(20.3, 15.6), target_velocity=(0.0, -0.5), max_range=60.0
    )
    tip = int(np.argmax(scene.planar.gaps.start[:, 1]))
    ctx = TrackerContext(max_speed=1.5, radius=0.9, dt=DT)
    out = make_tracker("vantage2d", ctx, {}).act(scene, DT)
    d = out.terms
    assert d.gaps.mode[tip] == 1 and d.gaps.prob[tip] > 0.5
    assert d.constraint.active == ("vertex",)
    assert np.linalg.norm(d.constraint.request) == pytest.approx(1.5)
    step = out.velocity[:2] * DT
    clearance = np.min(np.linalg.norm(scene.planar.obstacle_points - (origin + step), axis=1))
    assert clearance >= 0.9 - sagitta(1.5 * DT, 0.9)
    assert out.velocity[:2] @ d.constraint.request > 0  # still lowers the linearised risk


def test_lost_target_recovery_sequence(single_edge):
    seen = single_edge(3.0, e=0.5, target_velocity=(0.5, -0.2))
    lost = single_edge(3.0, e=0.5, tracked=False)
    for name, swing in (("vantage2d", True), ("sde2d", True), ("servo2d", False)):
        tracker = make_tracker(name, CTX, {"recovery_steps": 2} if swing else {})
        tracker.act(seen, DT)
        first = tracker.act(lost, DT)
        assert first.mode == MODE_RECOVER
        assert first.terms.recovery.phase == ("swing" if swing else "last_seen")
        assert np.linalg.norm(first.velocity) == pytest.approx(1.5)
        if swing:
            tracker.act(lost, DT)
            assert tracker.act(lost, DT).terms.recovery.phase == "last_seen"
        tracker.reset()
        assert tracker.act(lost, DT).mode == MODE_IDLE


def test_trackers_are_deterministic(room):
    for name in ("vantage2d", "sde2d", "servo2d"):
        a = act(name, room(open_exit=True))
        b = act(name, room(open_exit=True))
        np.testing.assert_array_equal(a.velocity, b.velocity)
        assert a.yaw_rate == b.yaw_rate


def test_tracker_needs_the_planar_slice(room):
    scene = room(open_exit=True)
    no_slice = LocalScene(
        scene.tracker, scene.planes, scene.range_surface, scene.obstacle_points, scene.target
    )
    for name in ("vantage2d", "sde2d", "servo2d"):
        with pytest.raises(ValueError, match="planar"):
            act(name, no_slice)


def _raw_scene(polygon, starts, ends, kinds, sides, points, target, velocity, fov, heading):
    o = np.zeros(2)
    gaps = GapEdges(
        np.asarray(starts, float).reshape(-1, 2),
        np.asarray(ends, float).reshape(-1, 2),
        np.asarray(kinds, np.int8),
        np.asarray(sides, np.int8),
    )
    k = len(polygon)
    planar = PlanarScene(
        origin=o,
        heading=heading,
        angles=np.linspace(-math.pi, math.pi, k) if k else np.zeros(0),
        ranges=np.linalg.norm(np.asarray(polygon, float).reshape(-1, 2), axis=1),
        polygon=np.asarray(polygon, float).reshape(-1, 2),
        is_obstacle=np.ones(k, bool),
        gaps=gaps,
        obstacle_vertices=gaps.start[gaps.kind == GAP_OCCLUSION],
        obstacle_points=np.asarray(points, float).reshape(-1, 2),
        max_range=10.0,
        fov=fov,
    )
    est = TargetEstimate(
        True, True, np.r_[target, 1.5], np.r_[velocity, 0.0], 0.1, 0, np.r_[target, 1.5]
    )
    return LocalScene(
        TrackerState(np.array([0.0, 0.0, 1.5]), np.zeros(3), heading),
        OcclusionPlanes.empty(),
        RangeSurface(np.zeros((1, 1), bool), np.zeros((0, 3)), 0.0, 10.0),
        np.zeros((0, 3)),
        est,
        planar,
    )


coord = st.floats(-6.0, 6.0, allow_nan=False)
point = st.tuples(coord, coord)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    polygon=st.lists(point, min_size=0, max_size=7),
    gaps=st.lists(
        st.tuples(
            point,
            point,
            st.sampled_from([GAP_OCCLUSION, GAP_RANGE, GAP_FOV]),
            st.sampled_from([-1, 0, 1]),
        ),
        max_size=5,
    ),
    points=st.lists(point, max_size=8),
    target=point,
    velocity=st.tuples(st.floats(-2, 2), st.floats(-2, 2)),
    fov=st.sampled_from([2 * math.pi, math.pi, 0.5]),
    heading=st.floats(-math.pi, math.pi),
    name=st.sampled_from(["vantage2d", "sde2d", "servo2d"]),
)
def test_degenerate_scenes_give_finite_bounded_actions(
    polygon, gaps, points, target, velocity, fov, heading, name
):
    """Self-intersecting, collinear, empty polygons; zero-length gaps; gaps at the tracker."""
    scene = _raw_scene(
        polygon,
        [g[0] for g in gaps],
        [g[1] for g in gaps],
        [g[2] for g in gaps],
        [g[3] for g in gaps],
        points,
        np.array(target),
        np.array(velocity),
        fov,
        heading,
    )
    out = act(name, scene)
    assert out.velocity.shape == (3,) and np.all(np.isfinite(out.velocity))
    assert out.velocity[2] == 0.0
    assert np.linalg.norm(out.velocity) <= CTX.max_speed * (1 + 1e-9)
    assert math.isfinite(out.yaw_rate) and abs(out.yaw_rate) <= 1.5 + 1e-9


@settings(
    max_examples=15, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    segs=st.lists(st.tuples(point, point), min_size=1, max_size=6),
    target=point,
    velocity=st.tuples(st.floats(-1.5, 1.5), st.floats(-1.5, 1.5)),
)
def test_cast_scenes_give_bounded_actions(planar_scene_from_segments, segs, target, velocity):
    scene = planar_scene_from_segments(
        np.array(segs, float) + 0.01,
        (0.0, 0.0),
        target=target,
        target_velocity=velocity,
        max_range=12.0,
        n_rays=180,
    )
    for name in ("vantage2d", "sde2d"):
        out = act(name, scene)
        assert np.all(np.isfinite(out.velocity))
        assert np.linalg.norm(out.velocity) <= CTX.max_speed * (1 + 1e-9)
        if name == "vantage2d":
            d = out.terms
            assert np.all(d.gaps.prob >= 0) and d.gaps.prob.sum() <= 1 + 1e-9
