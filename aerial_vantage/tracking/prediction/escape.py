"""Escape probabilities in 3-D (thesis section 5.4, eqs. 5.11-5.12; gap zones of eq. 3.21).

The probability that the target escapes through a surface is the mass of its heading
distribution (:mod:`.heading`) over the angular range the surface subtends at the target
(eq. 5.11; for the planes :mod:`.patches`; for the FoV surfaces the headings whose ray from
the target meets them, :func:`fov_exit_probability`), then normalised over all escape
surfaces: the occlusion planes, the range surface and the elevation FoV surfaces. A target
within δ of a patch or a FoV surface is taken to be heading through it with probability one
(before normalisation).

Approximations (documented, deliberate): overlapping zones are not split evenly as in
eq. 3.21 but the normalisation over all surfaces plays that role; the range surface's
no-return directions are seen from the tracker and used as seen from the target (D_max is
much larger than the tracker-target distance), each standing for an equal share of the
no-return cells, whose (θ, φ) area is taken as (fov / w)^2 (square scan cells).

Symbols: those of :mod:`.heading`, and δ, the gap-zone half-width (m, eq. 3.21); p_i, the
escape probability through plane i; p_R through the range surface.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from aerial_vantage.numerics import TOL, all_finite, norm
from aerial_vantage.perception.scene import OcclusionPlanes, RangeSurface, TargetEstimate
from aerial_vantage.tracking.prediction.heading import (
    _TWO_PI,
    AZIMUTH_UNIFORM,
    HeadingModel,
    _zenith_density,
    box_probability,
    heading_density,
    heading_model,
    zenith_mass,
)
from aerial_vantage.tracking.prediction.patches import _patch_boxes, patch_distance

RANGE_SAMPLES = 256
"""At most this many no-return directions are used to estimate the range surface's mass."""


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
    length = norm(d)
    phi = np.arccos((d[:, 2] / np.maximum(length, TOL.length)).clip(-1.0, 1.0))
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
        zenith_mass(0.0, np.pi / 2 - elevation_max, model.phi_v, model.sigma)
        if elevation_max < np.pi / 2
        else 0.0
    )
    bottom = (
        zenith_mass(np.pi / 2 - elevation_min, np.pi, model.phi_v, model.sigma)
        if elevation_min > -np.pi / 2
        else 0.0
    )
    return float(top + bottom)


FOV_GRID = (32, 64)
"""(zenith, azimuth) cells of the heading grid on which :func:`fov_exit_probability`
integrates the heading density: 32 x 64 cells of 5.6 degrees."""

FOV_VIEWS = ("target", "tracker")
"""Where the FoV surfaces' headings are taken from: ``"target"``, the rays λ_θ from the
target (:func:`fov_exit_probability`, sec. 3.5.1), or ``"tracker"``, the headings steeper
than the band (:func:`fov_probability`)."""


def _heading_grid(shape: tuple[int, int]) -> tuple[NDArray, NDArray, NDArray, float]:
    """Cell centres (θ, φ) of a regular grid over [0, 2π) x [0, π], their unit directions
    (k, 3) and the (θ, φ) area of one cell."""
    n_phi, n_theta = shape
    phi = (np.arange(n_phi) + 0.5) * (np.pi / n_phi)
    theta = (np.arange(n_theta) + 0.5) * (_TWO_PI / n_theta)
    t, p = (a.ravel() for a in np.meshgrid(theta, phi))
    sp = np.sin(p)
    u = np.stack([sp * np.cos(t), sp * np.sin(t), np.cos(p)], axis=1)
    return t, p, u, (np.pi / n_phi) * (_TWO_PI / n_theta)


_GRID_THETA, _GRID_PHI, _GRID_U, _GRID_CELL = _heading_grid(FOV_GRID)


def _cone_exit(rel: NDArray, u: NDArray, elevation: float) -> NDArray[np.float64]:
    """Distance s > 0 along each direction u (k, 3) from ``rel`` (the target relative to the
    sensor) at which the ray first meets the cone of the given elevation about the sensor's
    vertical axis (z = tan(ε) ρ), inf when it never does."""
    t2 = math.tan(elevation) ** 2
    rx, ry, rz = (float(c) for c in rel)
    ux, uy, uz = u[:, 0], u[:, 1], u[:, 2]
    a = uz * uz - t2 * (ux * ux + uy * uy)
    b = 2.0 * (rz * uz - t2 * (rx * ux + ry * uy))
    c = rz * rz - t2 * (rx * rx + ry * ry)
    with np.errstate(invalid="ignore", divide="ignore"):
        disc = np.sqrt(np.maximum(b * b - 4.0 * a * c, 0.0))
        linear = np.abs(a) <= TOL.tiny
        roots = np.stack(
            [
                np.where(linear, -c / b, (-b - disc) / (2.0 * a)),
                np.where(linear, np.inf, (-b + disc) / (2.0 * a)),
            ]
        )
        roots = np.where(b * b - 4.0 * a * c >= 0.0, roots, np.inf)
    z = rz + roots * uz
    # z^2 = tan^2(ε) ρ^2 holds on both nappes: keep the one of ε's sign
    on_nappe = (z >= 0.0) if elevation >= 0.0 else (z <= 0.0)
    ok = np.isfinite(roots) & (roots > TOL.length) & on_nappe
    return np.where(ok, roots, np.inf).min(axis=0)


def fov_exit_probability(
    model: HeadingModel,
    rel: ArrayLike,
    max_range: float,
    elevation_min: float,
    elevation_max: float,
    delta: float,
) -> float:
    """Unnormalised escape probability through the elevation FoV surfaces, from the target
    (section 3.5.1, eq. 3.21; "identical for computing p_g for FoV and range edges").

    The FoV surfaces are the cones ε = ε_min and ε = ε_max about the sensor, out to D_max. A
    heading θ leads through them when the ray λ_θ from the target meets a cone before it
    leaves the range sphere; its mass is ∫ p(θ, φ) dθ dφ over those headings (eq. 5.11),
    integrated on the cells of :data:`FOV_GRID`. A target within δ of a cone (its distance
    L sin(margin)) is heading through it (the gap zone of eq. 3.21), one outside the band
    has escaped already: both give 1.

    Parameters
    ----------
    model : HeadingModel
        The heading distribution.
    rel : (3,) float64
        The target's position relative to the sensor (m).
    max_range : float
        D_max (m).
    elevation_min, elevation_max : float
        The scanned elevation band (rad); a limit at or beyond ±π/2 is no surface.
    delta : float
        The gap-zone half-width δ (m).

    Returns
    -------
    float in [0, 1].
    """
    r = np.asarray(rel, dtype=np.float64)
    length = float(np.linalg.norm(r))
    if not math.isfinite(length) or length <= TOL.length:
        return 0.0
    elevation = math.atan2(float(r[2]), math.hypot(float(r[0]), float(r[1])))
    limits = [e for e in (elevation_min, elevation_max) if abs(e) < np.pi / 2]
    if not limits:
        return 0.0
    margin = min(abs(elevation - e) for e in limits)
    if elevation < elevation_min or elevation > elevation_max:
        return 1.0
    if length * math.sin(min(margin, np.pi / 2)) <= delta:
        return 1.0
    u = _GRID_U
    ru = u @ r
    # the ray leaves the range sphere at s with |r + s u| = D_max
    sphere = -ru + np.sqrt(np.maximum(ru * ru - (length * length - max_range * max_range), 0.0))
    cone = np.full(u.shape[0], np.inf)
    for e in limits:
        cone = np.minimum(cone, _cone_exit(r, u, e))
    through = cone < sphere
    if not np.count_nonzero(through):
        return 0.0
    density = heading_density(_GRID_THETA[through], _GRID_PHI[through], model)
    mass = float(np.add.reduce(density) * _GRID_CELL)
    return min(max(mass, 0.0), 1.0)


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
    sensor_position: ArrayLike | None = None,
    max_range: float = math.inf,
    fov_view: str = "target",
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
    sensor_position : (3,) float64, optional
        Where the sensor is (m): with ``fov_view = "target"`` the FoV surfaces are seen from
        the target (:func:`fov_exit_probability`), which needs it and ``max_range``.
    max_range : float
        D_max (m).
    fov_view : str
        ``"target"`` or ``"tracker"`` (:data:`FOV_VIEWS`); ``"tracker"`` without a
        ``sensor_position`` too.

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
            theta, phi = _patch_boxes(planes, q, delta)
            raw = box_probability(theta[0], theta[1], phi[0], phi[1], model)
            dist = (
                patch_distance(planes, q)
                if distances is None
                else np.asarray(distances, dtype=np.float64)
            )
        # eq. 3.21: a target inside the gap zone is heading through it
        raw = np.where(dist <= delta, 1.0, raw)
        raw = np.where(np.isfinite(raw), raw, 0.0)
    raw_range = range_probability(surface, model) if surface is not None else 0.0
    if fov_view not in FOV_VIEWS:
        raise ValueError(f"fov_view must be one of {FOV_VIEWS}, got {fov_view!r}")
    raw_fov = 0.0
    if elevation_limits is not None:
        if fov_view == "target" and sensor_position is not None:
            rel = q - np.asarray(sensor_position, dtype=np.float64)
            raw_fov = fov_exit_probability(model, rel, max_range, *elevation_limits, delta)
        else:
            raw_fov = fov_probability(model, *elevation_limits)
    total = float(raw.sum() + raw_range + raw_fov)
    if total <= 0.0:
        return EscapeProbabilities(np.zeros(n), 0.0, raw, raw_range, model, 0.0, raw_fov)
    return EscapeProbabilities(
        raw / total, raw_range / total, raw, raw_range, model, raw_fov / total, raw_fov
    )
