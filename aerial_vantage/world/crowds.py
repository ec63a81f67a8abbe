"""Crowds of moving obstacles drawn for a suite episode: where each mover of a
drawn crowd starts and which path it takes, clear of the city and of the helicopters.

A drawn crowd (:func:`crowd_movers`) shares the sky with the target. A ``"crossing"`` mover
is a passer-by (fig. 3.33): through a point p of the target's path (a random point of a
random leg; a random point of the region for a target without a route) it flies to and fro
along the horizontal normal n of that leg, over the stretch of the line p + t n,
|t| <= :data:`CROSSING_REACH`, that holds p (or the clear point nearest to it) and stays
clear of the city by the mover's radius: in a street, from wall to wall across it. A
``"random"`` mover roams the box of the target's path and both starts grown by
:data:`REGION_MARGIN` (the streets alongside), at the crowd's altitudes; it is placed there by
its own seed like any ``"random"`` entry of a world file
(:func:`~aerial_vantage.world.movers.place_movers`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from aerial_vantage.config import (
    MoverConfig,
    WorldConfig,
)
from aerial_vantage.errors import WorldFileError
from aerial_vantage.world.geometry import segments_hit_boxes, world_boxes
from aerial_vantage.world.movers import (
    PLACEMENT_TRIES,
    START_CLEARANCE,
    mover_radius,
    place_movers,
)
from aerial_vantage.world.scenarios import _point

# --------------------------------------------------------------------------------------
# Moving obstacles
# --------------------------------------------------------------------------------------

TARGET_SIZED = (1.8, 1.5, 0.6)
"""Extents (m) of a target-sized mover, a box: the helicopter's from tail to rotor tip, across
its 1.5 m rotor and from skids to rotor (``models/helicopter/model.xml``) -- within the
cluster detector's size and height gates, so the detector is shown look-alikes (a 1.1 m
sphere stands taller than its ``max_height``)."""
CROSSING_REACH = 8.0
"""Farthest (m) a crossing mover goes either side of the target's path: across the widest
streets of the bundled suites (14 m) from wall to wall."""
CROSSING_MIN_LENGTH = 2.0
"""Shortest crossing (m); a shorter clear stretch is drawn again elsewhere."""
CROSSING_SAMPLE = 0.1
"""Spacing (m) of the points tested along a crossing line."""
REGION_MARGIN = 10.0
"""Growth (m) of the box of the target's path and the starts into the random movers' region:
the streets alongside the route."""
ROUNDING_MARGIN = 0.02
"""Extra clearance (m) kept while placing, so the points rounded to the centimetre for the
world file stay clear."""


@dataclass(frozen=True)
class MoverDraw:
    """One mover of a drawn crowd (every value already drawn), before it is placed."""

    shape: str
    """``"box"`` or ``"sphere"``."""
    size: tuple[float, float, float]
    """Full extents (m); a sphere's diameter three times."""
    speed: float
    """m/s."""
    motion: str
    """``"crossing"`` or ``"random"``."""
    seed: int = 0
    """Placement seed of a ``"random"`` mover."""


def crowd_movers(
    rng: np.random.Generator,
    world: WorldConfig,
    movers: Sequence[MoverDraw],
    altitudes: tuple[float, float],
) -> tuple[MoverConfig, ...]:
    """The ``[[movers]]`` entries of ``movers`` in ``world`` (module docstring, "Moving
    obstacles"): the crossing ones first, each placed from ``rng``, then the random ones, one
    entry each (``count = 1``), so that :func:`~aerial_vantage.world.movers.place_movers`
    places every random mover clear of the city, of the helicopters' starts and of every
    mover placed before it.

    A crossing mover's whole stretch keeps the mover's radius plus
    :data:`~aerial_vantage.world.movers.START_CLEARANCE` from both starts (it is moving at
    step 0) and its start that much from the other movers' starts.

    Parameters
    ----------
    altitudes : (lo, hi) float
        Altitudes (m) of the random movers' region and of a crossing without a route.

    Raises
    ------
    WorldFileError
        ``movers``: a crossing mover that finds no clear stretch in
        :data:`~aerial_vantage.world.movers.PLACEMENT_TRIES` draws.
    """
    boxes = world_boxes(world)
    tr, ta = world.tracker, world.target
    route = (
        np.array([ta.start, *ta.waypoints], dtype=np.float64)
        if ta.motion == "waypoints" and ta.waypoints
        else None
    )
    corners = np.array([ta.start, *ta.waypoints, tr.start], dtype=np.float64)
    lo = [*(corners[:, :2].min(axis=0) - REGION_MARGIN), altitudes[0]]
    hi = [*(corners[:, :2].max(axis=0) + REGION_MARGIN), altitudes[1]]
    region = (_point(lo), _point(hi))
    helicopters = np.array([tr.start, ta.start], dtype=np.float64)
    taken = [(m.path[0], m.radius) for m in place_movers(world)] if world.movers else []
    out: list[MoverConfig] = []
    for j, m in enumerate(movers):
        if m.motion != "crossing":
            continue
        r = mover_radius(MoverConfig(shape=m.shape, size=m.size))
        ends = _crossing(rng, route, region, r, boxes, helicopters, taken)
        if ends is None:
            raise WorldFileError(
                world.source,
                "movers",
                f"cannot place crossing mover {j} (radius {r:g} m) clear of the city and the "
                "starts; expected smaller movers or wider streets",
            )
        taken.append((np.asarray(ends[0]), r))
        out.append(
            MoverConfig(
                shape=m.shape,
                size=m.size,
                speed=m.speed,
                motion="crossing",
                start=ends[0],
                waypoints=(ends[1],),
            )
        )
    for m in movers:
        if m.motion == "random":
            out.append(
                MoverConfig(
                    shape=m.shape,
                    size=m.size,
                    speed=m.speed,
                    motion="random",
                    region=region,
                    seed=m.seed,
                )
            )
    return tuple(out)


def _crossing(rng, route, region, r, boxes, helicopters, taken):
    """(start, end) of a crossing mover of radius ``r`` (module docstring), rounded to the
    centimetre, or None after :data:`PLACEMENT_TRIES` draws."""
    lo, hi = (np.asarray(p, dtype=np.float64) for p in region)
    t = np.arange(-CROSSING_REACH, CROSSING_REACH + CROSSING_SAMPLE / 2, CROSSING_SAMPLE)
    grown = r + ROUNDING_MARGIN
    for _ in range(PLACEMENT_TRIES):
        if route is not None:
            k = int(rng.integers(len(route) - 1))
            a, b = route[k], route[k + 1]
            p = a + rng.uniform() * (b - a)
            along = (b - a)[:2]
        else:
            p = rng.uniform(lo, hi)
            heading = rng.uniform(0.0, 2 * math.pi)
            along = np.array([math.cos(heading), math.sin(heading)])
        length = float(np.linalg.norm(along))
        if length < 1e-9 or p[2] <= grown:
            continue
        n = np.array([-along[1], along[0], 0.0]) / length
        points = p + t[:, None] * n
        clear = np.ones(len(t), dtype=bool)
        if len(boxes):
            clear = ~segments_hit_boxes(boxes, points, points, grown).any(axis=1)
        if not clear.any():
            continue
        # The clear stretch holding p, or the clear point nearest to it.
        i = int(np.flatnonzero(clear)[np.argmin(np.abs(t[clear]))])
        i0, i1 = i, i
        while i0 > 0 and clear[i0 - 1]:
            i0 -= 1
        while i1 < len(t) - 1 and clear[i1 + 1]:
            i1 += 1
        if t[i1] - t[i0] < CROSSING_MIN_LENGTH:
            continue
        ends = (points[i0], points[i1]) if rng.random() < 0.5 else (points[i1], points[i0])
        start, end = (np.array(_point(q)) for q in ends)
        if len(boxes) and segments_hit_boxes(boxes, start[None], end[None], r)[0].any():
            continue
        gap = r + START_CLEARANCE
        if any(_segment_distance(start, end, h) < gap for h in helicopters):
            continue
        if any(np.linalg.norm(start - q) < gap + rq for q, rq in taken):
            continue
        return _point(start), _point(end)
    return None


def _segment_distance(a: NDArray[np.float64], b: NDArray[np.float64], q) -> float:
    """Distance (m) from the point ``q`` to the segment a -> b."""
    ab = b - a
    f = float(np.clip(np.dot(q - a, ab) / max(float(np.dot(ab, ab)), 1e-12), 0.0, 1.0))
    return float(np.linalg.norm(q - (a + f * ab)))


__all__ = ["TARGET_SIZED", "MoverDraw", "crowd_movers"]
