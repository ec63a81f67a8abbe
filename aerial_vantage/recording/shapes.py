"""Flat shapely geometry as arrays for rerun: outlines and triangle fills of the planar
regions (visibility polygon V, danger zone D, V′, lookout regions, feasible region 𝓛).
"""

from __future__ import annotations

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray
from shapely.geometry.base import BaseGeometry


def outlines(geom: BaseGeometry | None) -> list[NDArray[np.float64]]:
    """Every ring of the polygons in ``geom`` (closed: first point repeated) and every
    line string, as (k, 2) float64 arrays; [] for None or empty geometry."""
    if geom is None or geom.is_empty:
        return []
    out: list[NDArray[np.float64]] = []
    for part in shapely.get_parts(geom):
        if isinstance(part, shapely.Polygon):
            for ring in (part.exterior, *part.interiors):
                out.append(np.asarray(ring.coords, dtype=np.float64)[:, :2])
        elif isinstance(part, shapely.LineString | shapely.LinearRing):
            out.append(np.asarray(part.coords, dtype=np.float64)[:, :2])
        elif isinstance(part, shapely.GeometryCollection):
            out.extend(outlines(part))
    return [o for o in out if o.shape[0] >= 2]


def ring_polygon(ring: ArrayLike) -> BaseGeometry:
    """A valid polygon from a (k, 2) ring (closed or not); empty if k < 3."""
    r = np.asarray(ring, dtype=np.float64).reshape(-1, 2)
    if r.shape[0] < 3:
        return shapely.Polygon()
    return shapely.make_valid(shapely.Polygon(r))


def triangulate(geom: BaseGeometry | None) -> tuple[NDArray[np.float64], NDArray[np.int32]]:
    """Triangles filling the polygons of ``geom`` (holes respected).

    Returns
    -------
    vertices : (V, 2) float64
        The distinct triangle corners (m).
    triangles : (T, 3) int32
        Indices into ``vertices``.
    """
    empty = (np.zeros((0, 2)), np.zeros((0, 3), np.int32))
    if geom is None or geom.is_empty:
        return empty
    parts = shapely.get_parts(geom)
    polys = parts[[isinstance(p, shapely.Polygon) and not p.is_empty for p in parts]]
    tris = shapely.get_parts(shapely.constrained_delaunay_triangles(polys))
    if tris.size == 0:
        return empty
    # Each triangle's exterior ring has 4 points (closed); keep the first 3 and share the
    # corners between triangles: the distinct (x, y) rows in lexicographic order, as
    # np.unique(axis=0) gives them, found as complex numbers (which sort the same way, in a
    # fraction of the time).
    coords = shapely.get_coordinates(shapely.get_exterior_ring(tris)).reshape(-1, 4, 2)
    corners = np.ascontiguousarray(coords[:, :3].reshape(-1, 2))
    distinct, inverse = np.unique(corners.view(np.complex128).ravel(), return_inverse=True)
    return distinct.view(np.float64).reshape(-1, 2), inverse.reshape(-1, 3).astype(np.int32)


def lift(xy: ArrayLike, z: float) -> NDArray[np.float32]:
    """(k, 2) points -> (k, 3) float32 at height ``z`` (m)."""
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    return np.column_stack([xy, np.full(xy.shape[0], z)]).astype(np.float32)
