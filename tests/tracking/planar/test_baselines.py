"""The planar baselines of section 3.4.3: SDE risk and weights, the visual servo."""

from __future__ import annotations

import math

import numpy as np
import pytest

from aerial_vantage.errors import UserError
from aerial_vantage.tracking import make_tracker
from aerial_vantage.tracking.planar.baselines import SDE_EPS, sde_gradient, sde_risk, sde_weights
from aerial_vantage.tracking.registry import TrackerContext

CTX = TrackerContext(max_speed=1.5, radius=0.6, dt=0.1)


def test_sde_risk_and_gradient_by_hand():
    # r = 4, e = 2: phi = 4; -grad = 2 r / e^2 r_hat + 2 r^2 / e^3 n_hat = 2 r_hat + 4 n_hat.
    np.testing.assert_allclose(sde_risk([4.0], [2.0]), [4.0])
    g = sde_gradient([4.0], [2.0], [[1.0, 0.0]], [[0.0, -1.0]])
    np.testing.assert_allclose(g, [[2.0, -4.0]])
    # The floor keeps a target on the edge finite.
    assert np.isfinite(sde_risk([4.0], [0.0])).all()
    np.testing.assert_allclose(sde_risk([1.0], [0.0]), [1.0 / SDE_EPS**2])


def test_sde_weights_favour_the_closer_edge():
    np.testing.assert_allclose(sde_weights([1.0, 3.0]), [0.75, 0.25])
    assert sde_weights(np.zeros(0)).shape == (0,)


def test_servo_stops_at_the_standoff(planar_scene_from_segments, box_sides):
    room = box_sides((-10, -10), (10, 10))
    far = planar_scene_from_segments(room, (0.0, 0.0), target=(5.0, 0.0))
    near = planar_scene_from_segments(room, (0.0, 0.0), target=(1.5, 0.0))
    mid = planar_scene_from_segments(room, (0.0, 0.0), target=(2.5, 0.0))
    servo = make_tracker("servo2d", CTX, {})
    np.testing.assert_allclose(servo.act(far, 0.1).velocity, [1.5, 0.0, 0.0])
    np.testing.assert_allclose(servo.act(near, 0.1).velocity, 0.0)
    np.testing.assert_allclose(servo.act(mid, 0.1).velocity, [0.5, 0.0, 0.0])  # gain (d - standoff)


def test_servo_turns_a_limited_fov_onto_the_target(planar_scene_from_segments, box_sides):
    scene = planar_scene_from_segments(
        box_sides((-10, -10), (10, 10)), (0.0, 0.0), target=(3.0, 3.0), fov=math.pi, max_range=8.0
    )
    out = make_tracker("servo2d", CTX, {"max_yaw_rate": 2.0}).act(scene, 0.1)
    assert out.yaw_rate == pytest.approx(2.0)  # (pi/4) / 0.1 clipped to the bound


def test_sde_moves_in_the_open_room(planar_scene_from_segments):
    segs = np.array(
        [
            [[-6, -6], [6, -6]],
            [[6, -6], [6, 6]],
            [[-6, 6], [-6, -6]],
            [[-6, 6], [-1.2, 6]],
            [[1.2, 6], [6, 6]],
        ],
        dtype=float,
    )
    scene = planar_scene_from_segments(segs, (-2.0, -4.0), target=(0.5, 5.0), max_range=30.0)
    out = make_tracker("sde2d", CTX, {}).act(scene, 0.1)
    d = out.terms
    assert np.all(np.isfinite(out.velocity)) and np.linalg.norm(out.velocity) > 0.1
    np.testing.assert_allclose(d.gaps.prob.sum(), 1.0)
    np.testing.assert_array_equal(d.v_star, d.gaps.prob @ d.gaps.action)
    # The SDE is the target's distance to the nearest escape edge: here its nearer jamb O_v.
    starts = scene.planar.gaps.start[scene.planar.gaps.kind == 0]
    assert d.sde == pytest.approx(np.min(np.linalg.norm(starts - [0.5, 5.0], axis=1)))


def test_bad_parameters_are_user_errors():
    with pytest.raises(UserError, match="standoff"):
        make_tracker("servo2d", CTX, {"standoff": -1.0})
    with pytest.raises(UserError, match="unknown parameter"):
        make_tracker("sde2d", CTX, {"sigma": 0.3})
    with pytest.raises(UserError, match="must be a number"):
        make_tracker("vantage2d", CTX, {"sigma": "wide"})
