"""Range surface, FoV bounds and obstacle points (thesis 5.1.2, 5.3.2, 3.6.2)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from aerial_vantage.perception.config import PerceptionConfig
from aerial_vantage.perception.rays import classify
from aerial_vantage.perception.surface import (
    fov_bounds,
    obstacle_points,
    range_surface,
    voxel_downsample,
)


def test_coverage_of_the_ground_seen_from_10_m(raycast):
    """Rays below -asin(10/60) = -9.6 deg hit the ground within range: rows -60..-10 (51 of
    91) return, the 40 rows from -9 to +30 deg do not."""
    rs = range_surface(classify(raycast((0.0, 0.0, 10.0))))
    assert rs.coverage == pytest.approx(40 / 91)
    assert rs.mask.shape == (91, 360)
    assert np.all(rs.mask[51:]) and not np.any(rs.mask[:51])
    # Every 4th row and column of the no-return rays.
    assert rs.directions.shape == (np.count_nonzero(rs.mask[::4, ::4]), 3)
    assert np.allclose(np.linalg.norm(rs.directions, axis=1), 1.0)
    assert np.all(np.isnan(rs.fov_bounds)) and rs.fov == pytest.approx(2 * np.pi)


def test_no_return_scan_has_full_coverage_and_dropouts_are_not_no_return(raycast):
    assert range_surface(classify(raycast((0.0, 0.0, 5.0), ground=False))).coverage == 1.0
    rng = np.random.default_rng(0)
    rs = range_surface(classify(raycast((0.0, 0.0, 5.0), ground=False, dropout=0.1, rng=rng)))
    assert 0.85 < rs.coverage < 0.95


def test_fov_bounds_are_world_azimuths():
    assert np.allclose(fov_bounds(0.5, np.pi), [0.5 - np.pi / 2, 0.5 + np.pi / 2])
    # Wrapped to [-pi, pi).
    assert np.allclose(fov_bounds(3.0, np.pi / 2), [3.0 - np.pi / 4, 3.0 + np.pi / 4 - 2 * np.pi])
    assert np.all(np.isnan(fov_bounds(1.0, 2 * np.pi)))


def test_limited_fov_range_surface(raycast):
    scan = raycast((0.0, 0.0, 5.0), heading=1.0, fov_deg=180.0)
    rs = range_surface(classify(scan))
    assert np.allclose(rs.fov_bounds, [1.0 - np.pi / 2, 1.0 + np.pi / 2])
    assert rs.fov == pytest.approx(np.pi)


def test_obstacle_points_exclude_the_target_and_are_capped(raycast, city_boxes):
    scan = raycast((2.0, 1.0, 8.0), city_boxes, target=((5.0, 1.0, 8.0), 0.6))
    assert scan.target_mask.sum() > 20
    pts = obstacle_points(classify(scan))
    assert pts.ndim == 2 and pts.shape[1] == 3 and 100 < len(pts) <= 4000
    assert np.min(np.linalg.norm(pts - np.array([5.0, 1.0, 8.0]), axis=1)) > 0.6 + 1e-6
    # Points are real returns: on the ground or on a box.
    boxes = np.array(city_boxes)
    inside = np.any(
        np.all(
            (pts[:, None] >= boxes[None, :, 0] - 1e-6) & (pts[:, None] <= boxes[None, :, 1] + 1e-6),
            axis=2,
        ),
        axis=1,
    )
    assert np.all(inside | (np.abs(pts[:, 2]) < 1e-6))
    capped = obstacle_points(classify(scan), PerceptionConfig(max_obstacle_points=50))
    assert len(capped) == 50
    assert len(obstacle_points(classify(raycast((0.0, 0.0, 5.0), ground=False)))) == 0


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10_000), st.floats(0.2, 3.0))
def test_voxel_downsample_keeps_one_point_per_occupied_voxel(seed, voxel):
    rng = np.random.default_rng(seed)
    p = rng.uniform(-20, 20, (500, 3))
    q = voxel_downsample(p, voxel)
    cells_in = {tuple(c) for c in np.floor(p / voxel).astype(int)}
    cells_out = [tuple(c) for c in np.floor(q / voxel).astype(int)]
    assert len(cells_out) == len(set(cells_out)) == len(cells_in)
    # Each output is one of the inputs.
    assert np.all(np.min(np.linalg.norm(q[:, None] - p[None], axis=2), axis=1) == 0.0)


def test_voxel_downsample_edge_cases():
    assert voxel_downsample(np.zeros((0, 3)), 1.0).shape == (0, 3)
    with pytest.raises(ValueError):
        voxel_downsample(np.zeros((4, 2)), 1.0)
    with pytest.raises(ValueError):
        voxel_downsample(np.zeros((4, 3)), 0.0)
