"""Perception's fast kernels agree exactly with their reference versions
(aerial_vantage.perception.reference) on random range images."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from aerial_vantage.numerics import cross
from aerial_vantage.perception import reference
from aerial_vantage.perception.config import PerceptionConfig
from aerial_vantage.perception.discontinuities import _jump_pairs
from aerial_vantage.perception.fast import cross_rows
from aerial_vantage.perception.link_kernel import link_labels
from aerial_vantage.perception.neighbours import target_bridges
from aerial_vantage.perception.rays import classify
from aerial_vantage.sensing.scan import RangeScan
from aerial_vantage.sensing.sweep import sensor_directions

MAX_RANGE = 15.0


def _scan(ranges: np.ndarray, target: np.ndarray, full_circle: bool) -> RangeScan:
    h, w = ranges.shape
    if full_circle:
        az, fov = np.arange(w) * (2.0 * np.pi / w), 2.0 * np.pi
    else:
        az, fov = np.linspace(-0.5, 0.5, w), 1.0
    el = np.linspace(-0.3, 0.3, h) if h > 1 else np.zeros(1)
    return RangeScan(
        origins=np.zeros((w, 3)),
        directions=sensor_directions(az, el),
        ranges=ranges,
        geom_ids=np.where(np.isfinite(ranges), 1, -1).astype(np.int32),
        target_mask=target,
        azimuths=az,
        elevations=el,
        times=np.zeros(w),
        max_range=MAX_RANGE,
        fov=fov,
    ).validate()


@st.composite
def range_images(draw):
    h = draw(st.integers(1, 6))
    w = draw(st.integers(3, 12))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    # Hits clustered at a few depths, so both jumps and near misses of the threshold occur.
    depth = rng.choice([2.0, 2.4, 5.0, 9.0, 14.0], size=(h, w)) + rng.normal(0.0, 0.3, (h, w))
    kind = rng.choice(3, size=(h, w), p=[0.7, 0.2, 0.1])  # hit, no return, dropout
    ranges = np.where(kind == 0, np.abs(depth), np.where(kind == 1, np.inf, np.nan))
    target = rng.random((h, w)) < draw(st.sampled_from([0.0, 0.15, 0.5]))
    if draw(st.booleans()) and h > 1:
        target[rng.integers(h)] = True  # a whole row of target rays
    return _scan(ranges, target, draw(st.booleans()))


@settings(max_examples=150, deadline=None)
@given(scan=range_images(), bridge=st.integers(0, 4))
def test_jump_pairs_match_the_ray_by_ray_threshold(scan, bridge):
    config = PerceptionConfig(target_bridge_max=bridge)
    rays = classify(scan)
    h, w = rays.shape
    target_rays = rays.target.ravel().nonzero()[0]
    bridges = target_bridges(target_rays, h, w, rays.wraps, bridge) if target_rays.size else None
    with np.errstate(invalid="ignore"):
        ab, code = _jump_pairs(
            rays.ranges, rays.no_return, rays.unknown, MAX_RANGE, bridges, rays.wraps, config
        )
    fast = sorted(zip(ab[0].tolist(), ab[1].tolist(), code.tolist(), strict=True))
    assert fast == reference.jump_pairs(rays, config)


@settings(max_examples=50, deadline=None)
@given(
    n=st.integers(0, 40), seed=st.integers(0, 2**32 - 1), scale=st.sampled_from([1e-6, 1.0, 1e4])
)
def test_cross_rows_is_numpys_cross_bit_for_bit(n, seed, scale):
    rng = np.random.default_rng(seed)
    a, b = rng.normal(0.0, scale, (2, n, 3))
    fast = cross_rows(a, b)
    np.testing.assert_array_equal(fast.view(np.uint64), reference.cross_rows(a, b).view(np.uint64))
    np.testing.assert_array_equal(fast, cross(a, b))


@settings(max_examples=150, deadline=None)
@given(
    scan=range_images(),
    link_abs=st.sampled_from([0.0, 0.3, 1.0]),
    link_rel=st.sampled_from([0.0, 0.06, 0.3]),
)
def test_link_labels_are_ndimage_labels_of_the_interleaved_image(scan, link_abs, link_rel):
    r = np.ascontiguousarray(scan.ranges)
    labels, n = link_labels(r, link_abs, link_rel)
    expected, m = reference.link_labels(r, link_abs, link_rel)
    assert labels.dtype == np.int32 and n == m
    np.testing.assert_array_equal(labels, expected)


def test_link_labels_match_on_an_image_of_a_whole_sweep():
    # 91 x 360 like the default laser: smooth surfaces (a random walk of range along each
    # row and down the columns), steps between them, and holes without a return
    rng = np.random.default_rng(7)
    r = (
        10.0
        + np.cumsum(rng.normal(0.0, 0.2, (91, 360)), axis=1)
        + np.cumsum(rng.normal(0.0, 0.2, (91, 1)), axis=0)
    )
    r = np.abs(r) + 5.0 * (rng.random((91, 360)) < 0.05)
    r[rng.random((91, 360)) < 0.1] = np.inf
    labels, n = link_labels(r, 0.3, 0.06)
    expected, m = reference.link_labels(r, 0.3, 0.06)
    assert n == m > 100
    np.testing.assert_array_equal(labels, expected)
