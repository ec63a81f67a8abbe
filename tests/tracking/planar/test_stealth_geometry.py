"""Chapter 4 geometry: V′ by the walk of Theorem 2, stealth edges, lookout regions (fig. 4.5,
fig. 4.11), the feasible region (eq. 4.2), the best vertex (Theorem 3) and the ground-truth
exposure test."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
import shapely.affinity
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from shapely.geometry import LineString, Point, Polygon

from aerial_vantage.sim.exposure import (
    Occluders,
    exposed,
    exposure_depth,
    true_stealth_edge,
    visibility_region,
)
from aerial_vantage.tracking.planar.constraints import obstacle_region
from aerial_vantage.tracking.planar.lookout import (
    best_vertex,
    feasible_region,
    lookout_region,
    lookout_regions,
)
from aerial_vantage.tracking.planar.visibility import disc, ray_boundary_hit, target_visibility

# --------------------------------------------------------------------------------------
# Brute force: the visibility polygon of x′ inside V by casting a ray at every vertex
# --------------------------------------------------------------------------------------


def brute_force_visibility(polygon: np.ndarray, x_t: np.ndarray) -> Polygon:
    """O(n^2) visibility polygon of x_t in the simple polygon: rays at (and just beside)
    every vertex, first crossing of any edge, sorted by angle."""
    p = np.asarray(polygon, float)
    a, e = p, np.roll(p, -1, axis=0) - p
    base = np.arctan2(p[:, 1] - x_t[1], p[:, 0] - x_t[0])
    angles = np.sort(np.mod(np.concatenate([base - 1e-8, base, base + 1e-8]), 2 * np.pi))
    u = np.column_stack([np.cos(angles), np.sin(angles)])
    cr = lambda m, n: m[..., 0] * n[..., 1] - m[..., 1] * n[..., 0]  # noqa: E731
    den = cr(u[:, None], e[None])
    with np.errstate(all="ignore"):
        t = cr((a - x_t)[None], e[None]) / den
        s = cr((a - x_t)[None], u[:, None]) / den
    ok = (np.abs(den) > 1e-15) & (t > 1e-9) & (s >= -1e-12) & (s <= 1 + 1e-12)
    hit = np.where(ok, t, np.inf).min(axis=1)
    return Polygon(x_t + hit[:, None] * u).buffer(0)


def star_polygon(weights, radii, phase) -> np.ndarray:
    """A polygon star-shaped about the origin: vertices at increasing angles."""
    w = np.asarray(weights, float)
    ang = phase + np.cumsum(w) / w.sum() * 2 * np.pi
    r = np.asarray(radii, float)
    return np.column_stack([r * np.cos(ang), r * np.sin(ang)])


def point_inside(polygon: np.ndarray, x: np.ndarray, angle: float, frac: float) -> np.ndarray:
    """A point of the star-shaped polygon: ``frac`` of the way from x to ∂V along ``angle``."""
    hit, _, _, _ = ray_boundary_hit(polygon, x, [math.cos(angle), math.sin(angle)])
    return x + frac * (hit - x)


def relative_mismatch(a: Polygon, b: Polygon) -> float:
    return a.symmetric_difference(b).area / max(b.area, 1e-12)


star_inputs = st.integers(3, 40).flatmap(
    lambda k: st.tuples(
        st.lists(st.floats(0.2, 1.0), min_size=k, max_size=k),
        st.lists(st.floats(0.5, 12.0), min_size=k, max_size=k),
        st.floats(0.0, 2 * math.pi),
        st.floats(0.0, 2 * math.pi),
        st.floats(0.02, 0.98),
    )
)


@settings(max_examples=150, deadline=None)
@given(star_inputs)
def test_walk_matches_brute_force_on_random_star_polygons(args):
    weights, radii, phase, angle, frac = args
    p = star_polygon(weights, radii, phase)
    gaps = np.diff(np.r_[np.arctan2(p[:, 1], p[:, 0]), 0.0])
    w = np.asarray(weights) / np.sum(weights) * 2 * np.pi
    assume(w.max() < 0.95 * math.pi and gaps.size)  # the origin strictly inside V
    x = np.zeros(2)
    x_t = point_inside(p, x, angle, frac)
    vis = target_visibility(p, x, x_t, max_range=1e6)
    walk = Polygon(vis.polygon)
    assert walk.is_valid
    assert relative_mismatch(walk, brute_force_visibility(p, x_t)) < 1e-5
    # V′ ⊂ V, and V′ is counter-clockwise
    assert walk.difference(Polygon(p)).area < 1e-6 * walk.area
    assert shapely.is_ccw(walk.exterior)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(star_inputs, st.integers(0, 2**32 - 1))
def test_walk_membership_agrees_with_segment_tests(args, seed):
    """q ∈ V′ exactly when the segment x′q stays in V (sec. 4.1.1), sampled."""
    weights, radii, phase, angle, frac = args
    w = np.asarray(weights) / np.sum(weights) * 2 * np.pi
    assume(w.max() < 0.95 * math.pi)
    p = star_polygon(weights, radii, phase)
    x = np.zeros(2)
    x_t = point_inside(p, x, angle, frac)
    walk = Polygon(target_visibility(p, x, x_t, max_range=1e6).polygon)
    v = Polygon(p)
    v_grown = v.buffer(1e-9)
    rng = np.random.default_rng(seed)
    q = rng.uniform(-12, 12, size=(80, 2))
    q = q[shapely.contains_xy(v, q[:, 0], q[:, 1])]
    for qi in q:
        if walk.exterior.distance(Point(qi)) < 1e-6:
            continue  # on the boundary of V′: either answer is right
        seen = v_grown.covers(LineString([x_t, qi]))
        assert walk.contains(Point(qi)) == seen


def box_segments(boxes) -> np.ndarray:
    segs = []
    for cx, cy, hx, hy in boxes:
        c = np.array(
            [[cx - hx, cy - hy], [cx + hx, cy - hy], [cx + hx, cy + hy], [cx - hx, cy + hy]]
        )
        segs += [[c[i], c[(i + 1) % 4]] for i in range(4)]
    return np.array(segs)


@settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    st.lists(
        st.tuples(st.floats(-25, 25), st.floats(-25, 25), st.floats(0.3, 4), st.floats(0.3, 4)),
        min_size=1,
        max_size=8,
    ),
    st.floats(0, 2 * math.pi),
    st.floats(0.05, 0.95),
)
def test_walk_on_laser_polygons_matches_brute_force(planar_scene_factory, boxes, angle, frac):
    """Polygons as the laser ring gives them: 1° rays, near-radial gap edges, range arcs."""
    boxes = [b for b in boxes if abs(b[0]) > b[2] + 0.5 or abs(b[1]) > b[3] + 0.5]
    assume(boxes)
    scene = planar_scene_factory(box_segments(boxes), (0.0, 0.0), max_range=30.0)
    p = scene.polygon
    x_t = point_inside(p, scene.origin, angle, frac)
    vis = target_visibility(p, scene.origin, x_t, max_range=1e6, is_obstacle=scene.is_obstacle)
    assert relative_mismatch(Polygon(vis.polygon), brute_force_visibility(p, x_t)) < 1e-5


def test_walk_with_limited_fov_where_x_is_a_vertex():
    """A 270° FoV: V includes the tracker as a vertex (PlanarScene convention)."""
    ang = np.radians(np.arange(-135, 136, 5))
    r = np.where(np.abs(np.degrees(ang)) < 30, 4.0, 9.0)  # a near wall ahead casts shadows
    arc = np.column_stack([r * np.cos(ang), r * np.sin(ang)])
    p = np.vstack([[0.0, 0.0], arc])
    for x_t in ([3.0, 3.5], [2.0, -1.0], [-2.0, 3.0], [-1.0, -3.0]):
        x_t = np.array(x_t)
        vis = target_visibility(p, np.zeros(2), x_t, max_range=1e6)
        assert relative_mismatch(Polygon(vis.polygon), brute_force_visibility(p, x_t)) < 1e-5


# --------------------------------------------------------------------------------------
# A hand-made L-shaped V with one stealth edge (the corner at (5, 0))
# --------------------------------------------------------------------------------------

L_SHAPE = np.array([[-5, -5], [5, -5], [5, 0], [10, 0], [10, 5], [-5, 5]], float)
X_L = np.array([0.0, 1.0])
XT_L = np.array([0.0, -4.0])


def test_l_shape_hidden_triangle_and_stealth_edge():
    vis = target_visibility(L_SHAPE, X_L, XT_L, max_range=100.0)
    # the corner (5, 0) hides the triangle (5,0) (10,0) (10,4): area 10 of 125
    assert Polygon(vis.polygon).area == pytest.approx(115.0, abs=1e-9)
    assert len(vis.edges) == 1
    np.testing.assert_allclose(vis.edges.start[0], [5.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(vis.edges.end[0], [10.0, 4.0], atol=1e-12)
    assert vis.edges.side[0] == 1  # V′ lies to the left of (5,0) -> (10,4)
    assert vis.edges.supported[0]


def test_l_shape_range_clips_v_prime_and_the_stealth_edge():
    d_max = 8.0
    vis = target_visibility(L_SHAPE, X_L, XT_L, max_range=d_max)
    assert np.all(np.hypot(*(vis.polygon - XT_L).T) <= d_max + 1e-9)
    full = Polygon(target_visibility(L_SHAPE, X_L, XT_L, max_range=100.0).polygon)
    exact = full.intersection(Point(XT_L).buffer(d_max, quad_segs=256))
    assert Polygon(vis.polygon).area == pytest.approx(exact.area, rel=2e-3)
    # |x′O_v| = sqrt(41) = 6.40, so the edge is cut at distance 8 along the shadow ray
    end = vis.edges.end[0]
    assert np.hypot(*(end - XT_L)) == pytest.approx(d_max)
    assert _cross(end - XT_L, np.array([5.0, 4.0])) == pytest.approx(0.0, abs=1e-9)


def _cross(a, b):
    return a[0] * b[1] - a[1] * b[0]


def test_target_at_tracker_sees_all_of_v():
    vis = target_visibility(L_SHAPE, X_L, X_L, max_range=100.0)
    assert Polygon(vis.polygon).area == pytest.approx(125.0)
    assert len(vis.edges) == 0


def test_target_outside_v_is_pulled_inside_along_its_ray():
    vis = target_visibility(L_SHAPE, X_L, [0.0, -7.0], max_range=100.0)
    assert vis.target[1] == pytest.approx(-5.0, abs=1e-4) and vis.target[1] > -5.0
    assert np.all(np.isfinite(vis.polygon)) and Polygon(vis.polygon).area > 100.0


@pytest.mark.parametrize(
    "polygon",
    [
        np.zeros((0, 2)),
        np.array([[0.0, 0.0], [1.0, 0.0]]),
        np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]),  # zero area
        np.array([[1.0, 1.0], [1.0, 1.0], [1.0, 1.0], [1.0, 1.0]]),
        np.array([[1.0, 0.0], [np.nan, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]]),
    ],
)
def test_degenerate_polygons_give_finite_outputs(polygon):
    vis = target_visibility(polygon, [0.0, 0.0], [0.5, 0.2], max_range=10.0)
    assert vis.polygon.ndim == 2 and vis.polygon.shape[1] == 2
    assert np.all(np.isfinite(vis.polygon))
    assert np.all(np.isfinite(vis.edges.start)) and np.all(np.isfinite(vis.edges.end))


def test_bad_shapes_raise_value_error():
    with pytest.raises(ValueError):
        target_visibility(np.zeros((4, 3)), [0, 0], [1, 0], 10.0)
    with pytest.raises(ValueError):
        target_visibility(L_SHAPE, [0, 0, 0, 0], [1, 0], 10.0)
    with pytest.raises(ValueError):
        target_visibility(L_SHAPE, X_L, XT_L, 0.0)
    with pytest.raises(ValueError):
        lookout_region([0, 0], [1, 0], 0, 1.0)


# --------------------------------------------------------------------------------------
# Lookout regions S′_g (fig. 4.5) with and without the cap at O_v (fig. 4.11)
# --------------------------------------------------------------------------------------


def test_lookout_region_is_rectangle_plus_two_half_disc_caps():
    s = lookout_region([0.0, 0.0], [10.0, 0.0], +1, 2.0, drop_ov_cap=False)
    # rectangle 10 x 2 plus two half discs of radius 2 (polygonised: within 0.5%)
    assert s.area == pytest.approx(20.0 + 4.0 * math.pi, rel=5e-3)
    inside = [(5, 1.9), (-1.5, 0.5), (-1.0, -1.0), (11.5, 0.5), (11.0, -1.0)]
    outside = [(5, -0.1), (5, 2.1), (-2.1, 0.0), (12.1, 0.0)]
    assert all(s.contains(Point(q)) for q in inside)
    assert not any(s.contains(Point(q)) for q in outside)


def test_lookout_region_without_ov_cap():
    s = lookout_region([0.0, 0.0], [10.0, 0.0], +1, 2.0, drop_ov_cap=True)
    assert s.area == pytest.approx(20.0 + 2.0 * math.pi, rel=5e-3)
    assert not s.contains(Point(-0.5, 0.5))  # the cap about O_v is gone
    assert s.contains(Point(0.5, 0.5)) and s.contains(Point(11.0, 0.5))
    assert s.bounds[0] == pytest.approx(0.0, abs=1e-12)


def test_lookout_region_side_minus_one_mirrors():
    a, b = np.array([2.0, 1.0]), np.array([2.0, 7.0])  # edge along +y
    plus = lookout_region(a, b, +1, 1.5)  # seen side counter-clockwise: -x
    minus = lookout_region(a, b, -1, 1.5)
    assert plus.contains(Point(1.0, 4.0)) and not plus.contains(Point(3.0, 4.0))
    assert minus.contains(Point(3.0, 4.0)) and not minus.contains(Point(1.0, 4.0))
    assert plus.area == pytest.approx(minus.area)


def test_lookout_regions_follow_the_edges_and_skip_unsupported():
    vis = target_visibility(L_SHAPE, X_L, XT_L, max_range=100.0)
    (s,) = lookout_regions(vis.edges, 1.0)
    # a band of width 1 along (5,0)-(10,4) on the V′ side, plus the far cap
    assert s.contains(Point(7.5, 2.0 + 0.5))
    assert not s.contains(Point(7.5, 2.0 - 0.3))
    unsupported = vis.edges.__class__(
        vis.edges.start, vis.edges.end, vis.edges.side, np.array([False])
    )
    assert lookout_regions(unsupported, 1.0)[0].is_empty
    assert not lookout_regions(unsupported, 1.0, supported_only=False)[0].is_empty


def test_degenerate_lookout_regions_are_empty():
    assert lookout_region([1.0, 1.0], [1.0, 1.0], 1, 2.0).is_empty
    assert lookout_region([0.0, 0.0], [1.0, 0.0], 1, 0.0).is_empty


# --------------------------------------------------------------------------------------
# Feasible region (eq. 4.2) and the best vertex (Theorem 3)
# --------------------------------------------------------------------------------------


def test_feasible_region_is_r_cap_s_minus_c_in_convex_pieces():
    r = disc([0.0, 0.0], 2.0)
    s = [Polygon([(-5, 0.5), (5, 0.5), (5, 5), (-5, 5)])]  # a half plane y >= 0.5, clipped
    c = obstacle_region(np.array([[0.0, 2.0]]), 0.5)
    f = feasible_region(r, s, avoid=c)
    exact = r.intersection(s[0]).difference(c)
    assert f.region.area == pytest.approx(exact.area)
    # the pieces are convex and tile 𝓛
    assert sum(Polygon(t).area for t in f.pieces) == pytest.approx(f.region.area)
    for t in f.pieces:
        assert Polygon(t).convex_hull.area == pytest.approx(Polygon(t).area)
    assert not f.region.contains(Point(0.0, 2.0))
    assert np.all(np.hypot(*f.vertices.T) <= 2.0 + 1e-9)


def test_feasible_region_empty_when_lookout_out_of_reach():
    f = feasible_region(disc([0, 0], 1.0), [disc([5.0, 0.0], 1.0)])
    assert f.is_empty and f.region.is_empty and f.pieces == []


def test_best_vertex_projects_vertices_on_the_gradient():
    verts = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])
    dx, value = best_vertex(verts, [0.0, 0.0], gradient=[-1.0, -2.0])
    np.testing.assert_array_equal(dx, [0.0, 1.0])  # min of -x - 2y over the diamond
    assert value == -2.0
    # zero gradient: every vertex ties, staying put wins when allowed
    dx, _ = best_vertex(verts + 3.0, [3.0, 3.0], gradient=[0.0, 0.0], include_stay=True)
    np.testing.assert_array_equal(dx, [0.0, 0.0])


def test_best_vertex_equals_lp_optimum_on_random_regions():
    """The vertex rule equals brute-force minimisation over a dense sample of 𝓛."""
    rng = np.random.default_rng(3)
    for _ in range(20):
        x = rng.uniform(-1, 1, 2)
        region = disc(x, 1.5).intersection(disc(x + rng.uniform(-1.5, 1.5, 2), 1.2))
        if region.area < 1e-3:
            continue
        f = feasible_region(region, [region])
        g = rng.normal(size=2)
        _, value = best_vertex(f.vertices, x, g)
        q = rng.uniform(-3, 3, size=(4000, 2))
        q = q[shapely.contains_xy(f.region, q[:, 0], q[:, 1])]
        assert value <= ((q - x) @ g).min() + 1e-9


# --------------------------------------------------------------------------------------
# Ground-truth exposure (for the exposed_steps metric)
# --------------------------------------------------------------------------------------


def test_exposed_line_of_sight_and_range():
    wall = Polygon([(4, -1), (5, -1), (5, 1), (4, 1)])
    assert not exposed([0, 0], [9, 0], wall, 60.0)  # behind the wall
    assert exposed([0, 0], [9, 3], wall, 60.0)  # beside it
    assert exposed([0, 0, 1.5], [9, 3, 1.5], wall, 60.0)  # 3-D inputs use x, y
    assert not exposed([0, 0], [9, 3], wall, 5.0)  # out of range
    assert exposed([0, 0], [9, 3], None, 60.0)
    # grazing the corner (4, 1) or running along a face touches the boundary only
    assert exposed([0, 0], [8, 2], wall, 60.0)
    assert exposed([0, 1], [9, 1], wall, 60.0)
    thin = LineString([(4, -1), (4, 1)])  # a zero-thickness wall
    assert not exposed([0, 0], [9, 0], thin, 60.0)
    assert exposed([0, 0], [9, 0], shapely.MultiPolygon(), 60.0)


def test_exposure_depth_is_the_distance_to_the_true_shadow():
    wall = Polygon([(4, -1), (5, -1), (5, 1), (4, 1)])
    # the target at (9, 0) sees past the corner (5, 1) along (-4, 1): |cross| / |(-4, 1)|
    assert exposure_depth([0, 3], [9, 0], wall, 60.0) == pytest.approx(3 / math.sqrt(17), abs=1e-12)
    assert exposure_depth([0, 0], [9, 0], wall, 60.0) == 0.0  # hidden
    # open space: exactly the distance to the range circle
    assert exposure_depth([3, 4], [0, 0], None, 20.0) == pytest.approx(15.0, abs=1e-12)
    assert exposure_depth([3, 4], [0, 0], shapely.MultiPolygon(), 20.0) == pytest.approx(15.0)
    assert exposure_depth([30, 0], [0, 0], None, 20.0) == 0.0  # out of range
    # 3-D inputs use x, y; a prepared Occluders gives the same
    occ = Occluders.from_geometry(wall)
    assert exposure_depth([0, 3, 1.5], [9, 0, 1.5], occ, 60.0) == pytest.approx(3 / math.sqrt(17))
    region = visibility_region([9, 0], wall, 60.0)
    assert region.is_valid and not region.contains(Point(0, 0)) and region.contains(Point(0, 3))


def test_exposure_depth_on_the_shadow_line_is_zero():
    """Grazing the corner counts as seen (closed sets), at depth 0: one step hides it."""
    wall = Polygon([(4, -1), (5, -1), (5, 1), (4, 1)])
    q = np.array([5.0, 1.0]) + 1.0 * np.array([-4.0, 1.0])  # on the ray (9, 0) -> (5, 1)
    assert exposed(q, [9, 0], wall, 60.0)
    assert exposure_depth(q, [9, 0], wall, 60.0) == pytest.approx(0.0, abs=1e-12)


def test_exposure_depth_ignores_the_walls_it_cannot_hide_behind():
    """In front of the face the target sees, the wall is 0.1 m away, but the way out of
    sight is round its corner: the depth is the distance to the corner (5, 1), where the
    shadow edge starts."""
    wall = Polygon([(4, -1), (5, -1), (5, 1), (4, 1)])
    assert exposure_depth([5.1, 0.0], [9, 0], wall, 60.0) == pytest.approx(math.sqrt(1.01))


def test_exposure_depth_zero_thickness_wall():
    thin = LineString([(4, -1), (4, 1)])
    # shadow ray from (4, 1) along (-5, 1); q = (0, 3): |cross((-5, 1), (-4, 2))| / sqrt(26)
    assert exposure_depth([0, 3], [9, 0], thin, 60.0) == pytest.approx(6 / math.sqrt(26))
    assert exposure_depth([0, 0], [9, 0], thin, 60.0) == 0.0


def test_exposure_depth_range_circle_behind_an_obstacle():
    """D_max - r only counts where the circle behind q is in sight: here a wall stands
    between q and the circle, and the nearest way out is the shadow edge at its corner
    (9.5, 3) (sqrt(0.25 + 9)), not the hidden circle point 1 m behind q."""
    wall = shapely.box(9.5, -3.0, 12.0, 3.0)
    assert exposure_depth([9.0, 0.0], [0.0, 0.0], wall, 10.0) == pytest.approx(math.sqrt(9.25))
    # beside the wall the circle is in sight again: 10 - |q|
    q = np.array([0.0, 9.0])
    assert exposure_depth(q, [0.0, 0.0], wall, 10.0) == pytest.approx(1.0)


def test_true_stealth_edge_stops_at_the_next_obstacle():
    a = shapely.box(2.0, -0.5, 3.0, 0.5)
    b = shapely.box(6.0, 0.5, 7.0, 3.0)
    occ = Occluders.from_geometry([a, b])
    # the line of sight grazing (2, 0.5) runs along (4, 1) into b's face x = 6 at y = 1.5
    np.testing.assert_allclose(true_stealth_edge([2, 0.5], [0, 0], occ, 60.0), [[2, 0.5], [6, 1.5]])
    # b's corner (7, 0.5) is behind a: no edge; (6, 3) casts one out to the range
    assert true_stealth_edge([7.0, 0.5], [0, 0], occ, 60.0) is None
    edge = true_stealth_edge([6.0, 3.0], [0, 0], occ, 20.0)
    np.testing.assert_allclose(edge, [[6, 3], [20 * 2 / math.sqrt(5), 20 / math.sqrt(5)]])
    # q near the clipped edge: the perpendicular foot lies on it
    assert exposure_depth([4.0, 1.5], [0, 0], occ, 60.0) == pytest.approx(2 / math.sqrt(17))


def test_occluders_split_obstacles_into_convex_pieces():
    square = shapely.box(0, 0, 1, 1)
    ell = Polygon([(3, 0), (6, 0), (6, 1), (4, 1), (4, 3), (3, 3)])  # non-convex
    hook = LineString([(8, 0), (8, 2), (9, 2)])  # zero-thickness walls
    occ = Occluders.from_geometry([square, ell, hook])
    assert occ.pieces.shape == (1 + 4 + 2, 4, 2)  # the square, 4 triangles, 2 segments
    assert Occluders.from_geometry(None).pieces.shape == (0, 2, 2)
    assert len(Occluders.from_geometry(shapely.Point(0, 0))) == 0
    # the L as triangles gives the depth of the L as two overlapping boxes: grazing rays that
    # run into a neighbouring piece cast no edge
    as_boxes = Occluders.from_geometry(
        [shapely.box(3, 0, 6, 1), shapely.box(3, 0, 4, 3), square, hook]
    )
    rng = np.random.default_rng(7)
    for _ in range(200):
        q, x_t = rng.uniform(-2, 10, 2), rng.uniform(-2, 10, 2)
        if ell.buffer(1e-9).contains(Point(x_t)):
            continue
        expected = exposure_depth(q, x_t, as_boxes, 9.0)
        assert exposure_depth(q, x_t, occ, 9.0) == pytest.approx(expected, abs=1e-9)


@settings(max_examples=25, deadline=None)
@given(
    st.integers(0, 2**32 - 1),
    st.floats(-math.pi, math.pi),
    st.floats(-20.0, 20.0),
    st.floats(-20.0, 20.0),
)
def test_exposure_depth_is_rigid_invariant_and_a_lower_bound(seed, angle, tx, ty):
    """In a random rigid frame the depth does not change, and every point the tracker reaches
    in a straight line shorter than it, without crossing an obstacle, is in the target's
    sight. (That it is tight, the hand-made cases above show: shadows can be slivers too
    thin to find by sampling.)"""
    rng = np.random.default_rng(seed)
    boxes = [
        shapely.box(*(c := rng.uniform(-8, 8, 2)), *(c + rng.uniform(0.3, 3, 2))) for _ in range(6)
    ]
    u = shapely.union_all(boxes)
    x_t, q = rng.uniform(-10, 10, 2), rng.uniform(-10, 10, 2)
    assume(not u.buffer(1e-6).contains(Point(x_t)) and not u.buffer(1e-6).contains(Point(q)))
    d_max = float(rng.uniform(8.0, 20.0))
    depth = exposure_depth(q, x_t, boxes, d_max)
    assert depth >= 0.0 and (depth == 0.0 or exposed(q, x_t, u, d_max))
    c, s_ = math.cos(angle), math.sin(angle)
    rot, shift = np.array([[c, -s_], [s_, c]]), np.array([tx, ty])
    moved = [shapely.affinity.affine_transform(b, [c, -s_, s_, c, tx, ty]) for b in boxes]
    depth_moved = exposure_depth(rot @ q + shift, rot @ x_t + shift, moved, d_max)
    assert depth_moved == pytest.approx(depth, abs=1e-7)
    if depth == 0.0:
        return
    theta = rng.uniform(0, 2 * math.pi, 100)
    ring = np.column_stack([np.cos(theta), np.sin(theta)])
    for p in q + ring * (depth * rng.uniform(0, 1 - 1e-9, (100, 1))):
        if not shapely.intersects(LineString([q, p]), u):
            assert exposed(p, x_t, u, d_max)


@pytest.mark.parametrize("seed", range(20))
def test_dedupe_matches_the_point_by_point_rule(seed):
    from aerial_vantage.numerics import TOL
    from aerial_vantage.tracking.planar.visibility import _dedupe, _dedupe_loop

    rng = np.random.default_rng(seed)
    n = 60
    # Vertices with runs of repeats, some of them drifting by steps near the tolerance (a
    # run whose points stay near their predecessor but leave its first point).
    base = rng.uniform(-5.0, 5.0, (n, 2))
    repeat = rng.random(n) < 0.5
    step = TOL.length * rng.choice([0.0, 0.3, 0.6, 0.9, 1.1], (n, 1)) * rng.choice([-1, 1], (n, 2))
    points = base.copy()
    for i in range(1, n):
        if repeat[i]:
            points[i] = points[i - 1] + step[i]
    flags = rng.random(n) < 0.5
    got_p, got_f = _dedupe(points, flags)
    want_p, want_f = _dedupe_loop(points, flags)
    np.testing.assert_array_equal(got_p, want_p)
    np.testing.assert_array_equal(got_f, want_f)
    assert got_f.dtype == bool and len(got_p) < n
