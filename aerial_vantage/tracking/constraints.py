"""Constraints on the tracker's action (thesis sections 3.6, 3.6.1, 3.6.2; 3-D motion model 5.1.1).

The risk-minimising action v* of a tracker (eq. 3.20) has to stay in the feasible region
L = R - ∪ C_i (eq. 3.22). Here R is the ball of velocities up to the speed bound and the
C_i are the velocities that would bring the tracker too close to an obstacle point
(eq. 3.24, lifted to 3-D; for the target and the other objects the detector tracks, in
their moving frames), below a ground clearance or above a ceiling. When v* is not
feasible, the feasible candidate with the lowest linearised risk (eq. 3.23, section 3.6.1) is
taken: with ∇Φ ≈ -v*, that is the candidate with the largest progress along v*.

These are the emergency actions shared by every 3-D tracker (vantage, SDE, servo), so that
comparisons between trackers are fair (section 3.7.1).

Symbols
-------
V        speed bound, |v| <= V (section 5.1.1)
s_r      radius of the tracker's bounding sphere plus a safety clearance (m)
s_b      braking distance v_b^2 / (2 a_max) for the approach speed v_b towards a point (m)
C        velocities whose step x + v dt ends within s_r + s_b of an obstacle point (eq. 3.24)
L        feasible set R - C (eq. 3.22)
Φ        risk, linearised as Φ(x + Δx) ≈ Φ(x) + ∇Φ · Δx (eq. 3.23)

Symbols of this module: :class:`EmergencyParams`, :func:`speed_limit`,
:func:`altitude_feasible`, :func:`candidate_velocities`, :func:`candidate_ring`,
:func:`choose_action`, :class:`ConstrainedAction`; the clearance region C itself,
:func:`braking_distance`, :func:`obstacle_feasible`, :func:`target_feasible` and
:func:`movers_feasible`, is in :mod:`~aerial_vantage.tracking.clearance` (imported here).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from aerial_vantage.numerics import TOL, all_finite
from aerial_vantage.perception.scene import MovingObstacles
from aerial_vantage.tracking.clearance import (
    as_vec3,
    braking_distance,
    movers_feasible,
    nearest_after_step,
    obstacle_feasible,
    target_feasible,
)
from aerial_vantage.tracking.terms import ConstraintReport


@dataclass(frozen=True)
class EmergencyParams:
    """Parameters of the emergency actions shared by vantage, SDE and servo trackers.

    Tracker ``Params`` dataclasses inherit these fields, so the same keys work for every
    3-D tracker.
    """

    clearance: float = 1.0
    """Safety distance (m) kept beyond the tracker radius from any obstacle point (eq. 3.24)."""
    ground_clearance: float = 2.0
    """Lowest allowed altitude (m above z = 0)."""
    ceiling: float = float("inf")
    """Highest allowed altitude (m above z = 0); ``inf`` = none."""
    recovery_steps: int = 10
    """Control steps of the swing towards the escape plane's occlusion point before flying to
    the last seen position (section 3.6.3)."""
    target_clearance: float = 2.0
    """Distance (m) kept between the tracker's centre and the target estimate's, or 0 for
    none: the clearance region of eq. 3.24 around the target, in the target's moving frame
    (:func:`target_feasible`) -- sec. 3.6's operational constraints ("keeping a minimum
    distance from people walking around"). This project's addition: the thesis keeps the
    target at D_min through the range risk, which a combination of actions can override."""
    fov_margin: float = 0.1
    """How far inside the scanned elevation band (rad) the band recovery brings the target's
    dead-reckoned position after a loss, or 0 for none (:mod:`~aerial_vantage.tracking.
    recovery`). This project's addition, not the thesis': a target that left through a FoV
    surface is looked for by turning the band back over it, not by a swing about a plane."""
    search_time: float = 0.0
    """Seconds of search (s) once the last seen position is reached without the target, or 0
    to hover there as section 3.6.3 does (:mod:`~aerial_vantage.tracking.recovery`). This
    project's addition, not the thesis': the tracker looks behind the occlusion plane nearest
    to where the target would be had it kept its last estimated velocity."""
    mover_clearance: float = 1.0
    """Safety distance (m) kept beyond the tracker's radius from the returns of an obstacle
    the detector tracks, in its moving frame (eq. 3.24 as for the target,
    :func:`~aerial_vantage.tracking.clearance.movers_feasible`; ``LocalScene.movers``), or 0
    for none: a mover's returns are then kept off as they stand, like a wall's, and a
    tracker hovering in its path stays there. This project's addition, not the thesis'."""


EMERGENCY_NONNEGATIVE = (
    "clearance",
    "recovery_steps",
    "search_time",
    "fov_margin",
    "target_clearance",
    "mover_clearance",
)
"""The :class:`EmergencyParams` fields that must be >= 0 (every 3-D tracker checks them)."""


@dataclass(frozen=True, eq=False)
class ConstrainedAction:
    """The outcome of :func:`choose_action`.

    Attributes
    ----------
    velocity : (3,) float64
        The chosen, feasible velocity (m/s).
    unconstrained : (3,) float64
        The requested velocity v* before any constraint (m/s).
    active : tuple of str
        Constraints that changed the request: ``"speed"``, ``"clearance"``, ``"ground"``,
        ``"ceiling"``, ``"target"``, ``"mover"``; empty when v* was used as requested.
    """

    velocity: NDArray[np.float64]
    unconstrained: NDArray[np.float64]
    active: tuple[str, ...] = ()

    @property
    def constrained(self) -> bool:
        """True when a constraint changed the requested velocity."""
        return bool(self.active)

    def report(self) -> ConstraintReport:
        """The tracker's :class:`~aerial_vantage.tracking.terms.ConstraintReport` of it."""
        return ConstraintReport(self.unconstrained, self.active)


def speed_limit(v: ArrayLike, max_speed: float) -> NDArray[np.float64]:
    """Scale velocities down to the speed bound |v| <= V (section 5.1.1).

    Parameters
    ----------
    v : (..., 3) float64
        Velocities (m/s); non-finite entries give zero velocity.
    max_speed : float
        V (m/s), >= 0.

    Returns
    -------
    (..., 3) float64
        Velocities with norm at most V, directions unchanged.
    """
    v = np.asarray(v, dtype=np.float64)
    if v.shape[-1:] != (3,):
        raise ValueError(f"v must have shape (..., 3), got {v.shape}")
    if v.ndim == 1:  # one velocity: the same arithmetic on floats
        x, y, z = v.tolist()
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
            return np.zeros(3)
        speed = math.sqrt(x * x + y * y + z * z)
        return v * (max_speed / max(speed, TOL.speed) if speed > max_speed else 1.0)
    v = np.where(np.isfinite(v).all(axis=-1, keepdims=True), v, 0.0)
    speed = np.linalg.norm(v, axis=-1, keepdims=True)
    scale = np.where(speed > max_speed, max_speed / np.maximum(speed, TOL.speed), 1.0)
    return v * scale


def altitude_feasible(
    candidates: ArrayLike,
    altitude: float,
    ground_clearance: float,
    ceiling: float,
    max_accel: float,
    dt: float,
) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    """Which candidates respect the ground clearance and the ceiling (with braking).

    The step end's altitude, less (plus) the braking distance of the descent (climb), must
    stay above the ground clearance (below the ceiling); a tracker already outside that band
    may not move further out of it.

    Parameters
    ----------
    candidates : (k, 3) float64
        Velocities (m/s).
    altitude : float
        Tracker altitude z (m).
    ground_clearance, ceiling : float
        Altitude band (m).
    max_accel, dt : float
        a_max (m/s^2) and the control period (s).

    Returns
    -------
    ground_ok, ceiling_ok : (k,) bool
    """
    c = np.asarray(candidates, dtype=np.float64)
    if c.ndim != 2 or c.shape[1] != 3:
        raise ValueError(f"candidates must have shape (k, 3), got {c.shape}")
    vz = c[:, 2]
    if vz.shape[0] == 1:  # one candidate (the request): the same arithmetic on floats
        w = float(vz[0])
        z_next, two_a = altitude + w * dt, 2.0 * max(max_accel, TOL.speed)
        down, up = max(-w, 0.0), max(w, 0.0)  # braking_distance of the descent / the climb
        ground = z_next - down * down / two_a >= min(ground_clearance, altitude) - TOL.length
        ceiling_ = z_next + up * up / two_a <= max(ceiling, altitude) + TOL.length
        return np.array([ground]), np.array([ceiling_])
    z1 = altitude + vz * dt
    ground_ok = (
        z1 - braking_distance(-vz, max_accel) >= min(ground_clearance, altitude) - TOL.length
    )
    ceiling_ok = z1 + braking_distance(vz, max_accel) <= max(ceiling, altitude) + TOL.length
    return ground_ok, ceiling_ok


def _fibonacci_sphere(count: int) -> NDArray[np.float64]:
    """(count, 3) float64: near-uniform unit directions (golden-angle spiral), deterministic."""
    i = np.arange(count, dtype=np.float64) + 0.5
    z = 1.0 - 2.0 * i / count
    rho = np.sqrt(1.0 - z * z)
    theta = np.pi * (3.0 - np.sqrt(5.0)) * i
    return np.stack([rho * np.cos(theta), rho * np.sin(theta), z], axis=1)


CANDIDATE_DIRECTIONS = _fibonacci_sphere(100)
"""(100, 3) float64: the fixed candidate directions of section 3.6.1."""
CANDIDATE_FRACTIONS = np.array([1.0 / 3.0, 2.0 / 3.0, 1.0])
"""Candidate speeds as fractions of the requested speed |v*|."""


def candidate_velocities(v_star: ArrayLike) -> NDArray[np.float64]:
    """Candidate actions for the constrained choice of section 3.6.1.

    The request v* itself, v* scaled by 3/4, 1/2, 1/4, the fixed directions at 1/3, 2/3 and 1
    times |v*|, and hovering (zero). Candidates never exceed |v*|: the reachable region R of
    the step is the ball of the requested speed, so a constraint never makes the tracker
    faster than it asked to be.

    Parameters
    ----------
    v_star : (3,) float64
        Requested velocity (m/s).

    Returns
    -------
    (k, 3) float64
        k = 1 + 3 + 300 + 1 = 305 candidates; row 0 is v*, the last row is zero.
    """
    v = as_vec3("v_star", v_star)
    speed = float(np.linalg.norm(v))
    scaled = v[None, :] * np.array([0.75, 0.5, 0.25])[:, None]
    return np.concatenate([v[None, :], scaled, candidate_ring(speed), np.zeros((1, 3))], axis=0)


def candidate_ring(speed: float) -> NDArray[np.float64]:
    """(300, 3) float64: the fixed candidate directions at 1/3, 2/3 and 1 times ``speed``
    (m/s), the ring of :func:`candidate_velocities` (section 3.6.1)."""
    return (CANDIDATE_FRACTIONS[:, None, None] * speed * CANDIDATE_DIRECTIONS[None]).reshape(-1, 3)


def choose_action(
    v_star: ArrayLike,
    position: ArrayLike,
    obstacle_points: ArrayLike,
    *,
    max_speed: float,
    max_accel: float,
    radius: float,
    params: EmergencyParams,
    dt: float,
    risk_gradient: ArrayLike | None = None,
    target: tuple[ArrayLike, ArrayLike] | None = None,
    movers: MovingObstacles | None = None,
) -> ConstrainedAction:
    """The best feasible action (eqs. 3.1, 3.22), by the linearised risk of section 3.6.1.

    v* is first limited to the speed bound. If it is feasible it is returned unchanged;
    otherwise every feasible candidate of :func:`candidate_velocities` is scored by the
    linearised risk ∇Φ · v dt (eq. 3.23) and the lowest is chosen (ties: the slower one).

    Parameters
    ----------
    v_star : (3,) float64
        Requested velocity (m/s); non-finite gives a zero request.
    position : (3,) float64
        Tracker position (m).
    obstacle_points : (m, 3) float64
        Obstacle points for the clearance constraint (m).
    max_speed, max_accel, radius : float
        V (m/s), a_max (m/s^2), tracker radius (m).
    params : EmergencyParams
        Clearance, ground clearance and ceiling.
    dt : float
        Control period (s), > 0.
    risk_gradient : (3,) float64, optional
        ∇Φ with respect to the step; default -v* (the request points down the risk slope).
    target : ((3,), (3,)) float64, optional
        The target estimate's position and velocity, kept ``params.target_clearance`` away
        (:func:`target_feasible`); None (or a clearance of 0) for none.
    movers : MovingObstacles, optional
        Obstacles the detector tracks, whose returns are kept ``radius +
        params.mover_clearance`` away in their moving frames (:func:`movers_feasible`);
        None (or a clearance of 0) for none. When no candidate keeps clear of them and of
        the rest (caught between a mover and a wall), the one whose step ends farthest
        from every return is taken, the movers' moved on (:func:`nearest_after_step`).

    Returns
    -------
    ConstrainedAction
    """
    request = np.asarray(v_star, dtype=np.float64)
    if request.shape != (3,):
        raise ValueError(f"v_star must have shape (3,), got {request.shape}")
    x = as_vec3("position", position)
    if not all_finite(request):
        request = np.zeros(3)
    if not dt > 0:
        raise ValueError(f"dt must be > 0, got {dt}")
    active: list[str] = []
    v = speed_limit(request, max_speed)
    if float(np.abs(v - request).max()) > TOL.rounding:  # np.allclose costs more than the check
        active.append("speed")
    safe_radius = radius + params.clearance

    keep_off = (
        target is not None
        and params.target_clearance > 0
        and all_finite(np.asarray(target[0], dtype=np.float64))
    )
    keep_clear = movers is not None and len(movers) > 0 and params.mover_clearance > 0
    mover_radius = radius + params.mover_clearance

    def feasibility(c: NDArray[np.float64]) -> tuple[NDArray, ...]:
        k = c.shape[0]
        obs = obstacle_feasible(c, x, obstacle_points, safe_radius, max_accel, dt)
        ground, ceiling = altitude_feasible(
            c, float(x[2]), params.ground_clearance, params.ceiling, max_accel, dt
        )
        off = np.ones(k, dtype=bool)
        if keep_off and target is not None:
            off = target_feasible(
                c, x, target[0], target[1], params.target_clearance, max_accel, dt
            )
        clear = np.ones(k, dtype=bool)
        if keep_clear and movers is not None:
            clear = movers_feasible(c, x, movers, mover_radius, max_accel, dt)
        return obs, ground, ceiling, off, clear

    obs, ground, ceiling, off, clear = feasibility(v[None, :])
    if obs[0] and ground[0] and ceiling[0] and off[0] and clear[0]:
        return ConstrainedAction(v, request.copy(), tuple(active))
    for name, ok in (
        ("clearance", obs[0]),
        ("ground", ground[0]),
        ("ceiling", ceiling[0]),
        ("target", off[0]),
        ("mover", clear[0]),
    ):
        if not ok:
            active.append(name)
    cand = candidate_velocities(v)
    if not off[0]:
        # a target coming at the tracker is backed away from at up to V, whatever was asked
        cand = np.concatenate([cand, max_speed * CANDIDATE_DIRECTIONS])
    if not clear[0]:
        # so is a mover, at the least of 1/3, 2/3 and all of V that keeps clear of it
        cand = np.concatenate([cand, candidate_ring(max_speed)])
    obs, ground, ceiling, off, clear = feasibility(cand)
    feasible = obs & ground & ceiling & off
    if (feasible & clear).any():
        feasible &= clear
    elif keep_clear and movers is not None:
        # caught (between a mover and a wall, say): of the candidates the altitude band and
        # the target allow, those whose step ends farthest from every return, braking
        # included, the movers' moved on -- eq. 3.24 relaxed, never "hover and be hit"
        reach = mover_radius + max_speed * dt + braking_distance(2.0 * max_speed, max_accel)
        gap = nearest_after_step(cand, x, obstacle_points, movers, float(reach), max_accel, dt)
        feasible = ground & ceiling & off
        if feasible.any():
            gap = np.where(feasible, gap, -np.inf)
            feasible &= gap >= np.max(gap) - TOL.length
    grad = -v if risk_gradient is None else as_vec3("risk_gradient", risk_gradient)
    # eq. 3.23: the change of risk over the step is ∇Φ · v dt; dt > 0 does not change the order.
    score = np.where(feasible, cand @ grad, np.inf)
    best = np.flatnonzero(score <= np.min(score) + TOL.rounding)
    pick = best[np.argmin(np.linalg.norm(cand[best], axis=1))]
    return ConstrainedAction(cand[pick].copy(), request.copy(), tuple(active))


def constrain_for(
    v_star: ArrayLike, scene: Any, context: Any, params: Any, dt: float
) -> ConstrainedAction:
    """:func:`choose_action` for a tracker: its platform (``context``: max_speed, max_accel,
    radius), its emergency ``params`` and the scene's tracker position and obstacle points.
    The one call through which vantage, SDE and servo share their emergency actions; the
    scene's target estimate, while tracked, is kept ``params.target_clearance`` away, and
    the returns of the obstacles it tracks (``scene.movers``), moving with them,
    ``params.mover_clearance``."""
    est = scene.target
    target = (est.position, est.velocity) if est.tracked else None
    return choose_action(
        v_star,
        scene.tracker.position,
        scene.obstacle_points,
        max_speed=context.max_speed,
        max_accel=context.max_accel,
        radius=context.radius,
        params=params,
        dt=dt,
        target=target,
        movers=scene.movers,
    )
