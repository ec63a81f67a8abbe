"""Local target recovery (section 3.6.3), and the servo baseline using it and the constraints."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import planes_from_edges

from aerial_vantage.errors import UserError
from aerial_vantage.perception.scene import (
    LocalScene,
    OcclusionPlanes,
    RangeSurface,
    TargetEstimate,
    TrackerState,
)
from aerial_vantage.tracking.base import MODE_IDLE, MODE_RECOVER, MODE_TRACK
from aerial_vantage.tracking.recovery import (
    PHASE_BAND,
    PHASE_LAST_SEEN,
    PHASE_SEARCH,
    PHASE_STOPPED,
    PHASE_SWING,
    PHASE_UNKNOWN,
    TargetRecovery,
    band_recovery_velocity,
    nearest_edge_plane,
    recovery_velocity,
)
from aerial_vantage.tracking.registry import TrackerContext, make_tracker

CTX = TrackerContext(max_speed=5.0)
NONE = RangeSurface(np.zeros((2, 2), bool), np.zeros((0, 3)), 0.0, 60.0)
X = np.array([0.0, 0.0, 5.0])
PLANES = planes_from_edges(
    X,
    [(10.0, -5.0, 5.0), (-20.0, 30.0, 5.0)],
    [(10.0, 5.0, 5.0), (-20.0, 40.0, 5.0)],
    hidden=[(10, 0, 0), (-20, 35, 0)],
)


def scene(q, tracked=True, x=X, obstacles=None, v=(0.0, 0.0, 0.0)) -> LocalScene:
    q = np.asarray(q, dtype=float)
    est = TargetEstimate(tracked, tracked, q, np.asarray(v, float), 0.5, 0 if tracked else 9, q)
    pts = np.zeros((0, 3)) if obstacles is None else np.asarray(obstacles, float)
    return LocalScene(TrackerState(np.asarray(x, float), np.zeros(3)), PLANES, NONE, pts, est)


def test_recovery_velocity_hand_values():
    # r = 10, r' = 10: v = (10 x + 10 z) / sqrt(200) V
    v = recovery_velocity(np.zeros(3), [10.0, 0, 0], [0, 0, 1.0], 10.0, 5.0)
    np.testing.assert_allclose(v, [5 / np.sqrt(2), 0, 5 / np.sqrt(2)])
    # r' = 0: swinging does not help, straight to O
    np.testing.assert_allclose(
        recovery_velocity(np.zeros(3), [0, 3.0, 0], [0, 0, 1.0], 0.0, 5.0), [0, 5.0, 0]
    )
    np.testing.assert_allclose(
        recovery_velocity(np.zeros(3), np.zeros(3), [0, 0, 1.0], 0.0, 5.0), 0.0
    )


def test_nearest_edge_plane():
    assert nearest_edge_plane(PLANES, np.array([12.0, 1.0, 6.0])) == 0
    assert nearest_edge_plane(PLANES, np.array([-21.0, 36.0, 6.0])) == 1
    assert nearest_edge_plane(OcclusionPlanes.empty(), np.zeros(3)) == -1
    assert nearest_edge_plane(PLANES, np.full(3, np.nan)) == -1


def test_two_step_strategy():
    rec = TargetRecovery(max_speed=5.0, steps=2)
    q = np.array([14.0, 1.0, 7.0])
    rec.observe(scene(q), dominant=0)
    o_point = np.array([10.0, 1.0, 5.0])  # nearest point of B_e to q
    lost = scene(q, tracked=False)
    first = rec.act(lost, 0.1)
    assert first.phase == PHASE_SWING
    expected = recovery_velocity(X, o_point, PLANES.n_hat[0], np.linalg.norm(q - o_point), 5.0)
    np.testing.assert_allclose(first.velocity, expected)
    assert expected[2] > 0  # +n̂ here is up: swing G down to look behind the edge
    assert rec.act(lost, 0.1).phase == PHASE_SWING
    third = rec.act(lost, 0.1)
    assert third.phase == PHASE_LAST_SEEN
    np.testing.assert_allclose(third.velocity, (q - X) / np.linalg.norm(q - X) * 5.0)
    # arriving: no overshoot, then the search stops
    near = scene(q, tracked=False, x=q - np.array([0.2, 0.0, 0.0]))
    assert rec.act(near, 0.1).phase == PHASE_STOPPED
    closer = scene(q, tracked=False, x=q - np.array([0.8, 0.0, 0.0]))
    np.testing.assert_allclose(rec.act(closer, 0.1).velocity, [5.0, 0, 0])
    rec.observe(scene(q), dominant=0)
    assert rec.act(lost, 0.1).phase == PHASE_SWING  # seen again: the count restarts


def test_without_escape_plane_goes_to_last_seen_and_without_target_idles():
    rec = TargetRecovery(max_speed=5.0, steps=3)
    q = np.array([0.0, 20.0, 5.0])
    rec.observe(scene(q), dominant=-1)
    assert rec.act(scene(q, tracked=False), 0.1).phase == PHASE_LAST_SEEN
    fresh = TargetRecovery(max_speed=5.0, steps=3)
    never = LocalScene(
        TrackerState(X, np.zeros(3)), PLANES, NONE, np.zeros((0, 3)), TargetEstimate.unknown()
    )
    out = fresh.act(never, 0.1)
    assert out.phase == PHASE_UNKNOWN
    np.testing.assert_array_equal(out.velocity, 0.0)


def test_servo_pursues_with_standoff_and_recovers():
    servo = make_tracker("servo", CTX, {"standoff": 6.0, "recovery_steps": 1})
    out = servo.act(scene((20.0, 0.0, 5.0)), 0.1)
    assert out.mode == MODE_TRACK
    np.testing.assert_allclose(out.velocity, [5.0, 0.0, 0.0])
    assert np.isfinite(out.terms.sde)
    assert np.linalg.norm(servo.act(scene((3.0, 0.0, 5.0)), 0.1).velocity) == 0.0
    q = np.array([14.0, 1.0, 7.0])
    servo.act(scene(q), 0.1)
    out = servo.act(scene(q, tracked=False), 0.1)
    assert out.mode == MODE_RECOVER and out.terms.recovery.phase == PHASE_SWING
    o_point = np.array([10.0, 1.0, 5.0])
    expected = recovery_velocity(X, o_point, PLANES.n_hat[0], np.linalg.norm(q - o_point), 5.0)
    np.testing.assert_allclose(out.velocity, expected)
    assert servo.act(scene(q, tracked=False), 0.1).terms.recovery.phase == PHASE_LAST_SEEN
    servo.reset()
    never = LocalScene(
        TrackerState(X, np.zeros(3)), PLANES, NONE, np.zeros((0, 3)), TargetEstimate.unknown()
    )
    assert servo.act(never, 0.1).mode == MODE_IDLE


def test_servo_respects_the_shared_constraints():
    servo = make_tracker("servo", CTX)
    wall = np.array([[1.5, y, z] for y in np.linspace(-2, 2, 9) for z in np.linspace(3, 7, 9)])
    out = servo.act(scene((20.0, 0.0, 5.0), obstacles=wall), 0.1)
    assert out.terms.constraint.constrained and "clearance" in out.terms.constraint.active
    assert out.velocity[0] < 5.0
    with pytest.raises(UserError, match="unknown parameter"):
        make_tracker("servo", CTX, {"stand_off": 3.0})


def test_the_search_looks_behind_the_gap_nearest_to_the_dead_reckoned_target():
    """search_time > 0: at P without the target, the recovery velocity towards the plane
    whose B_e is nearest to P + v_T t (t since the loss), then hovering after search_time."""
    q = np.array([-5.0, 20.0, 5.0])  # last seen, heading for the second plane's edge
    v_t = np.array([-3.0, 3.0, 0.0])
    rec = TargetRecovery(max_speed=5.0, steps=0, search_time=0.5)
    rec.observe(scene(q, v=v_t), dominant=-1)
    at_p = scene(q, tracked=False, x=q)  # the tracker is already at P
    lost_time = 0.0
    for _ in range(5):
        out = rec.act(at_p, 0.1)
        assert out.phase == PHASE_SEARCH
        predicted = q + v_t * lost_time
        np.testing.assert_allclose(out.terms.predicted, predicted)
        k = nearest_edge_plane(PLANES, predicted)
        assert k == 1
        a, b = PLANES.edge_start[1], PLANES.edge_end[1]
        s_ = np.clip((predicted - a) @ (b - a) / ((b - a) @ (b - a)), 0, 1)
        o_point = a + s_ * (b - a)
        expected = recovery_velocity(
            q, o_point, PLANES.n_hat[1], np.linalg.norm(predicted - o_point), 5.0
        )
        np.testing.assert_allclose(out.velocity, expected, atol=1e-12)
        lost_time += 0.1
    assert rec.act(at_p, 0.1).phase == PHASE_STOPPED  # 0.5 s of search, then hover


def test_without_a_search_time_the_tracker_hovers_at_the_last_seen_position():
    q = np.array([-5.0, 20.0, 5.0])
    rec = TargetRecovery(max_speed=5.0, steps=0)
    rec.observe(scene(q, v=(-3.0, 3.0, 0.0)), dominant=-1)
    out = rec.act(scene(q, tracked=False, x=q), 0.1)
    assert out.phase == PHASE_STOPPED and not np.any(out.velocity)


def test_the_search_caps_the_target_speed_at_v_and_flies_to_it_without_planes():
    rec = TargetRecovery(max_speed=2.0, steps=0, search_time=10.0)
    q = np.array([0.0, 0.0, 5.0])
    rec.observe(scene(q, v=(8.0, 0.0, 0.0)), dominant=-1)  # 8 m/s estimated: capped at V
    empty = LocalScene(
        TrackerState(q.copy(), np.zeros(3)),
        OcclusionPlanes.empty(),
        NONE,
        np.zeros((0, 3)),
        TargetEstimate(False, False, q, np.zeros(3), 0.5, 9, q),
    )
    rec.act(empty, 0.5)
    out = rec.act(empty, 0.5)  # 0.5 s after the loss: P_hat = P + (2, 0, 0) * 0.5
    np.testing.assert_allclose(out.terms.predicted, [1.0, 0.0, 5.0])
    np.testing.assert_allclose(out.velocity, [2.0, 0.0, 0.0])


@pytest.mark.parametrize("tracker", ["vantage", "sde", "servo"])
def test_every_3d_tracker_takes_the_search_time(tracker):
    assert make_tracker(tracker, CTX, {"search_time": 5.0}).recovery.search_time == 5.0
    with pytest.raises(UserError, match="search_time"):
        make_tracker(tracker, CTX, {"search_time": -1.0})


def _elevation(x, q):
    rel = np.asarray(q, float) - np.asarray(x, float)
    return np.arctan2(rel[2], np.hypot(rel[0], rel[1]))


BAND = (np.radians(-60.0), np.radians(30.0))


@pytest.mark.parametrize(
    "q, sign", [((2.0, 0.0, -3.0), +1.0), ((4.0, 1.0, 3.0), -1.0), ((8.0, 0.0, -1.0), 0.0)]
)
def test_band_recovery_turns_the_band_back_over_the_predicted_target(q, sign):
    """Below the band (shrunk by the margin) the tracker moves down and away along -ê, above
    it up and towards along +ê, at V and perpendicular to the line of sight; inside it, no
    band recovery."""
    x = np.zeros(3)
    v = band_recovery_velocity(x, q, *BAND, 0.1, 3.0)
    if sign == 0.0:
        assert v is None
        return
    assert np.linalg.norm(v) == pytest.approx(3.0)
    assert float(v @ np.asarray(q)) == pytest.approx(0.0, abs=1e-9)  # perpendicular to L
    after = _elevation(x + 0.1 * v, q)
    assert np.sign(after - _elevation(x, q)) == sign  # the elevation moves back to the band
    assert band_recovery_velocity(x, q, -np.pi / 2, np.pi / 2, 0.1, 3.0) is None


def test_a_target_lost_below_the_band_is_looked_for_by_the_band_recovery():
    """The target was last seen at the band's lower limit going down: no swing about the
    escape plane, the band recovery (its dead reckoning capped at the swing's duration);
    without a band, or with fov_margin 0, the two steps of sec. 3.6.3 as before."""
    x = np.array([0.0, 0.0, 10.0])
    q = np.array([3.0, 0.0, 10.0 - 3.0 * np.tan(np.radians(58.0))])  # at -58 deg
    v_t = np.array([0.0, 0.0, -1.0])

    def lost_after_seeing(rec):
        rec.observe(scene(q, x=x, v=v_t), dominant=0)
        return [rec.act(scene(q, tracked=False, x=x), 0.1) for _ in range(30)]

    band = lost_after_seeing(TargetRecovery(3.0, 10, elevation_limits=BAND, fov_margin=0.1))
    assert band[0].phase == PHASE_BAND and band[0].velocity[2] < 0  # down (and away)
    predicted = [a.terms.predicted for a in band]
    np.testing.assert_allclose(predicted[0], q)
    np.testing.assert_allclose(predicted[15], q + v_t * 1.0)  # 10 steps of 0.1 s at most
    assert [a.phase for a in lost_after_seeing(TargetRecovery(3.0, 10))][0] == PHASE_SWING
    off = TargetRecovery(3.0, 10, elevation_limits=BAND, fov_margin=0.0)
    assert lost_after_seeing(off)[0].phase == PHASE_SWING


def test_every_3d_tracker_shares_the_band_recovery():
    ctx = TrackerContext(max_speed=3.0, elevation_min=BAND[0], elevation_max=BAND[1])
    x = np.array([0.0, 0.0, 10.0])
    q = np.array([1.0, 0.0, 4.0])  # at -80 deg
    for name in ("vantage", "sde", "servo"):
        tracker = make_tracker(name, ctx)
        tracker.act(scene(q, x=x), 0.1)
        out = tracker.act(scene(q, tracked=False, x=x), 0.1)
        assert out.terms.recovery.phase == PHASE_BAND, name
        off = make_tracker(name, ctx, {"fov_margin": 0.0})
        off.act(scene(q, x=x), 0.1)
        assert off.act(scene(q, tracked=False, x=x), 0.1).terms.recovery.phase != PHASE_BAND
    with pytest.raises(UserError, match="fov_margin"):
        make_tracker("servo", ctx, {"fov_margin": -0.1})
