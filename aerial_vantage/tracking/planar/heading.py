"""Multiple edges (thesis section 3.5): the target's velocity from a short history of
detections (section 3.5.1), heading probabilities over gap zones of width δ with the overlap
split of eq. 3.21, and the combination v* = Σ p_i v_i* (eq. 3.20) turned into a velocity.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray
from scipy.special import erf

from aerial_vantage.numerics import TOL
from aerial_vantage.perception.scene import (
    LocalScene,
)
from aerial_vantage.tracking.mobility import wrap_angle
from aerial_vantage.tracking.planar.shared import TWO_PI, vec2

UNIFORM_SIGMA = TWO_PI
"""Heading spreads (rad) at or above this are replaced by the uniform distribution."""


def history_velocity(
    times: ArrayLike, positions: ArrayLike, position_sigma: float
) -> tuple[NDArray[np.float64], float]:
    """The target velocity v' from a short history of its positions (section 3.5.1).

    "We maintain an estimate of v' by storing a short history of the target trajectory and
    extrapolating": the least-squares straight line x'(t) = x'_0 + v' t through the stored
    detections, v' = Σ (t_k - t̄) x'_k / Σ (t_k - t̄)². With independent position noise of
    standard deviation σ_p per axis its standard deviation per axis is
    σ_v = σ_p / sqrt(Σ (t_k - t̄)²).

    Parameters
    ----------
    times : (n,) float64
        Detection times (s), n >= 2, not all equal.
    positions : (n, 2) float64
        Detected positions (m).
    position_sigma : float
        σ_p (m).

    Returns
    -------
    velocity : (2,) float64
        v' (m/s).
    sigma : float
        σ_v (m/s); inf when the times do not span an interval.
    """
    t = np.asarray(times, dtype=np.float64).reshape(-1)
    x = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    if t.shape[0] != x.shape[0]:
        raise ValueError(f"times has {t.shape[0]} entries but positions has {x.shape[0]} rows")
    tc = t - t.mean()
    sxx = float(tc @ tc)
    if not sxx > TOL.length:
        return np.zeros(2), math.inf
    return tc @ (x - x.mean(axis=0)) / sxx, position_sigma / math.sqrt(sxx)


class TargetHistory:
    """The short history of detections behind :func:`history_velocity` (section 3.5.1).

    Keeps the last ``window`` detected positions of the target with their times; forgets
    them when the target is lost (old positions would give a meaningless velocity on
    re-detection). With fewer than three detections, or ``window`` < 3, the perception's own
    estimate is used.
    """

    def __init__(self, window: int, position_sigma: float) -> None:
        self.window = int(window)
        self.position_sigma = float(position_sigma)
        self.reset()

    def reset(self) -> None:
        self.times: list[float] = []
        self.positions: list[NDArray[np.float64]] = []

    def update(self, scene: LocalScene) -> tuple[NDArray[np.float64], float]:
        """Record this scan's detection and return (v' (2,) m/s, σ_v m/s)."""
        est = scene.target
        velocity = np.nan_to_num(np.asarray(est.velocity, dtype=np.float64)[:2])
        sigma = float(est.velocity_sigma)
        if not est.tracked:
            self.reset()
            return velocity, sigma
        position = np.asarray(est.position, dtype=np.float64)[:2]
        time = float(scene.tracker.time)
        if self.window >= 3 and est.detected and np.all(np.isfinite(position)):
            if self.times and time <= self.times[-1]:
                self.reset()  # a new episode (time ran back)
            self.times.append(time)
            self.positions.append(position.copy())
            del self.times[: -self.window], self.positions[: -self.window]
        if len(self.times) < 3:
            return velocity, sigma
        return history_velocity(self.times, self.positions, self.position_sigma)


def heading_distribution(
    velocity: ArrayLike, velocity_sigma: float, sigma: float
) -> tuple[float, float]:
    """Mean and spread of the target's heading f(θ) (sections 3.1.2 and 3.5.1).

    The heading is that of the velocity estimate v'; its spread combines the model's σ with
    the estimate's own uncertainty, sqrt(σ² + (σ_v / |v'|)²). Without a usable velocity (speed
    ~ 0, σ_v infinite) the spread is infinite: f is uniform, the "circular bound" of
    section 3.1.2.

    Returns
    -------
    mu : float
        Mean heading (rad), 0 when uniform.
    spread : float
        Standard deviation (rad); ``inf`` for the uniform distribution.
    """
    v = vec2(velocity, "velocity")
    speed = float(np.linalg.norm(v))
    if not np.isfinite(speed) or speed <= 1e-6 or not np.isfinite(velocity_sigma):
        return 0.0, math.inf
    spread = math.hypot(sigma, velocity_sigma / speed)
    if spread >= UNIFORM_SIGMA:
        return 0.0, math.inf
    return math.atan2(v[1], v[0]), spread


def wrapped_normal_mass(
    a: ArrayLike, b: ArrayLike, mu: float, spread: float
) -> NDArray[np.float64]:
    """∫_a^b f(θ) dθ for the wrapped Gaussian f of mean ``mu`` and deviation ``spread``.

    Sums the unwrapped Gaussian's mass (with scipy.special.erf) over the 2πk images of the
    interval; ``spread = inf`` gives the uniform density 1/(2π).

    Parameters
    ----------
    a, b : (n,) float64
        Interval ends (rad), 0 <= b - a <= 2π.

    Returns
    -------
    (n,) float64
        Probabilities in [0, 1].
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    if not np.isfinite(spread):
        return (b - a) / TWO_PI
    if not spread > 0:
        raise ValueError(f"spread must be positive, got {spread}")
    k_max = int(math.ceil(5.0 * spread / TWO_PI)) + 1
    shifts = TWO_PI * np.arange(-k_max, k_max + 1)
    scale = spread * math.sqrt(2.0)
    hi = erf((b[..., None] - mu + shifts) / scale)
    lo = erf((a[..., None] - mu + shifts) / scale)
    return np.clip(0.5 * (hi - lo).sum(axis=-1), 0.0, 1.0)


def subtended_interval(ring: ArrayLike, point: ArrayLike) -> tuple[float, float]:
    """Angular range [lo, hi] (rad, hi - lo <= 2π) of directions from ``point`` that hit the
    region bounded by the closed ring (Θ_G of section 3.5.1).

    The angle of the ring's vertices seen from the point is unwrapped along the ring; for a
    region that does not contain the point its extent is the range swept. A ring that winds
    around the point (or touches it) subtends every direction: hi - lo = 2π.

    Parameters
    ----------
    ring : (n, 2) float64
        Ring vertices (m), closed or not.
    point : (2,) float64
        Viewpoint (m).
    """
    coords = np.asarray(ring, dtype=np.float64).reshape(-1, 2)
    if coords.shape[0] == 0:
        return 0.0, 0.0
    lo, hi = _subtended(coords, np.zeros(coords.shape[0], dtype=np.intp), 1, point)[0]
    return float(lo), float(hi)


def _subtended(
    coords: NDArray[np.float64], ring: NDArray[np.intp], n: int, point: ArrayLike
) -> NDArray[np.float64]:
    """:func:`subtended_interval` of ``n`` rings at once: ``coords`` (m, 2) holds their
    vertices one ring after the other, ``ring`` (m,) the ring of each (each ring non-empty).
    Returns (n, 2) [lo, hi] rows. Each ring's angles are summed in its own row of a padded
    table, in the order of its vertices, as one ring alone would be."""
    d = coords - vec2(point, "point")
    first = np.searchsorted(ring, np.arange(n))
    count = np.diff(np.append(first, ring.shape[0])).astype(np.intp, copy=False)
    a = np.arctan2(d[:, 1], d[:, 0])
    # Each vertex's step to the next one, the last one's back to its ring's first.
    nxt = np.arange(1, ring.shape[0] + 1)
    nxt[first + count - 1] = first
    steps = wrap_angle(a.take(nxt) - a)
    col = np.arange(ring.shape[0]) - first.take(ring)
    table = np.zeros((n, int(count.max())))
    table[ring, col] = steps
    turned = np.cumsum(table, axis=1)
    valid = np.arange(table.shape[1]) < count[:, None]
    t_min = np.minimum(np.where(valid, turned, np.inf).min(axis=1), 0.0)
    t_max = np.maximum(np.where(valid, turned, -np.inf).max(axis=1), 0.0)
    total = turned[np.arange(n), count - 1]
    a0 = a.take(first)
    out = np.stack([a0 + t_min, a0 + t_max], axis=1)
    # Winding number ±1, or the ring touches the point: every direction.
    near = np.zeros(n, dtype=bool)
    np.logical_or.at(near, ring, np.linalg.norm(d, axis=1) <= TOL.length)
    around = np.abs(total) > math.pi
    out[around] = np.stack([a0 - math.pi, a0 + math.pi], axis=1)[around]
    out[near] = (-math.pi, math.pi)
    return out


def zone_intervals(zone: shapely.Geometry, point: ArrayLike) -> NDArray[np.float64]:
    """Θ_G of a gap zone (possibly in several pieces): one [lo, hi] row per polygon piece.

    Returns
    -------
    (n, 2) float64
        Intervals (rad); (0, 2) for an empty zone.
    """
    return zones_intervals([zone], point)[0]


def zones_intervals(zones: list[shapely.Geometry], point: ArrayLike) -> list[NDArray[np.float64]]:
    """:func:`zone_intervals` of every zone, all their pieces at once."""
    parts, zone = shapely.get_parts(np.asarray(zones, dtype=object), return_index=True)
    ok = shapely.get_type_id(parts) == shapely.GeometryType.POLYGON
    ok &= ~shapely.is_empty(parts)
    ok[ok] = shapely.area(parts[ok]) > 0
    parts, zone = parts[ok], zone[ok]
    out = np.zeros((0, 2))
    if parts.size:
        coords, ring = shapely.get_coordinates(shapely.get_exterior_ring(parts), return_index=True)
        out = _subtended(coords, ring, parts.size, point)
    first = np.searchsorted(zone, np.arange(len(zones) + 1))
    return [out[first[i] : first[i + 1]] for i in range(len(zones))]


@dataclass(frozen=True, eq=False)
class HeadingProbabilities:
    """The result of eq. 3.21.

    Attributes
    ----------
    p : (z,) float64
        p_g of each gap zone; Σ p <= 1 (the rest is the target heading into the open).
    pieces : (q, 2) float64
        Elementary angular pieces [θ_a, θ_b] (rad) between the zones' interval ends.
    mass : (q,) float64
        ∫ f over each piece.
    h : (q,) int
        h(θ): number of gap zones hit by the rays of each piece.
    """

    p: NDArray[np.float64]
    pieces: NDArray[np.float64]
    mass: NDArray[np.float64]
    h: NDArray[np.int64]


def heading_probabilities(
    intervals: list[NDArray[np.float64]], mu: float, spread: float
) -> HeadingProbabilities:
    """p_g = ∫_{Θ_G} f(θ) / h(θ) dθ (eq. 3.21) for every gap zone.

    The circle is cut at every interval end into elementary pieces on which h(θ) is constant;
    each piece's Gaussian mass (erf) is split evenly between the zones it meets.

    Parameters
    ----------
    intervals : list of (n_i, 2) float64
        Θ_G of each zone as [lo, hi] rows (rad, hi - lo <= 2π); a zone may have several rows.
    mu, spread : float
        The heading distribution (:func:`heading_distribution`).
    """
    z = len(intervals)
    rows = [np.asarray(iv, dtype=np.float64).reshape(-1, 2) for iv in intervals]
    ends = [np.mod(r, TWO_PI).ravel() for r in rows if r.shape[0]]
    cuts = np.unique(np.concatenate([np.zeros(1), *ends])) if ends else np.zeros(1)
    pieces = np.stack([cuts, np.append(cuts[1:], TWO_PI)], axis=1)
    pieces = pieces[pieces[:, 1] - pieces[:, 0] > TOL.angle]
    mid = pieces.mean(axis=1)
    member = np.zeros((z, pieces.shape[0]), dtype=bool)
    for i, r in enumerate(rows):
        for lo, hi in r:
            width = hi - lo
            if width >= TWO_PI - TOL.angle:
                member[i] = True
            elif width > 0:
                member[i] |= np.mod(mid - lo, TWO_PI) <= width
    h = member.sum(axis=0)
    mass = wrapped_normal_mass(pieces[:, 0], pieces[:, 1], mu, spread)
    share = np.where(h > 0, mass / np.maximum(h, 1), 0.0)
    return HeadingProbabilities(member @ share if z else np.zeros(0), pieces, mass, h)


def combine_actions(p: ArrayLike, actions: ArrayLike) -> NDArray[np.float64]:
    """v* = Σ_i p_i v_i* (eq. 3.20).

    Parameters
    ----------
    p : (g,) float64
        Weights p_i.
    actions : (g, 2) float64
        Per-edge actions v_i*.

    Returns
    -------
    (2,) float64
    """
    p = np.asarray(p, dtype=np.float64).reshape(-1)
    a = np.asarray(actions, dtype=np.float64).reshape(-1, 2)
    if p.shape[0] != a.shape[0]:
        raise ValueError(f"p has {p.shape[0]} weights but actions has {a.shape[0]} rows")
    return p @ a if p.shape[0] else np.zeros(2)


def action_velocity(
    v_star: ArrayLike, max_speed: float, dt: float, gain: float = 1.0
) -> NDArray[np.float64]:
    """The velocity of the combined action v*: gain (V² / Δt) v*, clipped to |v| <= V.

    v* is a gradient of a time with respect to the action (s²/m). V²/Δt converts it so that a
    target one control step's reach (V Δt) deep inside D of a single edge with V_eff = V asks
    for full speed; shallower targets ask proportionally less, so the action fades to zero as
    the target leaves D instead of jumping. The same scaling is used for FoV yaw rates
    (ω_max² / Δt).
    """
    v = np.asarray(v_star, dtype=np.float64) * (gain * max_speed**2 / dt)
    if not np.all(np.isfinite(v)):
        v = np.where(np.isfinite(v), v, np.sign(np.nan_to_num(v, nan=0.0)) * max_speed)
    speed = float(np.linalg.norm(v))
    return v * (max_speed / speed) if speed > max_speed else v
