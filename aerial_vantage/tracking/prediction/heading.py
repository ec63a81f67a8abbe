"""The target's heading distribution and its mass over angular boxes (thesis section 5.4,
eqs. 5.11-5.12, fig. 5.11a).

The target's next heading is modelled in spherical coordinates at the target: azimuth θ
about the world z axis and zenith φ from +z. The zenith is Gaussian about the zenith φ_v of
the velocity estimate, with a standard deviation σ from the estimate's uncertainty relative
to the speed; the azimuth is uniform (the thesis' example of eq. 5.12) or Gaussian about the
velocity's azimuth θ_v (an option). Masses are integrated in closed form with ``erf``.

Symbols
-------
θ, φ       azimuth about +z, zenith from +z of a heading at the target (rad)
θ_v, φ_v   azimuth and zenith of the velocity estimate (rad)
σ          zenith standard deviation: max(σ_min, atan2(velocity_sigma, |v'|)) (rad)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.special import erf

from aerial_vantage.numerics import TOL

AZIMUTH_UNIFORM = "uniform"
AZIMUTH_GAUSSIAN = "gaussian"
AZIMUTH_MODELS = (AZIMUTH_UNIFORM, AZIMUTH_GAUSSIAN)
SIGMA_UNKNOWN = np.pi
"""σ (rad) used when the heading is unknown (no speed, or an infinite velocity_sigma)."""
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
    s = _SQRT2 * max(sigma, TOL.angle)
    z = erf((np.pi - phi_v) / s) - erf(-phi_v / s)  # the truncation to [0, π]
    e1 = erf((np.clip(phi1, 0.0, np.pi) - phi_v) / s)
    e2 = erf((np.clip(phi2, 0.0, np.pi) - phi_v) / s)
    return np.clip((e2 - e1) / max(z, TOL.tiny), 0.0, 1.0)  # eq. 5.12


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
    return np.exp(-0.5 * ((phi - model.phi_v) / s) ** 2) / (_SQRT_TWO_PI * s * max(z, TOL.tiny))


def box_probability(
    theta1: ArrayLike, theta2: ArrayLike, phi1: ArrayLike, phi2: ArrayLike, model: HeadingModel
) -> NDArray[np.float64]:
    """Eq. 5.12: p = ∫_{θ1}^{θ2} ∫_{φ1}^{φ2} p(φ) p(θ) dφ dθ for (θ, φ) boxes, with erf.

    Returns
    -------
    (n,) float64 in [0, 1].
    """
    return zenith_mass(phi1, phi2, model.phi_v, model.sigma) * azimuth_mass(theta1, theta2, model)
