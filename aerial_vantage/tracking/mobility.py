"""Differential-drive mobility for the planar trackers (thesis section 3.8, "Robot motion control").

The trackers of chapter 3 choose a holonomic velocity v*; a differential-drive base (the
Pioneer P3-DX of section 3.8) can only drive forward along its heading and turn. Section 3.8
applies "a simple low level control on the tracker velocity that tries to achieve v*"; this
module is that controller and the unicycle model it drives, as pure vectorised functions.

It also holds the base's forward-speed guard (this project's, not the thesis'): the base
drives along its heading, not along v*, and its velocity lags the command, so the
constraints the trackers put on v* (eq. 3.24) do not keep it off a wall it meets at a glancing
angle. :func:`guarded_speed` bounds the forward speed so that the base can still come to rest
clear of every return of its laser's horizontal ring (:func:`stopping_offset`,
:func:`free_run`).

Symbols
-------
v*      commanded planar velocity (m/s), from the tracker
θ       heading of the base (rad); with a rigidly mounted laser it is also the sensor heading
α       heading error: the angle from θ to v* (rad), wrapped to (-π, π]
v       forward speed of the base (m/s)
ω       yaw rate of the base (rad/s)
ω_R     yaw rate the tracker asks for to guard its FoV edges (eqs. 3.16-3.17)
u       the base's velocity (m/s, world frame); it lags the command
s_r     radius of the disc the guard keeps clear of the laser's returns (m)
D       free run: how far the base can drive along θ before a return comes within s_r (m)
gain    gain (1/s) of the velocity loop that pulls u towards the command
a_max   its acceleration bound (m/s²)

Conventions: angles in radians, counter-clockwise positive; every function broadcasts over
leading batch axes and returns plain floats for scalar input.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from aerial_vantage.numerics import TOL
from aerial_vantage.tracking.planar.constraints import sagitta


def _scalar_or_array(x: NDArray[np.float64]) -> float | NDArray[np.float64]:
    return float(x) if np.ndim(x) == 0 else x


def wrap_angle(angle: ArrayLike) -> float | NDArray[np.float64]:
    """Angles wrapped to (-π, π].

    Parameters
    ----------
    angle : (...) float64
        Angles (rad).

    Returns
    -------
    (...) float64
    """
    a = np.asarray(angle, dtype=np.float64)
    wrapped = np.pi - np.mod(np.pi - a, 2.0 * np.pi)
    return _scalar_or_array(wrapped)


def diffdrive_command(
    v_star: ArrayLike,
    heading: ArrayLike,
    max_speed: float,
    max_turn_rate: float,
    dt: float,
    fov_yaw_rate: ArrayLike = 0.0,
    allow_reverse: bool = False,
    heading_setpoint: ArrayLike | None = None,
    max_forward: ArrayLike = np.inf,
) -> tuple[float | NDArray[np.float64], float | NDArray[np.float64]]:
    """The low-level controller of section 3.8: (forward speed v, yaw rate ω) that follow v*.

    The base turns to face v* (a dead-beat turn of α within one control period, bounded by
    ``max_turn_rate``) and drives with the part of v* along its heading, v = |v*| cos α, so it
    never moves sideways and does not drive forward while facing away from v*. The turn is
    blended with the tracker's FoV yaw request ω_R by the fraction of full speed asked for,
    w = min(|v*| / V, 1): ω = w α/Δt + (1 - w) ω_R. A tracker that stays put therefore turns on
    the spot to guard its FoV (fig. 3.30), and ω stays continuous as v* shrinks to zero,
    where the heading error is undefined.

    Parameters
    ----------
    v_star : (..., 2) float64
        Commanded planar velocity v* (m/s, world frame).
    heading : (...) float64
        Current heading θ (rad).
    max_speed : float
        Forward speed bound V (m/s), > 0.
    max_turn_rate : float
        Yaw-rate bound (rad/s), > 0.
    dt : float
        Control period Δt (s), > 0.
    fov_yaw_rate : (...) float64
        Yaw rate ω_R requested by the tracker for its FoV edges (``TrackerOutput.yaw_rate``).
    allow_reverse : bool
        Drive backwards when v* points behind the base (v = |v*| cos α < 0, turning to align
        the tail with v*). Off by default: the 180° laser of section 3.8 looks forward only.
    heading_setpoint : (...) float64, optional
        The heading the base's own yaw loop is steering to (the integral of the yaw rates
        commanded so far). The turn starts from it instead of from the measured heading, so
        a base whose heading lags its set-point is not asked again for the turn it is still
        making (which winds the set-point up and overshoots); the forward speed still
        follows the measured heading. Default: ``heading``.
    max_forward : (...) float64
        A bound on the forward speed (m/s), >= 0: the guard of :func:`guarded_speed`.
        The turn is not changed by it. Default: none.

    Returns
    -------
    speed : (...) float64
        Forward speed v (m/s), in [0, V] (in [-V, V] with ``allow_reverse``).
    yaw_rate : (...) float64
        Yaw rate ω (rad/s), in [-max_turn_rate, max_turn_rate].

    Raises
    ------
    ValueError
        ``v_star`` does not end in an axis of length 2, or a bound is not positive.
    """
    v_star = np.asarray(v_star, dtype=np.float64)
    if v_star.ndim < 1 or v_star.shape[-1] != 2:
        raise ValueError(f"v_star must have shape (..., 2), got {v_star.shape}")
    if not (max_speed > 0 and max_turn_rate > 0 and dt > 0):
        raise ValueError(
            "max_speed, max_turn_rate and dt must be positive, "
            f"got {max_speed}, {max_turn_rate}, {dt}"
        )
    theta = np.asarray(heading, dtype=np.float64)
    omega_fov = np.asarray(fov_yaw_rate, dtype=np.float64)

    demand = np.minimum(np.linalg.norm(v_star, axis=-1), max_speed)
    moving = demand > TOL.speed  # below: no motion requested, the heading error is undefined
    direction = np.arctan2(v_star[..., 1], v_star[..., 0])
    alpha = np.where(moving, wrap_angle(direction - theta), 0.0)
    speed = demand * np.cos(alpha)
    if heading_setpoint is not None:
        ref = np.asarray(heading_setpoint, dtype=np.float64)
        alpha = np.where(moving, wrap_angle(direction - ref), 0.0)
    if allow_reverse:
        # Align the tail instead of the nose when v* points behind.
        alpha = np.where(np.cos(alpha) < 0.0, wrap_angle(alpha + np.pi), alpha)
    else:
        speed = np.maximum(speed, 0.0)
    speed = np.minimum(speed, np.asarray(max_forward, dtype=np.float64))
    w = demand / max_speed
    omega = w * alpha / dt + (1.0 - w) * omega_fov
    omega = np.clip(omega, -max_turn_rate, max_turn_rate)
    return _scalar_or_array(speed), _scalar_or_array(omega)


def stopping_offset(velocity: ArrayLike, gain: float, max_accel: float) -> NDArray[np.float64]:
    """Where the base comes to rest, relative to where it is, when told to stop now (m).

    Its velocity loop pulls the velocity u towards the command at a = gain (v_cmd - u),
    bounded by ``max_accel`` (:class:`~aerial_vantage.sim.dynamics.VelocityController`). Told
    v_cmd = 0 it brakes at the bound down to the speed u_s = a_max / gain, then decays with
    time constant 1 / gain, drifting on along u by

        S(u) = u / gain                                     for u <= u_s
        S(u) = (u² - u_s²) / (2 a_max) + u_s / gain         above,

    more than the u² / (2 a_max) of braking at the bound throughout. ``gain = inf`` (the
    point dynamics, which fly the command exactly) stops at once.

    Parameters
    ----------
    velocity : (2,) float64
        u (m/s).
    gain : float
        The velocity loop's gain (1/s), > 0 or inf.
    max_accel : float
        a_max (m/s²), > 0.
    """
    u = np.asarray(velocity, dtype=np.float64).reshape(2)
    speed = float(np.linalg.norm(u))
    if math.isinf(gain) or speed <= TOL.speed:
        return np.zeros(2)
    slow = max_accel / gain
    run = speed / gain if speed <= slow else (speed**2 - slow**2) / (2.0 * max_accel) + slow / gain
    return u * (run / speed)


def free_run(
    points: ArrayLike,
    heading: float,
    radius: float,
    start: ArrayLike = (0.0, 0.0),
    graze: float = 0.0,
) -> float:
    """D: how far the base can drive straight along its heading from ``start`` before its disc
    of radius s_r touches one of ``points`` (m; inf when none lies in its path, 0 when one is
    already inside the disc ahead of ``start``).

    In the frame of ``start`` with x along θ, a point (x, y) ahead (x > 0) with |y| < s_r is
    reached after x - sqrt(s_r² - y²); a point behind or beside the swept corridor never is,
    since the base drives forward only, nor one that only grazes it (|y| >= s_r - ``graze``).

    Parameters
    ----------
    points : (m, 2) float64
        Obstacle points relative to the base's centre (m, world frame); non-finite rows are
        ignored.
    heading : float
        θ (rad).
    radius : float
        s_r (m), > 0.
    start : (2,) float64
        Where the run starts, relative to the base's centre (m): :func:`stopping_offset`.
    graze : float
        Depth (m), >= 0, by which a point may lie inside the corridor's edge and not stop the
        run: a base sliding along a wall at the clearance it was given is not held by it.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    p = p[np.all(np.isfinite(p), axis=1)] - np.asarray(start, dtype=np.float64).reshape(2)
    c, s = math.cos(heading), math.sin(heading)
    x = p[:, 0] * c + p[:, 1] * s
    y = -p[:, 0] * s + p[:, 1] * c
    ahead = (x > 0.0) & (np.abs(y) < radius - graze)
    if not ahead.any():
        return math.inf
    reach = x[ahead] - np.sqrt(radius**2 - y[ahead] ** 2)
    return max(float(np.min(reach)), 0.0)


def guarded_speed(
    points: ArrayLike,
    heading: float,
    velocity: ArrayLike,
    radius: float,
    gain: float,
    max_accel: float,
    max_speed: float,
    dt: float,
) -> float:
    """The largest forward speed v after which the base can still stop clear of the points
    the laser saw: v <= D / Δt, D the free run (:func:`free_run`) from where it would come to
    rest if told to stop now (:func:`stopping_offset`).

    Told v along θ for one control period and then to stop, a base whose velocity loop is
    linear (a = gain (v_cmd - u)) comes to rest at u / gain + v Δt θ̂ whatever the loop's
    transient, so the bound keeps that rest point s_r from every point ahead; 0 when even
    stopping now would not. A point that only grazes the corridor, by no more than the
    sagitta (V Δt)² / (8 s_r) by which the constraints let a tracker sliding along the
    boundary of C dip into it (:func:`~.planar.constraints.sagitta`),
    does not stop it.

    This project's guard, not the thesis': the constraint of eq. 3.24 keeps v* clear of the
    obstacles, but a base that can only drive along its heading does not fly v*. Turning
    towards it, it drives on along θ at |v*| cos α (:func:`diffdrive_command`) and its
    velocity lags the command, so a wall seen at a glancing angle is reached before the turn
    is made.

    Parameters
    ----------
    points : (m, 2) float64
        Obstacle points relative to the base's centre (m, world frame).
    heading : float
        θ (rad).
    velocity : (2,) float64
        The base's velocity u (m/s).
    radius : float
        s_r (m), > 0.
    gain, max_accel : float
        The velocity loop's gain (1/s, or inf) and acceleration bound (m/s²).
    max_speed : float
        V (m/s).
    dt : float
        Δt (s), > 0.
    """
    if not (radius > 0 and gain > 0 and max_accel > 0 and max_speed > 0 and dt > 0):
        raise ValueError(
            "radius, gain, max_accel, max_speed and dt must be positive, "
            f"got {radius}, {gain}, {max_accel}, {max_speed}, {dt}"
        )
    rest = stopping_offset(velocity, gain, max_accel)
    graze = float(sagitta(max_speed * dt, radius))
    return free_run(points, heading, radius, start=rest, graze=graze) / dt


def unicycle_step(
    position: ArrayLike, heading: ArrayLike, speed: ArrayLike, yaw_rate: ArrayLike, dt: float
) -> tuple[NDArray[np.float64], float | NDArray[np.float64]]:
    """Advance the unicycle x' = v cos θ, y' = v sin θ, θ' = ω exactly over Δt.

    With constant (v, ω) the base moves on a circular arc of radius v/ω:
    x(Δt) = x + v/ω (sin(θ + ωΔt) - sin θ), y(Δt) = y - v/ω (cos(θ + ωΔt) - cos θ); for ω → 0
    the arc becomes the straight segment (the limit is evaluated with sinc, no branch).

    Parameters
    ----------
    position : (..., 2) float64
        Position (m).
    heading : (...) float64
        Heading θ (rad).
    speed : (...) float64
        Forward speed v (m/s).
    yaw_rate : (...) float64
        Yaw rate ω (rad/s).
    dt : float
        Time step Δt (s), >= 0.

    Returns
    -------
    position : (..., 2) float64
        New position (m).
    heading : (...) float64
        New heading (rad), wrapped to (-π, π].
    """
    p = np.asarray(position, dtype=np.float64)
    if p.ndim < 1 or p.shape[-1] != 2:
        raise ValueError(f"position must have shape (..., 2), got {p.shape}")
    if dt < 0:
        raise ValueError(f"dt must be >= 0, got {dt}")
    theta = np.asarray(heading, dtype=np.float64)
    v = np.asarray(speed, dtype=np.float64)
    omega = np.asarray(yaw_rate, dtype=np.float64)
    half = 0.5 * omega * dt
    # Chord of the arc: length v Δt sinc(ωΔt/2), direction θ + ωΔt/2 (exact for constant v, ω).
    chord = v * dt * np.sinc(half / np.pi)
    mid = theta + half
    step = np.stack([chord * np.cos(mid), chord * np.sin(mid)], axis=-1)
    return p + step, wrap_angle(theta + omega * dt)
