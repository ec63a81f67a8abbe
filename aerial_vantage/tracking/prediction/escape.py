"""Escape probabilities in 3-D (thesis section 5.4, eqs. 5.11-5.12; gap zones of eq. 3.21).

The probability that the target escapes through a surface is the mass of its heading
distribution (:mod:`.heading`) over the angular range the surface subtends at the target
(eq. 5.11; for the planes :mod:`.patches`), then normalised over all escape surfaces: the
occlusion planes, the range surface and the elevation FoV surfaces. A target within δ of a
patch is taken to be heading through it with probability one (before normalisation).

Approximations (documented, deliberate): overlapping zones are not split evenly as in
eq. 3.21 but the normalisation over all surfaces plays that role; the range surface's
no-return directions are seen from the tracker and used as seen from the target (D_max is
much larger than the tracker-target distance), each standing for an equal share of the
no-return cells, whose (θ, φ) area is taken as (fov / w)^2 (square scan cells).

Symbols: those of :mod:`.heading`, and δ, the gap-zone half-width (m, eq. 3.21); p_i, the
escape probability through plane i; p_R through the range surface.
"""

from __future__ import annotations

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
    raw_fov = fov_probability(model, *elevation_limits) if elevation_limits is not None else 0.0
    total = float(raw.sum() + raw_range + raw_fov)
    if total <= 0.0:
        return EscapeProbabilities(np.zeros(n), 0.0, raw, raw_range, model, 0.0, raw_fov)
    return EscapeProbabilities(
        raw / total, raw_range / total, raw, raw_range, model, raw_fov / total, raw_fov
    )
