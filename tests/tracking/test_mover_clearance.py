"""The clearance of eq. 3.24 in a tracked obstacle's moving frame (``mover_clearance``,
:func:`~aerial_vantage.tracking.clearance.movers_feasible`), and its relaxation when the
tracker is caught between a mover and a wall."""

from __future__ import annotations

import numpy as np

from aerial_vantage.perception.scene import MovingObstacles
from aerial_vantage.tracking.clearance import (
    movers_feasible,
    nearest_after_step,
    obstacle_feasible,
)
from aerial_vantage.tracking.constraints import EmergencyParams, choose_action

PARAMS = EmergencyParams(clearance=1.0, ground_clearance=2.0, ceiling=50.0)
S_R = 0.6 + 1.0  # the tracker's radius and the clearance


def choose(v, x, pts, params=PARAMS, **kw):
    return choose_action(
        v, x, pts, max_speed=3.0, max_accel=8.0, radius=0.6, params=params, dt=0.1, **kw
    )


def face(centre, normal_axis: int, half: float = 0.5, n: int = 5) -> np.ndarray:
    """(n*n, 3) points of a square face of side 2*half about ``centre``, normal to the axis."""
    u = np.linspace(-half, half, n)
    a, b = np.meshgrid(u, u)
    grid = np.zeros((a.size, 3))
    other = [i for i in range(3) if i != normal_axis]
    grid[:, other[0]], grid[:, other[1]] = a.ravel(), b.ravel()
    return grid + np.asarray(centre, dtype=np.float64)


def mover(points: np.ndarray, velocity) -> MovingObstacles:
    v = np.asarray(velocity, dtype=np.float64)[None, :]
    return MovingObstacles(
        points.mean(axis=0)[None, :], v, points, np.zeros(len(points), dtype=np.int64)
    )


def test_the_mover_s_clearance_is_the_obstacle_region_in_its_moving_frame():
    """A box face 1.8 m ahead (+x), inside s_r + s_b: hovering keeps the distance to its
    returns as they stand, so the static region allows it; coming on at 1.5 m/s, its frame
    does not, and backing off at its speed keeps the distance in its frame. A mover going
    away leaves hovering feasible."""
    x = np.array([0.0, 0.0, 10.0])
    pts = face(x + [1.8, 0.0, 0.0], 0)
    hover, back = np.zeros((1, 3)), np.array([[-1.5, 0.0, 0.0]])
    assert obstacle_feasible(hover, x, pts, S_R, 8.0, 0.1)[0]
    coming = mover(pts, [-1.5, 0.0, 0.0])
    assert not movers_feasible(hover, x, coming, S_R, 8.0, 0.1)[0]
    assert movers_feasible(back, x, coming, S_R, 8.0, 0.1)[0]
    np.testing.assert_array_equal(
        movers_feasible(np.vstack([hover, back]), x, coming, S_R, 8.0, 0.1),
        obstacle_feasible(np.vstack([hover, back]) + [1.5, 0.0, 0.0], x, pts, S_R, 8.0, 0.1),
    )
    assert movers_feasible(hover, x, mover(pts, [1.5, 0.0, 0.0]), S_R, 8.0, 0.1)[0]


def test_a_tracker_hovering_in_a_mover_s_path_moves_off_and_without_the_clearance_stays():
    """A hover request with a mover 1.85 m off coming at 1.5 m/s (hovering would end the
    step 1.7 m from it, under s_r + s_b = 1.6 + 1.5^2 / 16 m): the request is refused
    ("mover") and the tracker moves off, its step feasible in the mover's frame. With
    ``mover_clearance = 0`` (the thesis' rule: returns as they stand) it hovers on."""
    x = np.array([0.0, 0.0, 10.0])
    pts = face(x + [1.85, 0.0, 0.0], 0)
    coming = mover(pts, [-1.5, 0.0, 0.0])
    out = choose(np.zeros(3), x, pts, movers=coming)
    assert "mover" in out.active
    assert out.velocity[0] < -0.5, "it moves off ahead of the mover"
    assert movers_feasible(out.velocity[None], x, coming, S_R, 8.0, 0.1)[0]
    assert np.linalg.norm(out.velocity) <= 3.0 + 1e-9
    thesis = EmergencyParams(clearance=1.0, ground_clearance=2.0, ceiling=50.0, mover_clearance=0)
    still = choose(np.zeros(3), x, pts, params=thesis, movers=coming)
    np.testing.assert_array_equal(still.velocity, np.zeros(3))
    assert still.active == ()


def test_caught_between_a_mover_and_a_wall_the_tracker_slides_out_of_the_gap():
    """A wall 1.3 m to one side (-y), a mover's face 1.3 m to the other closing at 1 m/s:
    the static region leaves only hovering (every move gets nearer some return), and
    hovering lets the mover come on. The choice relaxes eq. 3.24 to the step that ends
    farthest from every return, braking included: along the gap, not into either side, and
    not standing still."""
    x = np.array([0.0, 0.0, 10.0])
    wall = face(x + [0.0, -1.3, 0.0], 1, half=3.0, n=13)
    face_ = face(x + [0.0, 1.3, 0.0], 1, half=0.5, n=5)
    coming = mover(face_, [0.0, -1.0, 0.0])
    pts = np.vstack([wall, face_])
    out = choose(np.array([0.0, 2.0, 0.0]), x, pts, movers=coming)
    assert {"clearance", "mover"} <= set(out.active)
    v = out.velocity
    assert np.linalg.norm(v) > 0.5
    assert abs(v[1]) < np.hypot(v[0], v[2]), "mostly along the gap"
    gaps = nearest_after_step(np.vstack([v, np.zeros(3)]), x, pts, coming, 5.0, 8.0, 0.1)
    assert gaps[0] > gaps[1], "it ends farther from everything than hovering"
    # hovering is the only move the static region allows here
    ring = np.vstack([np.zeros(3), 1.0 * np.eye(3), -1.0 * np.eye(3)])
    np.testing.assert_array_equal(
        obstacle_feasible(ring, x, pts, S_R, 8.0, 0.1), [True] + [False] * 6
    )
