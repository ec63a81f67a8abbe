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


def test_planar_search_sweeps_the_gap_nearest_to_the_dead_reckoned_target(
    planar_scene_from_segments,
):
    """search_time > 0: at P without the target, the recovery velocity about the vertex of
    the occlusion gap nearest to P + v_T t (v_T capped at V), then back to stopping at P."""
    segs = np.array([[[20.0, 0.0], [20.0, 15.0]]])
    scene = planar_scene_from_segments(segs, (15.0, 10.0), target=(21.0, 17.0), max_range=40)
    rec = PlanarRecovery(swing_steps=0, arrive_tolerance=0.5, search_time=0.3)
    rec.observe(scene.planar, [21.0, 17.0], velocity=[4.0, 0.0])  # 4 m/s: capped at V = 1
    p = np.array([21.0, 17.0])
    vertex = scene.planar.gaps.start[0]
    t = 0.0
    for _ in range(3):
        v, phase = rec.velocity(p, 1.0, scene.planar, 0.1)
        assert phase == "search"
        predicted = p + np.array([1.0, 0.0]) * t
        np.testing.assert_allclose(rec.aim, predicted)
        np.testing.assert_allclose(v, recovery_velocity(p, vertex, predicted, 1.0))
        t += 0.1
    assert rec.velocity(p, 1.0, scene.planar, 0.1)[1] == "done"  # 0.3 s of search, then stop
    assert np.array_equal(rec.aim, p)


def test_planar_search_without_gaps_heads_for_the_dead_reckoned_target(
    planar_scene_from_segments,
):
    bare = planar_scene_from_segments(np.zeros((0, 2, 2)), (0.0, 0.0), max_range=40)
    rec = PlanarRecovery(swing_steps=0, arrive_tolerance=0.5, search_time=5.0)
    rec.observe(bare.planar, [0.0, 0.0], velocity=[0.0, 1.0])
    rec.velocity([0.0, 0.0], 2.0, bare.planar, 1.0)  # t = 0: P_hat = P, at hand
    v, phase = rec.velocity([0.0, 0.0], 2.0, bare.planar, 1.0)  # t = 1 s: P_hat = (0, 1)
    assert phase == "search"
    np.testing.assert_allclose(v, [0.0, 2.0])
    # Without a search time the tracker stops at P (section 3.6.3).
    plain = PlanarRecovery(swing_steps=0, arrive_tolerance=0.5)
    plain.observe(bare.planar, [0.0, 0.0], velocity=[0.0, 1.0])
    assert plain.velocity([0.0, 0.0], 2.0, bare.planar, 1.0)[1] == "done"


@pytest.mark.parametrize("tracker", ["vantage2d", "sde2d", "servo2d"])
def test_every_planar_tracker_takes_the_search_time(tracker):
    from aerial_vantage.errors import UserError
    from aerial_vantage.tracking.registry import TrackerContext, make_tracker

    ctx = TrackerContext(max_speed=1.5)
    assert make_tracker(tracker, ctx, {"search_time": 5.0}).recovery.search_time == 5.0
    with pytest.raises(UserError, match="search_time"):
        make_tracker(tracker, ctx, {"search_time": -1.0})


def test_a_limited_fov_with_nowhere_to_go_sweeps_round_starting_towards_the_target(
    planar_scene_from_segments,
):
    """sweep: at P with the target lost (phase "done"), a FoV narrower than the full turn
    turns at the yaw bound, the short way towards the aim first, and keeps that direction
    past it; while flying, and without ``sweep``, it turns towards the aim and holds there;
    a full-turn FoV does not turn; never seen, it sweeps counter-clockwise."""
    bare = planar_scene_from_segments(np.zeros((0, 2, 2)), (0.0, 0.0), max_range=40)
    half = math.pi
    rec = PlanarRecovery(swing_steps=0, arrive_tolerance=0.5, sweep=True)
    rec.observe(bare.planar, [0.1, -0.2], velocity=[0.0, 0.0])  # P at hand, clockwise of x
    v, phase = rec.velocity([0.0, 0.0], 1.5, bare.planar, 0.1)
    assert phase == "done" and not v.any()
    assert rec.yaw_rate([0.0, 0.0], 0.0, half, phase, 1.5, 0.1) == -1.5
    # Past the aim (now counter-clockwise of the heading) it keeps turning clockwise.
    assert rec.yaw_rate([0.0, 0.0], -2.0, half, phase, 1.5, 0.1) == -1.5
    assert rec.yaw_rate([0.0, 0.0], 0.0, 2 * math.pi, phase, 1.5, 0.1) == 0.0
    # Without the sweep it holds on the aim: half the bearing error a step.
    hold = PlanarRecovery(swing_steps=0, arrive_tolerance=0.5)
    hold.observe(bare.planar, [0.1, -0.2], velocity=[0.0, 0.0])
    hold.velocity([0.0, 0.0], 1.5, bare.planar, 0.1)
    error = math.atan2(-0.2, 0.1) + 1.2
    assert hold.yaw_rate([0.0, 0.0], -1.2, half, "done", 1.5, 0.1) == pytest.approx(5 * error)
    # Flying (the swing, the way to P), it turns towards the aim, sweep or not.
    far = PlanarRecovery(swing_steps=0, arrive_tolerance=0.5, sweep=True)
    far.observe(bare.planar, [10.0, 0.1], velocity=[0.0, 0.0])
    phase = far.velocity([0.0, 0.0], 1.5, bare.planar, 0.1)[1]
    assert phase == "last_seen"
    assert far.yaw_rate([0.0, 0.0], 0.0, half, phase, 1.5, 0.1) == pytest.approx(0.05, rel=1e-3)
    # Never seen: nothing to aim at, a counter-clockwise sweep.
    blind = PlanarRecovery(swing_steps=0, arrive_tolerance=0.5, sweep=True)
    phase = blind.velocity([0.0, 0.0], 1.5, bare.planar, 0.1)[1]
    assert blind.yaw_rate([0.0, 0.0], 0.3, half, phase, 1.5, 0.1) == 1.5
    # A new sighting forgets the direction of the last sweep.
    rec.observe(bare.planar, [0.1, 0.2], velocity=[0.0, 0.0])
    phase = rec.velocity([0.0, 0.0], 1.5, bare.planar, 0.1)[1]
    assert rec.yaw_rate([0.0, 0.0], 0.0, half, phase, 1.5, 0.1) == 1.5


@pytest.mark.parametrize("tracker", ["vantage2d", "sde2d", "servo2d"])
def test_every_planar_tracker_sweeps_by_default_and_takes_the_switch(tracker):
    from aerial_vantage.errors import UserError
    from aerial_vantage.tracking.registry import TrackerContext, make_tracker

    ctx = TrackerContext(max_speed=1.5)
    assert make_tracker(tracker, ctx, {}).recovery.sweep is True
    assert make_tracker(tracker, ctx, {"sweep": False}).recovery.sweep is False
    with pytest.raises(UserError, match="sweep"):
        make_tracker(tracker, ctx, {"sweep": "sometimes"})
