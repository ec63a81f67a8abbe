"""Motion of the moving obstacles (``[[movers]]``): kinematic bodies on known paths.

Each mover is a mocap body (:mod:`aerial_vantage.world.builder`): the simulation sets its
position at every physics sub-step from :meth:`MoverMotion.positions` (so the laser's sweep,
cast group by group over the sub-steps, sees it move), and the physics pushes the tracker out
of it but never the mover. Motions, at the mover's constant ``speed``:

* ``"waypoints"`` — the closed polygon start, waypoints..., start, round and round;
* ``"crossing"``  — start to the last waypoint and back, to and fro (the box pushed between
  tracker and target of fig. 3.29, the passer-by of fig. 3.33);
* ``"random"``    — the random-waypoint model: a goal drawn uniformly in the entry's region
  whose straight leg is clear of the city, flown to, then the next (a crowd, fig. 3.32).

Positions along a path are a function of time (no integration error); random goals come from
the simulation's seed.
"""

from __future__ import annotations

import mujoco
import numpy as np
from numpy.typing import NDArray

from aerial_vantage.world.geometry import ObstacleBoxes
from aerial_vantage.world.movers import PlacedMover, clear_leg

GOAL_TRIES = 50
"""Random goals drawn before a ``"random"`` mover waits a second in place and tries again."""
WAIT_TIME = 1.0
"""How long (s) a ``"random"`` mover without a clear goal waits."""

_BOX = int(mujoco.mjtGeom.mjGEOM_BOX)
_SPHERE = int(mujoco.mjtGeom.mjGEOM_SPHERE)


class _Path:
    """A mover on a fixed polyline, its position a function of the arc length s = speed t."""

    def __init__(self, points: NDArray[np.float64], speed: float, closed: bool) -> None:
        pts = np.concatenate([points, points[:1]]) if closed else points
        self.points = pts
        self.s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
        self.speed, self.closed = float(speed), closed

    def at(self, times: NDArray[np.float64]) -> NDArray[np.float64]:
        length = self.s[-1]
        if length <= 0.0:
            return np.repeat(self.points[:1], len(times), axis=0)
        s = self.speed * times
        s = np.mod(s, length) if self.closed else length - np.abs(np.mod(s, 2 * length) - length)
        return np.stack([np.interp(s, self.s, self.points[:, c]) for c in range(3)], axis=1)


class _RandomGoals:
    """A mover flying straight legs to random clear goals in its region."""

    def __init__(self, start, speed, region, radius, boxes: ObstacleBoxes) -> None:
        self.start = np.asarray(start, dtype=np.float64)
        self.speed, self.radius, self.boxes = float(speed), float(radius), boxes
        self.lo, self.hi = (np.asarray(p, dtype=np.float64) for p in region)

    def reset(self, rng: np.random.Generator) -> None:
        self.rng = rng
        self.p0 = self.p1 = self.start
        self.t0 = self.t1 = 0.0

    def _next_leg(self) -> None:
        self.p0, self.t0 = self.p1, self.t1
        for _ in range(GOAL_TRIES):
            goal = self.rng.uniform(self.lo, self.hi)
            if clear_leg(self.boxes, self.p0, goal, self.radius):
                self.p1 = goal
                self.t1 = self.t0 + float(np.linalg.norm(goal - self.p0)) / self.speed
                return
        self.t1 = self.t0 + WAIT_TIME

    def at(self, times: NDArray[np.float64]) -> NDArray[np.float64]:
        out = np.empty((len(times), 3))
        for k, t in enumerate(times):  # times increase: legs are drawn as they are reached
            while t > self.t1:
                self._next_leg()
            span = self.t1 - self.t0
            f = 0.0 if span <= 0.0 else (t - self.t0) / span
            out[k] = self.p0 + f * (self.p1 - self.p0)
        return out


class MoverMotion:
    """The paths of a world's placed movers (:func:`~aerial_vantage.world.movers.place_movers`).

    Parameters
    ----------
    placed : list of PlacedMover
        The movers, in mocap-id order.
    boxes : ObstacleBoxes
        The static city, which random goals' legs must clear.
    """

    def __init__(self, placed: list[PlacedMover], boxes: ObstacleBoxes) -> None:
        self.placed = list(placed)
        self._paths: list[_Path | _RandomGoals] = []
        for m in self.placed:
            c = m.config
            if c.motion == "random":
                self._paths.append(_RandomGoals(m.path[0], c.speed, c.region, m.radius, boxes))
            else:
                self._paths.append(_Path(m.path, c.speed, closed=c.motion == "waypoints"))
        self.half = np.array([m.half for m in self.placed]).reshape(-1, 3)
        self.geom_type = np.array(
            [_SPHERE if m.config.shape == "sphere" else _BOX for m in self.placed], dtype=np.int32
        )

    def __len__(self) -> int:
        return len(self.placed)

    def reset(self, rng: np.random.Generator) -> None:
        """Back to the starts; ``rng`` draws the random movers' goals."""
        for p in self._paths:
            if isinstance(p, _RandomGoals):
                p.reset(rng)

    def positions(self, times: NDArray[np.float64]) -> NDArray[np.float64]:
        """(n, k, 3) float64: every mover's position (m) at each of ``times`` (n,) (s), which
        must not decrease from one call to the next (random legs are drawn as time passes)."""
        times = np.atleast_1d(np.asarray(times, dtype=np.float64))
        out = np.empty((len(times), len(self._paths), 3))
        for j, p in enumerate(self._paths):
            out[:, j] = p.at(times)
        return out

    def segment_blocked(
        self, centres: NDArray[np.float64], a: NDArray[np.float64], b: NDArray[np.float64]
    ) -> bool:
        """Whether the segment a -> b meets a mover at ``centres`` (k, 3) (MuJoCo's ray-geom
        test, ``mju_rayGeom``, per mover: the movers are axis-aligned)."""
        a = np.asarray(a, dtype=np.float64)
        v = np.asarray(b, dtype=np.float64) - a
        length = float(np.linalg.norm(v))
        if length < 1e-12 or not len(self):
            return False
        u = v / length
        # Only movers whose bounding sphere the segment passes near are tested exactly.
        c = centres - a
        along = np.clip(c @ u, 0.0, length)
        near = np.linalg.norm(c - along[:, None] * u, axis=1) <= np.linalg.norm(self.half, axis=1)
        eye = np.eye(3).reshape(-1)
        for j in np.flatnonzero(near):
            d = mujoco.mju_rayGeom(centres[j], eye, self.half[j], a, u, int(self.geom_type[j]))
            if 0.0 <= d <= length:
                return True
        return False
