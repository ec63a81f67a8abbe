"""Section 3.5 (planar.heading): the target's velocity, heading probabilities, combination."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from aerial_vantage.perception.scene import (
    LocalScene,
    OcclusionPlanes,
    RangeSurface,
    TargetEstimate,
    TrackerState,
)
from aerial_vantage.tracking.planar.heading import (
    TargetHistory,
    action_velocity,
    combine_actions,
    heading_distribution,
    heading_probabilities,
    history_velocity,
    subtended_interval,
    wrapped_normal_mass,
    zone_intervals,
    zones_intervals,
)

# The fig. 3.7 frame used by the hand computations: tracker at the origin, O_v = (4, 0), the
# hidden region counter-clockwise of G (side +1), so n_hat = (0, -1) points to the visible side.
X = np.zeros(2)
OV = np.array([[4.0, 0.0]])
SIDE = np.array([1])


def rotation(a: float) -> np.ndarray:
    return np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])


def test_action_velocity_scale_and_clip():
    np.testing.assert_allclose(action_velocity([0.01, 0.0], 2.0, 0.1), [0.4, 0.0])
    v = action_velocity([3.0, 4.0], 2.0, 0.1)
    np.testing.assert_allclose(np.linalg.norm(v), 2.0)
    np.testing.assert_allclose(v / 2.0, [0.6, 0.8])
    np.testing.assert_array_equal(action_velocity([0.0, 0.0], 2.0, 0.1), [0.0, 0.0])


def test_wrapped_normal_mass():
    np.testing.assert_allclose(
        wrapped_normal_mass([-0.3], [0.3], 0.0, 0.3), [math.erf(1 / math.sqrt(2))]
    )
    np.testing.assert_allclose(wrapped_normal_mass([0.0], [2 * math.pi], 1.0, 2.0), [1.0])
    # Wrapping: the mass of [pi - 0.2, pi + 0.2] around a mean at -pi equals that around pi.
    np.testing.assert_allclose(
        wrapped_normal_mass([math.pi - 0.2], [math.pi + 0.2], -math.pi, 0.4),
        wrapped_normal_mass([-0.2], [0.2], 0.0, 0.4),
    )
    np.testing.assert_allclose(wrapped_normal_mass([0.0], [math.pi / 2], 0.0, math.inf), [0.25])


def test_heading_distribution():
    mu, s = heading_distribution([0.0, 2.0], 0.2, 0.5)
    assert mu == pytest.approx(math.pi / 2)
    assert s == pytest.approx(math.hypot(0.5, 0.1))
    assert heading_distribution([0.0, 0.0], 0.2, 0.5)[1] == math.inf
    assert heading_distribution([1.0, 0.0], math.inf, 0.5)[1] == math.inf


def test_subtended_interval_of_a_square():
    ring = [[2, -0.5], [3, -0.5], [3, 0.5], [2, 0.5]]
    lo, hi = subtended_interval(ring, [0, 0])
    np.testing.assert_allclose([lo, hi], [-math.atan(0.25), math.atan(0.25)])
    lo, hi = subtended_interval(ring, [2.5, 0.0])  # inside: every direction
    assert hi - lo == pytest.approx(2 * math.pi)
    # Behind the viewpoint (across the -pi / pi cut) the interval stays contiguous.
    lo, hi = subtended_interval([[-3, -0.5], [-2, -0.5], [-2, 0.5], [-3, 0.5]], [0, 0])
    assert hi - lo == pytest.approx(2 * math.atan(0.25))


def test_eq_3_21_overlap_split_uniform():
    # Zones [0, 1] and [0.5, 1.5] under the uniform f: the overlap [0.5, 1] is split evenly.
    hp = heading_probabilities([np.array([[0.0, 1.0]]), np.array([[0.5, 1.5]])], 0.0, math.inf)
    np.testing.assert_allclose(hp.p, [0.75 / (2 * math.pi), 0.75 / (2 * math.pi)])
    np.testing.assert_allclose(hp.mass.sum(), 1.0)
    assert hp.h.max() == 2


def test_eq_3_21_gaussian_and_disjoint():
    hp = heading_probabilities([np.array([[-0.2, 0.2]]), np.array([[1.0, 2.0]])], 0.0, 0.2)
    np.testing.assert_allclose(hp.p[0], math.erf(1 / math.sqrt(2)), rtol=1e-9)
    expected = 0.5 * (math.erf(2.0 / (0.2 * math.sqrt(2))) - math.erf(1.0 / (0.2 * math.sqrt(2))))
    np.testing.assert_allclose(hp.p[1], expected, atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(
    ivs=st.lists(st.tuples(st.floats(-7, 7), st.floats(0.0, 2 * math.pi)), min_size=1, max_size=6),
    mu=st.floats(-math.pi, math.pi),
    spread=st.one_of(st.floats(0.05, 3.0), st.just(math.inf)),
)
def test_heading_probabilities_sum_to_covered_mass(ivs, mu, spread):
    """Σ p_g equals the probability of hitting at least one zone (h >= 1), never more than 1."""
    zones = [np.array([[lo, lo + w]]) for lo, w in ivs]
    hp = heading_probabilities(zones, mu, spread)
    assert np.all(hp.p >= 0)
    np.testing.assert_allclose(hp.p.sum(), hp.mass[hp.h > 0].sum(), atol=1e-9)
    assert hp.p.sum() <= 1.0 + 1e-9
    np.testing.assert_allclose(hp.mass.sum(), 1.0, atol=1e-9)


def test_zone_intervals_of_a_split_zone():
    zone = shapely.MultiPolygon([shapely.box(2, -0.5, 3, 0.5), shapely.box(-0.5, 2, 0.5, 3)])
    iv = zone_intervals(zone, [0.0, 0.0])
    assert iv.shape == (2, 2)
    np.testing.assert_allclose(sorted(iv[:, 1] - iv[:, 0]), [2 * math.atan(0.25)] * 2)


def test_zones_intervals_match_each_zone_and_ring_alone():
    point = [0.4, -0.2]
    zones = [
        shapely.MultiPolygon([shapely.box(2, -0.5, 3, 0.5), shapely.box(-0.5, 2, 0.5, 3)]),
        shapely.Polygon(),
        shapely.box(-1, -1, 1, 1),  # around the point: every direction
        shapely.box(0.4, -0.2, 1.0, 1.0),  # touching it
        shapely.GeometryCollection(
            [shapely.LineString([(0, 0), (1, 1)]), shapely.box(-3, 0, -2, 5)]
        ),
        shapely.Polygon([(-3, -0.1), (-2, -0.1), (-2, 0.1), (-3, 0.1)]),  # across the -pi/pi cut
    ]
    got = zones_intervals(zones, point)
    assert [len(g) for g in got] == [2, 0, 1, 1, 1, 1]
    for zone, g in zip(zones, got, strict=True):
        rings = [
            shapely.get_coordinates(p.exterior)
            for p in shapely.get_parts(zone)
            if isinstance(p, shapely.Polygon) and not p.is_empty and p.area > 0
        ]
        want = np.array([subtended_interval(r, point) for r in rings]).reshape(-1, 2)
        np.testing.assert_array_equal(g, want)
    assert got[2][0, 1] - got[2][0, 0] == pytest.approx(2 * math.pi)
    assert tuple(got[3][0]) == (-math.pi, math.pi)
    assert zones_intervals([], point) == []


def test_eq_3_20_combination_is_the_weighted_sum():
    p = np.array([0.2, 0.5, 0.3])
    a = np.array([[1.0, 0.0], [0.0, 2.0], [-1.0, -1.0]])
    np.testing.assert_allclose(combine_actions(p, a), [0.2 - 0.3, 1.0 - 0.3])
    np.testing.assert_array_equal(combine_actions(np.zeros(0), np.zeros((0, 2))), [0.0, 0.0])
    with pytest.raises(ValueError):
        combine_actions([1.0], np.zeros((2, 2)))


def test_history_velocity_is_the_least_squares_line():
    t = np.array([0.0, 0.1, 0.2, 0.3, 0.4])
    x = np.column_stack([1.0 + 1.5 * t, -2.0 + 0.5 * t])
    v, sigma = history_velocity(t, x, 0.1)
    np.testing.assert_allclose(v, [1.5, 0.5])
    np.testing.assert_allclose(sigma, 0.1 / math.sqrt(np.sum((t - t.mean()) ** 2)))
    noisy = x + np.random.default_rng(0).normal(0.0, 0.05, x.shape)
    np.testing.assert_allclose(history_velocity(t, noisy, 0.1)[0], np.polyfit(t, noisy, 1)[0])
    assert history_velocity([1.0, 1.0], [[0.0, 0.0], [1.0, 1.0]], 0.1)[1] == math.inf


def _scene_with_target(position, velocity, time, detected=True, tracked=True):
    est = TargetEstimate(
        detected, tracked, np.r_[position, 1.5], np.r_[velocity, 0.0], 2.5, 0, np.r_[position, 1.5]
    )
    return LocalScene(
        TrackerState(np.array([0.0, 0.0, 1.5]), np.zeros(3), 0.0, time),
        OcclusionPlanes.empty(),
        RangeSurface(np.zeros((1, 1), bool), np.zeros((0, 3)), 0.0, 10.0),
        np.zeros((0, 3)),
        est,
    )


def test_target_history_fits_its_window_and_forgets_a_lost_target():
    h = TargetHistory(window=4, position_sigma=0.1)
    noisy = np.array([5.0, 5.0])  # the perception's own (3-point) estimate
    # Fewer than three detections: the perception's estimate.
    for k in range(2):
        v, s = h.update(_scene_with_target([0.2 * k, 0.0], noisy, 0.1 * k))
        np.testing.assert_array_equal(v, noisy)
    for k in range(2, 7):
        v, _ = h.update(_scene_with_target([0.2 * k, 0.0], noisy, 0.1 * k))
        np.testing.assert_allclose(v, [2.0, 0.0])
    assert len(h.times) == 4
    # A missed scan within the hold keeps the fit without adding a point.
    v, _ = h.update(_scene_with_target([1.2, 0.0], noisy, 0.7, detected=False))
    np.testing.assert_allclose(v, [2.0, 0.0])
    assert len(h.times) == 4
    h.update(_scene_with_target([1.2, 0.0], noisy, 0.8, detected=False, tracked=False))
    assert h.times == []
    off = TargetHistory(window=0, position_sigma=0.1)
    for k in range(5):
        v, _ = off.update(_scene_with_target([0.2 * k, 0.0], noisy, 0.1 * k))
    np.testing.assert_array_equal(v, noisy)
