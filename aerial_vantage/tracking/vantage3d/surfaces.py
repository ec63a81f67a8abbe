"""The sensor's own escape surfaces in 3-D: the range surface (thesis section 5.3.2, eq. 5.10)
and the elevation FoV surfaces (section 3.4.2, eqs. 3.16-3.17), with the yaw that keeps a
limited horizontal FoV on the target.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from aerial_vantage.numerics import TOL, as_float
from aerial_vantage.perception.scene import LocalScene
from aerial_vantage.tracking.vantage3d.times import TIME_CAP, finite_velocity, t_esc_range

_Z = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True, eq=False)
class RangeAction:
    """The range surface's risk and action (section 5.3.2).

    Attributes
    ----------
    t_esc : float
        Escape time towards D_max at the action (s), eq. 5.10.
    action : (3,) float64
        Velocity (m/s) along r̂_T, the direction from the tracker to the target.
    distance : float
        D_max - e: the target's distance to the range surface along r̂_T (m).
    r_hat : (3,) float64
        r̂_T (zero when the target is at the sensor).
    bounds : (2,) float64
        [lo, hi] (m/s): the radial velocities under which the tracker does not lose ground on
        a target beyond D_min -- [v'_r, inf) there, under which the escape time of eq. 5.10
        does not fall; (-inf, inf) inside D_min or with the target at the sensor.
    """

    t_esc: float
    action: NDArray[np.float64]
    distance: float
    r_hat: NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))
    bounds: NDArray[np.float64] = field(default_factory=lambda: np.array([-np.inf, np.inf]))

    def constrain(self, velocity: ArrayLike) -> NDArray[np.float64]:
        """``velocity`` with its component along r̂_T moved into [lo, hi], the rest
        unchanged: beyond the stand-off, a velocity under which the tracker does not fall
        behind the target."""
        return _clip_component(velocity, self.r_hat, self.bounds)


def range_action(
    tracker: ArrayLike,
    target: ArrayLike,
    target_velocity: ArrayLike,
    *,
    max_range: float,
    standoff: float,
    max_speed: float,
    horizon: float,
    cap: float = TIME_CAP,
) -> RangeAction:
    """Move along r̂_T, towards the target, to maximise t_esc towards D_max (section 5.3.2,
    t_esc of eq. 5.10 by :func:`~.times.t_esc_range`).

    t_esc = (D_max - e) / (v'_r - v_r) grows as the tracker closes in, which is the visual
    servo behaviour of section 5.3.2; the inner range limit D_min (here the stand-off;
    section 3.4.2: "the analysis for D_min is identical", the tracker backs away) bounds it.
    The radial speed matches the target's radial speed v'_r and closes the distance to D_min
    within τ: v_r = v'_r + (e - D_min) / τ, clipped to [-V, V].

    Parameters
    ----------
    tracker, target : (3,) float64
        Positions (m).
    target_velocity : (3,) float64
        v' (m/s).
    max_range, standoff : float
        D_max and D_min (m).
    max_speed : float
        V (m/s).
    horizon : float
        τ (s), > 0.

    Returns
    -------
    RangeAction
    """
    x, q = as_float(tracker), as_float(target)
    vt = finite_velocity(target_velocity)
    rel = q - x
    e = float(np.linalg.norm(rel))
    if e <= TOL.length or not math.isfinite(e):
        return RangeAction(float(cap), np.zeros(3), float(max_range))
    r_hat_t = rel / e
    v_rt = float(vt @ r_hat_t)
    v_r = v_rt + (e - standoff) / max(horizon, TOL.speed)
    v_r = min(max(v_r, -max_speed), max_speed)
    t = float(t_esc_range(max_range, e, v_r, v_rt, cap))
    # beyond D_min: v_r >= v'_r, under which t_esc of eq. 5.10 does not fall
    bounds = np.array([v_rt if e > standoff else -np.inf, np.inf])
    return RangeAction(t, v_r * r_hat_t, float(max_range - e), r_hat_t, bounds)


@dataclass(frozen=True, eq=False)
class FovAction:
    """The elevation FoV surfaces' risk and action (section 3.4.2).

    Attributes
    ----------
    t_esc : float
        Escape time through the nearer elevation limit at the action (s), eq. 3.16.
    action : (3,) float64
        Velocity (m/s) along ê, the upward normal to the line of sight in its vertical plane.
    margin : float
        Angular distance (rad) of the target from the nearer elevation limit.
    e_hat : (3,) float64
        ê (zero when the target is at the sensor).
    bounds : (2,) float64
        [lo, hi] (m/s): the velocities along ê that keep both escape times at least τ
        (lo > hi when none does); (-inf, inf) when the target is at the sensor.
    """

    t_esc: float
    action: NDArray[np.float64]
    margin: float
    e_hat: NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))
    bounds: NDArray[np.float64] = field(default_factory=lambda: np.array([-np.inf, np.inf]))

    def constrain(self, velocity: ArrayLike) -> NDArray[np.float64]:
        """``velocity`` with its component along ê moved into [lo, hi] (the midpoint when
        the interval is empty), the rest unchanged: a velocity under which the target stays
        in the band for τ, as far as the motion along ê decides it."""
        return _clip_component(velocity, self.e_hat, self.bounds)


def _clip_component(velocity: ArrayLike, axis: NDArray, bounds: NDArray) -> NDArray[np.float64]:
    """``velocity`` with its component along the unit ``axis`` moved into ``bounds`` [lo, hi]
    (their midpoint when lo > hi), the rest unchanged."""
    v = as_float(velocity)
    lo, hi = (float(b) for b in bounds)
    v_a = float(v @ axis)
    target = min(max(v_a, lo), hi) if lo <= hi else 0.5 * (lo + hi)
    return v + (target - v_a) * axis if target != v_a else v


def fov_action(
    tracker: ArrayLike,
    target: ArrayLike,
    target_velocity: ArrayLike,
    *,
    elevation_min: float,
    elevation_max: float,
    max_speed: float,
    horizon: float,
    cap: float = TIME_CAP,
    target_radius: float = 0.0,
) -> FovAction:
    """Eqs. 3.16-3.17 for the scanner's elevation limits, with translation for rotation.

    The sensor cannot pitch, but moving the tracker along ê (perpendicular to the line of
    sight, upwards) lowers the target's elevation ε_T at the rate v · ê / L. With
    ω_T = v' · ê / L, the escape time through the upper limit is
    t_esc = δθ / (ω_T - ω_R) (eq. 3.16), δθ = ε_max - ε_T, and likewise for the lower one.
    The action is the least effort along ê that keeps both escape times at least τ:
    v' · ê - δθ_top L / τ <= v · ê <= v' · ê + δθ_bottom L / τ, clipped to [-V, V]; a target
    well inside the band needs no action.

    Parameters
    ----------
    tracker, target : (3,) float64
        Positions (m).
    target_velocity : (3,) float64
        v' (m/s).
    elevation_min, elevation_max : float
        Scanned elevation band (rad).
    max_speed : float
        V (m/s).
    horizon : float
        τ (s), > 0.
    target_radius : float
        a (m): the band is kept for the whole target, each limit moved inwards by its
        angular radius asin(a / L) (both at the band's middle when that leaves none); 0 for
        the thesis' point target (``VantageParams.fov_whole_target``).

    Returns
    -------
    FovAction
    """
    x, q = as_float(tracker), as_float(target)
    vt = finite_velocity(target_velocity)
    rel = q - x
    length = float(np.linalg.norm(rel))
    rx, ry, rz = rel.tolist()
    rho = float(np.hypot(rx, ry))
    if length <= TOL.length or not math.isfinite(length):
        return FovAction(float(cap), np.zeros(3), float(elevation_max - elevation_min) / 2)
    h_hat = np.array([rx / rho, ry / rho, 0.0]) if rho > TOL.length else np.array([1.0, 0, 0])
    e_hat = (rho * _Z - rz * h_hat) / length  # ê = (ρ ẑ - r_z ĥ) / L
    elevation = float(np.arctan2(rz, rho))
    if target_radius > 0:
        inset = min(
            math.asin(min(target_radius / length, 1.0)), 0.5 * (elevation_max - elevation_min)
        )
        elevation_min, elevation_max = elevation_min + inset, elevation_max - inset
    top, bottom = elevation_max - elevation, elevation - elevation_min
    tau = max(horizon, TOL.speed)
    vt_e = float(vt @ e_hat)
    lo = vt_e - top * length / tau
    hi = vt_e + bottom * length / tau
    v_e = max(lo, min(0.0, hi)) if lo <= hi else 0.5 * (lo + hi)
    v_e = min(max(v_e, -max_speed), max_speed)
    omega = (vt_e - v_e) / length  # ω_T - ω_R, positive towards the upper limit
    t_top = top / omega if omega > TOL.angle else cap  # eq. 3.16
    t_bottom = bottom / -omega if omega < -TOL.angle else cap
    # a target outside the band (a lagging estimate) has already escaped
    t = 0.0 if min(top, bottom) < 0 else max(min(t_top, t_bottom, cap), 0.0)
    return FovAction(t, v_e * e_hat, float(min(top, bottom)), e_hat, np.array([lo, hi]))


def fov_yaw_rate(scene: LocalScene, fov: float, gain: float) -> float:
    """Yaw rate (rad/s) that keeps the target centred in a limited FoV (eqs. 3.16-3.17).

    The tracker turns its sensor towards the target estimate's azimuth with a proportional
    gain; with an omnidirectional sensor (fov >= 2π) no turning is needed.
    """
    if fov >= 2.0 * np.pi - TOL.full_turn:
        return 0.0
    q = as_float(scene.target.position)
    if not scene.target.tracked or not np.all(np.isfinite(q)):
        q = as_float(scene.target.last_seen_position)
    if not np.all(np.isfinite(q)):
        return 0.0
    rel = q - as_float(scene.tracker.position)
    if np.hypot(rel[0], rel[1]) <= TOL.length:
        return 0.0
    err = np.arctan2(rel[1], rel[0]) - scene.tracker.heading
    err = (err + np.pi) % (2.0 * np.pi) - np.pi
    return float(gain * err)
