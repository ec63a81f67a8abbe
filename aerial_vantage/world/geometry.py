"""Exact geometry of the static world: box obstacles, footprints, point and segment tests.

The world of section 3.1 / 5.1 is a Euclidean space with rigid obstacles; here every obstacle
is a box standing on the ground z = 0 — a ``[[buildings]]`` entry, or a ``[[walls]]`` entry
seen as a box from ``start`` to ``end`` with its thickness and height. The free space F of
section 3.1.1 is the complement of the boxes above the ground.

Symbols and arrays (m obstacles, n points or segments)
------------------------------------------------------
c      : (m, 2) float64   footprint centres (x, y), m
a      : (m, 2) float64   half extents along the box's own x and y axes, m
h      : (m,)   float64   heights, m (the box spans 0 <= z <= h)
psi    : (m,)   float64   yaw about z, rad
q      : (n, 3) float64   query points, m

These are pure functions over arrays, used by the world-file validation (world_file), the city
generator and the static mesh; none of them knows about MuJoCo.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import shapely
from numpy.typing import NDArray

if TYPE_CHECKING:
    from aerial_vantage.config import BuildingConfig, WallConfig, WorldConfig


@dataclass(frozen=True, eq=False)
class ObstacleBoxes:
    """All static obstacles of a world as boxes on the ground (structure of arrays).

    Buildings come first, in file order, then walls; ``names`` gives each box's world-file
    key (``"buildings[2]"``, ``"walls[0]"``) for error messages.
    """

    center: NDArray[np.float64]
    """(m, 2) float64: footprint centres (m)."""
    half: NDArray[np.float64]
    """(m, 2) float64: half extents along the box's own axes (m)."""
    height: NDArray[np.float64]
    """(m,) float64: heights (m); each box spans 0 <= z <= height."""
    yaw: NDArray[np.float64]
    """(m,) float64: rotation about z (rad)."""
    names: tuple[str, ...] = ()
    """World-file key of each box."""

    def __post_init__(self) -> None:
        m = len(self.height)
        shapes = {"center": (m, 2), "half": (m, 2), "height": (m,), "yaw": (m,)}
        for key, shape in shapes.items():
            if np.shape(getattr(self, key)) != shape:
                raise ValueError(
                    f"ObstacleBoxes.{key}: expected shape {shape}, "
                    f"got {np.shape(getattr(self, key))}"
                )
        if self.names and len(self.names) != m:
            raise ValueError(f"ObstacleBoxes.names: expected {m} names, got {len(self.names)}")

    def __len__(self) -> int:
        return len(self.height)


def obstacle_boxes(
    buildings: Sequence[BuildingConfig], walls: Sequence[WallConfig] = ()
) -> ObstacleBoxes:
    """The boxes of ``buildings`` and ``walls``.

    A wall becomes the box whose centre line runs exactly from ``start`` to ``end`` (length
    |end - start|, width ``thickness``); walls meeting at a corner therefore overlap on the
    inside and leave no gap.

    Returns
    -------
    ObstacleBoxes
        m = len(buildings) + len(walls) boxes, buildings first.
    """
    # The buildings as arrays in one go (a city may hold 100,000 of them), the walls one by one.
    nb = len(buildings)
    c = np.array([b.center for b in buildings], np.float64).reshape(nb, 2)
    size = np.array([b.size for b in buildings], np.float64).reshape(nb, 3)
    a = 0.5 * size[:, :2]
    h = size[:, 2].copy()
    psi = np.deg2rad(np.array([b.yaw_deg for b in buildings], np.float64))
    names = [f"buildings[{i}]" for i in range(nb)]
    if walls:
        wc, wa, wh, wpsi = [], [], [], []
        for i, w in enumerate(walls):
            p0, p1 = np.asarray(w.start, float), np.asarray(w.end, float)
            d = p1 - p0
            wc.append(0.5 * (p0 + p1))
            wa.append((0.5 * float(np.hypot(*d)), 0.5 * w.thickness))
            wh.append(w.height)
            wpsi.append(float(np.arctan2(d[1], d[0])))
            names.append(f"walls[{i}]")
        c = np.concatenate([c, np.asarray(wc, np.float64).reshape(-1, 2)])
        a = np.concatenate([a, np.asarray(wa, np.float64).reshape(-1, 2)])
        h = np.concatenate([h, np.asarray(wh, np.float64)])
        psi = np.concatenate([psi, np.asarray(wpsi, np.float64)])
    return ObstacleBoxes(center=c, half=a, height=h, yaw=psi, names=tuple(names))


def world_boxes(world: WorldConfig) -> ObstacleBoxes:
    """The boxes of all buildings (generated ones included) and walls of ``world``."""
    return obstacle_boxes(world.buildings, world.walls)


def box_corners(boxes: ObstacleBoxes) -> NDArray[np.float64]:
    """Footprint corners of every box, counter-clockwise seen from above.

    Returns
    -------
    (m, 4, 2) float64
        Corners c + R(psi) (±a_x, ±a_y), starting at (-a_x, -a_y).
    """
    signs = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
    local = signs[None] * boxes.half[:, None, :]
    cos, sin = np.cos(boxes.yaw)[:, None], np.sin(boxes.yaw)[:, None]
    x = cos * local[..., 0] - sin * local[..., 1]
    y = sin * local[..., 0] + cos * local[..., 1]
    return np.stack([x, y], axis=-1) + boxes.center[:, None, :]


def footprint_polygons(boxes: ObstacleBoxes) -> NDArray[np.object_]:
    """Footprints of the boxes as shapely polygons.

    Returns
    -------
    (m,) object
        One ``shapely.Polygon`` per box (an empty array for an empty world).
    """
    if len(boxes) == 0:
        return np.empty(0, dtype=object)
    return shapely.polygons(box_corners(boxes))


def _to_box_frames(boxes: ObstacleBoxes, q: NDArray[np.float64]) -> NDArray[np.float64]:
    """(n, m, 3) float64: every point ``q`` (n, 3) in every box's frame (origin at the
    footprint centre on the ground, x along the box's own x axis)."""
    dx = q[:, None, 0] - boxes.center[None, :, 0]
    dy = q[:, None, 1] - boxes.center[None, :, 1]
    cos, sin = np.cos(boxes.yaw)[None], np.sin(boxes.yaw)[None]
    u = cos * dx + sin * dy
    v = -sin * dx + cos * dy
    return np.stack([u, v, np.broadcast_to(q[:, None, 2], u.shape)], axis=-1)


def _box_bounds(
    boxes: ObstacleBoxes, margin: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(m, 3), (m, 3) float64: lower and upper corners of each box in its own frame, grown by
    ``margin`` on every side (the bottom too, so a margin also keeps points off the ground
    next to a box)."""
    lo = np.column_stack([-boxes.half - margin, np.full(len(boxes), -margin)])
    hi = np.column_stack([boxes.half + margin, boxes.height + margin])
    return lo, hi


def points_in_boxes(
    boxes: ObstacleBoxes, q: NDArray[np.float64], margin: float = 0.0
) -> NDArray[np.bool_]:
    """Which points lie inside (or on the surface of) which boxes grown by ``margin``.

    Parameters
    ----------
    boxes : ObstacleBoxes
        m boxes.
    q : (n, 3) float64
        Points (m).
    margin : float
        Growth of every box on every side (m), >= 0.

    Returns
    -------
    (n, m) bool
        True where point i is in the closed box j.
    """
    q = np.asarray(q, dtype=np.float64)
    if q.ndim != 2 or q.shape[1] != 3:
        raise ValueError(f"q: expected shape (n, 3), got {q.shape}")
    if margin < 0:
        raise ValueError(f"margin: expected >= 0, got {margin}")
    local = _to_box_frames(boxes, q)
    lo, hi = _box_bounds(boxes, margin)
    return np.all((local >= lo[None]) & (local <= hi[None]), axis=-1)


def segments_hit_boxes(
    boxes: ObstacleBoxes, p0: NDArray[np.float64], p1: NDArray[np.float64], margin: float = 0.0
) -> NDArray[np.bool_]:
    """Which 3-D segments p0 -> p1 touch which boxes grown by ``margin`` (slab test).

    In each box's frame the segment q(t) = q0 + t (q1 - q0), 0 <= t <= 1, meets the box
    lo <= q <= hi iff the intersection of the per-axis parameter intervals
    [(lo - q0) / d, (hi - q0) / d] with [0, 1] is non-empty; an axis with d = 0 contributes
    (-inf, inf) if q0 lies within the slab and the empty set otherwise.

    Parameters
    ----------
    boxes : ObstacleBoxes
        m boxes.
    p0, p1 : (n, 3) float64
        Segment end points (m).
    margin : float
        Growth of every box on every side (m), >= 0.

    Returns
    -------
    (n, m) bool
        True where segment i touches the closed box j.
    """
    p0 = np.asarray(p0, dtype=np.float64)
    p1 = np.asarray(p1, dtype=np.float64)
    if p0.ndim != 2 or p0.shape[1] != 3 or p1.shape != p0.shape:
        raise ValueError(
            f"p0, p1: expected two arrays of shape (n, 3), got {p0.shape} and {p1.shape}"
        )
    if margin < 0:
        raise ValueError(f"margin: expected >= 0, got {margin}")
    q0 = _to_box_frames(boxes, p0)
    d = _to_box_frames(boxes, p1) - q0
    lo, hi = _box_bounds(boxes, margin)
    lo, hi = np.broadcast_to(lo[None], q0.shape), np.broadcast_to(hi[None], q0.shape)
    parallel = d == 0.0
    # Parallel axes get a dummy divisor; their interval is set from the slab test below.
    safe_d = np.where(parallel, 1.0, d)
    t_a, t_b = (lo - q0) / safe_d, (hi - q0) / safe_d
    inside_slab = (q0 >= lo) & (q0 <= hi)
    t_enter = np.where(parallel, np.where(inside_slab, -np.inf, np.inf), np.minimum(t_a, t_b))
    t_leave = np.where(parallel, np.where(inside_slab, np.inf, -np.inf), np.maximum(t_a, t_b))
    t_in = np.maximum(t_enter.max(axis=-1), 0.0)
    t_out = np.minimum(t_leave.min(axis=-1), 1.0)
    return t_in <= t_out


def segment_clearance(boxes: ObstacleBoxes, s: NDArray[np.float64]) -> NDArray[np.float64]:
    """Horizontal distance from each 2-D segment to the nearest footprint (shapely).

    Parameters
    ----------
    boxes : ObstacleBoxes
        m boxes (their heights are ignored: this is the conservative test for paths that
        stay below every roof).
    s : (n, 2, 2) float64
        Segments [[x0, y0], [x1, y1]] (m).

    Returns
    -------
    (n,) float64
        Distance (m); 0 where a segment crosses a footprint, inf when there are no boxes.
    """
    s = np.asarray(s, dtype=np.float64)
    if s.ndim != 3 or s.shape[1:] != (2, 2):
        raise ValueError(f"s: expected shape (n, 2, 2), got {s.shape}")
    if len(boxes) == 0 or len(s) == 0:
        return np.full(len(s), np.inf)
    lines = shapely.linestrings(s)
    polys = footprint_polygons(boxes)
    return shapely.distance(lines[:, None], polys[None, :]).min(axis=1)
