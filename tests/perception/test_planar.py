"""The planar slice (thesis 3.1.1 escape gaps, 3.8 visibility polygon from a radial scan)."""

from __future__ import annotations

import numpy as np
import pytest

from aerial_vantage.perception.planar import planar_scene, ring_row
from aerial_vantage.perception.rays import classify
from aerial_vantage.perception.scene import GAP_FOV, GAP_OCCLUSION, GAP_RANGE

ROOM = [
    ((5.0, -5.3, 0.0), (5.3, 5.3, 3.0)),
    ((-5.3, -5.3, 0.0), (-5.0, 5.3, 3.0)),
    ((-5.3, 5.0, 0.0), (5.3, 5.3, 3.0)),
    ((-5.3, -5.3, 0.0), (5.3, -5.0, 3.0)),
]
"""A 10 m x 10 m room, walls 0.3 m thick and 3 m tall, inner faces at x, y = +-5."""


def polygon_area(p: np.ndarray) -> float:
    return 0.5 * float(np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1]))


def test_square_room_seen_from_its_centre(raycast):
    """Vertex k at angle k deg and range 5 / max(|cos|, |sin|); the corners fall on rays
    (45, 135, ... deg), so the polygon is the square itself: area 100, no escape gaps."""
    scan = raycast((0.0, 0.0, 1.5), ROOM)
    assert np.rad2deg(scan.elevations[ring_row(scan.elevations)]) == pytest.approx(0.0)
    ps = planar_scene(classify(scan))
    phi = np.deg2rad(np.arange(360.0))
    expected = 5.0 / np.maximum(np.abs(np.cos(phi)), np.abs(np.sin(phi)))
    assert np.allclose(ps.angles, phi)
    assert np.allclose(ps.ranges, expected, atol=1e-9)
    assert np.allclose(
        ps.polygon, expected[:, None] * np.column_stack([np.cos(phi), np.sin(phi)]), atol=1e-9
    )
    assert ps.is_obstacle.all()
    assert polygon_area(ps.polygon) == pytest.approx(100.0, abs=1e-6)
    assert len(ps.gaps) == 0 and ps.obstacle_vertices.shape == (0, 2)
    assert ps.obstacle_points.shape == (360, 2)
    assert np.allclose(ps.origin, [0.0, 0.0]) and ps.max_range == 60.0


def test_single_box_in_the_open(raycast):
    """Box face x = 6 over y in [-1, 1]: rays -9..9 deg hit it. Two occlusion gaps at its
    silhouette rays (9 and 351 deg), hidden region on the box's side, and one range gap
    over the 341 free rays from 10 to 350 deg."""
    scan = raycast((0.0, 0.0, 1.5), [((6.0, -1.0, 0.0), (8.0, 1.0, 3.0))], ground=False)
    ps = planar_scene(classify(scan))
    assert ps.is_obstacle.sum() == 19
    occ = ps.gaps.kind == GAP_OCCLUSION
    assert occ.sum() == 2
    ccw_edge = np.deg2rad(9.0)
    start = 6.0 * np.array([1.0, np.tan(ccw_edge)])
    i = int(np.flatnonzero(occ & (ps.gaps.start[:, 1] > 0))[0])
    assert np.allclose(ps.gaps.start[i], start, atol=1e-9)
    assert np.allclose(
        ps.gaps.end[i], 60.0 * np.array([np.cos(ccw_edge), np.sin(ccw_edge)]), atol=1e-9
    )
    assert ps.gaps.side[i] == -1
    j = int(np.flatnonzero(occ & (ps.gaps.start[:, 1] < 0))[0])
    assert np.allclose(ps.gaps.start[j], start * [1, -1], atol=1e-9) and ps.gaps.side[j] == 1
    assert np.allclose(ps.obstacle_vertices, ps.gaps.start[occ])
    rng = np.flatnonzero(ps.gaps.kind == GAP_RANGE)
    assert rng.size == 1
    a, b = np.deg2rad(10.0), np.deg2rad(350.0)
    assert np.allclose(ps.gaps.start[rng[0]], 60.0 * np.array([np.cos(a), np.sin(a)]), atol=1e-9)
    assert np.allclose(ps.gaps.end[rng[0]], 60.0 * np.array([np.cos(b), np.sin(b)]), atol=1e-9)
    assert ps.gaps.side[rng[0]] == 0
    assert polygon_area(ps.polygon) > 0


def test_limited_fov_includes_the_origin_and_fov_gaps(raycast):
    scan = raycast(
        (0.0, 0.0, 1.5), [((6.0, -1.0, 0.0), (8.0, 1.0, 3.0))], ground=False, fov_deg=90.0
    )
    ps = planar_scene(classify(scan))
    assert np.allclose(ps.polygon[0], ps.origin) and ps.ranges[0] == 0.0 and not ps.is_obstacle[0]
    assert len(ps.polygon) == len(ps.angles) == len(ps.ranges) == len(ps.is_obstacle) == 92
    assert polygon_area(ps.polygon) > 0
    fov = np.flatnonzero(ps.gaps.kind == GAP_FOV)
    assert fov.size == 2
    right, left = np.deg2rad(-45.0), np.deg2rad(45.0)
    sides = dict(zip(ps.gaps.side[fov].tolist(), fov.tolist(), strict=True))
    assert np.allclose(ps.gaps.start[sides[-1]], ps.origin)
    assert np.allclose(
        ps.gaps.end[sides[-1]], 60.0 * np.array([np.cos(right), np.sin(right)]), atol=1e-9
    )
    assert np.allclose(
        ps.gaps.end[sides[1]], 60.0 * np.array([np.cos(left), np.sin(left)]), atol=1e-9
    )
    assert np.sum(ps.gaps.kind == GAP_OCCLUSION) == 2
    # Two range gaps, on either side of the box; a limited FoV does not wrap around.
    assert np.sum(ps.gaps.kind == GAP_RANGE) == 2


def test_target_rays_give_no_vertex_and_no_gap(raycast):
    scan = raycast((0.0, 0.0, 1.5), ROOM, target=((2.0, 0.0, 1.5), 0.3))
    ring = scan.target_mask[ring_row(scan.elevations)]
    assert ring.sum() > 3
    ps = planar_scene(classify(scan))
    assert len(ps.polygon) == 360 - ring.sum()
    assert len(ps.gaps) == 0


def test_range_gap_across_the_seam_is_one_gap(raycast):
    # Free rays around heading 0 (the seam between columns 359 and 0).
    scan = raycast((0.0, 0.0, 1.5), [((-8.0, -1.0, 0.0), (-6.0, 1.0, 3.0))], ground=False)
    ps = planar_scene(classify(scan))
    assert np.sum(ps.gaps.kind == GAP_RANGE) == 1


def test_planar_scene_factory_fixture(planar_scene_factory):
    segs = np.array([[[6.0, -1.0], [6.0, 1.0]]])
    ps = planar_scene_factory(segs, (0.0, 0.0), max_range=30.0)
    assert ps.max_range == 30.0
    assert ps.is_obstacle.sum() == 19 and np.sum(ps.gaps.kind == GAP_OCCLUSION) == 2
