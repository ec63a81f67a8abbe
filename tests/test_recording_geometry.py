"""What the recordings draw, checked without rerun: the danger zone D against its definition
(eq. 5.1 / 3.2 with η = 1: the points within r = dist(x, B_e) of G, split by G's nearest
feature, fig. 5.3 / 3.7), the voxel downsampling, and the event detector."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from aerial_vantage.experiment.metrics import StepRecord
from aerial_vantage.recording.danger_zone import danger_zone_3d, edge_distance
from aerial_vantage.recording.danger_zone_2d import danger_zone_2d
from aerial_vantage.recording.entities import voxel_downsample
from aerial_vantage.recording.events import (
    COLLISION,
    RECOVERY_ENDED,
    RECOVERY_STARTED,
    TARGET_LOST,
    TARGET_REGAINED,
    EdgeIdentity,
    EventDetector,
    dominant_gap,
    dominant_index,
    same_obstacle_edge,
)
from aerial_vantage.recording.shapes import outlines, triangulate
from aerial_vantage.tracking.terms import GapTerms, TrackerTerms

TOL = 1e-7


def point_quad_distance(p: np.ndarray, quad: np.ndarray) -> float:
    """Exact distance from p to the planar convex quad (4, 3): the plane distance if the
    projection falls inside, else the distance to the nearest side."""
    n = np.cross(quad[1] - quad[0], quad[3] - quad[0])
    n /= np.linalg.norm(n)
    e = float((p - quad[0]) @ n)
    foot = p - e * n
    centre = quad.mean(axis=0)
    inside = True
    for s, t in zip(quad, np.roll(quad, -1, axis=0), strict=True):
        w = np.cross(t - s, n)
        if w @ (centre - s) > 0:
            w = -w
        inside &= bool((foot - s) @ w <= 1e-12)
    if inside:
        return abs(e)
    best = np.inf
    for s, t in zip(quad, np.roll(quad, -1, axis=0), strict=True):
        u = t - s
        k = np.clip((p - s) @ u / (u @ u), 0.0, 1.0)
        best = min(best, float(np.linalg.norm(p - (s + k * u))))
    return best


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q *= np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


def occlusion_plane(seed: int):
    """A plane as perception builds it, in a random frame: sensor x, B_e = (A, B), far ends
    on the rays from x through A and B at 40 m, n̂ of random sign convention fixed towards
    a chosen side."""
    rng = np.random.default_rng(seed)
    rot, shift = random_rotation(rng), rng.uniform(-20, 20, 3)
    a = np.array([rng.uniform(4, 15), rng.uniform(-3, 0), rng.uniform(-6, -0.5)])
    b = np.array([a[0] + rng.uniform(-2, 2), rng.uniform(0.5, 3), rng.uniform(0.5, 6)])
    x = np.zeros(3)
    far = [x + 40.0 * v / np.linalg.norm(v) for v in (a, b)]
    n = np.cross(b - a, far[0] - a)
    n /= np.linalg.norm(n)
    n *= rng.choice([-1.0, 1.0])
    pts = [rot @ v + shift for v in (x, a, b, far[0], far[1])]
    return pts[0], pts[1], pts[2], pts[3], pts[4], rot @ n


def test_radius_is_the_distance_to_the_line_of_b_e():
    # B_e vertical at (10, 0): the line x = 10, y = 0 is 10 m from the origin at any height.
    r = edge_distance([0, 0, 3], [[10, 0, 0], [3, 4, 0]], [[10, 0, 5], [3, 4, 1]])
    assert r[0] == pytest.approx(10.0)
    # A vertical line through (3, 4) is 5 m away.
    assert r[1] == pytest.approx(5.0)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_every_surface_vertex_is_at_distance_r_from_g(seed):
    x, a, b, a2, b2, n = occlusion_plane(seed)
    zone = danger_zone_3d(x, a[None], b[None], a2[None], b2[None], n[None], segments=6)
    r = float(zone.radius[0])
    assert r == pytest.approx(float(edge_distance(x, a[None], b[None])[0]))
    quad = np.stack([a, b, b2, a2])
    for name, mesh in zone.parts().items():
        assert len(mesh) > 0, name
        assert mesh.triangles.min() >= 0 and mesh.triangles.max() < len(mesh), name
        d = np.array([point_quad_distance(v, quad) for v in mesh.vertices])
        # ∂D = {dist(q, G) = r}; the inner face of the slab lies on G.
        np.testing.assert_allclose(d[mesh.boundary], r, rtol=1e-9, atol=1e-7, err_msg=name)
        np.testing.assert_allclose(d[~mesh.boundary], 0.0, atol=1e-7, err_msg=name)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_each_part_lies_in_its_voronoi_cell(seed):
    x, a, b, a2, b2, n = occlusion_plane(seed)
    zone = danger_zone_3d(x, a[None], b[None], a2[None], b2[None], n[None], segments=6)
    r = float(zone.radius[0])
    e_be, e_oe = (b - a) / np.linalg.norm(b - a), (a2 - a) / np.linalg.norm(a2 - a)
    # D_N is on the visible side: 0 <= e <= r.
    e = (zone.d_n.vertices - a) @ n
    assert np.all(e >= -TOL) and np.all(e <= r + TOL)
    # D_V: in the normal cone at a vertex, |q - O_v| = r.
    for v in zone.d_v.vertices:
        o, e1, e2 = (
            (a, e_be, e_oe)
            if np.linalg.norm(v - a) < np.linalg.norm(v - b)
            else (b, -e_be, (b2 - b) / np.linalg.norm(b2 - b))
        )
        assert np.linalg.norm(v - o) == pytest.approx(r)
        assert (v - o) @ e1 <= 1e-7 and (v - o) @ e2 <= 1e-7
    # D_R projects onto B_e within its ends; D_L projects onto an O_e within its ends.
    t = (zone.d_r.vertices - a) @ (b - a) / ((b - a) @ (b - a))
    assert np.all(t >= -TOL) and np.all(t <= 1 + TOL)
    for v in zone.d_l.vertices:
        s_a = (v - a) @ (a2 - a) / ((a2 - a) @ (a2 - a))
        s_b = (v - b) @ (b2 - b) / ((b2 - b) @ (b2 - b))
        assert (-TOL <= s_a <= 1 + TOL) or (-TOL <= s_b <= 1 + TOL)


def test_degenerate_planes_are_left_out():
    a = np.array([[5.0, 0, 0], [5.0, 0, 0]])
    b = np.array([[5.0, 0, 2], [5.0, 0, 0]])  # the second B_e has zero length
    far = 8 * a
    zone = danger_zone_3d([0, 0, 0], a, b, far, 8 * b, [[0, 1, 0], [0, 1, 0]])
    assert zone.radius[0] == pytest.approx(5.0) and math.isnan(zone.radius[1])
    assert set(np.unique(zone.d_n.plane)) == {0}
    with pytest.raises(ValueError, match="shape"):
        danger_zone_3d([0, 0, 0], a[:, :2], b, far, far, a)


def test_planar_danger_zone_areas():
    # Tracker at the origin; an obstacle fills x >= 3, y <= 0, so the occlusion gap G runs
    # from O_v = (3, 0) to (10, 0) and V is the square minus that quadrant; r = 3.
    square = shapely.box(-10, -10, 10, 10).difference(shapely.box(3, -10, 10, 0))
    v = np.asarray(square.exterior.coords)[:-1]
    zone = danger_zone_2d(v, [0, 0], [[3, 0]], [[10, 0]], quad_segs=64)
    assert zone.radius[0] == pytest.approx(3.0)
    # D_N: the strip 7 x 3 on the visible side; D_R: the half disc of radius 3 behind O_v.
    assert zone.d_n[0].area == pytest.approx(21.0, rel=1e-9)
    assert zone.d_r[0].area == pytest.approx(4.5 * math.pi, rel=1e-3)
    assert zone.d_r[0].bounds[2] == pytest.approx(3.0)


def test_triangulated_fill_shares_the_distinct_corners_in_lexicographic_order():
    geom = shapely.union_all([shapely.box(0, 0, 4, 3), shapely.box(3, 1, 6, 5)]).difference(
        shapely.Point(1.5, 1.5).buffer(0.5, quad_segs=3)
    )
    verts, tris = triangulate(geom)
    corners = verts[tris].reshape(-1, 2)
    expected = np.unique(corners, axis=0)
    np.testing.assert_array_equal(verts, expected)  # each corner once, sorted by (x, y)
    assert tris.dtype == np.int32 and tris.max() == len(verts) - 1
    assert triangulate(shapely.LineString([(0, 0), (1, 1)]))[1].shape == (0, 3)


def test_triangulated_fill_has_the_polygon_area():
    geom = shapely.box(0, 0, 4, 3).difference(shapely.box(1, 1, 2, 2))
    verts, tris = triangulate(geom)
    p = verts[tris]
    d1, d2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    area = 0.5 * np.abs(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]).sum()
    assert area == pytest.approx(11.0)
    assert len(outlines(geom)) == 2 and triangulate(shapely.Polygon())[1].shape == (0, 3)


def test_voxel_downsample_keeps_the_first_point_per_voxel():
    pts = np.array([[0.1, 0.1, 0.1], [0.9, 0.2, 0.3], [1.5, 0.0, 0.0], [0.2, 0.2, 0.2]])
    out = voxel_downsample(pts, 1.0)
    np.testing.assert_array_equal(out, pts[[0, 2]])
    assert voxel_downsample(np.zeros((0, 3)), 1.0).shape == (0, 3)
    with pytest.raises(ValueError):
        voxel_downsample(pts[:, :2], 1.0)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000), st.floats(0.2, 3.0), st.booleans())
def test_voxel_downsample_is_the_first_index_of_each_unique_voxel(seed, voxel, on_grid):
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-10, 10, (int(rng.integers(1, 800)), 3))
    if on_grid:  # long runs of one voxel and voxels met again later, as in a scan's rows
        pts = np.repeat(np.round(pts[: len(pts) // 4 + 1]), rng.integers(1, 6), axis=0)
        pts = np.concatenate([pts, pts[::-3]])
    cells = np.floor(pts / voxel).astype(np.int64)
    _, first = np.unique(cells, axis=0, return_index=True)
    np.testing.assert_array_equal(voxel_downsample(pts, voxel), pts[np.sort(first)])


# ------------------------------------------------------------------------------ events


def record(step: int, visible: bool, mode: str = "track", collision: bool = False) -> StepRecord:
    zero = (0.0, 0.0, 0.0)
    return StepRecord(
        step,
        0.1 * step,
        (1.0, 2.0, 3.0),
        zero,
        zero,
        zero,
        zero,
        visible,
        visible,
        visible,
        collision,
        False,
        math.nan,
        False,
        mode,
        math.nan,
        math.nan,
        0,
        0.0,
        0.0,
        0.0,
    )


def test_events_at_the_steps_they_happen():
    det = EventDetector()
    script = [
        (True, "track", False),
        (True, "track", False),
        (False, "track", False),  # 2: lost
        (False, "recover", True),  # 3: recovery started, collision
        (True, "track", False),  # 4: regained, recovery ended
        (True, "track", False),
    ]
    events = [e for k, (v, m, c) in enumerate(script) for e in det.update(record(k, v, m, c))]
    assert [(e.step, e.kind) for e in events] == [
        (2, TARGET_LOST),
        (3, RECOVERY_STARTED),
        (3, COLLISION),
        (4, TARGET_REGAINED),
        (4, RECOVERY_ENDED),
    ]
    assert events[0].level == "WARN" and events[2].level == "ERROR"
    assert (
        events[2].text.startswith("step 3 (0.3 s): collision")
        and "(1.0, 2.0, 3.0)" in events[2].text
    )
    det.reset()
    assert det.update(record(0, False)) == []  # no transition before the first step


def test_same_obstacle_edge():
    a = EdgeIdentity(np.array([0.0, 0, 0]), np.array([0.0, 0, 10]), np.array([1.0, 0, 0]))
    along = EdgeIdentity(np.array([0.0, 0, 3]), np.array([0.0, 0, 8]), np.array([1.0, 0, 0]))
    offset = EdgeIdentity(np.array([0.0, 2, 0]), np.array([0.0, 2, 10]), np.array([1.0, 0, 0]))
    tilted = EdgeIdentity(np.array([0.0, 0, 0]), np.array([0.0, 7, 7]), np.array([1.0, 0, 0]))
    flipped = EdgeIdentity(np.array([0.0, 0, 10]), np.array([0.0, 0, 0]), np.array([1.0, 0, 0]))
    other_side = EdgeIdentity(np.array([0.0, 0, 0]), np.array([0.0, 0, 10]), np.array([-1.0, 0, 0]))
    assert same_obstacle_edge(a, along) and same_obstacle_edge(a, flipped)
    assert not same_obstacle_edge(a, offset)
    assert not same_obstacle_edge(a, tilted)
    assert not same_obstacle_edge(a, other_side)
    p, q = np.array([1.0, 2.0]), np.array([1.5, 2.0])
    assert same_obstacle_edge(EdgeIdentity(p, p), EdgeIdentity(q, q))
    assert not same_obstacle_edge(EdgeIdentity(p, p), EdgeIdentity(p + 3, p + 3))


def test_dominant_index_is_defensive():
    assert dominant_index(TrackerTerms(), 3) == -1
    assert dominant_index(TrackerTerms(dominant=5), 3) == -1
    assert dominant_index(TrackerTerms(dominant=1), 3) == 1
    kinds = np.array([1, 0, 0])  # a range gap then two occlusion gaps

    def gaps(prob):
        return TrackerTerms(gaps=GapTerms(kinds, np.zeros(3), np.array(prob), np.zeros((3, 2))))

    assert dominant_gap(gaps([0.9, 0.05, 0.05 + 1e-3]), kinds) == 2
    assert dominant_gap(gaps([1.0, 0.0, 0.0]), kinds) == -1
    assert dominant_gap(TrackerTerms(), kinds) == -1
