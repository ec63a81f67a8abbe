"""Target motion: waypoint following, a seeded random walk, and an evasive adversary.

Each model returns the target's commanded velocity once per control step. The evasive
target uses ground truth (it knows where the tracker is and sees the city): seen, it heads
for the nearest reachable place hidden from the tracker; hidden, it keeps moving, to hidden
places farther from the tracker, so it is never a sitting target. Its own generator (given
to ``reset``) breaks ties and varies the choices: two seeds evade differently.

In a world with ``[planar]`` every motion stays on the planar slice (``altitude``, m): the
waypoints are flown at that altitude, the random walk and the evasive target do not climb,
and a drift off the slice is corrected (:data:`ALTITUDE_GAIN`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from aerial_vantage.config import TargetConfig

MOTIONS = ("waypoints", "random", "evasive")

ALTITUDE_GAIN = 2.0
"""Gain (1/s) that holds a target on the planar slice."""

SegmentClear = Callable[[NDArray[np.float64], NDArray[np.float64]], bool]
"""Ground-truth query: is the straight segment a -> b free of static obstacles?"""


def _hold_altitude(
    velocity: NDArray[np.float64], z: float, altitude: float | None
) -> NDArray[np.float64]:
    """``velocity`` with its vertical part replaced by the pull back to ``altitude`` (m), or
    unchanged without a planar slice."""
    if altitude is None:
        return velocity
    return np.array([velocity[0], velocity[1], ALTITUDE_GAIN * (altitude - z)])


class WaypointMotion:
    """Fly the waypoints in order at max speed, then hover at the last one (on a planar
    slice at ``altitude``, m, the waypoints are flown at that altitude)."""

    def __init__(self, config: TargetConfig, altitude: float | None = None) -> None:
        self.speed = config.max_speed
        self.waypoints = np.asarray(config.waypoints, dtype=np.float64).reshape(-1, 3).copy()
        if altitude is not None:
            self.waypoints[:, 2] = altitude
        self.index = 0

    def reset(self, rng: np.random.Generator) -> None:
        self.index = 0

    def command(
        self,
        position: NDArray[np.float64],
        tracker: NDArray[np.float64],
        dt: float,
        clear: SegmentClear,
    ) -> NDArray[np.float64]:
        while self.index < len(self.waypoints):
            offset = self.waypoints[self.index] - position
            dist = float(np.linalg.norm(offset))
            if dist > self.speed * dt * 0.5:
                return offset / dist * min(self.speed, dist / dt)
            self.index += 1
        return np.zeros(3)

    @property
    def finished(self) -> bool:
        return self.index >= len(self.waypoints)


@dataclass
class RandomWalkMotion:
    """A seeded random walk at max speed: the heading drifts, obstacles turn it away. On a
    planar slice (``altitude``, m) it does not climb."""

    config: TargetConfig
    altitude: float | None = None
    """The planar slice (m), or None (the walk climbs and descends)."""
    turn_sigma: float = 0.35
    """Heading change per step (rad, standard deviation)."""
    climb_sigma: float = 0.15
    """Change of the climb angle per step (rad)."""
    min_altitude: float = 2.0
    max_altitude: float = 40.0
    look_ahead: float = 4.0
    """Distance (m) checked ahead for obstacles."""

    def __post_init__(self) -> None:
        self.rng = np.random.default_rng(0)
        self.yaw = 0.0
        self.climb = 0.0

    def reset(self, rng: np.random.Generator) -> None:
        self.rng = rng
        self.yaw = float(rng.uniform(-np.pi, np.pi))
        self.climb = 0.0

    def command(
        self,
        position: NDArray[np.float64],
        tracker: NDArray[np.float64],
        dt: float,
        clear: SegmentClear,
    ) -> NDArray[np.float64]:
        for _attempt in range(8):
            self.yaw += float(self.rng.normal(0.0, self.turn_sigma))
            if self.altitude is None:
                self.climb = float(
                    np.clip(self.climb + self.rng.normal(0.0, self.climb_sigma), -0.5, 0.5)
                )
                if position[2] < self.min_altitude:
                    self.climb = abs(self.climb)
                elif position[2] > self.max_altitude:
                    self.climb = -abs(self.climb)
            u = np.array(
                [
                    np.cos(self.yaw) * np.cos(self.climb),
                    np.sin(self.yaw) * np.cos(self.climb),
                    np.sin(self.climb),
                ]
            )
            if clear(position, position + self.look_ahead * u):
                return _hold_altitude(self.config.max_speed * u, position[2], self.altitude)
            self.yaw += np.pi / 2 + float(self.rng.uniform(0, np.pi))
        return _hold_altitude(np.zeros(3), position[2], self.altitude)


@dataclass
class EvasiveMotion:
    """An adversary that keeps out of the tracker's sight (ground truth).

    Candidate places are offsets of :attr:`radii` x :attr:`n_azimuth` directions x
    :attr:`climbs` around the target (no climbs on a planar slice). Seen by the tracker, it
    flies to a near candidate it can reach in a straight line that the tracker cannot see:
    of those within :attr:`wander` m of the nearest, the one whose distance plus a random
    bonus of up to :attr:`wander` m is least. Hidden, it keeps moving: to a
    reachable candidate hidden from the tracker, at the end and half-way, chosen among up
    to :attr:`choices` such (visited in a random order) by the distance it puts between
    itself and the tracker, plus a random bonus of up to :attr:`wander` m, and holds that
    goal until it is reached, the tracker can see it, or twice the time it needs at full
    speed has passed (a goal near a wall may be out of the hull's reach).
    """

    config: TargetConfig
    altitude: float | None = None
    """The planar slice (m), or None."""
    radii: tuple[float, ...] = (3.0, 6.0, 12.0)
    """Candidate distances (m)."""
    n_azimuth: int = 16
    climbs: tuple[float, ...] = (-3.0, 0.0, 3.0)
    """Candidate altitude changes (m)."""
    min_altitude: float = 1.5
    choices: int = 6
    """Hidden candidates weighed per new goal while hidden."""
    wander: float = 3.0
    """Random bonus (m) added to a candidate's distance (from the target when seen, from the
    tracker when hidden): the variety of the evasions."""

    def __post_init__(self) -> None:
        az = np.linspace(0, 2 * np.pi, self.n_azimuth, endpoint=False)
        climbs = (0.0,) if self.altitude is not None else self.climbs
        offs = [(r * np.cos(a), r * np.sin(a), dz) for r in self.radii for a in az for dz in climbs]
        self.offsets = np.array(offs)
        self.norms = np.linalg.norm(self.offsets, axis=1)
        self.rng = np.random.default_rng(0)
        self.goal: NDArray[np.float64] | None = None
        self.budget = 0
        """Control steps left to reach the goal."""

    def reset(self, rng: np.random.Generator) -> None:
        self.rng = rng
        self.goal = None
        self.budget = 0

    def _candidates(self, position: NDArray[np.float64]) -> NDArray[np.float64]:
        """(k, 3) candidate places around ``position``, on the slice or above the floor."""
        cand = position + self.offsets
        if self.altitude is not None:
            cand[:, 2] = self.altitude
            return cand
        return cand[cand[:, 2] >= self.min_altitude]

    def _new_goal(
        self, position: NDArray[np.float64], tracker: NDArray[np.float64], clear: SegmentClear
    ) -> NDArray[np.float64] | None:
        cand = self._candidates(position)
        if not clear(tracker, position):
            # Hidden: weigh a few hidden places, visited in a random order, by how far from
            # the tracker they are (plus a random bonus), preferring those farther than now.
            here = float(np.linalg.norm(position - tracker))
            far = np.linalg.norm(cand - tracker, axis=1)
            order = self.rng.permutation(len(cand))
            order = order[np.argsort(far[order] <= here, kind="stable")]  # farther first
            found: list[tuple[float, NDArray[np.float64]]] = []
            for k in order:
                c = cand[k]
                if (
                    clear(position, c)
                    and not clear(tracker, c)
                    and not clear(tracker, 0.5 * (position + c))
                ):
                    found.append((far[k] + float(self.rng.uniform(0, self.wander)), c))
                    if len(found) >= self.choices:
                        break
            return max(found, key=lambda f: f[0])[1] if found else None
        # Seen: a near hidden place, the nearest one's distance plus a random bonus of up to
        # ``wander`` against each of those within ``wander`` of it.
        norms = np.linalg.norm(cand - position, axis=1)
        best, best_score, nearest = None, np.inf, None
        for k in np.lexsort((self.rng.permutation(len(cand)), norms)):
            if nearest is not None and norms[k] > nearest + self.wander:
                break
            c = cand[k]
            if clear(position, c) and not clear(tracker, c):
                nearest = norms[k] if nearest is None else nearest
                score = norms[k] + float(self.rng.uniform(0, self.wander))
                if score < best_score:
                    best, best_score = c, score
        return best

    def command(
        self,
        position: NDArray[np.float64],
        tracker: NDArray[np.float64],
        dt: float,
        clear: SegmentClear,
    ) -> NDArray[np.float64]:
        speed = self.config.max_speed
        goal = self.goal
        self.budget -= 1
        if (
            goal is None
            or self.budget <= 0
            or np.linalg.norm(goal - position) <= speed * dt
            or clear(tracker, goal)
        ):
            goal = self.goal = self._new_goal(position, tracker, clear)
            if goal is not None:
                self.budget = int(np.ceil(2 * np.linalg.norm(goal - position) / (speed * dt)))
        if goal is not None:
            offset = goal - position
            dist = float(np.linalg.norm(offset))
            if dist > 1e-9:
                v = offset / dist * min(speed, dist / dt)
                return _hold_altitude(v, position[2], self.altitude)
        away = position - tracker
        away[2] = 0.0
        n = float(np.linalg.norm(away))
        v = away / n * speed if n > 1e-9 else np.zeros(3)
        return _hold_altitude(v, position[2], self.altitude)


def make_motion(
    config: TargetConfig, planar_altitude: float | None = None
) -> WaypointMotion | RandomWalkMotion | EvasiveMotion:
    """The target motion model named by ``config.motion``; ``planar_altitude`` (m): the
    world's planar slice, on which the motion then stays (None: free 3-D motion)."""
    if config.motion == "waypoints":
        return WaypointMotion(config, planar_altitude)
    if config.motion == "random":
        return RandomWalkMotion(config, planar_altitude)
    if config.motion == "evasive":
        return EvasiveMotion(config, planar_altitude)
    raise ValueError(f"target motion must be one of {MOTIONS}, got {config.motion!r}")
