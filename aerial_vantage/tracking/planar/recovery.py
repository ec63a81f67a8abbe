"""Local target recovery on the planar slice (thesis section 3.6.3, fig. 3.21)."""

from __future__ import annotations

import math

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray

from aerial_vantage.numerics import TOL
from aerial_vantage.perception.scene import (
    GAP_OCCLUSION,
    PlanarScene,
)
from aerial_vantage.tracking.mobility import wrap_angle
from aerial_vantage.tracking.planar.gaps import gap_geometries, shortest_escape_distance
from aerial_vantage.tracking.planar.shared import vec2

RECOVER_SWING = "swing"
RECOVER_LAST_SEEN = "last_seen"
RECOVER_DONE = "done"


def recovery_velocity(
    origin: ArrayLike, vertex: ArrayLike, escape_point: ArrayLike, max_speed: float
) -> NDArray[np.float64]:
    """v = V (r r̂ + r' n̂) / sqrt(r² + r'²) (section 3.6.3, fig. 3.21).

    r = |O - x| with r̂ towards the occlusion vertex O of the gap the target escaped through,
    r' = |OP| with P the possible escape position, and n̂ ⊥ r̂ on the side away from P, the
    swing that sweeps the gap over P.

    Returns
    -------
    (2,) float64
        Velocity (m/s) of magnitude V; zero when the tracker is at O and P = O.
    """
    x = vec2(origin, "origin")
    o_v = vec2(vertex, "vertex")
    p = vec2(escape_point, "escape_point")
    d = o_v - x
    r = float(np.linalg.norm(d))
    r_prime = float(np.linalg.norm(p - o_v))
    if r <= TOL.length:
        return (p - x) / r_prime * max_speed if r_prime > TOL.length else np.zeros(2)
    r_hat = d / r
    perp = np.array([-r_hat[1], r_hat[0]])
    cross = r_hat[0] * (p - o_v)[1] - r_hat[1] * (p - o_v)[0]
    n_hat = -math.copysign(1.0, cross) * perp if abs(cross) > TOL.length else np.zeros(2)
    return max_speed * (r * r_hat + r_prime * n_hat) / math.hypot(r, r_prime)


class PlanarRecovery:
    """Local target recovery (section 3.6.3): swing about the escape vertex, then search.

    While the target is seen, :meth:`observe` remembers the last seen position P and the
    occlusion vertex O of the gap nearest to it (the gap it is most likely to leave by; a
    scan without occlusion gaps keeps the previous O).
    Once the target is lost, :meth:`velocity` runs the recovery velocity of section 3.6.3 for
    ``swing_steps`` steps, then heads for P ("the tracker moves to eliminate the gap") and
    stops there: beyond that the problem is a search.
    """

    def __init__(self, swing_steps: int, arrive_tolerance: float) -> None:
        self.swing_steps = int(swing_steps)
        self.arrive_tolerance = float(arrive_tolerance)
        self.reset()

    def reset(self) -> None:
        self.vertex: NDArray[np.float64] | None = None
        self.last_seen: NDArray[np.float64] | None = None
        self.steps = 0

    def observe(
        self, scene: PlanarScene, target: ArrayLike, edges: list[shapely.Geometry] | None = None
    ) -> None:
        """Remember the target's position and the occlusion vertex of the gap nearest to it."""
        p = vec2(target, "target")
        self.last_seen = p.copy()
        self.steps = 0
        occl = np.flatnonzero(np.asarray(scene.gaps.kind) == GAP_OCCLUSION)
        if occl.shape[0] == 0:
            # A scan without occlusion gaps (the edge flickered out of perception) keeps the
            # vertex remembered from earlier scans.
            return
        edges = gap_geometries(scene) if edges is None else edges
        dist = shortest_escape_distance([edges[i] for i in occl], p)
        all_dist = shortest_escape_distance(edges[: len(scene.gaps)], p)
        nearest = int(occl[int(np.argmin(dist))])
        # Only an occlusion gap that is the nearest escape edge overall has a vertex to swing about.
        self.vertex = (
            np.asarray(scene.gaps.start[nearest], dtype=np.float64).copy()
            if dist.min() <= all_dist.min() + TOL.length
            else None
        )

    def velocity(self, origin: ArrayLike, max_speed: float) -> tuple[NDArray[np.float64], str]:
        """The recovery velocity (m/s) and the phase: RECOVER_SWING, RECOVER_LAST_SEEN or
        RECOVER_DONE."""
        x = vec2(origin, "origin")
        if self.last_seen is None:
            return np.zeros(2), RECOVER_DONE
        self.steps += 1
        if self.vertex is not None and self.steps <= self.swing_steps:
            return recovery_velocity(x, self.vertex, self.last_seen, max_speed), RECOVER_SWING
        to_p = self.last_seen - x
        dist = float(np.linalg.norm(to_p))
        if dist <= self.arrive_tolerance:
            return np.zeros(2), RECOVER_DONE
        return to_p / dist * max_speed, RECOVER_LAST_SEEN


def bearing_yaw_rate(
    origin: ArrayLike, heading: float, point: ArrayLike, max_yaw_rate: float, dt: float
) -> float:
    """Yaw rate (rad/s) that turns half the bearing error to ``point`` per step, bounded by
    ``max_yaw_rate``; 0 at the point itself. (A dead-beat turn of the whole error oscillated
    in the simulation, whose scan heading lags the command by a step.)"""
    d = vec2(point, "point") - vec2(origin, "origin")
    if float(np.linalg.norm(d)) <= TOL.length or not np.all(np.isfinite(d)):
        return 0.0
    error = wrap_angle(math.atan2(d[1], d[0]) - heading)
    return float(np.clip(0.5 * error / dt, -max_yaw_rate, max_yaw_rate))
