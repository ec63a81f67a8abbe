"""Stepping the simulation: one control period of target motion, dynamics and laser.

:class:`Stepping` holds the fixed step order of the module header of
:mod:`aerial_vantage.sim.simulation`: the target's command, then per physics sub-step the
movers, the dynamics controllers' forces (or, in point mode, poses moved along v*dt), the
MuJoCo step and the laser's next column group; then the step's collisions.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
from numpy.typing import NDArray

from aerial_vantage.sensing.scan import RangeScan
from aerial_vantage.sim.dynamics import clip_norm
from aerial_vantage.sim.state import SimulationState
from aerial_vantage.world.builder import TARGET, TRACKER


class Stepping(SimulationState):
    """The simulation's stepping: the control period, the forces, the yaw set-points."""

    def _set_yaw(self, agent: str, yaw: float) -> None:
        self._yaw_des[agent] = yaw
        q = self._qpos[agent]
        self.data.qpos[q + 3 : q + 7] = [math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)]

    def _apply_forces(self, agent: str, v_cmd: NDArray[np.float64]) -> None:
        bid = self._bid[agent]
        d = self._dof[agent]
        yaw = self._yaw_des[agent]
        q_des, err = self._q_des, self._attitude_error
        q_des[0], q_des[3] = math.cos(yaw / 2), math.sin(yaw / 2)
        mujoco.mju_subQuat(err, self.data.xquat[bid], q_des)
        self.controllers[agent].wrench_into(
            self.data.xfrc_applied[bid],
            self._mass[agent],
            self.data.qvel[d : d + 6],
            v_cmd,
            err,
            self.data.xmat[bid].reshape(3, 3),
        )

    def step(self, tracker_velocity: NDArray[np.float64], yaw_rate: float = 0.0) -> RangeScan:
        """Advance one control period with the tracker's command; return the laser sweep
        collected during it."""
        dt = self.dt
        v_tr = clip_norm(
            np.asarray(tracker_velocity, dtype=np.float64), self.world.tracker.max_speed
        )
        if not np.all(np.isfinite(v_tr)):
            raise ValueError(f"tracker velocity command must be finite, got {tracker_velocity}")
        self.tracker_command = v_tr
        v_tg = clip_norm(
            self.motion.command(
                self.body_position(TARGET), self.body_position(TRACKER), dt, self.segment_clear
            ),
            self.world.target.max_speed,
        )
        self.target_command = v_tg
        yaw0 = self._yaw_des[TRACKER]
        if np.linalg.norm(v_tg[:2]) > 1e-6:
            self._yaw_des[TARGET] = math.atan2(v_tg[1], v_tg[0])
        self.laser.begin(self.heading(TRACKER))
        contact = False
        n = self.n_substeps
        if self.dynamics == "point":
            start = {TRACKER: self.body_position(TRACKER), TARGET: self.body_position(TARGET)}
        if self.movers is not None:
            h = self.model.opt.timestep if self.dynamics == "dynamic" else dt / n
            mover_at = self.movers.positions(self.time + h * np.arange(1, n + 1))
        mover_contact = False
        for k in range(n):
            if self.movers is not None:
                self.data.mocap_pos[:] = mover_at[k]
            self._yaw_des[TRACKER] = yaw0 + yaw_rate * dt * (k + 1) / n
            if self.dynamics == "dynamic":
                self._apply_forces(TRACKER, v_tr)
                self._apply_forces(TARGET, v_tg)
                mujoco.mj_step(self.model, self.data)
            else:
                frac = (k + 1) / n
                for agent, v in ((TRACKER, v_tr), (TARGET, v_tg)):
                    q = self._qpos[agent]
                    self.data.qpos[q : q + 3] = start[agent] + v * dt * frac
                    self._set_yaw(agent, self._yaw_des[agent])
                    d = self._dof[agent]
                    self.data.qvel[d : d + 3] = v
                    self.data.qvel[d + 3 : d + 6] = 0.0
                self.data.time += dt / n
                mujoco.mj_forward(self.model, self.data)
            contact = contact or self.tracker_in_contact()
            if self.movers is not None:
                mover_contact = mover_contact or self.tracker_touches_mover()
            if self._group_at[k] >= 0:
                self.laser.cast_group(self._group_at[k], self.sensor_position(), self.time)
        if contact and not self._in_contact:
            self.collisions += 1
        self._in_contact = contact
        if mover_contact and not self._mover_contact:
            self.mover_collisions += 1
        self._mover_contact = mover_contact
        return self.laser.finish()

    def warnings(self) -> list[str]:
        """MuJoCo warnings raised so far (e.g. instabilities), as text."""
        out = []
        for i, w in enumerate(self.data.warning):
            if w.number:
                out.append(f"{mujoco.mjtWarning(i).name}: {w.number}")
        return out
