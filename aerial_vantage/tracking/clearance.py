"""The obstacle region C of eq. 3.24, lifted to 3-D: for obstacle points as they stand, and in
a moving obstacle's own frame (thesis sections 3.6, 3.6.2).

A candidate velocity v is kept out of C when its step x + v dt ends at least ``s_r + s_b``
from every obstacle point, s_b the braking distance v_b^2 / (2 a_max) for the approach speed
v_b towards it (:func:`obstacle_feasible`). For an obstacle that moves, the step and the
approach are those of v - v_o, its velocity v_o subtracted (:func:`target_feasible` for the
target, :func:`movers_feasible` for the other objects the detector tracks): hovering in its
path is no longer feasible once it is near, and the tracker moves off in time.

:mod:`~aerial_vantage.tracking.constraints` combines these with the speed bound and the
altitude band into the emergency action of section 3.6.1.

Symbols of this module: :func:`braking_distance`, :func:`obstacle_feasible`,
:func:`target_feasible`, :func:`movers_feasible`, :func:`nearest_after_step`,
:func:`as_vec3`.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from aerial_vantage.numerics import TOL, all_finite, dot
from aerial_vantage.perception.scene import MovingObstacles


def as_vec3(name: str, value: ArrayLike) -> NDArray[np.float64]:
    """``value`` as a (3,) float64 array; ValueError naming ``name`` for another shape."""
    v = np.asarray(value, dtype=np.float64)
    if v.shape != (3,):
        raise ValueError(f"{name} must have shape (3,), got {v.shape}")
    return v


def braking_distance(approach_speed: ArrayLike, max_accel: float) -> NDArray[np.float64]:
    """Braking distance s_b = v_b^2 / (2 a_max) for approach speeds v_b (section 3.6.2).

    Parameters
    ----------
    approach_speed : (...) float64
        Speed towards the obstacle (m/s); negative (receding) speeds need no braking.
    max_accel : float
        a_max (m/s^2), > 0.

    Returns
    -------
    (...) float64
        s_b (m), >= 0.
    """
    vb = np.maximum(np.asarray(approach_speed, dtype=np.float64), 0.0)
    return vb * vb / (2.0 * max(max_accel, TOL.speed))


_ONES3 = np.ones(3)
_CULL_MARGIN = 1e-3
"""Margin (m) of the first pass of :func:`obstacle_feasible` over all points."""


def obstacle_feasible(
    candidates: ArrayLike,
    position: ArrayLike,
    obstacle_points: ArrayLike,
    safe_radius: float,
    max_accel: float,
    dt: float,
) -> NDArray[np.bool_]:
    """Which candidate velocities keep out of the obstacle region C of eq. 3.24 (in 3-D).

    A candidate v is feasible when, for every obstacle point o, the step end x + v dt stays at
    least ``s_r + s_b`` from o, with s_b the braking distance for the approach speed towards
    o; a tracker already closer than that to o may not get any closer (so it can always back
    out, and hovering is always feasible).

    Parameters
    ----------
    candidates : (k, 3) float64
        Velocities (m/s).
    position : (3,) float64
        Tracker position x (m).
    obstacle_points : (m, 3) float64
        Obstacle returns (m); non-finite rows are ignored.
    safe_radius : float
        s_r: tracker radius plus clearance (m).
    max_accel : float
        a_max (m/s^2).
    dt : float
        Control period (s).

    Returns
    -------
    (k,) bool
    """
    c = np.asarray(candidates, dtype=np.float64)
    if c.ndim != 2 or c.shape[1] != 3:
        raise ValueError(f"candidates must have shape (k, 3), got {c.shape}")
    x = as_vec3("position", position)
    o = np.asarray(obstacle_points, dtype=np.float64).reshape(-1, 3)
    if not all_finite(o):
        o = o[np.isfinite(o).all(axis=1)]
    if o.shape[0] == 0 or c.shape[0] == 0 or not all_finite(x):  # (no point is near a NaN x)
        return np.ones(c.shape[0], dtype=bool)
    # Only points within reach of the fastest candidate can constrain anything. The first
    # pass, |x - o|² as |o|² - 2 o·x + |x|², costs less than forming x - o for every point;
    # its rounding lies far below the _CULL_MARGIN added to the reach, so it keeps every
    # point that can, and the extra ones it keeps are feasible.
    if c.shape[0] == 1:  # one candidate (the request): its speed on floats
        vx, vy, vz = c[0].tolist()
        vmax = math.sqrt(vx * vx + vy * vy + vz * vz)
    else:
        vmax = math.sqrt(dot(c, c).max())
    # braking_distance(vmax) on a float; reach bounds the cull only, which its margin makes
    # insensitive to rounding.
    reach = safe_radius + vmax * dt + vmax * vmax / (2.0 * max(max_accel, TOL.speed)) + TOL.length
    near = (o * o) @ _ONES3 - 2.0 * (o @ x) < (reach + _CULL_MARGIN) ** 2 - x.dot(x)
    if not np.count_nonzero(near):
        return np.ones(c.shape[0], dtype=bool)
    rel = x - o[near]
    dist0 = np.sqrt(dot(rel, rel))
    away = rel / np.maximum(dist0, TOL.length)[:, None]
    # approach speed v_b of each candidate towards each point: (k, m)
    vb = -(c @ away.T)
    required = safe_radius + braking_distance(vb, max_accel)  # eq. 3.24: s_r + s_b
    step_end = rel[None, :, :] + c[:, None, :] * dt
    dist1 = np.sqrt(dot(step_end, step_end))
    ok = dist1 >= np.minimum(required, dist0[None, :]) - TOL.length
    feasible: NDArray[np.bool_] = np.logical_and.reduce(ok, axis=1)
    return feasible


def target_feasible(
    candidates: ArrayLike,
    position: ArrayLike,
    target: ArrayLike,
    target_velocity: ArrayLike,
    clearance: float,
    max_accel: float,
    dt: float,
) -> NDArray[np.bool_]:
    """Which candidates keep the tracker ``clearance`` from the moving target (eq. 3.24).

    :func:`obstacle_feasible` in the target's frame: the target is one obstacle point and the
    candidates are taken relative to its velocity v_T (its step and the approach speed that
    needs braking are those of v - v_T). A tracker already closer may not get closer still.

    Parameters
    ----------
    candidates : (k, 3) float64
        Velocities (m/s).
    position, target, target_velocity : (3,) float64
        Tracker x (m), the target estimate q (m) and its velocity v_T (m/s).
    clearance : float
        Centre-to-centre distance (m) to keep.
    max_accel, dt : float
        a_max (m/s^2) and the control period (s).

    Returns
    -------
    (k,) bool
    """
    c = np.asarray(candidates, dtype=np.float64)
    v_t = np.asarray(target_velocity, dtype=np.float64)
    if not all_finite(v_t):
        v_t = np.zeros(3)
    q = np.asarray(target, dtype=np.float64).reshape(1, 3)
    return obstacle_feasible(c - v_t, position, q, clearance, max_accel, dt)


def movers_feasible(
    candidates: ArrayLike,
    position: ArrayLike,
    movers: MovingObstacles,
    safe_radius: float,
    max_accel: float,
    dt: float,
) -> NDArray[np.bool_]:
    """Which candidates keep the tracker clear of every moving obstacle, each in its own
    moving frame (eq. 3.24).

    :func:`obstacle_feasible` on each obstacle's returns with the candidates taken relative
    to its velocity v_j: the step of v - v_j must end at least ``s_r + s_b`` from every
    return, s_b the braking distance of the approach speed of v - v_j. A tracker already
    closer may not get closer still. The same returns are obstacle points as they stand
    too (the clearance of ``obstacle_feasible``): this adds where they are going.

    Parameters
    ----------
    candidates : (k, 3) float64
        Velocities (m/s).
    position : (3,) float64
        Tracker x (m).
    movers : MovingObstacles
        The obstacles' velocities (m/s) and returns (m); an obstacle with a non-finite
        velocity is ignored.
    safe_radius : float
        s_r: the tracker's radius plus the clearance to keep from a mover (m).
    max_accel, dt : float
        a_max (m/s^2) and the control period (s).

    Returns
    -------
    (k,) bool
    """
    c = np.asarray(candidates, dtype=np.float64)
    ok = np.ones(c.shape[0], dtype=bool)
    for j, v_j in enumerate(movers.velocity):
        if all_finite(v_j):
            ok &= obstacle_feasible(
                c - v_j, position, movers.points_of(j), safe_radius, max_accel, dt
            )
    return ok


def nearest_after_step(
    candidates: ArrayLike,
    position: ArrayLike,
    obstacle_points: ArrayLike,
    movers: MovingObstacles,
    reach: float,
    max_accel: float,
    dt: float,
) -> NDArray[np.float64]:
    """The least distance (m) from each candidate's step end x + v dt to the returns within
    ``reach`` (m) of the tracker, less the braking distance s_b of the approach towards
    each (section 3.6.2): the obstacle points as they stand, the movers' returns moved on
    by their velocities (o + v_j dt), their approach that of v - v_j; inf where none is
    that near.

    When no candidate keeps clear of everything (a tracker caught between a mover and a
    wall, where :func:`obstacle_feasible` leaves only hovering and the mover comes on), the
    candidate with the largest of these is the relaxation of eq. 3.24: the step that ends
    farthest from everything, braking included, sliding out of the gap.

    Parameters
    ----------
    candidates : (k, 3) float64
        Velocities (m/s).
    position : (3,) float64
        Tracker x (m).
    obstacle_points : (m, 3) float64
        Obstacle returns (m); non-finite rows are ignored.
    movers : MovingObstacles
        The obstacles' velocities (m/s) and returns (m).
    reach : float
        Only returns this near count (m).
    max_accel, dt : float
        a_max (m/s^2) and the control period (s).

    Returns
    -------
    (k,) float64
    """
    c = np.asarray(candidates, dtype=np.float64)
    x = as_vec3("position", position)
    parts = [(np.asarray(obstacle_points, dtype=np.float64).reshape(-1, 3), np.zeros(3))]
    parts += [(movers.points_of(j), v) for j, v in enumerate(movers.velocity) if all_finite(v)]
    nearest = np.full(c.shape[0], np.inf)
    for points, v_o in parts:
        rel = points - x
        rel = rel[np.isfinite(rel).all(axis=1)]
        d2 = dot(rel, rel)
        near = d2 < reach * reach
        if near.any():
            rel = rel[near]
            end = rel[None, :, :] + (v_o - c)[:, None, :] * dt  # o + v_o dt - (x + v dt)
            dist = np.sqrt(dot(end, end))
            towards = rel / np.maximum(np.sqrt(d2[near]), TOL.length)[:, None]
            braking = braking_distance((c - v_o) @ towards.T, max_accel)  # (k, m)
            nearest = np.minimum(nearest, (dist - braking).min(axis=1))
    return nearest
