"""Scenario worlds drawn from numbers: a street city with a corner-hugging route, and a floor
of rooms and doors (the maze and office layouts of section 3.7, made procedural).

These are the worlds the benchmark suites draw (:mod:`aerial_vantage.experiment.suite`):
every number here is already drawn; this module only builds a valid world from them.

Symbols (street city)
---------------------
b   : block side (m)            w : street width (m)        P = b + w : street pitch (m)
C_k : the k-th street crossing of the route, (X_i, Y_j)
d_k : unit direction of leg k, C_k -> C_{k+1} (axis-aligned)
c   : corner clearance (m), the distance at which the route passes the buildings

A route that *hugs* its corners turns at the inside corner of every crossing,

    P_k = C_k + (w/2 - c) (d_k - d_{k-1}),        k = 1 .. L-1,

so each leg runs at c from the block faces on the inside of its turns: the hardest line for a
tracker that follows behind, since the target is out of sight the moment it turns. Every leg
stays inside the strip |lateral| <= w/2 - c of its street, which no building enters
(buildings stay inside their blocks), so the clearance is at least c everywhere.

Symbols (rooms)
---------------
n_x, n_y : rooms along x and y      s : room side (m)      u : door width (m)
The rooms' walls form a grid; a random spanning tree of the rooms gets a door in each of its
walls (so every room is reachable: a maze), and each other inner wall is left open with
probability ``openness`` or gets a door with probability ``loops``.

The crowds of moving obstacles a suite draws are in :mod:`aerial_vantage.world.crowds`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from aerial_vantage.config import (
    LaserConfig,
    PlanarConfig,
    TargetConfig,
    TrackerConfig,
    WallConfig,
    WorldConfig,
)
from aerial_vantage.world.generator import generate_city, street_lines

_STEPS = ((1, 0), (0, 1), (-1, 0), (0, -1))
"""The four axis directions, indexed by heading (east, north, west, south)."""


def _round(values: Sequence[float] | NDArray[np.float64]) -> tuple[float, ...]:
    """Values rounded to the centimetre, so drawn world files read well."""
    return tuple(round(float(v), 2) for v in np.ravel(values))


def _point(values: Sequence[float] | NDArray[np.float64]) -> tuple[float, float, float]:
    """An (x, y, z) point, :func:`_round`-ed."""
    x, y, z = _round(values)
    return (x, y, z)


def _xy(values: Sequence[float] | NDArray[np.float64]) -> tuple[float, float]:
    """The (x, y) of a point, :func:`_round`-ed."""
    x, y = _round(values)[:2]
    return (x, y)


def street_walk(
    rng: np.random.Generator, crossings: tuple[int, int], legs: int
) -> list[tuple[int, int]]:
    """A walk of ``legs`` legs over the interior crossings (i, j), 1 <= i < n_x, 1 <= j < n_y
    of a street grid, so that blocks line both sides of every leg. Each leg runs one block
    (70 %) or two, the walk turns left or right after every leg and never runs a street
    twice; random restarts until one fits (shorter if none of ``legs`` legs does)."""
    n_x, n_y = crossings
    best: list[tuple[int, int]] = []
    for _ in range(200):
        node = (int(rng.integers(1, n_x)), int(rng.integers(1, n_y)))
        heading = int(rng.integers(4))
        nodes, used = [node], set[frozenset[tuple[int, int]]]()
        for leg in range(legs):
            if leg == 0:
                options = [(heading + t) % 4 for t in range(4)]
            else:
                turn = 1 if rng.random() < 0.5 else -1
                options = [(heading + turn) % 4, (heading - turn) % 4]
            first = 2 if rng.random() < 0.3 else 1
            moved = False
            for h in options:
                for n in dict.fromkeys((first, 1)):
                    cells = [
                        (node[0] + k * _STEPS[h][0], node[1] + k * _STEPS[h][1])
                        for k in range(n + 1)
                    ]
                    edges = {frozenset(e) for e in zip(cells[:-1], cells[1:], strict=True)}
                    end = cells[-1]
                    if 1 <= end[0] < n_x and 1 <= end[1] < n_y and not edges & used:
                        used |= edges
                        node, heading, moved = end, h, True
                        break
                if moved:
                    break
            if not moved:
                break
            nodes.append(node)
        if len(nodes) > len(best):
            best = nodes
        if len(nodes) == legs + 1:
            break
    return best


def hugging_route(
    crossings_xy: NDArray[np.float64], street_width: float, clearance: float
) -> NDArray[np.float64]:
    """The corner-hugging waypoints P_k of the module docstring.

    Parameters
    ----------
    crossings_xy : (L + 1, 2) float64
        The crossings C_k of the route (m), consecutive ones on one street.
    street_width : float
        w (m).
    clearance : float
        c (m), 0 < c < w / 2.

    Returns
    -------
    (L + 1, 2) float64
        P_0 and P_L keep the lateral offset of the leg they end, P_k turns at the inside
        corner (m).
    """
    C = np.asarray(crossings_xy, dtype=np.float64)
    d = np.diff(C, axis=0)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    inset = street_width / 2 - clearance
    P = C.copy()
    for k in range(1, len(C) - 1):
        P[k] = C[k] + inset * (d[k] - d[k - 1])
    if len(d) >= 2:
        P[0] = C[0] + inset * d[1]  # the lateral offset of P_1 on leg 0
        P[-1] = C[-1] - inset * d[-2]  # the lateral offset of P_{L-1} on leg L-1
    return P


@dataclass(frozen=True)
class StreetCity:
    """A drawn street city (every value already drawn)."""

    kind: str
    """``"grid"`` (buildings fill their blocks) or ``"jittered"`` (see generate_city)."""
    blocks: tuple[int, int]
    block_size: float
    street_width: float
    height_range: tuple[float, float]
    fill: float
    seed: int
    """Seed of the buildings' layout."""


@dataclass(frozen=True)
class Rooms:
    """A drawn floor of rooms (every value already drawn)."""

    rooms: tuple[int, int]
    room_size: float
    door_width: float
    openness: float
    """Probability that an inner wall off the spanning tree is left out."""
    loops: float
    """Probability that an inner wall off the spanning tree gets a door."""
    wall_height: float = 3.0
    wall_thickness: float = 0.2


@dataclass(frozen=True)
class Agents:
    """The drawn agents of an episode."""

    tracker_speed: float
    """V (m/s)."""
    target_speed: float
    """V' (m/s), <= V."""
    motion: str
    """``route``, ``random`` or ``evasive``."""
    start_distance: float
    """Tracker behind the target (m)."""
    corner_clearance: float = 2.0
    """c of a route (m)."""
    legs: int = 5
    altitudes: tuple[float, float] = (3.0, 12.0)
    """Range the target's altitudes are drawn from (m), per waypoint."""


def street_world(
    name: str,
    rng: np.random.Generator,
    city: StreetCity,
    agents: Agents,
    *,
    dt: float,
    steps: int,
    sensor: LaserConfig,
    planar: PlanarConfig | None = None,
    description: str = "",
) -> WorldConfig:
    """A street city with its target's route (or start, for a random / evasive target) and
    the tracker ``start_distance`` behind it along the first leg, at its altitude.

    With ``planar``, every altitude is the slice's. The route's waypoints take their
    altitudes uniformly from ``agents.altitudes``.
    """
    buildings = generate_city(
        city.seed,
        kind=city.kind,
        blocks=city.blocks,
        block_size=city.block_size,
        street_width=city.street_width,
        height_range=city.height_range,
        fill=city.fill,
    )
    X, Y = street_lines(city.blocks, city.block_size, city.street_width)
    nodes = street_walk(rng, city.blocks, agents.legs)
    C = np.array([(X[i], Y[j]) for i, j in nodes])
    P = hugging_route(C, city.street_width, agents.corner_clearance)
    if planar is not None:
        z = np.full(len(P), planar.altitude)
    else:
        z = rng.uniform(*agents.altitudes, size=len(P))
    path = [_point([x, y, zz]) for (x, y), zz in zip(P, z, strict=True)]
    d0 = (C[1] - C[0]) / np.linalg.norm(C[1] - C[0])
    tracker_xy = P[0] - agents.start_distance * d0
    motion = "waypoints" if agents.motion == "route" else agents.motion
    return WorldConfig(
        name=name,
        description=description,
        dt=dt,
        steps=steps,
        buildings=tuple(buildings),
        tracker=TrackerConfig(
            start=_point([*tracker_xy, path[0][2]]), max_speed=agents.tracker_speed
        ),
        target=TargetConfig(
            start=path[0],
            max_speed=agents.target_speed,
            motion=motion,
            waypoints=tuple(path[1:]) if motion == "waypoints" else (),
        ),
        sensor=sensor,
        planar=planar,
    )


def _spanning_tree(rng: np.random.Generator, n_x: int, n_y: int) -> set[frozenset]:
    """A uniformly shuffled depth-first spanning tree of the n_x x n_y room grid, as a set of
    edges {(i, j), (i', j')} between adjacent rooms."""
    start = (int(rng.integers(n_x)), int(rng.integers(n_y)))
    seen, stack, edges = {start}, [start], set()
    while stack:
        i, j = stack[-1]
        nbrs = [
            (i + di, j + dj)
            for di, dj in _STEPS
            if 0 <= i + di < n_x and 0 <= j + dj < n_y and (i + di, j + dj) not in seen
        ]
        if not nbrs:
            stack.pop()
            continue
        nxt = nbrs[int(rng.integers(len(nbrs)))]
        edges.add(frozenset(((i, j), nxt)))
        seen.add(nxt)
        stack.append(nxt)
    return edges


def _wall_with_door(
    a: tuple[float, float], b: tuple[float, float], door: float | None, at: float, room: Rooms
) -> list[WallConfig]:
    """The wall a -> b, or its two pieces around a door of width ``door`` centred at the
    fraction ``at`` of its length."""
    a_, b_ = np.asarray(a), np.asarray(b)
    if door is None:
        pieces = [(a_, b_)]
    else:
        L = float(np.linalg.norm(b_ - a_))
        u = (b_ - a_) / L
        lo, hi = at * L - door / 2, at * L + door / 2
        pieces = [(a_, a_ + lo * u), (a_ + hi * u, b_)]
    return [
        WallConfig(
            start=_xy(p),
            end=_xy(q),
            thickness=room.wall_thickness,
            height=room.wall_height,
        )
        for p, q in pieces
        if np.linalg.norm(q - p) > 0.05
    ]


def rooms_world(
    name: str,
    rng: np.random.Generator,
    rooms: Rooms,
    agents: Agents,
    *,
    dt: float,
    steps: int,
    sensor: LaserConfig,
    planar: PlanarConfig,
    description: str = "",
) -> WorldConfig:
    """A floor of rooms (module docstring) on the planar slice, the target in a random room
    and the tracker ``start_distance`` from it (at most a third of the room side) in the same
    room. A ``route`` target goes from room to room through the doors of the spanning tree:
    room centre, door, next room's centre, ..."""
    n_x, n_y = rooms.rooms
    s, u = rooms.room_size, rooms.door_width
    tree = _spanning_tree(rng, n_x, n_y)
    walls: list[WallConfig] = []
    W, H = n_x * s, n_y * s
    for a, b in (((0, 0), (W, 0)), ((W, 0), (W, H)), ((W, H), (0, H)), ((0, H), (0, 0))):
        walls += _wall_with_door(a, b, None, 0.5, rooms)
    doors: dict[frozenset, tuple[float, float]] = {}
    for i in range(n_x):
        for j in range(n_y):
            for di, dj in ((1, 0), (0, 1)):
                if i + di >= n_x or j + dj >= n_y:
                    continue
                edge = frozenset(((i, j), (i + di, j + dj)))
                if di:  # the wall x = (i + 1) s between rooms (i, j) and (i + 1, j)
                    a, b = ((i + 1) * s, j * s), ((i + 1) * s, (j + 1) * s)
                else:
                    a, b = (i * s, (j + 1) * s), ((i + 1) * s, (j + 1) * s)
                at = float(rng.uniform(0.25, 0.75))
                if edge in tree or rng.random() < rooms.loops:
                    walls += _wall_with_door(a, b, u, at, rooms)
                    doors[edge] = (a[0] + at * (b[0] - a[0]), a[1] + at * (b[1] - a[1]))
                elif rng.random() < rooms.openness:
                    doors[edge] = ((a[0] + b[0]) / 2, (a[1] + b[1]) / 2)
                else:
                    walls += _wall_with_door(a, b, None, 0.5, rooms)
    room = (int(rng.integers(n_x)), int(rng.integers(n_y)))
    z = planar.altitude
    centre = ((room[0] + 0.5) * s, (room[1] + 0.5) * s)
    bearing = float(rng.uniform(-math.pi, math.pi))
    r = min(agents.start_distance, s / 3)
    tracker_xy = (centre[0] + r * math.cos(bearing), centre[1] + r * math.sin(bearing))
    waypoints: tuple[tuple[float, float, float], ...] = ()
    if agents.motion == "route":
        path, here, last = [], room, None
        for _ in range(agents.legs):
            options = [
                (here[0] + di, here[1] + dj)
                for di, dj in _STEPS
                if frozenset((here, (here[0] + di, here[1] + dj))) in doors
            ]
            forward = [o for o in options if o != last] or options
            nxt = forward[int(rng.integers(len(forward)))]
            path.append(doors[frozenset((here, nxt))])
            path.append(((nxt[0] + 0.5) * s, (nxt[1] + 0.5) * s))
            last, here = here, nxt
        waypoints = tuple(_point([x, y, z]) for x, y in path)
    motion = "waypoints" if agents.motion == "route" else agents.motion
    return WorldConfig(
        name=name,
        description=description,
        dt=dt,
        steps=steps,
        walls=tuple(walls),
        tracker=TrackerConfig(start=_point([*tracker_xy, z]), max_speed=agents.tracker_speed),
        target=TargetConfig(
            start=_point([*centre, z]),
            max_speed=agents.target_speed,
            motion=motion,
            waypoints=waypoints,
        ),
        sensor=sensor,
        planar=planar,
    )


__all__ = [
    "Agents",
    "Rooms",
    "StreetCity",
    "hugging_route",
    "rooms_world",
    "street_walk",
    "street_world",
]
