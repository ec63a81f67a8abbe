"""The sensor's limits as escape edges on the planar slice (thesis section 3.4.2): the FoV
edges by rotating the body (ω_R, eqs. 3.16-3.17: turning with the target and centring it)
and the range edges D_max and D_min (eqs. 3.18-3.19).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from aerial_vantage.numerics import TOL
from aerial_vantage.tracking.mobility import wrap_angle
from aerial_vantage.tracking.planar.shared import TWO_PI, vec2


@dataclass(frozen=True, eq=False)
class RangeRisk:
    """Escape through the range edges D_max and D_min (eqs. 3.18-3.19).

    Attributes
    ----------
    e : (2,) float64
        Target's distance to D_max and to D_min (m); NaN for D_min when it is not modelled.
    v_eff : (2,) float64
        v_e' - v_r: speed at which the target closes on each edge (m/s).
    t_esc : (2,) float64
        φ = e / v_eff (s); inf when v_eff <= 0.
    gradient : (2, 2) float64
        ∇φ = (e / v_eff²) ∇v_r for each edge (eq. 3.19); 0 when the edge does not threaten.
    push : (2, 2) float64
        ∇v_r: the unit direction that pushes each edge away from the target, towards it for
        D_max and away from it for D_min.
    """

    e: NDArray[np.float64]
    v_eff: NDArray[np.float64]
    t_esc: NDArray[np.float64]
    gradient: NDArray[np.float64]
    push: NDArray[np.float64]


def range_risk(
    origin: ArrayLike,
    target: ArrayLike,
    target_velocity: ArrayLike,
    tracker_velocity: ArrayLike,
    max_range: float,
    min_range: float = 0.0,
) -> RangeRisk:
    """t_esc of the range edges and its gradient (eqs. 3.18-3.19).

    With û the unit vector from the tracker to the target at distance ρ: for D_max,
    e = D_max - ρ, v_e' = v'·û and v_r = v·û (the tracker pushes the edge by moving towards
    the target); for D_min, e = ρ - D_min, v_e' = -v'·û and v_r = -v·û. t_esc uses the current
    velocities of both (section 3.3: "given the current position, velocity of the tracker and
    the target").

    Parameters
    ----------
    origin, target : (2,) float64
        Tracker and target positions (m).
    target_velocity, tracker_velocity : (2,) float64
        v' and v (m/s).
    max_range : float
        D_max (m).
    min_range : float
        D_min (m); 0 disables the D_min edge.
    """
    x = vec2(origin, "origin")
    d = vec2(target, "target") - x
    v_t = vec2(target_velocity, "target_velocity")
    v = vec2(tracker_velocity, "tracker_velocity")
    rho = float(np.linalg.norm(d))
    u = d / rho if rho > TOL.length else np.zeros(2)
    push = np.array([u, -u])  # ∇v_r of each edge
    e = np.array([max_range - rho, rho - min_range if min_range > 0 else np.nan])
    v_eff = np.array([v_t @ u - v @ u, -(v_t @ u) + v @ u])  # eq. 3.18: v_e' - v_r
    active = np.isfinite(e) & (v_eff > TOL.speed) & (rho > TOL.length)
    e_pos = np.maximum(np.nan_to_num(e, nan=0.0), 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        t_esc = np.where(active, e_pos / np.where(active, v_eff, 1.0), np.inf)
        weight = np.where(active, e_pos / np.where(active, v_eff, 1.0) ** 2, 0.0)  # eq. 3.19
    return RangeRisk(e, v_eff, t_esc, weight[:, None] * push, push)


@dataclass(frozen=True, eq=False)
class FovRisk:
    """Escape through the two FoV edges by rotation (eqs. 3.16-3.17).

    Index 0 is the right (clockwise) edge at heading - fov/2, index 1 the left edge at
    heading + fov/2.

    Attributes
    ----------
    delta_theta : (2,) float64
        δθ: the target's angular distance to each edge (rad); negative when the target is
        outside the FoV beyond that edge.
    omega_eff : (2,) float64
        ω_eff = ω_T - ω_R towards each edge (rad/s).
    t_esc : (2,) float64
        φ = δθ / ω_eff (eq. 3.16), inf when ω_eff <= 0.
    yaw_gradient : (2,) float64
        ∇φ = (φ / ω_eff) ∇ω_R (eq. 3.17) as a signed yaw rate direction (+ = counter-clockwise),
        s²/rad; 0 when the edge does not threaten.
    """

    delta_theta: NDArray[np.float64]
    omega_eff: NDArray[np.float64]
    t_esc: NDArray[np.float64]
    yaw_gradient: NDArray[np.float64]


def fov_risk(
    origin: ArrayLike,
    heading: float,
    fov: float,
    target: ArrayLike,
    target_velocity: ArrayLike,
    tracker_velocity: ArrayLike,
    yaw_rate: float = 0.0,
) -> FovRisk:
    """t_esc of the FoV edges and the yaw-rate gradient (eqs. 3.16-3.17).

    ω_T is the target's angular rate about the tracker, (d × (v' - v)) / |d|² with d = x' - x;
    it closes on the left edge at ω_T - ω_R and on the right one at -(ω_T - ω_R). Turning
    with the target (ω_R towards it) lengthens t_esc, so ∇φ = (δθ / ω_eff²) points the yaw
    towards the threatened edge. A FoV of 2π has no FoV edges (all zeros, t_esc inf).
    """
    x = vec2(origin, "origin")
    d = vec2(target, "target") - x
    v_rel = vec2(target_velocity, "target_velocity") - vec2(tracker_velocity, "tracker_velocity")
    if fov >= TWO_PI - TOL.full_turn:
        z = np.zeros(2)
        return FovRisk(np.full(2, np.inf), z, np.full(2, np.inf), z.copy())
    rho2 = float(d @ d)
    theta_t = wrap_angle(math.atan2(d[1], d[0]) - heading)  # bearing relative to the heading
    omega_t = (d[0] * v_rel[1] - d[1] * v_rel[0]) / rho2 if rho2 > TOL.length else 0.0
    half = 0.5 * fov
    delta_theta = np.array([theta_t + half, half - theta_t])
    omega_eff = np.array([-(omega_t - yaw_rate), omega_t - yaw_rate])
    active = omega_eff > TOL.speed
    with np.errstate(divide="ignore", invalid="ignore"):
        t_esc = np.where(active, delta_theta / np.where(active, omega_eff, 1.0), np.inf)  # eq. 3.16
        grad = np.where(
            active, np.maximum(delta_theta, 0.0) / np.where(active, omega_eff, 1.0) ** 2, 0.0
        )
    return FovRisk(delta_theta, omega_eff, t_esc, grad * np.array([-1.0, 1.0]))  # eq. 3.17


def centring_yaw_rate(fov: FovRisk, horizon: float, max_yaw_rate: float) -> float:
    """Yaw rate (rad/s) that guards both FoV edges and centres the target (section 3.4.2).

    With the body turning at ω_R = ω_T the target's bearing stays put, so neither FoV edge
    gains on it: both escape times of eq. 3.16 are infinite. The thesis prefers the target
    "within the boundaries of FoV, preferably around its center", so the bearing θ from the
    FoV centre is turned away within ``horizon`` τ_c on top: ω_R = ω_T + θ / τ_c, clipped to
    the yaw-rate bound. A FoV of 2π has nothing to guard (0).

    Parameters
    ----------
    fov : FovRisk
        :func:`fov_risk` of the tracker at rest (ω_eff of the left edge is then ω_T).
    horizon : float
        τ_c (s), > 0.
    max_yaw_rate : float
        Yaw-rate bound (rad/s).
    """
    if not np.all(np.isfinite(fov.delta_theta)):
        return 0.0
    theta = 0.5 * float(fov.delta_theta[0] - fov.delta_theta[1])  # eq. 3.16's δθ: θ + f/2, f/2 - θ
    omega = float(fov.omega_eff[1]) + theta / horizon
    return float(np.clip(np.nan_to_num(omega), -max_yaw_rate, max_yaw_rate))
