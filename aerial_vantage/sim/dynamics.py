"""Helicopter dynamics: a velocity-command interface on a free body.

Dynamic mode: a proportional velocity controller turns the commanded velocity into a
world-frame force on the body's centre of mass, with the acceleration bounded by
``max_accel`` and the command bounded by ``max_speed``; gravity is compensated by the body's
``gravcomp``. An attitude controller holds the body level at the desired heading.

Point mode (the thesis' idealised model, eq. x(t+1) = x(t) + v dt of sections 3.1 and 5.1.1):
the simulation moves the body exactly v*dt per control step.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

DYNAMICS_MODES = ("dynamic", "point")


def clip_norm(v: NDArray[np.float64], bound: float) -> NDArray[np.float64]:
    """``v`` scaled down to norm ``bound`` if longer."""
    n = float(np.linalg.norm(v))
    return v if n <= bound or n == 0.0 else v * (bound / n)


def _clip3(x: float, y: float, z: float, bound: float) -> tuple[float, float, float]:
    """:func:`clip_norm` of the vector (x, y, z) on floats: its norm sqrt(x x + y y + z z),
    summed left to right, and the same scaling."""
    n = math.sqrt(x * x + y * y + z * z)
    if n <= bound or n == 0.0:
        return x, y, z
    s = bound / n
    return x * s, y * s, z * s


@dataclass(frozen=True)
class VelocityController:
    """Velocity-tracking force law of the dynamic mode."""

    max_speed: float
    """Speed bound (m/s) applied to the command."""
    max_accel: float
    """Acceleration bound (m/s^2) of the controller's force."""
    kp: float = 5.0
    """Velocity gain (1/s)."""
    k_att: float = 2.0
    """Attitude stiffness (N m / rad)."""
    k_rate: float = 0.5
    """Angular-rate damping (N m s / rad)."""

    def acceleration(
        self, v: NDArray[np.float64], v_cmd: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """Commanded acceleration (m/s^2) for the velocity v (3,) and the command v_cmd (3,):
        a = kp (clip(v_cmd) - v), bounded by max_accel."""
        return np.array(
            self._acceleration(
                np.asarray(v, dtype=np.float64).tolist(),
                np.asarray(v_cmd, dtype=np.float64).tolist(),
            )
        )

    def _acceleration(
        self, v: Sequence[float], v_cmd: Sequence[float]
    ) -> tuple[float, float, float]:
        """:meth:`acceleration` on three floats each."""
        cx, cy, cz = _clip3(v_cmd[0], v_cmd[1], v_cmd[2], self.max_speed)
        vx, vy, vz = v
        kp = self.kp
        return _clip3(kp * (cx - vx), kp * (cy - vy), kp * (cz - vz), self.max_accel)

    def torque(
        self,
        attitude_error: NDArray[np.float64],
        omega_body: NDArray[np.float64],
        rot: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """World-frame torque (N m) from the body-frame attitude error and angular velocity
        (3,): rot (3, 3) times -k_att error - k_rate omega."""
        return rot @ self._body_torque(
            np.asarray(attitude_error, dtype=np.float64).tolist(),
            np.asarray(omega_body, dtype=np.float64).tolist(),
        )

    def _body_torque(
        self, attitude_error: Sequence[float], omega_body: Sequence[float]
    ) -> NDArray[np.float64]:
        """The body-frame torque (3,) of :meth:`torque`, from three floats each."""
        ka, kr = -self.k_att, self.k_rate
        (ex, ey, ez), (wx, wy, wz) = attitude_error, omega_body
        return np.array([ka * ex - kr * wx, ka * ey - kr * wy, ka * ez - kr * wz])

    def wrench_into(
        self,
        out: NDArray[np.float64],
        mass: float,
        qvel: NDArray[np.float64],
        v_cmd: NDArray[np.float64],
        attitude_error: NDArray[np.float64],
        rot: NDArray[np.float64],
    ) -> None:
        """Write the controller's wrench on a free body of ``mass`` (kg) into ``out`` (6,),
        its row of MuJoCo's ``xfrc_applied``: the force ``mass * acceleration(v, v_cmd)``
        and the ``torque(attitude_error, omega_body, rot)``, where ``qvel`` (6,) is the free
        joint's velocity (v in the world frame, then omega_body in the body frame).

        The same numbers as those two methods, in fewer NumPy calls: the simulation calls
        this for both helicopters at every physics sub-step."""
        vel = qvel.tolist()
        ax, ay, az = self._acceleration(vel[:3], np.asarray(v_cmd, dtype=np.float64).tolist())
        out[:3] = (mass * ax, mass * ay, mass * az)
        np.matmul(rot, self._body_torque(attitude_error.tolist(), vel[3:]), out=out[3:])
