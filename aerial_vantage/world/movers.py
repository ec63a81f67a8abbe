"""Moving obstacles of a world file (``[[movers]]``): where each one starts and which path it
may take, checked against the static city.

A mover is a free body the laser sees and the tracker can hit (the thesis' moving box of
fig. 3.29 and the crowd of figs. 3.32 / 3.33). The world builder adds one mocap body per
placed mover (:func:`place_movers`); ``sim/movers.py`` moves them. A ``"random"`` entry of
``count`` movers is placed here, from its own ``seed``, so a world file names one layout.

The speed bound (:func:`max_mover_speed`): a mover is kinematic, teleported by ``v h`` every
physics step ``h``; MuJoCo resolves a contact only if it is seen before the bodies pass
through each other. A mover may move at most :data:`MAX_STEP_FRACTION` of its smallest half
extent per step, so no contact (the tracker's hull is a 0.5 m sphere, larger than that
step) is ever skipped and each starts shallow enough for the solver to push the tracker out.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from aerial_vantage.bounds import PHYSICS_TIMESTEP
from aerial_vantage.errors import WorldFileError
from aerial_vantage.world.geometry import segments_hit_boxes, world_boxes

if TYPE_CHECKING:
    from aerial_vantage.config import MoverConfig, WorldConfig

MAX_STEP_FRACTION = 0.5
"""Largest displacement per physics step, as a fraction of the mover's smallest half extent."""

START_CLEARANCE = 1.5
"""Least gap (m) between a randomly placed mover and the helicopters' start points or another
mover."""

PLACEMENT_TRIES = 1000
"""Random draws per mover before a ``"random"`` entry is reported as impossible to place."""


def max_mover_speed(mover: MoverConfig) -> float:
    """The fastest a mover may go (m/s): :data:`MAX_STEP_FRACTION` of its smallest half
    extent per physics step (see the module docstring)."""
    return MAX_STEP_FRACTION * 0.5 * min(mover.size) / PHYSICS_TIMESTEP


def mover_radius(mover: MoverConfig) -> float:
    """Radius (m) of the sphere about its centre that holds the mover."""
    half = 0.5 * np.asarray(mover.size, dtype=np.float64)
    return float(half[0] if mover.shape == "sphere" else np.linalg.norm(half))


@dataclass(frozen=True)
class PlacedMover:
    """One mover of the world, placed: a body of the model."""

    name: str
    """Body and geom name in the model (``"mover3"``)."""
    key: str
    """Its world-file entry (``"movers[1]"``), for messages."""
    config: MoverConfig
    path: NDArray[np.float64]
    """(k, 3) float64: the start, then the waypoints (m); just the start for ``"random"``."""

    @property
    def half(self) -> NDArray[np.float64]:
        """(3,) float64: half extents (m); a sphere's radius three times."""
        return 0.5 * np.asarray(self.config.size, dtype=np.float64)

    @property
    def radius(self) -> float:
        return mover_radius(self.config)


def place_movers(world: WorldConfig) -> list[PlacedMover]:
    """Every mover of ``world`` in file order, a ``"random"`` entry expanded into ``count``.

    Raises
    ------
    WorldFileError
        A mover faster than :func:`max_mover_speed`; a start, waypoint or leg of its path
        (the closing leg back to the start for ``"waypoints"``) whose mover would touch a
        building, a wall or the ground; a ``"random"`` entry whose movers cannot all be placed
        in its region, clear of the city, of each other and of the start points.
    """
    boxes = world_boxes(world)
    placed: list[PlacedMover] = []
    starts = np.array([world.tracker.start, world.target.start], dtype=np.float64)
    for i, m in enumerate(world.movers):
        key = f"movers[{i}]"
        bound = max_mover_speed(m)
        if m.speed > bound:
            raise WorldFileError(
                world.source,
                f"{key}.speed",
                f"expected at most {bound:g} (m/s) for this size (a physics step may move a "
                f"mover by at most {MAX_STEP_FRACTION:g} of its smallest half extent), "
                f"got {m.speed:g}",
            )
        r = mover_radius(m)
        if m.motion == "random":
            assert m.region is not None  # validated with the file: a random mover has a region
            rng = np.random.default_rng(m.seed)
            lo, hi = (np.asarray(p, dtype=np.float64) for p in m.region)
            for _ in range(m.count):
                placed_at = np.array([p.path[0] for p in placed]).reshape(-1, 3)
                others = np.concatenate([starts, placed_at])
                gaps = np.concatenate([np.zeros(len(starts)), [p.radius for p in placed]])
                point = _draw_clear(rng, lo, hi, r, boxes, others, gaps + r + START_CLEARANCE)
                if point is None:
                    raise WorldFileError(
                        world.source,
                        f"{key}.count",
                        f"cannot place {m.count} movers of radius {r:g} m in region "
                        f"{[list(p) for p in m.region]}, clear of the city, of each other and "
                        f"of the start points; expected a larger region or a smaller count",
                    )
                placed.append(PlacedMover(f"mover{len(placed)}", key, m, point[None, :]))
            continue
        path = np.array([m.start, *m.waypoints], dtype=np.float64)
        names = ["start"] + [f"waypoints[{k}]" for k in range(len(m.waypoints))]
        legs = list(zip(path, np.roll(path, -1, axis=0), strict=True))
        if m.motion == "crossing":
            legs = legs[:-1]  # to and fro along the same legs
        _check_points(world.source, key, names, path, r, boxes)
        for k, (p0, p1) in enumerate(legs):
            hit = segments_hit_boxes(boxes, p0[None], p1[None], r)[0] if len(boxes) else []
            if np.any(hit):
                end = names[(k + 1) % len(names)]
                raise WorldFileError(
                    world.source,
                    f"{key}.{end}",
                    f"expected a path clear of every building and wall (by the mover's radius "
                    f"{r:g} m), but the leg from {names[k]} to {end} meets "
                    f"{boxes.names[int(np.flatnonzero(hit)[0])]}",
                )
        placed.append(PlacedMover(f"mover{len(placed)}", key, m, path))
    return placed


def _check_points(source, key, names, points, r, boxes) -> None:
    """Each point far enough above the ground and outside every box grown by ``r``."""
    hits = segments_hit_boxes(boxes, points, points, r) if len(boxes) else None
    for k, p in enumerate(points):
        if p[2] <= r:
            raise WorldFileError(
                source,
                f"{key}.{names[k]}",
                f"expected a point above the ground by more than the mover's radius {r:g} m, "
                f"got {p.tolist()}",
            )
        if hits is not None and hits[k].any():
            raise WorldFileError(
                source,
                f"{key}.{names[k]}",
                f"expected a point clear of every building and wall by the mover's radius "
                f"{r:g} m, got {p.tolist()} in {boxes.names[int(np.flatnonzero(hits[k])[0])]}",
            )


def _draw_clear(rng, lo, hi, r, boxes, others, gaps) -> NDArray[np.float64] | None:
    """A point drawn uniformly in the box [lo, hi], clear of ``boxes`` by ``r`` and of each of
    ``others`` by its ``gaps``; None after :data:`PLACEMENT_TRIES` draws."""
    for _ in range(PLACEMENT_TRIES):
        p = rng.uniform(lo, hi)
        if len(boxes) and segments_hit_boxes(boxes, p[None], p[None], r)[0].any():
            continue
        if p[2] <= r or np.any(np.linalg.norm(others - p, axis=1) < gaps):
            continue
        return p
    return None


def clear_leg(boxes, p0: NDArray[np.float64], p1: NDArray[np.float64], r: float) -> bool:
    """Whether a mover of radius ``r`` flying straight from p0 to p1 stays clear of ``boxes``
    and of the ground."""
    if min(p0[2], p1[2]) <= r:
        return False
    return not (len(boxes) and segments_hit_boxes(boxes, p0[None], p1[None], r)[0].any())
