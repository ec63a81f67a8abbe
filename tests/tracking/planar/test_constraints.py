"""Section 3.6 constraints: braking distance, C of eq. 3.24, L = R - C, the vertex choice."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from aerial_vantage.perception.scene import GapEdges, PlanarScene
from aerial_vantage.tracking.planar.constraints import (
    POINT_QUAD_SEGS,
    QUAD_SEGS,
    STATUS_CLEARANCE,
    STATUS_FREE,
    STATUS_STAY,
    STATUS_VERTEX,
    best_vertex,
    braking_distance,
    constrain_action,
    feasible_region,
    fov_cone,
    obstacle_region,
    reachable_region,
    sagitta,
    visibility_region,
)


def scene_with_points(points, origin=(0.0, 0.0), polygon=None) -> PlanarScene:
    o = np.asarray(origin, float)
    if polygon is None:
        t = np.linspace(0, 2 * np.pi, 64, endpoint=False)
        polygon = o + 20.0 * np.column_stack([np.cos(t), np.sin(t)])
    return PlanarScene(
        origin=o,
        heading=0.0,
        angles=np.zeros(0),
        ranges=np.zeros(0),
        polygon=np.asarray(polygon, float),
        is_obstacle=np.zeros(len(polygon), bool),
        gaps=GapEdges.empty(),
        obstacle_vertices=np.zeros((0, 2)),
        obstacle_points=np.asarray(points, float).reshape(-1, 2),
        max_range=20.0,
    )


def wall(x: float, y0: float = -5.0, y1: float = 5.0, step: float = 0.02) -> np.ndarray:
    y = np.arange(y0, y1 + step / 2, step)
    return np.column_stack([np.full_like(y, x), y])


def test_braking_distance_by_hand():
    # v_b^2 / (2 a): approaching (2, 0) at 1 m/s with a = 2 -> 0.25 m; receding or sideways -> 0.
    s = braking_distance([[2.0, 0.0], [-2.0, 0.0], [0.0, 3.0], [0.0, 0.0]], [1.0, 0.0], 2.0)
    np.testing.assert_allclose(s, [0.25, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(braking_distance([[3.0, 4.0]], [3.0, 4.0], 5.0), [2.5])
    with pytest.raises(ValueError):
        braking_distance([[1.0, 0.0]], [1.0, 0.0, 0.0], 1.0)


def test_obstacle_region_contains_every_disc():
    # One point: the circumscribed 4*POINT_QUAD_SEGS-gon of radius s / cos(pi / n).
    n = 4 * POINT_QUAD_SEGS
    c = obstacle_region([[1.0, 2.0]], 0.5)
    outer = 0.5 / math.cos(math.pi / n)
    np.testing.assert_allclose(c.area, 0.5 * n * outer**2 * math.sin(2 * math.pi / n), rtol=1e-9)
    t = np.linspace(0, 2 * np.pi, 100)
    ring = np.column_stack([1 + 0.5 * np.cos(t), 2 + 0.5 * np.sin(t)])
    assert shapely.covers(c.buffer(1e-9), shapely.LineString(ring))
    assert obstacle_region(np.zeros((0, 2)), 0.5).is_empty


def test_reachable_region_is_the_inscribed_disc():
    r = reachable_region(2.0)
    n = 4 * QUAD_SEGS
    np.testing.assert_allclose(r.area, 0.5 * n * 4.0 * math.sin(2 * math.pi / n))
    assert reachable_region(0.0).is_empty


def test_feasible_region_cuts_the_wall_band():
    # A wall at x = 1 with clearance 0.5: the tracker's piece of L holds no point with
    # x > 0.5 (eq. 3.24); what is left behind the wall (x > 1.5) is a separate piece.
    L = feasible_region(2.0, wall(1.0), 0.5)
    parts = list(shapely.get_parts(L))
    home = [g for g in parts if g.contains(shapely.Point(0.0, 0.0))]
    assert len(home) == 1 and len(parts) == 2
    minx, _, maxx, _ = home[0].bounds
    assert maxx <= 0.5 + 1e-9
    assert minx == pytest.approx(-2.0, abs=1e-9)
    assert min(g.bounds[0] for g in parts if g is not home[0]) >= 1.5 - 1e-9
    np.testing.assert_allclose(
        feasible_region(2.0, np.zeros((0, 2)), 0.5).area, reachable_region(2.0).area
    )


def test_visibility_cuts_the_reachable_region():
    # A half-plane visibility wedge (FoV 180 deg facing +x): L lies in x >= 0.
    v = visibility_region([[0, 0], [0, -10], [10, -10], [10, 10], [0, 10]], [0, 0])
    L = feasible_region(1.0, np.zeros((0, 2)), 0.5, v)
    assert L.bounds[0] >= -1e-12
    assert visibility_region([[0, 0], [1, 1], [2, 2]], [0, 0]) is None  # zero area
    assert visibility_region([[0, 0], [1, 0]], [0, 0]) is None


def test_best_vertex_slides_along_the_wall():
    # Asking for (1, 0.3) towards a wall: the best vertex of L lies on the clearance line
    # (x = 0.5, moved in by at most the polygonisation, 0.5 / cos(pi / 16) - 0.5) with y > 0:
    # the linearised risk prefers it to staying put.
    L = feasible_region(2.0, wall(1.0), 0.5)
    dx, n = best_vertex([1.0, 0.3], L)
    assert n > 0
    outer = 0.5 / math.cos(math.pi / (4 * POINT_QUAD_SEGS))
    assert 1.0 - outer - 1e-9 <= dx[0] <= 0.5 and dx[1] > 0
    assert np.hypot(*dx) <= 2.0 + 1e-9
    # No vertex of the tracker's piece of L scores better on v* . dx.
    home = next(g for g in shapely.get_parts(L) if g.contains(shapely.Point(0.0, 0.0)))
    verts = shapely.get_coordinates(home)
    assert dx @ [1.0, 0.3] >= np.max(verts @ [1.0, 0.3]) - 1e-9


def test_best_vertex_stays_when_nothing_helps():
    L = feasible_region(1.0, np.zeros((0, 2)), 0.5)
    dx, _ = best_vertex([0.0, 0.0], L)
    np.testing.assert_array_equal(dx, [0.0, 0.0])


def test_constrain_action_free_vertex_stay_and_clearance():
    dt = 0.5
    free = constrain_action([1.0, 0.0], scene_with_points(wall(5.0)), [0, 0], 0.5, 2.0, 2.0, dt)
    assert free.status == STATUS_FREE
    np.testing.assert_array_equal(free.velocity, [1.0, 0.0])

    blocked = constrain_action([2.0, 0.2], scene_with_points(wall(1.2)), [0, 0], 0.5, 2.0, 2.0, dt)
    assert blocked.status == STATUS_VERTEX
    step = blocked.velocity * dt
    assert step[0] <= 0.7 + 1e-9 and blocked.velocity @ [2.0, 0.2] > 0
    assert np.linalg.norm(blocked.velocity) <= np.linalg.norm([2.0, 0.2]) + 1e-9

    # At the clearance limit facing a wall, asked to go straight at it: stay put.
    stay = constrain_action([1.0, 0.0], scene_with_points(wall(0.505)), [0, 0], 0.5, 2.0, 2.0, dt)
    assert stay.status == STATUS_STAY
    np.testing.assert_array_equal(stay.velocity, [0.0, 0.0])

    # Already inside C (0.3 m from a wall, radius 0.5): back away at deficit / dt = 0.4 m/s.
    inside = constrain_action([1.0, 0.0], scene_with_points(wall(0.3)), [0, 0], 0.5, 2.0, 2.0, dt)
    assert inside.status == STATUS_CLEARANCE
    np.testing.assert_allclose(inside.velocity, [-0.4, 0.0], atol=0.02)
    deep = constrain_action([1.0, 0.0], scene_with_points(wall(0.3)), [0, 0], 2.0, 2.0, 2.0, dt)
    assert np.linalg.norm(deep.velocity) == pytest.approx(2.0)  # (2 - 0.3) / dt, bounded by V


def test_sagitta_by_hand():
    # A 0.2 m chord of a 0.6 m circle dips 0.04 / 4.8 m inside it.
    np.testing.assert_allclose(sagitta(0.2, 0.6), 0.2**2 / (8 * 0.6))
    np.testing.assert_allclose(sagitta(0.2, 0.6), 0.6 - math.sqrt(0.6**2 - 0.1**2), rtol=0.01)


def test_inside_c_slides_along_the_wall():
    # 0.3 m from a wall with a 0.5 m radius, asked to fly along it: keep the sliding part
    # and back away at deficit / dt.
    out = constrain_action([0.0, 1.0], scene_with_points(wall(0.3)), [0, 0], 0.5, 2.0, 2.0, 0.5)
    assert out.status == STATUS_CLEARANCE
    np.testing.assert_allclose(out.velocity, [-0.4, 1.0], atol=0.02)


def test_braking_distance_widens_the_band():
    # Approaching the wall at 2 m/s with a = 2: s_b = 1, so a 0.5 m radius needs 1.5 m.
    # The 0.2 m step asked for would end 1.4 m from the wall; at rest it would be free.
    ahead = scene_with_points(wall(1.6))
    out = constrain_action([2.0, 0.0], ahead, [2.0, 0.0], 0.5, 2.0, 2.0, 0.1)
    assert out.status in (STATUS_VERTEX, STATUS_STAY)
    assert out.velocity[0] * 0.1 <= 0.1 + 1e-9
    assert constrain_action([2.0, 0.0], ahead, [0.0, 0.0], 0.5, 2.0, 2.0, 0.1).status == STATUS_FREE


def test_obstacle_avoidance_can_be_switched_off():
    out = constrain_action(
        [2.0, 0.0], scene_with_points(wall(1.2)), [0, 0], 0.5, 2.0, 2.0, 0.5, avoid_obstacles=False
    )
    assert out.status == STATUS_FREE


@settings(max_examples=40, deadline=None)
@given(
    points=st.lists(st.tuples(st.floats(-3, 3), st.floats(-3, 3)), max_size=30),
    request=st.tuples(st.floats(-2, 2), st.floats(-2, 2)),
    velocity=st.tuples(st.floats(-2, 2), st.floats(-2, 2)),
)
def test_constrained_move_keeps_clearance(points, request, velocity):
    """Outside C the chosen move never ends closer than s_r + s_b (less the sliding slack,
    the sagitta of a one-step chord) to any obstacle point."""
    pts = np.asarray(points, float).reshape(-1, 2)
    scene = scene_with_points(pts)
    out = constrain_action(request, scene, velocity, 0.4, 3.0, 2.0, 0.2)
    assert np.all(np.isfinite(out.velocity))
    assert np.linalg.norm(out.velocity) <= max(np.linalg.norm(request), 2.0) + 1e-9
    if out.status != STATUS_CLEARANCE and pts.shape[0]:
        s = 0.4 + braking_distance(pts, np.asarray(velocity), 3.0)
        end = out.velocity * 0.2
        slack = sagitta(np.linalg.norm(request) * 0.2, s)
        assert np.all(np.linalg.norm(pts - end, axis=1) >= s - slack - 1e-6)


def test_fov_cone_keeps_inside_and_projects_outside():
    # Target due north (bearing pi/2), cone half-angle 45 deg.
    half = math.radians(45.0)
    np.testing.assert_array_equal(fov_cone([0.3, 1.0], math.pi / 2, half), [0.3, 1.0])
    # Due east: projected on the cone's right side (bearing 45 deg), |v| cos 45 deg long.
    v = fov_cone([1.0, 0.0], math.pi / 2, half)
    np.testing.assert_allclose(v, [0.5, 0.5])
    # Pointing away from the target (more than 90 deg outside the cone): stay.
    np.testing.assert_array_equal(fov_cone([0.0, -1.0], math.pi / 2, half), [0.0, 0.0])
    # Across the -pi / pi cut: target due west, request south-west-ish beyond the cone.
    v = fov_cone([-0.2, -1.0], math.pi, half)
    side = np.array([math.cos(math.pi + half), math.sin(math.pi + half)])
    np.testing.assert_allclose(v, (np.array([-0.2, -1.0]) @ side) * side)
    # A cone of pi or more leaves every velocity alone; zero stays zero.
    np.testing.assert_array_equal(fov_cone([0.0, -1.0], math.pi / 2, math.pi), [0.0, -1.0])
    np.testing.assert_array_equal(fov_cone([0.0, 0.0], 0.0, half), [0.0, 0.0])
    with pytest.raises(ValueError):
        fov_cone([1.0, 0.0, 0.0], 0.0, half)


@settings(max_examples=60, deadline=None)
@given(
    angle=st.floats(-math.pi, math.pi),
    speed=st.floats(0.0, 3.0),
    bearing=st.floats(-math.pi, math.pi),
    half=st.floats(0.0, math.pi / 2),
)
def test_fov_cone_result_is_in_the_cone_and_no_longer(angle, speed, bearing, half):
    v = speed * np.array([math.cos(angle), math.sin(angle)])
    out = fov_cone(v, bearing, half)
    assert np.linalg.norm(out) <= np.linalg.norm(v) + 1e-12
    if np.linalg.norm(out) > 1e-9:
        off = math.atan2(out[1], out[0]) - bearing
        off = (off + math.pi) % (2 * math.pi) - math.pi
        assert abs(off) <= half + 1e-9
    # Rotating the frame rotates the result.
    R = np.array([[math.cos(0.7), -math.sin(0.7)], [math.sin(0.7), math.cos(0.7)]])
    np.testing.assert_allclose(fov_cone(R @ v, bearing + 0.7, half), R @ out, atol=1e-9)
