"""Escape probabilities (section 5.4, eqs. 5.11-5.12; gap zones, eq. 3.21) vs analytic values."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import planes_from_edges
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.special import erf

from aerial_vantage.perception.scene import OcclusionPlanes, RangeSurface, TargetEstimate
from aerial_vantage.tracking.prediction import (
    AZIMUTH_GAUSSIAN,
    HeadingModel,
    azimuth_mass,
    box_probability,
    escape_probabilities,
    fov_exit_probability,
    fov_probability,
    heading_density,
    heading_model,
    patch_angles,
    patch_distance,
    range_probability,
    zenith_mass,
)

ONE_SIGMA = erf(1.0 / np.sqrt(2.0))  # 0.682689...


def quad(a, b, fb, fa, n_hat) -> OcclusionPlanes:
    """One patch given by its four corners (B_e = a-b, far edge fa-fb) and its normal."""
    a, b, fb, fa, n = (np.asarray(x, dtype=float)[None] for x in (a, b, fb, fa, n_hat))
    p = (b - a) / np.linalg.norm(b - a)
    r = np.cross(n, p)
    return OcclusionPlanes(
        np.zeros(3), a, b, r, n, p, fa, fb, np.zeros(1, np.int8), np.ones(1, np.int32)
    )


def estimate(q, v=(0.0, 0.0, 0.0), sigma=float("inf")) -> TargetEstimate:
    q = np.asarray(q, dtype=float)
    return TargetEstimate(True, True, q, np.asarray(v, dtype=float), sigma, 0, q)


WALL = quad((10, -5, -5), (10, 5, -5), (10, 5, 5), (10, -5, 5), (-1, 0, 0))
"""A 10 m x 10 m square in the plane x = 10, seen from the origin."""


def test_heading_model_sigma():
    m = heading_model(np.array([2.0, 0.0, 0.0]), 0.5, 0.1)
    assert m.sigma == pytest.approx(np.arctan2(0.5, 2.0))
    assert m.phi_v == pytest.approx(np.pi / 2) and m.theta_v == pytest.approx(0.0)
    assert heading_model(np.array([2.0, 0.0, 0.0]), 0.5, 0.35).sigma == pytest.approx(0.35)
    unknown = heading_model(np.zeros(3), 0.1, 0.35)
    assert unknown.sigma == pytest.approx(np.pi) and unknown.azimuth == "uniform"
    assert heading_model(np.array([1.0, 1, 0]), float("inf"), 0.35).sigma == pytest.approx(np.pi)
    with pytest.raises(ValueError):
        heading_model(np.ones(3), 0.1, 0.3, azimuth="cauchy")


def test_zenith_and_azimuth_masses():
    # ±1 σ about a horizontal heading; the truncation to [0, π] removes ~1e-7 of the mass
    assert zenith_mass(np.pi / 2 - 0.3, np.pi / 2 + 0.3, np.pi / 2, 0.3) == pytest.approx(
        ONE_SIGMA, rel=1e-6
    )
    assert zenith_mass(0.0, np.pi, 0.4, 0.7) == pytest.approx(1.0)
    assert zenith_mass(1.0, 0.5, 0.4, 0.7) == 0.0
    uniform = HeadingModel()
    assert azimuth_mass(0.0, np.pi / 2, uniform) == pytest.approx(0.25)
    gauss = HeadingModel(
        theta_v=3.0, phi_v=np.pi / 2, sigma=0.5, sigma_theta=0.5, azimuth=AZIMUTH_GAUSSIAN
    )
    assert azimuth_mass(2.5, 3.5, gauss) == pytest.approx(ONE_SIGMA, rel=1e-9)  # across the ±π seam
    assert azimuth_mass(-np.pi, np.pi, gauss) == pytest.approx(1.0)


def test_density_integrates_to_one():
    m = HeadingModel(theta_v=1.0, phi_v=1.2, sigma=0.4, sigma_theta=0.45, azimuth=AZIMUTH_GAUSSIAN)
    theta, phi = np.meshgrid(
        np.linspace(-np.pi, np.pi, 721), np.linspace(0, np.pi, 361), indexing="ij"
    )
    total = np.trapezoid(np.trapezoid(heading_density(theta, phi, m), phi[0], axis=1), theta[:, 0])
    assert total == pytest.approx(1.0, rel=1e-4)


def test_patch_angles_of_a_square_in_front():
    theta1, theta2, phi1, phi2 = patch_angles(WALL, np.zeros(3), 0.0)
    assert theta1[0] == pytest.approx(-np.arctan(0.5)) and theta2[0] == pytest.approx(
        np.arctan(0.5)
    )
    assert phi1[0] == pytest.approx(np.arccos(5 / np.sqrt(150)))  # upper corners
    assert phi2[0] == pytest.approx(np.arccos(-5 / np.sqrt(125)))  # B_e's point nearest the target
    # eq. 5.12, uniform azimuth and the zenith Gaussian N(π/2, σ = π) truncated to [0, π]
    p = box_probability(theta1, theta2, phi1, phi2, HeadingModel())
    s = np.pi * np.sqrt(2.0)
    zenith = (erf((phi2[0] - np.pi / 2) / s) - erf((phi1[0] - np.pi / 2) / s)) / (
        2 * erf(np.pi / 2 / s)
    )
    assert p[0] == pytest.approx(zenith * (theta2 - theta1)[0] / (2 * np.pi))


def test_patch_over_the_target_contains_the_pole():
    roof = quad((-5, -5, 10), (5, -5, 10), (5, 5, 10), (-5, 5, 10), (0, 0, -1))
    theta1, theta2, phi1, phi2 = patch_angles(roof, np.zeros(3), 0.0)
    assert theta2[0] - theta1[0] == pytest.approx(2 * np.pi)
    assert phi1[0] == 0.0
    assert phi2[0] == pytest.approx(np.arccos(10 / np.sqrt(150)))
    floor = quad((-5, -5, -10), (5, -5, -10), (5, 5, -10), (-5, 5, -10), (0, 0, 1))
    assert patch_angles(floor, np.zeros(3), 0.0)[3][0] == pytest.approx(np.pi)


def test_edge_on_patch_gets_mass_only_from_its_gap_zone():
    """Eq. 3.21: a patch seen edge-on subtends no azimuth; its δ-zone does."""
    q = np.array([10.0, 20.0, 0.0])  # in the plane x = 10, beside the square
    p0 = box_probability(*patch_angles(WALL, q, 0.0), HeadingModel())
    p1 = box_probability(*patch_angles(WALL, q, 1.0), HeadingModel())
    assert p0[0] == pytest.approx(0.0, abs=1e-12)
    # the zone's nearest side is 15 m away and ±1 m wide; its top and bottom corners at z = ±5
    dtheta = 2 * np.arctan(1 / 15)
    expected = zenith_mass(
        np.arccos(5 / np.sqrt(251)), np.arccos(-5 / np.sqrt(251)), np.pi / 2, np.pi
    )
    assert p1[0] == pytest.approx(expected * dtheta / (2 * np.pi))


def test_patch_distance():
    np.testing.assert_allclose(patch_distance(WALL, np.zeros(3)), [10.0])
    np.testing.assert_allclose(patch_distance(WALL, np.array([10.0, 8.0, 9.0])), [5.0])


def test_target_inside_a_gap_zone_heads_through_it():
    sky = RangeSurface(np.zeros((2, 2), bool), np.zeros((0, 3)), 0.0, 60.0)
    far = quad((-50, 40, -5), (-50, 50, -5), (-50, 50, 5), (-50, 40, 5), (1, 0, 0))
    both = OcclusionPlanes.concatenate(WALL, far)
    probs = escape_probabilities(both, sky, estimate((10.5, 0.0, 0.0)), sigma_min=0.3, delta=1.0)
    assert probs.raw_plane[0] == 1.0
    assert probs.plane[0] > probs.plane[1]
    assert probs.plane.sum() == pytest.approx(1.0)


def test_range_surface_of_the_whole_sphere_has_all_the_mass():
    """A uniform heading and no return anywhere: Σ density x cell area = 1 (eq. 5.11)."""
    h, w = 180, 360
    el = np.radians(np.arange(h) - 89.5)
    az = np.radians(np.arange(w) + 0.5)
    e, a = np.meshgrid(el, az, indexing="ij")
    d = np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)], axis=-1).reshape(-1, 3)
    surface = RangeSurface(np.ones((h, w), bool), d, 1.0, 60.0)
    assert range_probability(surface, HeadingModel()) == pytest.approx(1.0, rel=1e-3)
    upper = RangeSurface(
        np.broadcast_to((el > 0)[:, None], (h, w)).copy(), d[(e > 0).ravel()], 0.5, 60.0
    )
    assert range_probability(upper, HeadingModel()) == pytest.approx(0.5, rel=1e-2)


def test_prediction_focuses_on_the_heading():
    """Section 3.5.1 / fig. 3.16: the surface the target heads for gets the large probability."""
    left = quad((-5, 10, -5), (5, 10, -5), (5, 10, 5), (-5, 10, 5), (0, -1, 0))
    right = quad((5, -10, -5), (-5, -10, -5), (-5, -10, 5), (5, -10, 5), (0, 1, 0))
    both = OcclusionPlanes.concatenate(left, right)
    none = RangeSurface(np.zeros((2, 2), bool), np.zeros((0, 3)), 0.0, 60.0)
    for azimuth in ("uniform", "gaussian"):
        towards_left = escape_probabilities(
            both,
            none,
            estimate((0, 0, 0), (0, 2, 0), 0.2),
            sigma_min=0.2,
            delta=0.5,
            azimuth=azimuth,
        )
        unknown = escape_probabilities(
            both, none, estimate((0, 0, 0)), sigma_min=0.2, delta=0.5, azimuth=azimuth
        )
        assert unknown.plane[0] == pytest.approx(unknown.plane[1])
        if azimuth == "gaussian":
            assert towards_left.plane[0] > 0.99
        else:
            # a uniform azimuth (the example of eq. 5.12) cannot tell two patches at the same
            # zenith apart; only the Gaussian azimuth option uses the heading's azimuth
            assert towards_left.plane[0] == pytest.approx(towards_left.plane[1])


def test_fov_probability_is_the_zenith_mass_outside_the_band():
    m = HeadingModel(theta_v=0.0, phi_v=np.pi / 2, sigma=0.3)
    lo, hi = np.radians(-60.0), np.radians(30.0)
    top = zenith_mass(0, np.radians(60), np.pi / 2, 0.3)
    bottom = zenith_mass(np.radians(150), np.pi, np.pi / 2, 0.3)
    assert fov_probability(m, lo, hi) == pytest.approx(top + bottom)
    assert fov_probability(m, -np.pi / 2, np.pi / 2) == 0.0
    assert fov_probability(HeadingModel(theta_v=0.0, phi_v=0.2, sigma=0.3), lo, hi) > 0.99
    none = RangeSurface(np.zeros((2, 2), bool), np.zeros((0, 3)), 0.0, 60.0)
    climbing = estimate((0, 0, 0), (0, 0, 3.0), 0.1)
    probs = escape_probabilities(
        WALL, none, climbing, sigma_min=0.2, delta=0.5, elevation_limits=(lo, hi)
    )
    assert probs.fov > 0.9 and probs.plane.sum() + probs.fov == pytest.approx(1.0)


def _exits_through_the_band_by_marching(rel, u, max_range, lo, hi, step=0.01):
    """Walk each ray from rel along u: does it leave the band before the range sphere?"""
    s = np.arange(step, 2 * max_range, step)
    p = rel[None, None, :] + s[None, :, None] * u[:, None, :]
    el = np.arctan2(p[..., 2], np.hypot(p[..., 0], p[..., 1]))
    out_band = (el < lo) | (el > hi)
    out_range = np.linalg.norm(p, axis=-1) > max_range
    first_band = np.where(out_band.any(1), out_band.argmax(1), s.size)
    first_range = np.where(out_range.any(1), out_range.argmax(1), s.size)
    return first_band < first_range


@pytest.mark.parametrize("elevation_deg", [-40.0, -10.0, 15.0])
def test_fov_exit_probability_is_the_mass_of_the_rays_that_leave_through_the_band(
    elevation_deg,
):
    """Sec. 3.5.1: p_g is the heading mass whose ray from the target meets the FoV surface.
    Checked against the same mass from rays walked step by step, on a (θ, φ) grid."""
    lo, hi, max_range = np.radians(-60.0), np.radians(30.0), 12.0
    e = np.radians(elevation_deg)
    rel = 5.0 * np.array([np.cos(e), 0.0, np.sin(e)])
    model = heading_model(np.array([0.0, 1.5, -0.8]), 0.3, 0.35, "gaussian")
    n_phi, n_theta = 36, 72
    phi = (np.arange(n_phi) + 0.5) * np.pi / n_phi
    theta = (np.arange(n_theta) + 0.5) * 2 * np.pi / n_theta
    t, p = (a.ravel() for a in np.meshgrid(theta, phi))
    u = np.stack([np.sin(p) * np.cos(t), np.sin(p) * np.sin(t), np.cos(p)], axis=1)
    through = _exits_through_the_band_by_marching(rel, u, max_range, lo, hi)
    cell = (np.pi / n_phi) * (2 * np.pi / n_theta)
    walked = float(heading_density(t[through], p[through], model).sum() * cell)
    got = fov_exit_probability(model, rel, max_range, lo, hi, delta=0.0)
    assert 0.02 < walked < 0.98, "the case must split the headings"
    assert got == pytest.approx(walked, abs=0.03)


def test_fov_exit_probability_gap_zone_outside_and_no_band():
    lo, hi = np.radians(-60.0), np.radians(30.0)
    model = heading_model(np.array([1.0, 0.0, 0.0]), 0.1, 0.35)
    near_bottom = 10.0 * np.array([np.cos(lo + 0.05), 0.0, np.sin(lo + 0.05)])  # 0.5 m off it
    assert fov_exit_probability(model, near_bottom, 60.0, lo, hi, delta=1.0) == 1.0
    assert fov_exit_probability(model, near_bottom, 60.0, lo, hi, delta=0.1) < 1.0
    below = np.array([1.0, 0.0, -5.0])  # at -79 deg: out of the band already
    assert fov_exit_probability(model, below, 60.0, lo, hi, delta=0.0) == 1.0
    middle = np.array([10.0, 0.0, -2.0])
    assert fov_exit_probability(model, middle, 60.0, -np.pi / 2, np.pi / 2, 1.0) == 0.0
    # a target beside a limit weighs more than one in the band's middle (the tracker view
    # cannot tell them apart)
    beside = fov_exit_probability(model, near_bottom, 60.0, lo, hi, delta=0.1)
    assert beside > fov_exit_probability(model, middle, 60.0, lo, hi, delta=0.1)


def test_escape_probabilities_see_the_band_from_the_target_by_default():
    lo, hi = np.radians(-60.0), np.radians(30.0)
    none = RangeSurface(np.zeros((2, 2), bool), np.zeros((0, 3)), 0.0, 60.0)
    sensor = np.array([0.0, 0.0, 9.6])
    est = estimate((1.5, 0.0, 7.0), (1.0, 0.0, 0.0), 0.1)  # at -60 + 0.5 deg below the sensor
    kw = dict(sigma_min=0.2, delta=0.5, elevation_limits=(lo, hi), max_range=60.0)
    seen = escape_probabilities(WALL, none, est, sensor_position=sensor, **kw)
    assert seen.raw_fov == 1.0  # inside the gap zone of the lower cone
    old = escape_probabilities(WALL, none, est, sensor_position=sensor, fov_view="tracker", **kw)
    assert old.raw_fov == pytest.approx(fov_probability(seen.model, lo, hi))
    assert old.raw_fov < 0.01
    with pytest.raises(ValueError, match="fov_view"):
        escape_probabilities(WALL, none, est, sensor_position=sensor, fov_view="sky", **kw)


def test_no_surfaces_and_unknown_target():
    none = RangeSurface(np.zeros((2, 2), bool), np.zeros((0, 3)), 0.0, 60.0)
    probs = escape_probabilities(
        OcclusionPlanes.empty(), none, estimate((1, 2, 3)), sigma_min=0.3, delta=1.0
    )
    assert probs.plane.shape == (0,) and probs.range == 0.0
    lost = escape_probabilities(WALL, none, TargetEstimate.unknown(), sigma_min=0.3, delta=1.0)
    np.testing.assert_array_equal(lost.plane, [0.0])


coord = st.floats(-40, 40, allow_nan=False)


@settings(max_examples=50, deadline=None)
@given(
    edges=st.lists(
        st.tuples(st.tuples(coord, coord, coord), st.tuples(coord, coord, coord)),
        min_size=1,
        max_size=5,
    ),
    q=st.tuples(coord, coord, coord),
    v=st.tuples(st.floats(-5, 5), st.floats(-5, 5), st.floats(-5, 5)),
    sigma=st.sampled_from([0.0, 0.3, float("inf")]),
    azimuth=st.sampled_from(["uniform", "gaussian"]),
    delta=st.floats(0.0, 3.0),
)
def test_probabilities_are_a_distribution(edges, q, v, sigma, azimuth, delta):
    a = np.array([e[0] for e in edges], dtype=float)
    b = a + np.array([e[1] for e in edges], dtype=float) + 1e-3
    planes = planes_from_edges(np.array([0.0, 0.0, 5.0]), a, b, hidden=a - np.array([0, 0, 1.0]))
    surface = RangeSurface(
        np.ones((3, 4), bool), np.array([[0.0, 0.0, 1.0], [1.0, 0, 0]]), 1.0, 60.0
    )
    probs = escape_probabilities(
        planes, surface, estimate(q, v, sigma), sigma_min=0.2, delta=delta, azimuth=azimuth
    )
    assert np.all(np.isfinite(probs.plane)) and np.isfinite(probs.range)
    assert np.all(probs.plane >= 0) and probs.range >= 0
    assert probs.plane.sum() + probs.range == pytest.approx(1.0)
