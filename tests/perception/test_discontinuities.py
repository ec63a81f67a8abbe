"""Range discontinuities (thesis 3.8, 5.5.2): thresholds, near/far sides, unknown rays."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from aerial_vantage.perception.config import PerceptionConfig
from aerial_vantage.perception.continuity import line_ray_range
from aerial_vantage.perception.discontinuities import find_discontinuities, range_jump
from aerial_vantage.perception.neighbours import FAR_CCW, FAR_CW, FAR_DOWN, FAR_UP
from aerial_vantage.perception.rays import classify, wraps_around


def test_range_jump_threshold_by_hand():
    # max(0.5, 0.1 * 10) = 1.0: 1.1 m is a jump, 0.9 m is not; no return counts as 60 m.
    r_n = np.array([10.0, 10.0, 10.0, 58.0, 2.0, 2.0])
    r_f = np.array([11.1, 10.9, np.inf, np.inf, 2.6, 2.4])
    assert range_jump(r_n, r_f, 60.0, 0.5, 0.1).tolist() == [True, False, True, False, True, False]


def test_line_ray_range_by_hand():
    # The x axis through (1,0,0) -> (2,0,0) meets the ray from (3,1,0) going -y at s = 1.
    s = line_ray_range(
        np.array([[1.0, 0, 0]]),
        np.array([[2.0, 0, 0]]),
        np.array([[3.0, 1, 0]]),
        np.array([[0.0, -1, 0]]),
    )
    assert s == pytest.approx([1.0])
    # Behind N (t < 0) and parallel lines give no intersection.
    s = line_ray_range(
        np.array([[1.0, 0, 0], [0, 0, 0]]),
        np.array([[2.0, 0, 0], [1, 0, 0]]),
        np.array([[0.5, 1, 0], [0, 1, 0]]),
        np.array([[0.0, -1, 0], [1, 0, 0]]),
    )
    assert np.all(np.isinf(s))
    with pytest.raises(ValueError):
        line_ray_range(np.zeros((2, 3)), np.zeros((3, 3)), np.zeros((3, 3)), np.zeros((3, 3)))


@pytest.mark.parametrize("z", [1.5, 2.0, 5.0, 10.0, 30.0])
def test_flat_ground_has_no_discontinuities(raycast, z):
    """The ground's range grows fast at grazing elevations and leaves range at the horizon:
    neither is an occlusion (the extended surface predicts the next ray)."""
    assert len(find_discontinuities(classify(raycast((0.0, 0.0, z))))) == 0


def test_wall_top_near_side_on_the_wall_far_side_above(raycast, make_wall):
    scan = raycast((0.0, 0.0, 2.0), [make_wall((8.0, -5.0), (8.0, 5.0), 3.0)])
    d = find_discontinuities(classify(scan))
    up = d.direction == FAR_UP
    assert up.sum() > 40
    # Near rays hit the wall face (x = 7.85) just below its top; far rays see nothing.
    hits = scan.hit_points()[d.near[up, 0], d.near[up, 1]]
    assert np.allclose(hits[:, 0], 7.85)
    assert np.all((hits[:, 2] > 2.8) & (hits[:, 2] <= 3.0))
    assert np.all(np.isinf(d.far_range[up]))
    assert np.all(d.far[up, 0] == d.near[up, 0] + 1)
    # Edge points lie on the top edge within the half-pixel error (8.5 m * 0.5 deg = 7 cm).
    assert np.all(np.abs(d.point[up, 2] - 3.0) < 0.08)
    assert np.allclose(d.point[up, 0], 7.85, atol=1e-6)
    # Azimuth discontinuities: the two wall ends (far side outward) and the steps of the
    # top edge's image, which descends towards the ends.
    ccw, cw = d.direction == FAR_CCW, d.direction == FAR_CW
    on_top = np.abs(d.point[:, 2] - 3.0) < 0.08
    assert np.all(on_top[ccw] | (np.abs(d.point[ccw, 1] - 5.0) < 0.01))
    assert np.all(on_top[cw] | (np.abs(d.point[cw, 1] + 5.0) < 0.01))
    assert (np.abs(d.point[ccw, 1] - 5.0) < 0.01).sum() > 10
    assert not np.any(d.direction == FAR_DOWN)


def test_near_side_is_nearer_and_a_hit(raycast, city_boxes):
    d = find_discontinuities(classify(raycast((2.0, 1.0, 8.0), city_boxes)))
    assert len(d) > 100
    assert np.all(d.near_range < d.far_range)
    assert np.all(d.rays.hit[d.near[:, 0], d.near[:, 1]])
    assert np.array_equal(d.near_mask().sum(), len(np.unique(d.near, axis=0)))


def test_dropouts_are_neither_near_nor_far(raycast, make_wall):
    rng = np.random.default_rng(3)
    scan = raycast(
        (0.0, 0.0, 2.0), [make_wall((8.0, -5.0), (8.0, 5.0), 3.0)], dropout=0.05, rng=rng
    )
    d = find_discontinuities(classify(scan))
    nan = np.isnan(scan.ranges)
    assert not nan[d.near[:, 0], d.near[:, 1]].any()
    assert not nan[d.far[:, 0], d.far[:, 1]].any()
    # Dropouts inside the wall create no discontinuity: all near points are on the rim.
    rim = (np.abs(d.point[:, 2] - 3.0) < 0.1) | (np.abs(np.abs(d.point[:, 1]) - 5.0) < 0.05)
    assert rim.all()


def test_target_rays_are_transparent(raycast, make_wall):
    # Only the target, in empty space: no discontinuity at all.
    scan = raycast((0.0, 0.0, 5.0), ground=False, target=((6.0, 0.0, 5.0), 0.5))
    assert scan.target_mask.sum() > 10
    assert len(find_discontinuities(classify(scan))) == 0
    # In front of a wall: nothing on or around the target's rays.
    wall = make_wall((8.0, -5.0), (8.0, 5.0), 3.0)
    scan = raycast((0.0, 0.0, 1.5), [wall], target=((5.0, 0.0, 1.5), 0.5))
    d = find_discontinuities(classify(scan))
    tm = scan.target_mask
    assert not tm[d.near[:, 0], d.near[:, 1]].any() and not tm[d.far[:, 0], d.far[:, 1]].any()
    rim = (np.abs(d.point[:, 2] - 3.0) < 0.1) | (np.abs(np.abs(d.point[:, 1]) - 5.0) < 0.05)
    assert rim.all()


def test_edge_right_behind_the_target_is_still_found(raycast, make_wall):
    """The target hides the wall's end for some rows; comparing across it finds the edge."""
    wall = make_wall((8.0, -5.0), (8.0, 5.0), 3.0)
    plain = find_discontinuities(classify(raycast((0.0, 0.0, 1.5), [wall])))
    scan = raycast((0.0, 0.0, 1.5), [wall], target=((5.0, 3.125, 1.5), 0.4))
    d = find_discontinuities(classify(scan))
    rows_plain = set(plain.near[plain.direction == FAR_CCW, 0])
    rows = set(d.near[d.direction == FAR_CCW, 0])
    covered = set(np.nonzero(scan.target_mask.any(axis=1))[0])
    assert covered & rows_plain
    assert rows_plain <= rows
    # Behind the target the end is only known to within the rays it hides (~1 pixel).
    ccw = d.direction == FAR_CCW
    on_top = np.abs(d.point[ccw, 2] - 3.0) < 0.1
    assert np.all(on_top | (np.abs(d.point[ccw, 1] - 5.0) < 0.2))


def test_edge_behind_a_target_on_the_seam_is_still_found(raycast, make_wall):
    """A target straddling the azimuth seam is one run of rays, bridged across the seam:
    the wall end right behind it is found in the rows the target covers as without it."""
    wall = make_wall((8.0, -5.0), (8.0, 0.0), 3.0)  # its end at azimuth 0, the seam
    heading = np.deg2rad(0.5)
    plain = find_discontinuities(classify(raycast((0.0, 0.0, 1.5), [wall], heading=heading)))
    scan = raycast((0.0, 0.0, 1.5), [wall], heading=heading, target=((5.0, 0.0, 1.5), 0.3))
    w = scan.shape[1]
    covered = np.flatnonzero(scan.target_mask[:, 0] & scan.target_mask[:, w - 1])
    assert covered.size >= 3  # the target's rays run across the seam
    d = find_discontinuities(classify(scan))
    az = (plain.direction == FAR_CCW) | (plain.direction == FAR_CW)
    az_t = (d.direction == FAR_CCW) | (d.direction == FAR_CW)
    rows_plain = set(plain.near[az, 0]) & set(covered)
    assert rows_plain and rows_plain <= set(d.near[az_t, 0])


def _walk_runs(t: np.ndarray, axis: int, wraps: bool) -> set:
    """Runs of True along rows (axis 1, closed if ``wraps``) or columns (axis 0), found ray
    by ray: (first, last, before, after, length) as flat indices, -1 outside the image."""
    h, w = t.shape
    lines = t if axis == 1 else t.T
    n = lines.shape[1]
    closed = wraps and axis == 1
    runs = set()
    for li, line in enumerate(lines):
        if closed and line.all():
            continue  # a full row has no neighbours

        def flat(p: int, li: int = li) -> int:
            return li * w + p if axis == 1 else p * w + li

        for p0 in range(n):
            prev_on = line[p0 - 1] if (p0 > 0 or closed) else False
            if not line[p0] or prev_on:
                continue
            k = 1
            while k < n and line[(p0 + k) % n] and (closed or p0 + k < n):
                k += 1
            p1 = (p0 + k - 1) % n
            if closed:
                before, after = flat((p0 - 1) % n), flat((p1 + 1) % n)
            else:
                before = flat(p0 - 1) if p0 > 0 else -1
                after = flat(p1 + 1) if p1 < n - 1 else -1
            runs.add((flat(p0), flat(p1), before, after, k))
    return runs


def _target_runs(target, axis, wraps):
    """The perception's runs (``target_runs``, both axes at once) of one axis, one entry per run
    as (first, last, before, after, length); a run through the seam once, from its first ray
    to its last (its part at column 0 ends at the ray before that part's ``after``)."""
    from aerial_vantage.perception.neighbours import target_runs

    h, w = target.shape
    idx = np.flatnonzero(target)
    if idx.size == 0:
        return set()
    runs = target_runs(idx, h, w, wraps)
    last = np.where(runs.enter[1], runs.last, runs.after - 1)
    sel = (runs.own & (runs.along_rows == (axis == 1))).nonzero()[0]
    return set(
        zip(
            runs.first[sel],
            last[sel],
            runs.before[sel],
            runs.after[sel],
            runs.length[sel],
            strict=True,
        )
    )


def test_target_runs_match_a_ray_by_ray_walk():
    """The target's runs against a direct walk along each row / column (wrapping rows)."""
    rng = np.random.default_rng(3)
    for _ in range(300):
        h, w = int(rng.integers(1, 6)), int(rng.integers(2, 9))
        t = rng.random((h, w)) < rng.uniform(0.1, 0.9)
        for axis in (0, 1):
            for wraps in (False, True):
                got = _target_runs(t, axis, wraps)
                assert got == _walk_runs(t, axis, wraps), (t.astype(int), axis, wraps)


def test_azimuth_seam_is_compared_for_full_circle(raycast, make_wall):
    # A wall end straddles heading + 180 deg (columns 179/180) or the seam (columns 359/0).
    scan = raycast(
        (0.0, 0.0, 2.0), [make_wall((8.0, 0.0), (8.0, 5.0), 3.0)], heading=np.deg2rad(0.5)
    )
    assert wraps_around(scan)
    d = find_discontinuities(classify(scan))
    seam = (d.direction == FAR_CW) & (d.near[:, 1] == 0) & (d.far[:, 1] == scan.shape[1] - 1)
    assert seam.sum() >= 10
    narrow = raycast((0.0, 0.0, 2.0), fov_deg=90.0)
    assert not wraps_around(narrow)


def test_empty_and_degenerate_scans(raycast):
    scan = raycast((0.0, 0.0, 5.0), ground=False)
    assert len(find_discontinuities(classify(scan))) == 0
    one_row = raycast((0.0, 0.0, 5.0), elevation_min_deg=0.0, elevation_max_deg=0.0)
    assert one_row.shape == (1, 360)
    assert len(find_discontinuities(classify(one_row))) == 0


@settings(max_examples=15, deadline=None)
@given(
    st.floats(4.0, 20.0),
    st.floats(-20.0, 20.0),
    st.floats(1.0, 6.0),
    st.floats(1.0, 6.0),
    st.floats(2.0, 20.0),
    st.floats(1.0, 25.0),
)
def test_random_box_discontinuities_are_consistent(raycast, x, y, sx, sy, height, z):
    box = ((x, y, 0.0), (x + sx, y + sy, height))
    scan = raycast((0.0, 0.0, z), [box])
    d = find_discontinuities(classify(scan))
    assert np.all(d.near_range < d.far_range)
    # Every near ray hits the box (never the ground: the ground only meets the box's foot).
    hits = scan.hit_points()[d.near[:, 0], d.near[:, 1]]
    lo, hi = np.array(box[0]) - 1e-6, np.array(box[1]) + 1e-6
    assert np.all((hits >= lo) & (hits <= hi))
    # The edge point lies on the half-pixel ray between the near and the far ray.
    mid = d.near_direction + d.far_direction
    mid /= np.linalg.norm(mid, axis=1, keepdims=True)
    u = (d.point - scan.origin) / np.linalg.norm(d.point - scan.origin, axis=1, keepdims=True)
    assert np.allclose(u, mid, atol=1e-9)


def test_grazing_rays_past_a_roof_onto_the_ground_are_no_edge(raycast):
    """Past a low box's roof the next rays graze the ground metres apart (35.8 m, then 47.7 m,
    then beyond range): one continuous ground, no discontinuity (hypothesis found it)."""
    box = ((4.0, 0.0, 0.0), (6.0, 1.0, 2.0))
    scan = raycast((0.0, 0.0, 2.5), [box])
    d = find_discontinuities(classify(scan))
    hits = scan.hit_points()[d.near[:, 0], d.near[:, 1]]
    assert np.all(hits[:, 2] > 0.05)  # every near ray is on the box, none on the ground
    unaware = find_discontinuities(classify(scan), PerceptionConfig(ground_height=None))
    on_ground = scan.hit_points()[unaware.near[:, 0], unaware.near[:, 1]][:, 2] < 0.05
    assert on_ground.any()  # without the ground plane the range jump alone would be an edge


def test_config_rejects_bad_tolerances():
    with pytest.raises(ValueError, match="jump_abs_tol"):
        PerceptionConfig(jump_abs_tol=0.0)
    with pytest.raises(ValueError, match="min_support"):
        PerceptionConfig(min_support=0)
