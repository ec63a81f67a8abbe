"""Escape probabilities in 3-D (thesis section 5.4, eqs. 5.11-5.12; gap zones of eq. 3.21).

The target's next heading is modelled in spherical coordinates at the target (fig. 5.11a):
azimuth θ about the world z axis and zenith φ from +z. The zenith is Gaussian about the
zenith φ_v of the velocity estimate, with a standard deviation σ from the estimate's
uncertainty relative to the speed; the azimuth is uniform (the thesis' example of eq. 5.12)
or Gaussian about the velocity's azimuth θ_v (an option). The probability that the target
escapes through a surface is the mass of that distribution over the angular range the
surface subtends at the target (eq. 5.11), integrated in closed form with ``erf``
(eq. 5.12), then normalised over all escape surfaces: the occlusion planes and the range
surface.

Patches seen edge-on (the target near the plane of G) subtend almost no angle although the
target may well slip through them; as in eq. 3.21 each plane is widened into its gap zone,
the patch thickened by ±δ along its normal, and a target within δ of a patch is taken to be
heading through it with probability one (before normalisation).

Approximations (documented, deliberate): the range a patch subtends is the (θ, φ) bounding
box of its corners, the point of B_e nearest the target and their ±δ offsets (a box that
contains a pole of the sphere spans all azimuths); overlapping zones are not split evenly as
in eq. 3.21 but the normalisation over all surfaces plays that role; the range surface's
no-return directions are seen from the tracker and used as seen from the target (D_max is
much larger than the tracker-target distance), each standing for an equal share of the
no-return cells, whose (θ, φ) area is taken as (fov / w)^2 (square scan cells).

Symbols
-------
θ, φ       azimuth about +z, zenith from +z of a heading at the target (rad)
θ_v, φ_v   azimuth and zenith of the velocity estimate (rad)
σ          zenith standard deviation: max(σ_min, atan2(velocity_sigma, |v'|)) (rad)
δ          gap-zone half-width (m), eq. 3.21
p_i        escape probability through plane i; p_R through the range surface

Symbols of this module: :class:`HeadingModel`, :func:`heading_model`,
:func:`zenith_mass`, :func:`azimuth_mass`, :func:`heading_density`, :func:`patch_angles`,
:func:`patch_distance`, :func:`box_probability`, :func:`range_probability`,
:func:`fov_probability`,
:func:`escape_probabilities`, :class:`EscapeProbabilities`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.special import erf

from aerial_vantage.perception.scene import OcclusionPlanes, RangeSurface, TargetEstimate
from aerial_vantage.tracking.constraints import TOL, all_finite, cross3

AZIMUTH_UNIFORM = "uniform"
AZIMUTH_GAUSSIAN = "gaussian"
AZIMUTH_MODELS = (AZIMUTH_UNIFORM, AZIMUTH_GAUSSIAN)
SIGMA_UNKNOWN = np.pi
"""σ (rad) used when the heading is unknown (no speed, or an infinite velocity_sigma)."""
RANGE_SAMPLES = 256
"""At most this many no-return directions are used to estimate the range surface's mass."""
_SQRT2 = np.sqrt(2.0)
_TWO_PI = 2.0 * np.pi
_SQRT_TWO_PI = float(np.sqrt(_TWO_PI))


@dataclass(frozen=True)
class HeadingModel:
    """The distribution over the target's heading (fig. 5.11a).

    Attributes
    ----------
    theta_v, phi_v : float
        Azimuth and zenith (rad) of the velocity estimate (0 and π/2 when unknown).
    sigma : float
        Zenith standard deviation σ (rad).
    sigma_theta : float
        Azimuth standard deviation (rad), σ / sin φ_v, used by the Gaussian azimuth model.
    azimuth : str
        ``"uniform"`` or ``"gaussian"``.
    """

    theta_v: float = 0.0
    phi_v: float = np.pi / 2
    sigma: float = SIGMA_UNKNOWN
    sigma_theta: float = SIGMA_UNKNOWN
    azimuth: str = AZIMUTH_UNIFORM


def heading_model(
    velocity: ArrayLike, velocity_sigma: float, sigma_min: float, azimuth: str = AZIMUTH_UNIFORM
) -> HeadingModel:
    """The heading distribution from a velocity estimate (section 5.4).

    σ = max(σ_min, atan2(velocity_sigma, |v'|)): the angle the velocity's uncertainty
    subtends relative to its speed. An unknown heading (zero speed or infinite uncertainty)
    gives σ = π and a uniform azimuth.

    Parameters
    ----------
    velocity : (3,) float64
        Target velocity estimate v' (m/s).
    velocity_sigma : float
        Its standard deviation (m/s); inf when unknown.
    sigma_min : float
        Floor σ_min on σ (rad), > 0.
    azimuth : str
        ``"uniform"`` or ``"gaussian"``.
    """
    if azimuth not in AZIMUTH_MODELS:
        raise ValueError(f"azimuth must be one of {AZIMUTH_MODELS}, got {azimuth!r}")
    v = np.asarray(velocity, dtype=np.float64)
    if v.shape != (3,):
        raise ValueError(f"velocity must have shape (3,), got {v.shape}")
    vx, vy, vz = v.tolist()
    speed = math.sqrt(vx * vx + vy * vy + vz * vz)
    if not math.isfinite(speed) or speed <= TOL.speed or not math.isfinite(velocity_sigma):
        return HeadingModel(sigma=SIGMA_UNKNOWN, sigma_theta=SIGMA_UNKNOWN, azimuth=AZIMUTH_UNIFORM)
    sigma = max(float(sigma_min), math.atan2(max(velocity_sigma, 0.0), speed))
    theta_v = math.atan2(vy, vx)
    phi_v = math.acos(min(max(vz / speed, -1.0), 1.0))
    sigma_theta = min(sigma / max(math.sin(phi_v), 1e-6), 1e6)
    return HeadingModel(theta_v, phi_v, sigma, sigma_theta, azimuth)


def zenith_mass(
    phi1: ArrayLike, phi2: ArrayLike, phi_v: float, sigma: float
) -> NDArray[np.float64]:
    """Mass of the zenith Gaussian N(φ_v, σ) truncated to [0, π] over [φ1, φ2] (eq. 5.12).

    Parameters
    ----------
    phi1, phi2 : (...) float64
        Zenith limits (rad), clipped to [0, π]; φ2 < φ1 gives 0.

    Returns
    -------
    (...) float64 in [0, 1].
    """
    bounds = np.broadcast_arrays(
        np.asarray(phi1, dtype=np.float64), np.asarray(phi2, dtype=np.float64)
    )
    return _zenith_bounds_mass(np.stack(bounds), phi_v, sigma)


def _zenith_bounds_mass(
    phi: NDArray[np.float64], phi_v: float, sigma: float
) -> NDArray[np.float64]:
    """:func:`zenith_mass` (eq. 5.12) of the stacked limits φ = (φ1, φ2), (2, ...) float64:
    one erf over both."""
    s = _SQRT2 * max(sigma, TOL.angle)
    z = erf((np.pi - phi_v) / s) - erf(-phi_v / s)
    e = erf((phi.clip(0.0, np.pi) - phi_v) / s)
    mass = (e[1] - e[0]) / max(z, 1e-300)
    return mass.clip(0.0, 1.0)


def azimuth_mass(theta1: ArrayLike, theta2: ArrayLike, model: HeadingModel) -> NDArray[np.float64]:
    """Mass of the azimuth distribution over [θ1, θ2] (rad, θ2 >= θ1, span <= 2π).

    Uniform: (θ2 - θ1) / 2π. Gaussian: the wrapped N(θ_v, σ_θ), with erf, summed over the
    three nearest wraps.

    Returns
    -------
    (...) float64 in [0, 1].
    """
    t1 = np.asarray(theta1, dtype=np.float64)
    t2 = np.asarray(theta2, dtype=np.float64)
    span = (t2 - t1).clip(0.0, _TWO_PI)
    if model.azimuth == AZIMUTH_UNIFORM:
        return span / _TWO_PI
    s = _SQRT2 * max(model.sigma_theta, TOL.angle)
    # centre the interval on the velocity azimuth so three wraps cover the Gaussian's mass
    lo = np.mod(t1 - model.theta_v + np.pi, _TWO_PI) - np.pi
    hi = lo + span
    mass = np.zeros(np.broadcast(lo, hi).shape)
    for k in (-1, 0, 1):
        mass = mass + 0.5 * (erf((hi + k * _TWO_PI) / s) - erf((lo + k * _TWO_PI) / s))
    return mass.clip(0.0, 1.0)


def heading_density(theta: ArrayLike, phi: ArrayLike, model: HeadingModel) -> NDArray[np.float64]:
    """Density p(φ) p(θ) of the heading model per unit (θ, φ) area (1/rad^2), eq. 5.11.

    Parameters
    ----------
    theta, phi : (...) float64
        Azimuth and zenith (rad).
    """
    theta = np.asarray(theta, dtype=np.float64)
    p_phi = _zenith_density(np.asarray(phi, dtype=np.float64), model)
    if model.azimuth == AZIMUTH_UNIFORM:
        # a constant; an array only where theta widens the result's shape
        p_theta: float | NDArray[np.float64] = 1.0 / _TWO_PI
        if np.shape(theta) != np.shape(p_phi):
            p_theta = np.full(np.shape(theta), p_theta)
    else:
        st = max(model.sigma_theta, TOL.angle)
        d = np.mod(theta - model.theta_v + np.pi, _TWO_PI) - np.pi
        p_theta = sum(np.exp(-0.5 * ((d + k * _TWO_PI) / st) ** 2) for k in (-1, 0, 1)) / (
            _SQRT_TWO_PI * st
        )
    return p_phi * p_theta


def _zenith_density(phi: NDArray[np.float64], model: HeadingModel) -> NDArray[np.float64]:
    """p(φ) of :func:`heading_density` (eq. 5.11): the zenith Gaussian N(φ_v, σ) truncated to
    [0, π], per radian."""
    s = max(model.sigma, TOL.angle)
    z = 0.5 * (erf((np.pi - model.phi_v) / (_SQRT2 * s)) - erf(-model.phi_v / (_SQRT2 * s)))
    return np.exp(-0.5 * ((phi - model.phi_v) / s) ** 2) / (_SQRT_TWO_PI * s * max(z, 1e-300))


def _patch_points(
    planes: OcclusionPlanes, q: NDArray[np.float64], delta: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The patch's corners (edge_start, edge_end, far_end, far_start) and the point of B_e
    nearest q, (5, n, 3), and those points offset by +δ and then -δ along n_hat, (10, n, 3).

    The nearest point of B_e stands in for the side where the patch comes closest to the
    target, where its angular extent peaks between the corners. Points come first so that
    the reductions over them run over whole rows.
    """
    a, b = planes.edge_start, planes.edge_end
    ab = b - a
    s = np.einsum("ij,ij->i", q - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), TOL.length**2)
    nearest = a + s.clip(0.0, 1.0)[:, None] * ab
    pts = np.concatenate([a, b, planes.far_end, planes.far_start, nearest]).reshape(5, *a.shape)
    off = delta * planes.n_hat
    out = np.empty((10, *a.shape))
    np.add(pts, off, out=out[:5])
    np.subtract(pts, off, out=out[5:])
    return pts, out


POLE_MARGIN = 0.01
"""Margin (m) of the pole test's (x, y) pre-check, far above the rounding of the edge test."""


def _pole_crossing(
    planes: OcclusionPlanes,
    q: NDArray[np.float64],
    rows: NDArray[np.intp] | None = None,
    quad: NDArray[np.float64] | None = None,
) -> NDArray[np.int8]:
    """(n,) int8: +1 if the ray q + t z (t > 0) crosses the patch, -1 for t < 0, else 0;
    for the planes ``rows`` only if given (without copying the other fields). ``quad``
    (m, 4, 3): the corners of these patches (edge_start, edge_end, far_end, far_start), if
    already gathered.

    The edge test (:func:`_pole_test`) works on the patch projected along n̂ onto the plane
    through edge_start, which the vertical line through q meets at one point. It runs only
    where q's (x, y) lies within :data:`POLE_MARGIN` of the (x, y) bounds of the projected
    corners: elsewhere that point lies outside the patch.
    """
    pick = (lambda x: x) if rows is None else (lambda x: x[rows])
    n = pick(planes.n_hat)
    if quad is None:
        quad = np.stack(
            [
                pick(planes.edge_start),
                pick(planes.edge_end),
                pick(planes.far_end),
                pick(planes.far_start),
            ],
            axis=1,
        )
    rel = quad - q
    depth = np.einsum("mkj,mj->mk", rel - rel[:, :1], n)  # corners' offsets along n̂
    xy = rel[..., :2] - depth[..., None] * n[:, None, :2]  # projected corners' (x, y) - q's
    near = ((xy.min(axis=1) <= POLE_MARGIN) & (xy.max(axis=1) >= -POLE_MARGIN)).all(axis=1)
    pole = np.zeros(n.shape[0], dtype=np.int8)
    test = near.nonzero()[0]
    if test.size:
        pole[test] = _pole_test(n[test], quad[test], q)
    return pole


def _pole_test(
    n: NDArray[np.float64], quad: NDArray[np.float64], q: NDArray[np.float64]
) -> NDArray[np.int8]:
    """The edge test of :func:`_pole_crossing` for patches with normals n (m, 3) and corners
    quad (m, 4, 3): where the vertical line through q meets each patch's plane, and whether
    that point lies on the inner side of all four edges."""
    start = quad[:, 0]
    nz = n[:, 2]
    crosses = np.abs(nz) > 1e-9  # a vertical plane never meets the vertical line
    t = np.einsum("ij,ij->i", start - q, n) / np.where(crosses, nz, 1.0)
    hit = np.repeat(q[None, :], t.shape[0], axis=0)  # q + t ẑ (rows of non-finite t are unused)
    hit[:, 2] += t
    edges = quad[:, [1, 2, 3, 0]] - quad
    side = np.einsum("ij,ikj->ik", n, cross3(edges, hit[:, None, :] - quad))
    inside = (side >= 0.0).all(axis=1) | (side <= 0.0).all(axis=1)
    ok = inside & crosses & np.isfinite(t)
    return np.where(ok, np.sign(t), 0).astype(np.int8)


def patch_angles(planes: OcclusionPlanes, target: ArrayLike, delta: float) -> tuple[NDArray, ...]:
    """The (θ, φ) box each plane's gap zone subtends at the target (fig. 5.11b).

    Parameters
    ----------
    planes : OcclusionPlanes
        n planes; the patch of plane i is the quadrilateral edge_start, edge_end, far_end,
        far_start.
    target : (3,) float64
        Target position q (m).
    delta : float
        Gap-zone half-width δ (m), eq. 3.21.

    Returns
    -------
    theta1, theta2, phi1, phi2 : (n,) float64
        Azimuth limits (θ2 - θ1 in [0, 2π]) and zenith limits (0 <= φ1 <= φ2 <= π), rad.
    """
    q = np.asarray(target, dtype=np.float64)
    if q.shape != (3,):
        raise ValueError(f"target must have shape (3,), got {q.shape}")
    theta, phi = _patch_boxes(planes, q, delta)
    return theta[0], theta[1], phi[0], phi[1]


def _patch_boxes(
    planes: OcclusionPlanes, q: NDArray[np.float64], delta: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """:func:`patch_angles` of a (3,) float64 q, its bounds stacked: θ = (θ1, θ2) and
    φ = (φ1, φ2), each (2, n) float64."""
    corners, points = _patch_points(planes, q, delta)
    rel = points - q  # (10, n, 3)
    x, y = rel[..., 0], rel[..., 1]
    # the points' azimuths relative to the centre's and their zeniths side by side, so that
    # one reduction each gives the lower and the upper bounds of both
    angles = np.empty((2, *x.shape))
    theta = np.arctan2(y, x)
    np.arctan2(np.hypot(x, y), rel[..., 2], out=angles[1])  # φ
    centre = rel.sum(axis=0)
    theta_c = np.arctan2(centre[:, 1], centre[:, 0])
    theta -= theta_c
    theta += np.pi
    np.subtract(np.mod(theta, _TWO_PI, out=theta), np.pi, out=angles[0])
    bounds = np.empty((2, 2, theta_c.shape[0]))  # [lower, upper][θ - θ_c, φ]
    np.minimum.reduce(angles, axis=1, out=bounds[0])
    np.maximum.reduce(angles, axis=1, out=bounds[1])
    theta = theta_c + bounds[:, 0]
    phi = bounds[:, 1]
    # a patch around a pole of the target's sphere spans wide azimuths; test only those
    wide = (theta[1] - theta[0] > 0.5 * np.pi).nonzero()[0]
    if wide.size:
        pole = np.zeros(theta_c.shape, dtype=np.int8)
        pole[wide] = _pole_crossing(planes, q, wide, corners[:4, wide].swapaxes(0, 1))
        if np.count_nonzero(pole):
            full = pole != 0
            theta = np.where(full, [[-np.pi], [np.pi]], theta)
            phi = np.stack([np.where(pole > 0, 0.0, phi[0]), np.where(pole < 0, np.pi, phi[1])])
    return theta, phi


def patch_distance(planes: OcclusionPlanes, target: ArrayLike) -> NDArray[np.float64]:
    """(n,) float64: shortest distance (m) from the target to each plane's patch (quadrilateral)."""
    q = np.asarray(target, dtype=np.float64)
    quad = np.stack([planes.edge_start, planes.edge_end, planes.far_end, planes.far_start], axis=1)
    n = planes.n_hat
    h = np.einsum("ij,ij->i", q - planes.edge_start, n)
    foot = q[None, :] - h[:, None] * n
    edges = np.roll(quad, -1, axis=1) - quad
    side = np.einsum("ij,ikj->ik", n, cross3(edges, foot[:, None, :] - quad))
    inside = np.all(side >= 0, axis=1) | np.all(side <= 0, axis=1)
    w = q[None, None, :] - quad
    ee = np.maximum(np.einsum("ikj,ikj->ik", edges, edges), TOL.length**2)
    s = np.clip(np.einsum("ikj,ikj->ik", w, edges) / ee, 0.0, 1.0)
    gap = w - s[..., None] * edges
    seg = np.sqrt(np.einsum("nkj,nkj->nk", gap, gap).min(axis=1))
    return np.where(inside, np.abs(h), seg)


def box_probability(
    theta1: ArrayLike, theta2: ArrayLike, phi1: ArrayLike, phi2: ArrayLike, model: HeadingModel
) -> NDArray[np.float64]:
    """Eq. 5.12: p = ∫_{θ1}^{θ2} ∫_{φ1}^{φ2} p(φ) p(θ) dφ dθ for (θ, φ) boxes, with erf.

    Returns
    -------
    (n,) float64 in [0, 1].
    """
    return zenith_mass(phi1, phi2, model.phi_v, model.sigma) * azimuth_mass(theta1, theta2, model)


def _box_mass(
    theta: NDArray[np.float64], phi: NDArray[np.float64], model: HeadingModel
) -> NDArray[np.float64]:
    """:func:`box_probability` (eq. 5.12) of boxes with stacked bounds θ = (θ1, θ2) and
    φ = (φ1, φ2), (2, n) float64 (the zenith's erf over both bounds at once)."""
    zenith = _zenith_bounds_mass(phi, model.phi_v, model.sigma)
    return zenith * azimuth_mass(theta[0], theta[1], model)


def range_probability(surface: RangeSurface, model: HeadingModel) -> float:
    """Unnormalised escape probability through the range surface (section 5.3.2, eq. 5.11).

    Σ_j p(φ_j) p(θ_j) ΔA over the no-return directions j, each standing for an equal share of
    the no-return cells of the scan, of (θ, φ) area (fov / w)^2 each.

    Returns
    -------
    float in [0, 1].
    """
    d = np.asarray(surface.directions, dtype=np.float64).reshape(-1, 3)
    mask = np.asarray(surface.mask)
    if d.shape[0] == 0 or mask.ndim != 2 or mask.shape[1] == 0:
        return 0.0
    if d.shape[0] > RANGE_SAMPLES:
        # an evenly strided subset estimates the same mean density
        d = d[:: -(-d.shape[0] // RANGE_SAMPLES)]
    if not all_finite(d):
        d = d[np.all(np.isfinite(d), axis=1)]
    if d.shape[0] == 0:
        return 0.0
    cell = (surface.fov / mask.shape[1]) ** 2
    area = float(np.count_nonzero(mask)) * cell
    norm = np.sqrt(np.einsum("ij,ij->i", d, d))
    phi = np.arccos((d[:, 2] / np.maximum(norm, TOL.length)).clip(-1.0, 1.0))
    if model.azimuth == AZIMUTH_UNIFORM:  # heading_density with p(θ) = 1 / 2π
        density = _zenith_density(phi, model) * (1.0 / _TWO_PI)
    else:
        density = heading_density(np.arctan2(d[:, 1], d[:, 0]), phi, model)
    mass = float(np.add.reduce(density) / density.size * area)  # the mean, as ndarray.mean
    return min(max(mass, 0.0), 1.0)  # (NaN stays NaN)


def fov_probability(model: HeadingModel, elevation_min: float, elevation_max: float) -> float:
    """Unnormalised escape probability through the sensor's elevation limits (section 3.4.2).

    The headings steeper than the scanned band [elevation_min, elevation_max] leave it through
    its upper or lower FoV surface: the zenith masses of [0, π/2 - ε_max] and
    [π/2 - ε_min, π] (eq. 5.12; the azimuth integrates to 1). Seen from the tracker, as for
    the range surface.
    """
    top = (
        _zenith_mass_float(0.0, np.pi / 2 - elevation_max, model.phi_v, model.sigma)
        if elevation_max < np.pi / 2
        else 0.0
    )
    bottom = (
        _zenith_mass_float(np.pi / 2 - elevation_min, np.pi, model.phi_v, model.sigma)
        if elevation_min > -np.pi / 2
        else 0.0
    )
    return float(top + bottom)


def _zenith_mass_float(phi1: float, phi2: float, phi_v: float, sigma: float) -> float:
    """:func:`zenith_mass` (eq. 5.12) of one interval, the same arithmetic on floats."""
    p1, p2 = min(max(phi1, 0.0), np.pi), min(max(phi2, 0.0), np.pi)  # (NaN stays NaN)
    s = _SQRT2 * max(sigma, TOL.angle)
    z = erf((np.pi - phi_v) / s) - erf(-phi_v / s)
    mass = (erf((p2 - phi_v) / s) - erf((p1 - phi_v) / s)) / max(z, 1e-300)
    return float(min(max(mass, 0.0), 1.0))


@dataclass(frozen=True, eq=False)
class EscapeProbabilities:
    """Normalised escape probabilities over all escape surfaces.

    Attributes
    ----------
    plane : (n,) float64
        p_i for each occlusion plane.
    range : float
        p_R for the range surface. ``plane.sum() + range + fov`` is 1, or 0 when no surface
        has any mass (no escape surface at all).
    raw_plane : (n,) float64
        Unnormalised masses (eq. 5.12, gap zones).
    raw_range : float
        Unnormalised mass of the range surface.
    model : HeadingModel
        The heading distribution used.
    fov : float
        p_F for the elevation FoV surfaces (0 when no limits are given).
    raw_fov : float
        Their unnormalised mass.
    """

    plane: NDArray[np.float64]
    range: float
    raw_plane: NDArray[np.float64]
    raw_range: float
    model: HeadingModel
    fov: float = 0.0
    raw_fov: float = 0.0


def escape_probabilities(
    planes: OcclusionPlanes,
    surface: RangeSurface | None,
    target: TargetEstimate,
    *,
    sigma_min: float,
    delta: float,
    azimuth: str = AZIMUTH_UNIFORM,
    distances: ArrayLike | None = None,
    elevation_limits: tuple[float, float] | None = None,
) -> EscapeProbabilities:
    """Escape probability of the target through each plane and the range surface (sec. 5.4).

    Parameters
    ----------
    planes : OcclusionPlanes
        n occlusion planes.
    surface : RangeSurface or None
        The range surface (None: not an escape surface).
    target : TargetEstimate
        Position and velocity estimate of the target.
    sigma_min : float
        Floor of the zenith σ (rad).
    delta : float
        Gap-zone half-width δ (m), eq. 3.21.
    azimuth : str
        ``"uniform"`` or ``"gaussian"`` azimuth model.
    distances : (n,) float64, optional
        Precomputed target-to-patch distances (m); computed with :func:`patch_distance` if
        omitted.
    elevation_limits : (float, float), optional
        The scanned elevation band (rad); its FoV surfaces are escape surfaces too.

    Returns
    -------
    EscapeProbabilities
    """
    n = len(planes)
    model = heading_model(target.velocity, target.velocity_sigma, sigma_min, azimuth)
    q = np.asarray(target.position, dtype=np.float64)
    if not all_finite(q):
        zero = np.zeros(n)
        return EscapeProbabilities(zero, 0.0, zero, 0.0, model)
    raw = np.zeros(n)
    if n:
        with np.errstate(invalid="ignore"):
            raw = _box_mass(*_patch_boxes(planes, q, delta), model)
            dist = (
                patch_distance(planes, q)
                if distances is None
                else np.asarray(distances, dtype=np.float64)
            )
        # eq. 3.21: a target inside the gap zone is heading through it
        raw = np.where(dist <= delta, 1.0, raw)
        raw = np.where(np.isfinite(raw), raw, 0.0)
    raw_range = range_probability(surface, model) if surface is not None else 0.0
    raw_fov = fov_probability(model, *elevation_limits) if elevation_limits is not None else 0.0
    total = float(raw.sum() + raw_range + raw_fov)
    if total <= 0.0:
        return EscapeProbabilities(np.zeros(n), 0.0, raw, raw_range, model, 0.0, raw_fov)
    return EscapeProbabilities(
        raw / total, raw_range / total, raw, raw_range, model, raw_fov / total, raw_fov
    )
