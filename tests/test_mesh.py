"""Static mesh, footprints and planar sections against analytic boxes; the exact point and
segment tests of world.geometry against shapely and hand-computed cases."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st

from aerial_vantage.config import (
    BuildingConfig,
    TargetConfig,
    TrackerConfig,
    WallConfig,
    WorldConfig,
)
from aerial_vantage.world import generate_world
from aerial_vantage.world.geometry import (
    ObstacleBoxes,
    box_corners,
    footprint_polygons,
    obstacle_boxes,
    points_in_boxes,
    segment_clearance,
    segments_hit_boxes,
    world_boxes,
)
from aerial_vantage.world.mesh import boxes_mesh, footprints, planar_section, static_mesh
from aerial_vantage.world.world_file import bundled_worlds, load_world


def world_of(buildings=(), walls=()) -> WorldConfig:
    """A world around the given obstacles; the robots are parked far away at x = -500."""
    return WorldConfig(
        name="m",
        buildings=tuple(buildings),
        walls=tuple(walls),
        tracker=TrackerConfig(start=(-500.0, 0.0, 5.0), max_speed=3.0),
        target=TargetConfig(
            start=(-500.0, 10.0, 5.0), max_speed=2.0, waypoints=((-500.0, 20.0, 5.0),)
        ),
    )


building = st.builds(
    BuildingConfig,
    center=st.tuples(st.floats(-50, 50), st.floats(-50, 50)),
    size=st.tuples(st.floats(0.1, 30), st.floats(0.1, 30), st.floats(0.1, 60)),
    yaw_deg=st.floats(-360, 360),
)


def analytic_corners(b: BuildingConfig) -> np.ndarray:
    """(4, 2): the footprint corners by hand, c + R(psi) (±sx/2, ±sy/2)."""
    psi = np.deg2rad(b.yaw_deg)
    R = np.array([[np.cos(psi), -np.sin(psi)], [np.sin(psi), np.cos(psi)]])
    local = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * np.array(b.size[:2]) / 2
    return local @ R.T + np.array(b.center)


# --------------------------------------------------------------------------------------
# Mesh
# --------------------------------------------------------------------------------------


@settings(max_examples=40, deadline=None)
@given(st.lists(building, min_size=1, max_size=6))
def test_mesh_volume_and_bounds_equal_the_boxes(buildings) -> None:
    mesh = boxes_mesh(obstacle_boxes(buildings))
    assert mesh.faces.shape == (12 * len(buildings), 3)
    # Overlaps are kept, so the signed volume is the sum of the boxes' volumes.
    assert mesh.volume == pytest.approx(sum(np.prod(b.size) for b in buildings), rel=1e-9)
    corners = np.vstack([analytic_corners(b) for b in buildings])
    lo = [*corners.min(axis=0), 0.0]
    hi = [*corners.max(axis=0), max(b.size[2] for b in buildings)]
    np.testing.assert_allclose(mesh.bounds, [lo, hi], atol=1e-9)


@settings(max_examples=30, deadline=None)
@given(building)
def test_each_box_is_a_closed_outward_box(b: BuildingConfig) -> None:
    mesh = boxes_mesh(obstacle_boxes([b]))
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0
    # Outward normals: from the box centre, every face's centroid lies along its normal.
    centre = np.array([*b.center, b.size[2] / 2])
    assert np.all(np.sum((mesh.triangles_center - centre) * mesh.face_normals, axis=1) > 0)


def test_wall_is_a_box_from_start_to_end() -> None:
    wall = WallConfig(start=(1.0, 2.0), end=(4.0, 6.0), thickness=0.4, height=3.0)
    mesh = static_mesh(world_of(walls=[wall]))
    assert mesh.volume == pytest.approx(5.0 * 0.4 * 3.0)
    (poly,) = footprints(world_of(walls=[wall]))
    # The centre line runs start -> end: both end points bisect the short sides.
    assert poly.area == pytest.approx(2.0)
    d = np.array([3.0, 4.0]) / 5.0
    n = np.array([-d[1], d[0]]) * 0.2
    for p in (np.array(wall.start), np.array(wall.end)):
        assert poly.boundary.distance(shapely.Point(p + n)) < 1e-9
        assert poly.boundary.distance(shapely.Point(p - n)) < 1e-9


@pytest.mark.parametrize("name", sorted(bundled_worlds()))
def test_static_mesh_of_bundled_worlds(name: str) -> None:
    w = load_world(name)
    mesh = static_mesh(w)
    boxes = world_boxes(w)
    expected = sum(np.prod(b.size) for b in w.buildings) + sum(
        np.hypot(*np.subtract(x.end, x.start)) * x.thickness * x.height for x in w.walls
    )
    assert len(mesh.faces) == 12 * len(boxes)
    assert mesh.volume == pytest.approx(expected, rel=1e-9)
    assert mesh.bounds[1, 2] == pytest.approx(boxes.height.max())


def test_ground_quad_faces_up_and_covers_the_world() -> None:
    w = load_world("two_buildings")
    mesh = static_mesh(w, ground=True, ground_margin=5.0)
    plain = static_mesh(w)
    assert len(mesh.faces) == len(plain.faces) + 2
    ground = mesh.faces[-2:]
    np.testing.assert_allclose(mesh.vertices[ground][..., 2], 0.0)
    np.testing.assert_allclose(mesh.face_normals[-2:], [[0, 0, 1], [0, 0, 1]])
    lo, hi = (
        mesh.vertices[ground].reshape(-1, 3).min(0),
        mesh.vertices[ground].reshape(-1, 3).max(0),
    )
    pts = np.vstack([plain.vertices, [w.tracker.start, w.target.start, *w.target.waypoints]])
    assert np.all(pts[:, :2] >= lo[:2] + 5.0 - 1e-9) and np.all(pts[:, :2] <= hi[:2] - 5.0 + 1e-9)
    # The default margin is the sensor's range.
    big = static_mesh(w, ground=True)
    assert np.ptp(big.vertices[-4:, 0]) == pytest.approx(
        np.ptp(mesh.vertices[-4:, 0]) - 10.0 + 2 * w.sensor.max_range
    )


# --------------------------------------------------------------------------------------
# Footprints and sections
# --------------------------------------------------------------------------------------


@settings(max_examples=30, deadline=None)
@given(building)
def test_footprint_is_the_rotated_rectangle(b: BuildingConfig) -> None:
    (poly,) = footprints(world_of([b]))
    assert poly.is_valid and poly.exterior.is_ccw
    assert poly.area == pytest.approx(b.size[0] * b.size[1], rel=1e-9)
    np.testing.assert_allclose(np.asarray(poly.exterior.coords)[:4], analytic_corners(b), atol=1e-9)


def test_section_excludes_buildings_shorter_than_z() -> None:
    w = load_world("two_buildings")  # 14 x 14 x 12 and 16 x 16 x 35, a street apart
    assert planar_section(w, 5.0).area == pytest.approx(14 * 14 + 16 * 16)
    above_low = planar_section(w, 13.0)
    assert above_low.area == pytest.approx(16 * 16)
    assert not above_low.intersects(shapely.Point(0, 0)) and above_low.contains(
        shapely.Point(27, 0)
    )
    assert planar_section(w, 12.0).area == pytest.approx(16 * 16)  # a roof is not cut
    assert planar_section(w, 40.0).is_empty and planar_section(w, -1.0).is_empty


def test_section_of_overlapping_boxes_is_their_union() -> None:
    a = BuildingConfig(center=(0, 0), size=(4, 4, 10))
    b = BuildingConfig(center=(2, 0), size=(4, 4, 10), yaw_deg=90)
    assert planar_section(world_of([a, b]), 1.0).area == pytest.approx(16 + 16 - 8)


@pytest.mark.parametrize("z", [1.0, 7.0, 15.0, 30.0])
def test_section_matches_slicing_the_mesh(z: float) -> None:
    # Cross-check with the mesh route of NOTES-apis.md (mesh_plane + polygonize), on a
    # generated city with rotated buildings.
    w = generate_world(3)
    mesh = static_mesh(w)
    segs = trimesh.intersections.mesh_plane(mesh, plane_normal=[0, 0, 1], plane_origin=[0, 0, z])
    sliced = shapely.union_all(
        shapely.get_parts(shapely.polygonize(shapely.linestrings(np.round(segs[:, :, :2], 9))))
    )
    section = planar_section(w, z)
    assert section.area == pytest.approx(sliced.area, rel=1e-6)
    assert section.symmetric_difference(sliced).area < 1e-6 * max(section.area, 1.0)


# --------------------------------------------------------------------------------------
# Point and segment tests
# --------------------------------------------------------------------------------------


@settings(max_examples=40, deadline=None)
@given(building, st.integers(0, 2**32 - 1))
def test_points_in_boxes_matches_shapely(b: BuildingConfig, seed: int) -> None:
    rng = np.random.default_rng(seed)
    boxes = obstacle_boxes([b])
    q = np.column_stack(
        [
            rng.uniform(-1.5, 1.5, (200, 2)) * max(b.size[:2]) + b.center,
            rng.uniform(-1, 1.5 * b.size[2], 200),
        ]
    )
    (poly,) = footprint_polygons(boxes)
    inside_xy = shapely.contains_xy(poly, q[:, 0], q[:, 1])
    expected = inside_xy & (q[:, 2] >= 0) & (q[:, 2] <= b.size[2])
    got = points_in_boxes(boxes, q)[:, 0]
    # Points within float noise of a face may go either way.
    near = shapely.distance(poly.boundary, shapely.points(q[:, :2])) < 1e-9
    assert np.array_equal(got[~near], expected[~near])


def test_points_in_boxes_closed_and_with_margin() -> None:
    boxes = obstacle_boxes([BuildingConfig(center=(0, 0), size=(2, 4, 3))])
    q = np.array([[1, 2, 3], [1.0001, 0, 1], [0, 0, 3.5], [0, 0, -0.5], [1.4, 2.4, 3.4]])
    assert points_in_boxes(boxes, q)[:, 0].tolist() == [True, False, False, False, False]
    assert points_in_boxes(boxes, q, margin=0.5)[:, 0].tolist() == [True, True, True, True, True]


def test_segments_hit_boxes_hand_cases() -> None:
    wall = obstacle_boxes([], [WallConfig(start=(-20, 12), end=(20, 12), thickness=0.5, height=8)])
    p0 = np.array(
        [[0, 0, 4], [0, 0, 9], [0, 0, 4], [-30, 12, 4], [0, 12, 4], [25, 0, 4], [0, 11.75, 0]]
    )
    p1 = np.array(
        [[0, 20, 4], [0, 20, 9], [0, 11, 4], [30, 12, 4], [0, 12, 4], [25, 20, 4], [0, 11.75, 8]]
    )
    # through / over the top / stops short / along it / a point inside / past its end / on its face
    assert segments_hit_boxes(wall, p0, p1)[:, 0].tolist() == [
        True,
        False,
        False,
        True,
        True,
        False,
        True,
    ]
    # Over the top with 1 m to spare clears a 0.5 m margin but not a 1.5 m one.
    assert not segments_hit_boxes(wall, p0[1:2], p1[1:2], margin=0.5).any()
    assert segments_hit_boxes(wall, p0[1:2], p1[1:2], margin=1.5).all()


@settings(max_examples=40, deadline=None)
@given(st.lists(building, min_size=1, max_size=4), st.integers(0, 2**32 - 1))
def test_low_segments_hit_iff_their_shadow_crosses_a_footprint(buildings, seed: int) -> None:
    rng = np.random.default_rng(seed)
    boxes = obstacle_boxes(buildings)
    z = 0.5 * boxes.height.min()
    xy = rng.uniform(-80, 80, (30, 2, 2))
    p0, p1 = (
        np.column_stack([xy[:, 0], np.full(30, z)]),
        np.column_stack([xy[:, 1], np.full(30, z)]),
    )
    got = segments_hit_boxes(boxes, p0, p1)
    polys = footprint_polygons(boxes)
    lines = shapely.linestrings(xy)
    d = shapely.distance(lines[:, None], polys[None])
    decided = np.abs(d) > 1e-7  # tangent segments may go either way
    expected = d == 0
    assert np.array_equal(got[decided | expected], expected[decided | expected])
    np.testing.assert_allclose(segment_clearance(boxes, xy), d.min(axis=1))


def test_segment_of_zero_length_is_a_point_test() -> None:
    boxes = obstacle_boxes([BuildingConfig(center=(3, 4), size=(2, 2, 5), yaw_deg=30)])
    q = np.array([[3, 4, 2], [3, 4, 6], [10, 4, 2]], dtype=float)
    assert np.array_equal(segments_hit_boxes(boxes, q, q), points_in_boxes(boxes, q))


def test_empty_world_geometry() -> None:
    boxes = obstacle_boxes([])
    assert len(boxes) == 0 and box_corners(boxes).shape == (0, 4, 2)
    assert points_in_boxes(boxes, np.zeros((3, 3))).shape == (3, 0)
    assert np.all(np.isinf(segment_clearance(boxes, np.zeros((2, 2, 2)))))
    assert planar_section(world_of(), 1.0).is_empty
    assert len(static_mesh(world_of()).faces) == 0


@pytest.mark.parametrize(
    "call",
    [
        lambda b: points_in_boxes(b, np.zeros((3, 2))),
        lambda b: points_in_boxes(b, np.zeros(3)),
        lambda b: points_in_boxes(b, np.zeros((1, 3)), margin=-1),
        lambda b: segments_hit_boxes(b, np.zeros((2, 3)), np.zeros((3, 3))),
        lambda b: segment_clearance(b, np.zeros((2, 3, 2))),
        lambda b: ObstacleBoxes(np.zeros((2, 2)), np.zeros((1, 2)), np.zeros(1), np.zeros(1)),
    ],
)
def test_bad_shapes_raise_value_error(call) -> None:
    with pytest.raises(ValueError):
        call(obstacle_boxes([BuildingConfig(center=(0, 0), size=(1, 1, 1))]))
