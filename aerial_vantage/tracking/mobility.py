"""Differential-drive mobility for the planar trackers (thesis section 3.8, "Robot motion control").

The trackers of chapter 3 choose a holonomic velocity v*; a differential-drive base (the
Pioneer P3-DX of section 3.8) can only drive forward along its heading and turn. Section 3.8
applies "a simple low level control on the tracker velocity that tries to achieve v*"; this
module is that controller and the unicycle model it drives, as pure vectorised functions.

Symbols
-------
v*      commanded planar velocity (m/s), from the tracker
θ       heading of the base (rad); with a rigidly mounted laser it is also the sensor heading
α       heading error: the angle from θ to v* (rad), wrapped to (-π, π]
v       forward speed of the base (m/s)
ω       yaw rate of the base (rad/s)
ω_R     yaw rate the tracker asks for to guard its FoV edges (eqs. 3.16-3.17)

Conventions: angles in radians, counter-clockwise positive; every function broadcasts over
leading batch axes and returns plain floats for scalar input.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from aerial_vantage.numerics import TOL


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
    w = demand / max_speed
    omega = w * alpha / dt + (1.0 - w) * omega_fov
    omega = np.clip(omega, -max_turn_rate, max_turn_rate)
    return _scalar_or_array(speed), _scalar_or_array(omega)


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
