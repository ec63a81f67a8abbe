"""Obstacle edges B_e and occlusion planes G (thesis 5.1.2, fig. 5.1; 5.5.2) on analytic scenes."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from aerial_vantage.perception import Perception, PerceptionConfig, TrackerState
from aerial_vantage.perception.chains import label_chains
from aerial_vantage.perception.discontinuities import find_discontinuities
from aerial_vantage.perception.edges import principal_axis, split_chains
from aerial_vantage.perception.planes import occlusion_planes, plane_kinds
from aerial_vantage.perception.rays import classify
from aerial_vantage.perception.scene import PLANE_HORIZONTAL, PLANE_OBLIQUE, PLANE_VERTICAL

PIXEL = np.deg2rad(1.0)


def planes_of(scan):
    return Perception()(scan, TrackerState(scan.origin, np.zeros(3))).planes


def segment_distance(p, a, b):
    """Distance from point p to segment ab."""
    ab = b - a
    s = np.clip(np.dot(p - a, ab) / np.dot(ab, ab), 0.0, 1.0)
    return float(np.linalg.norm(p - (a + s * ab)))


def true_normal(origin, a, b):
    n = np.cross(a - origin, b - origin)
    return n / np.linalg.norm(n)


def angle_deg(u, v):
    return float(np.degrees(np.arccos(np.clip(abs(np.dot(u, v)), -1.0, 1.0))))


def matching_plane(planes, a, b, tol=0.2):
    """Index of the plane whose B_e ends both lie within ``tol`` of the true edge ab and that
    covers at least half of it, or None."""
    for i in range(len(planes)):
        s, e = planes.edge_start[i], planes.edge_end[i]
        if segment_distance(s, a, b) <= tol and segment_distance(e, a, b) <= tol:
            if np.linalg.norm(e - s) >= 0.5 * np.linalg.norm(b - a):
                return i
    return None


def check_frame(planes):
    """Orthonormal right-handed (r, p, n); r towards the foot of the perpendicular on B_e;
    p along start -> end; O_e ends at D_max on the rays through O_v."""
    o = planes.origin
    for i in range(len(planes)):
        r, p, n = planes.r_hat[i], planes.p_hat[i], planes.n_hat[i]
        frame = np.stack([r, p, n])
        assert np.allclose(frame @ frame.T, np.eye(3), atol=1e-9)
        assert np.allclose(np.cross(r, p), n, atol=1e-9)
        a, b = planes.edge_start[i], planes.edge_end[i]
        assert np.dot(b - a, p) > 0
        foot = a + np.dot(o - a, p) * p
        assert np.allclose((foot - o) / np.linalg.norm(foot - o), r, atol=1e-9)
        # G contains the origin and B_e.
        assert abs(np.dot(a - o, n)) < 1e-6 and abs(np.dot(b - o, n)) < 1e-6
        for v, far in ((a, planes.far_start[i]), (b, planes.far_end[i])):
            assert np.linalg.norm(far - o) == pytest.approx(60.0)
            assert np.allclose(np.cross(far - o, v - o), 0.0, atol=1e-6)


@pytest.mark.parametrize("z", [2.0, 6.0])
def test_wall_top_edge_is_one_horizontal_plane(raycast, make_wall, z):
    """A wall seen from in front, from below (z = 2) and above (z = 6) its 3 m top: one
    horizontal plane, B_e within 0.2 m of the true silhouette edge, n_hat within 3 deg of
    the normal of the plane through the sensor and that edge, pointing to the visible side."""
    origin = np.array([0.0, 0.0, z])
    scan = raycast(origin, [make_wall((8.0, -5.0), (8.0, 5.0), 3.0, thickness=0.3)])
    planes = planes_of(scan)
    check_frame(planes)
    horizontal = np.flatnonzero(planes.kind == PLANE_HORIZONTAL)
    assert horizontal.size == 1
    i = int(horizontal[0])
    # From below the front top edge is the silhouette, from above the back one.
    x_edge = 7.85 if z < 3.0 else 8.15
    a, b = np.array([x_edge, -5.0, 3.0]), np.array([x_edge, 5.0, 3.0])
    assert matching_plane(planes, a, b) == i
    n = planes.n_hat[i]
    assert angle_deg(n, true_normal(origin, a, b)) < 3.0
    # Visible side: a point above the top edge; hidden: behind the wall, below G.
    assert np.dot(np.array([8.0, 0.0, 4.5]) - origin, n) > 0
    assert np.dot(np.array([12.0, 0.0, 1.0]) - origin, n) < 0
    # The two wall ends are vertical planes.
    assert np.sum(planes.kind == PLANE_VERTICAL) == 2
    assert len(planes) == 3


def test_box_seen_off_its_diagonal(raycast):
    """A box below its roof (8 m; the scan reaches +30 deg), seen 4 deg off its diagonal:
    the two silhouette corners are vertical planes and the top edges of the two visible
    faces are found, B_e within 0.2 m, n_hat within 3 deg, kinds from the true normals."""
    origin = np.array([0.0, 0.0, 5.0])
    scan = raycast(origin, [((5.5, 4.5, 0.0), (8.5, 7.5, 8.0))])
    planes = planes_of(scan)
    check_frame(planes)
    edges = {
        "corner (8.5, 4.5)": ((8.5, 4.5, 0.0), (8.5, 4.5, 8.0)),
        "corner (5.5, 7.5)": ((5.5, 7.5, 0.0), (5.5, 7.5, 8.0)),
        "top of face x = 5.5": ((5.5, 4.5, 8.0), (5.5, 7.5, 8.0)),
        "top of face y = 4.5": ((5.5, 4.5, 8.0), (8.5, 4.5, 8.0)),
    }
    found = set()
    for name, (a, b) in edges.items():
        a, b = np.array(a), np.array(b)
        i = matching_plane(planes, a, b)
        assert i is not None, name
        n_true = true_normal(origin, a, b)
        assert angle_deg(planes.n_hat[i], n_true) < 3.0, name
        assert planes.kind[i] == plane_kinds(n_true[None], 30.0)[0], name
        found.add(i)
    assert len(found) == 4 == len(planes)
    assert np.sum(planes.kind == PLANE_VERTICAL) == 2
    # Visible side of the corner (8.5, 4.5): the far rays pass it on the -y side.
    i = matching_plane(planes, np.array([8.5, 4.5, 0.0]), np.array([8.5, 4.5, 8.0]))
    assert np.dot(np.array([12.0, 3.0, 5.0]) - origin, planes.n_hat[i]) > 0
    assert np.dot(np.array([12.0, 8.0, 5.0]) - origin, planes.n_hat[i]) < 0


def test_box_face_at_a_grazing_angle(raycast):
    """The face next to a silhouette corner seen 17 deg from edge-on: a pixel spans
    r * pixel / sin(17 deg) = 1 m of it, so B_e's depth is uncertain by half of that; G,
    through the sensor, is still within 3 deg."""
    origin = np.array([0.0, 0.0, 5.0])
    scan = raycast(origin, [((10.0, 5.0, 0.0), (16.0, 11.0, 10.0))])
    planes = planes_of(scan)
    check_frame(planes)
    for a, b in (
        ((16.0, 5.0, 0.0), (16.0, 5.0, 10.0)),
        ((10.0, 11.0, 0.0), (10.0, 11.0, 10.0)),
        ((10.0, 5.0, 10.0), (10.0, 11.0, 10.0)),
        ((10.0, 5.0, 10.0), (16.0, 5.0, 10.0)),
    ):
        a, b = np.array(a), np.array(b)
        i = matching_plane(planes, a, b, tol=0.5)
        assert i is not None
        assert angle_deg(planes.n_hat[i], true_normal(origin, a, b)) < 3.0


def test_box_seen_from_above_its_roof(raycast):
    """From above, the far roof edges are seen at a grazing angle: their depth along the
    line of sight is uncertain, but G (through the sensor) is still within 3 deg."""
    origin = np.array([0.0, 0.0, 15.0])
    scan = raycast(origin, [((10.0, 5.0, 0.0), (16.0, 11.0, 10.0))])
    planes = planes_of(scan)
    check_frame(planes)
    for a, b in (((16.0, 5.0, 10.0), (16.0, 11.0, 10.0)), ((10.0, 11.0, 10.0), (16.0, 11.0, 10.0))):
        a, b = np.array(a), np.array(b)
        i = matching_plane(planes, a, b, tol=0.5)
        assert i is not None
        assert planes.kind[i] == PLANE_HORIZONTAL
        assert angle_deg(planes.n_hat[i], true_normal(origin, a, b)) < 3.0
    assert np.sum(planes.kind == PLANE_VERTICAL) == 2


def test_wall_across_the_azimuth_seam_is_one_plane(raycast, make_wall):
    """Column 359 borders column 0: a wall straight ahead (heading 0) is not cut in two."""
    scan = raycast((0.0, 0.0, 2.0), [make_wall((8.0, -5.0), (8.0, 5.0), 3.0)], heading=0.0)
    assert np.isfinite(scan.ranges[60, 0]) and np.isfinite(scan.ranges[60, -1])
    planes = planes_of(scan)
    assert np.sum(planes.kind == PLANE_HORIZONTAL) == 1
    i = int(np.flatnonzero(planes.kind == PLANE_HORIZONTAL)[0])
    assert planes.edge_start[i][1] < -4.5 and planes.edge_end[i][1] > 4.5


def test_no_returns_and_target_only_give_no_planes(raycast):
    scan = raycast((0.0, 0.0, 5.0), ground=False)
    scene = Perception()(scan, TrackerState(scan.origin, np.zeros(3)))
    assert len(scene.planes) == 0
    assert scene.range_surface.coverage == 1.0
    scan = raycast((0.0, 0.0, 5.0), ground=False, target=((4.0, 1.0, 5.5), 0.5))
    scene = Perception()(scan, TrackerState(scan.origin, np.zeros(3)))
    assert len(scene.planes) == 0
    assert scene.target.detected
    # The target in front of a wall adds nothing to the wall's planes.
    wall = ((7.85, -5.0, 0.0), (8.15, 5.0, 3.0))
    plain = planes_of(raycast((0.0, 0.0, 2.0), [wall]))
    with_target = planes_of(raycast((0.0, 0.0, 2.0), [wall], target=((5.0, -1.0, 2.0), 0.5)))
    assert len(with_target) == len(plain) == 3


def test_single_dropouts_neither_split_nor_create_planes(raycast, make_wall):
    wall = make_wall((8.0, -5.0), (8.0, 5.0), 3.0)
    scan = raycast((0.0, 0.0, 2.0), [wall])
    plain = planes_of(scan)
    d = find_discontinuities(classify(scan))
    top = d.near[d.direction == 0]
    ranges = scan.ranges.copy()
    # One dropout on the top edge row, one in the middle of the wall, one on the ground.
    r, c = top[len(top) // 2]
    ranges[r, c] = np.nan
    ranges[r - 10, c + 3] = np.nan
    ranges[20, 100] = np.nan
    holed = planes_of(dataclasses.replace(scan, ranges=ranges).validate())
    assert len(holed) == len(plain) == 3
    assert np.sum(holed.kind == PLANE_HORIZONTAL) == 1


def test_noise_and_dropout(raycast, make_wall, city_boxes):
    """sigma = 2 cm and 5 % dropout: the plane count of a multi-box scene stays within
    20 % of the noise-free count, and the wall test still holds."""
    for origin in ((2.0, 1.0, 8.0), (0.0, 0.0, 3.0), (-8.0, 0.0, 25.0)):
        clean = len(planes_of(raycast(origin, city_boxes)))
        for seed in range(2):
            rng = np.random.default_rng(seed)
            noisy = len(
                planes_of(raycast(origin, city_boxes, noise_sigma=0.02, dropout=0.05, rng=rng))
            )
            assert abs(noisy - clean) <= 0.2 * clean, (origin, seed, noisy, clean)
    origin = np.array([0.0, 0.0, 2.0])
    a, b = np.array([7.85, -5.0, 3.0]), np.array([7.85, 5.0, 3.0])
    for seed in range(3):
        rng = np.random.default_rng(100 + seed)
        scan = raycast(
            origin,
            [make_wall((8.0, -5.0), (8.0, 5.0), 3.0)],
            noise_sigma=0.02,
            dropout=0.05,
            rng=rng,
        )
        planes = planes_of(scan)
        horizontal = np.flatnonzero(planes.kind == PLANE_HORIZONTAL)
        assert horizontal.size == 1
        i = int(horizontal[0])
        assert matching_plane(planes, a, b) == i
        assert angle_deg(planes.n_hat[i], true_normal(origin, a, b)) < 3.0


@settings(max_examples=10, deadline=None)
@given(st.floats(-200.0, 200.0), st.floats(-200.0, 200.0), st.floats(0.0, 30.0))
def test_planes_move_with_the_scene(raycast, make_wall, dx, dy, dz):
    """Translating the whole scene (ground included) translates the planes and keeps their
    frames."""
    shift = np.array([dx, dy, dz])
    lo, hi = (np.array(c) for c in make_wall((8.0, -5.0), (8.0, 5.0), 3.0))
    ground = ((-1000.0, -1000.0, -1.0), (1000.0, 1000.0, 0.0))
    base = planes_of(raycast((0.0, 0.0, 2.0), [(lo, hi), ground], ground=False))
    moved = planes_of(
        raycast(
            shift + (0.0, 0.0, 2.0),
            [(lo + shift, hi + shift), (np.array(ground[0]) + shift, np.array(ground[1]) + shift)],
            ground=False,
        )
    )
    assert len(moved) == len(base) == 3
    for name in ("edge_start", "edge_end", "far_start", "far_end"):
        assert np.allclose(getattr(moved, name), getattr(base, name) + shift, atol=1e-6)
    for name in ("n_hat", "r_hat", "p_hat"):
        assert np.allclose(getattr(moved, name), getattr(base, name), atol=1e-6)


def test_plane_kinds_by_hand():
    s = np.sqrt(0.5)
    n = np.array([[0, 0, 1.0], [1.0, 0, 0], [s, 0, s], [0, np.sin(0.2), np.cos(0.2)], [0, -1.0, 0]])
    assert plane_kinds(n, 30.0).tolist() == [
        PLANE_HORIZONTAL,
        PLANE_VERTICAL,
        PLANE_OBLIQUE,
        PLANE_HORIZONTAL,
        PLANE_VERTICAL,
    ]
    with pytest.raises(ValueError):
        plane_kinds(np.zeros(3), 30.0)


@settings(max_examples=30, deadline=None)
@given(
    st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3),
    st.floats(0.5, 20.0),
    st.floats(0.0, 0.3),
)
def test_principal_axis_matches_eigh(v, length, width):
    v = np.asarray(v)
    if np.linalg.norm(v) < 0.1:
        v = np.array([0.0, 0.0, 1.0])
    v = v / np.linalg.norm(v)
    w = np.cross(v, [0.3, -0.5, 0.8])
    w /= np.linalg.norm(w)
    # A chain: the spread across is at most half the spread along.
    width = min(width, 0.5 * length / np.sqrt(12.0))
    C = (length**2 / 12.0) * np.outer(v, v) + width**2 * np.outer(w, w)
    got = principal_axis(C[None])[0]
    assert abs(np.dot(got, np.linalg.eigh(C)[1][:, 2])) == pytest.approx(1.0, abs=1e-6)


def test_split_chains_at_the_corner_of_an_l():
    """Points along two perpendicular straight edges in one chain: two pieces, split at the
    corner, each with a straight line fit."""
    o = np.zeros(3)
    t = np.linspace(0.0, 6.0, 40)
    arm1 = np.column_stack([np.full_like(t, 10.0), t - 3.0, np.full_like(t, 4.0)])
    arm2 = np.column_stack([10.0 + t[1:], np.full_like(t[1:], 3.0), np.full_like(t[1:], 4.0)])
    pts = np.vstack([arm1, arm2])
    fit = split_chains(pts, np.zeros(len(pts), dtype=np.intp), o, PIXEL)
    assert len(fit.count) == 2
    assert len(set(fit.piece[:35])) == 1 and len(set(fit.piece[-35:])) == 1
    assert fit.piece[0] != fit.piece[-1]
    straight = split_chains(arm1, np.zeros(len(arm1), dtype=np.intp), o, PIXEL)
    assert len(straight.count) == 1
    assert abs(straight.axis[0] @ np.array([0.0, 1.0, 0.0])) == pytest.approx(1.0)
    assert straight.t_hi[0] - straight.t_lo[0] == pytest.approx(6.0)


def test_depth_staircases_are_not_chained(raycast):
    """A face seen almost edge-on ends one pixel after its near corner: the corner's rays
    and the face's far end are both near sides of the same far direction, side by side; a
    near ray that is itself the far ray of another discontinuity is chained apart."""
    scan = raycast((43.0, 27.5, 10.0), [((0.0, 31.0, 0.0), (8.0, 41.0, 10.0))])
    d = find_discontinuities(classify(scan))
    labels, n = label_chains(d)
    key = {
        (int(k), int(r), int(c)): i
        for i, (k, (r, c)) in enumerate(zip(d.direction, d.near, strict=True))
    }
    pairs = [
        (i, key[(int(d.direction[i]), int(d.far[i, 0]), int(d.far[i, 1]))])
        for i in range(len(d))
        if (int(d.direction[i]), int(d.far[i, 0]), int(d.far[i, 1])) in key
    ]
    assert len(pairs) > 5
    assert all(labels[i] != labels[j] for i, j in pairs)
    assert n == len(np.unique(labels))


def test_chains_and_empty_inputs(raycast):
    d = find_discontinuities(classify(raycast((0.0, 0.0, 5.0), ground=False)))
    labels, n = label_chains(d)
    assert labels.shape == (0,) and n == 0
    planes = occlusion_planes(d, np.zeros(3), 60.0, PIXEL)
    assert len(planes) == 0
    with pytest.raises(ValueError):
        occlusion_planes(d, np.array([np.nan, 0.0, 0.0]), 60.0, PIXEL)
    fit = split_chains(np.zeros((0, 3)), np.zeros(0, dtype=np.intp), np.zeros(3), PIXEL)
    assert fit.piece.shape == (0,)


def test_min_support_and_length_drop_small_edges(raycast):
    scan = raycast((0.0, 0.0, 5.0), [((20.0, -1.0, 0.0), (21.0, 1.0, 3.0))])
    assert len(planes_of(scan)) > 0
    strict = PerceptionConfig(min_support=100)
    assert len(Perception(strict)(scan, TrackerState(scan.origin, np.zeros(3))).planes) == 0
