"""The escape edges of the planar slice as geometry (thesis sections 3.1, 3.5.1, fig. 3.1a):
each gap as a shapely line, its gap zone G(𝒢) of width δ (section 3.5.1), the shortest
escape distance, and the fig. 3.16 probability segments.
"""

from __future__ import annotations

import math

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray

from aerial_vantage.numerics import TOL
from aerial_vantage.perception.planar import range_arc
from aerial_vantage.perception.scene import (
    GAP_FOV,
    GAP_OCCLUSION,
    GAP_RANGE,
    PlanarScene,
)
from aerial_vantage.tracking.mobility import wrap_angle
from aerial_vantage.tracking.planar.shared import vec2

PROB_SEGMENT_LENGTH = 5.0
"""Length (m) of a heading-probability segment of probability 1 (fig. 3.16 recordings)."""


def gap_geometries(scene: PlanarScene, min_range: float = 0.0) -> list[shapely.Geometry]:
    """The escape edges of the slice as shapely lines (m, world frame), one per gap, plus the
    D_min circle when ``min_range > 0``.

    An occlusion gap runs from O_v along its ray to the far surface seen by the neighbouring
    ray (fig. 3.1a), not on to D_max behind that surface; a FoV gap is its segment start-end;
    a range gap is its arc at D_max between start and end, sampled every ARC_STEP, running
    the way round that the scene reports as free (no return).
    """
    o = np.asarray(scene.origin, dtype=np.float64)[:2]
    gaps = scene.gaps
    out: list[shapely.Geometry] = []
    for i in range(len(gaps)):
        a = np.asarray(gaps.start[i], dtype=np.float64)
        b = np.asarray(gaps.end[i], dtype=np.float64)
        kind = int(gaps.kind[i])
        if kind == GAP_RANGE:
            out.append(range_arc(scene, i))
            continue
        if kind == GAP_OCCLUSION:
            b = _far_end(scene, o, a, b)
        out.append(
            shapely.LineString([a, b]) if np.linalg.norm(b - a) > TOL.length else shapely.Point(a)
        )
    if min_range > 0:
        out.append(shapely.Point(o).buffer(min_range, quad_segs=16).exterior)
    return out


def _far_end(scene: PlanarScene, o: NDArray, a: NDArray, b: NDArray) -> NDArray:
    """Where the occlusion gap through O_v = ``a`` meets the far surface (m): at the range of
    the farther neighbour of O_v's ray; ``b`` when the scene's rays do not tell."""
    angles = np.asarray(scene.angles, dtype=np.float64)
    ranges = np.asarray(scene.ranges, dtype=np.float64)
    d = a - o
    rho_near = float(np.linalg.norm(d))
    if angles.shape[0] < 3 or ranges.shape != angles.shape or rho_near <= TOL.length:
        return b
    i = int(np.argmin(np.abs(wrap_angle(angles - math.atan2(d[1], d[0])))))
    neighbours = ranges[[(i - 1) % angles.shape[0], (i + 1) % angles.shape[0]]]
    rho_far = float(np.max(neighbours))
    if not np.isfinite(rho_far) or rho_far <= rho_near:
        return b
    return o + d * (min(rho_far, float(np.linalg.norm(b - o))) / rho_near)


def gap_zones(
    scene: PlanarScene, edges: list[shapely.Geometry], delta: float
) -> list[shapely.Geometry]:
    """G(𝒢) = {q ∈ V : Dist(q, 𝒢) <= δ}, the gap zones of section 3.5.1 (m, world frame).

    The δ-neighbourhood of each edge, restricted to the visible side: for an occlusion or
    FoV gap the band on the hidden side (``GapEdges.side``) is removed; a range arc keeps the
    part inside D_max. The sampled visibility polygon is not used to clip: between the ray
    through O_v and its neighbour it cuts off the very strip along the gap edge through which
    the target leaves.

    Parameters
    ----------
    scene : PlanarScene
    edges : list of shapely.Geometry
        :func:`gap_geometries` of the scene (its gaps, then the optional D_min circle).
    delta : float
        δ (m).
    """
    if not edges:
        return []
    width = max(delta, 1e-6)
    o = np.asarray(scene.origin, dtype=np.float64)[:2]
    n = len(edges)
    kinds = np.full(n, -1, dtype=np.int64)  # the D_min circle after the gaps: no kind
    sides = np.zeros(n, dtype=np.float64)
    g = min(n, len(scene.gaps))
    kinds[:g] = np.asarray(scene.gaps.kind)[:g]
    sides[:g] = np.asarray(scene.gaps.side)[:g]
    # Every edge's buffer in one vectorised call (GEOS per geometry, as edge.buffer does).
    geoms = np.empty(n, dtype=object)
    geoms[:] = edges
    zones = shapely.buffer(geoms, width, quad_segs=4)
    lines = np.array([isinstance(e, shapely.LineString) for e in edges], dtype=bool)
    sided = np.isin(kinds, (GAP_OCCLUSION, GAP_FOV)) & (sides != 0) & lines
    if sided.any():
        # Single-sided buffers grow to the left of the line for a positive distance; a line
        # from the tracker outwards has the counter-clockwise side on its left.
        hidden = shapely.buffer(
            geoms[sided], sides[sided] * 1.01 * width, quad_segs=16, single_sided=True
        )
        zones[sided] = shapely.difference(zones[sided], hidden)
    ranged = kinds == GAP_RANGE
    if ranged.any():
        disk = shapely.Point(o).buffer(scene.max_range, quad_segs=32)
        zones[ranged] = shapely.intersection(zones[ranged], disk)
    return list(zones)


def shortest_escape_distance(
    edges: list[shapely.Geometry], target: ArrayLike
) -> NDArray[np.float64]:
    """Distance (m) from the target to each escape edge; its minimum is the SDE of [3]."""
    if not edges:
        return np.zeros(0)
    return np.asarray(
        shapely.distance(shapely.Point(vec2(target, "target")), np.array(edges, dtype=object))
    )


def fov_gap_sides(scene: PlanarScene) -> NDArray[np.int64]:
    """For each gap, 0 = right FoV edge, 1 = left FoV edge, -1 = not a FoV gap."""
    gaps = scene.gaps
    out = np.full(len(gaps), -1, dtype=np.int64)
    o = np.asarray(scene.origin, dtype=np.float64)[:2]
    for i in np.flatnonzero(np.asarray(gaps.kind) == GAP_FOV):
        far = np.asarray(gaps.end[i], dtype=np.float64) - o
        rel = wrap_angle(math.atan2(far[1], far[0]) - scene.heading)
        out[i] = 1 if rel > 0 else 0
    return out


def probability_segments(
    origin: ArrayLike, edges: list[shapely.Geometry], p: ArrayLike
) -> NDArray[np.float64]:
    """Fig. 3.16 segments: from the tracker towards each edge's nearest point, length p · 5 m.

    Returns
    -------
    (g, 2, 2) float64
        [start, end] of each segment (m).
    """
    o = vec2(origin, "origin")
    p = np.asarray(p, dtype=np.float64).reshape(-1)
    out = np.repeat(o[None, None, :], p.shape[0], axis=0).repeat(2, axis=1)
    if p.shape[0] == 0:
        return out
    lines = shapely.shortest_line(shapely.Point(o), np.array(edges[: p.shape[0]], dtype=object))
    near = np.array([shapely.get_coordinates(line)[-1] for line in lines])
    d = near - o
    norm = np.linalg.norm(d, axis=1)
    ok = norm > TOL.length
    out[ok, 1] = o + d[ok] / norm[ok, None] * (p[ok, None] * PROB_SEGMENT_LENGTH)
    return out
