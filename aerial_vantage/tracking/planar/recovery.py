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
from aerial_vantage.tracking.planar.shared import TWO_PI, vec2

RECOVER_SWING = "swing"
RECOVER_LAST_SEEN = "last_seen"
RECOVER_SEARCH = "search"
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

    With ``search_time`` > 0 (this project's addition, not the thesis'; the planar form of
    :mod:`aerial_vantage.tracking.recovery`'s search) the tracker searches at P for that long
    instead of stopping: the target dead-reckoned from its last estimated velocity v_T
    (capped at V), P_hat = P + v_T t for the t seconds since the loss, is most likely behind
    the occlusion gap of the current slice nearest to it, and the recovery velocity about
    that gap's vertex, with P_hat as the escape position, sweeps the gap over it; with no
    occlusion gap in sight the tracker heads for P_hat. Then it returns to P and stops.
    """

    def __init__(
        self,
        swing_steps: int,
        arrive_tolerance: float,
        search_time: float = 0.0,
        sweep: bool = False,
    ) -> None:
        self.swing_steps = int(swing_steps)
        self.arrive_tolerance = float(arrive_tolerance)
        self.search_time = float(search_time)
        self.sweep = bool(sweep)
        self.reset()

    def reset(self) -> None:
        self.vertex: NDArray[np.float64] | None = None
        self.last_seen: NDArray[np.float64] | None = None
        self.last_velocity = np.zeros(2)
        self.predicted: NDArray[np.float64] | None = None
        self.sweep_sign: float | None = None
        self.steps = 0
        self.lost_time = 0.0
        self.search_started: float | None = None

    def observe(
        self,
        scene: PlanarScene,
        target: ArrayLike,
        edges: list[shapely.Geometry] | None = None,
        velocity: ArrayLike | None = None,
    ) -> None:
        """Remember the target's position (and its estimated ``velocity``, for the search)
        and the occlusion vertex of the gap nearest to it."""
        p = vec2(target, "target")
        self.last_seen = p.copy()
        self.steps = 0
        self.lost_time = 0.0
        self.search_started = None
        self.predicted = None
        self.sweep_sign = None
        v = np.zeros(2) if velocity is None else np.asarray(velocity, dtype=np.float64)[:2]
        self.last_velocity = v.copy() if v.shape == (2,) and np.all(np.isfinite(v)) else np.zeros(2)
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

    @property
    def aim(self) -> NDArray[np.float64] | None:
        """Where the recovery looks: the dead-reckoned target while searching, else P."""
        return self.predicted if self.predicted is not None else self.last_seen

    def velocity(
        self,
        origin: ArrayLike,
        max_speed: float,
        scene: PlanarScene | None = None,
        dt: float = 0.0,
    ) -> tuple[NDArray[np.float64], str]:
        """The recovery velocity (m/s) and the phase: RECOVER_SWING, RECOVER_LAST_SEEN,
        RECOVER_SEARCH (with ``search_time`` > 0, the current ``scene`` and the control
        period ``dt``) or RECOVER_DONE."""
        x = vec2(origin, "origin")
        if self.last_seen is None:
            return np.zeros(2), RECOVER_DONE
        self.steps += 1
        lost_time = self.lost_time
        self.lost_time += dt
        self.predicted = None
        if self.vertex is not None and self.steps <= self.swing_steps:
            return recovery_velocity(x, self.vertex, self.last_seen, max_speed), RECOVER_SWING
        to_p = self.last_seen - x
        dist = float(np.linalg.norm(to_p))
        arrived = dist <= self.arrive_tolerance
        if (
            self.search_time > 0
            and scene is not None
            and (self.search_started is not None or arrived)
        ):
            if self.search_started is None:
                self.search_started = lost_time
            if lost_time - self.search_started < self.search_time:
                return self._search(x, scene, lost_time, max_speed)
        if arrived:
            return np.zeros(2), RECOVER_DONE
        return to_p / dist * max_speed, RECOVER_LAST_SEEN

    def yaw_rate(
        self,
        origin: ArrayLike,
        heading: float,
        fov: float,
        phase: str,
        max_yaw_rate: float,
        dt: float,
    ) -> float:
        """The yaw rate (rad/s) of a limited FoV while the target is lost (this project's).

        While the recovery flies (swing, last seen, search) the FoV turns towards :attr:`aim`
        (:func:`bearing_yaw_rate`). With nothing left to fly to (``phase`` RECOVER_DONE: at P,
        the search over, or the target never seen) it holds on :attr:`aim`, or, with
        ``sweep``, turns at ``max_yaw_rate`` for as long as the target stays lost, starting the
        short way round towards :attr:`aim` (counter-clockwise without one): a FoV narrower
        than the full turn is swept over every bearing, as a full-turn laser sees them at
        once. A full-turn FoV does not turn.
        """
        if fov >= TWO_PI - TOL.full_turn:
            return 0.0
        x = vec2(origin, "origin")
        aim = self.aim
        if phase != RECOVER_DONE or not self.sweep:
            return bearing_yaw_rate(x, heading, x if aim is None else aim, max_yaw_rate, dt)
        if self.sweep_sign is None:
            towards = bearing_yaw_rate(x, heading, aim, max_yaw_rate, dt) if aim is not None else 0
            self.sweep_sign = -1.0 if towards < 0 else 1.0
        return self.sweep_sign * max_yaw_rate

    def _search(
        self, x: NDArray[np.float64], scene: PlanarScene, lost_time: float, max_speed: float
    ) -> tuple[NDArray[np.float64], str]:
        """The search step: sweep the occlusion gap nearest to P_hat = P + v_T t over it."""
        assert self.last_seen is not None
        v = self.last_velocity
        speed = float(np.linalg.norm(v))
        if speed > max_speed > 0:
            v = v * (max_speed / speed)
        predicted = self.last_seen + v * lost_time
        self.predicted = predicted
        occl = np.flatnonzero(np.asarray(scene.gaps.kind) == GAP_OCCLUSION)
        if occl.shape[0]:
            edges = gap_geometries(scene)
            dist = shortest_escape_distance([edges[i] for i in occl], predicted)
            k = int(occl[int(np.argmin(dist))])
            vertex = np.asarray(scene.gaps.start[k], dtype=np.float64)[:2]
            return recovery_velocity(x, vertex, predicted, max_speed), RECOVER_SEARCH
        to_q = predicted - x
        d = float(np.linalg.norm(to_q))
        if d <= self.arrive_tolerance:
            return np.zeros(2), RECOVER_SEARCH
        return to_q / d * max_speed, RECOVER_SEARCH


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
