"""Chapter 4 (2-D stealth tracker): where the tracker may move unseen, on the planar slice.

Sections 4.2.3 (Lemma 1: lookout regions and the feasible region, figs. 4.4-4.5), 4.2.4
(Theorem 3: the best vertex of the linearised risk) and 4.4 (the lookout region without the
cap at O_v, fig. 4.11). Symbols as in :mod:`aerial_vantage.tracking.planar.visibility`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray
from shapely.geometry import Polygon
from shapely.geometry.base import BaseGeometry

from aerial_vantage.numerics import TOL
from aerial_vantage.tracking.planar.visibility import (
    ARC_SEGMENTS,
    StealthEdges,
    _as_point,
    _as_points,
)

# --------------------------------------------------------------------------------------
# Sec. 4.2.3: lookout regions (fig. 4.5) and the feasible region (eq. 4.2, Lemma 1)
# --------------------------------------------------------------------------------------


def _sector(center: NDArray[np.float64], radius: float, a0: float, a1: float) -> Polygon:
    """The circular sector of ``radius`` about ``center`` from angle a0 to a1 > a0 (rad)."""
    n = max(2, int(np.ceil((a1 - a0) / (0.5 * np.pi) * ARC_SEGMENTS)) + 1)
    ang = np.linspace(a0, a1, n)
    arc = center + radius * np.column_stack([np.cos(ang), np.sin(ang)])
    return Polygon(np.vstack([center, arc]))


def lookout_region(
    start: ArrayLike, end: ArrayLike, side: int, lookout: float, drop_ov_cap: bool = True
) -> Polygon:
    """S′_g of one stealth edge: a rectangle of width L on the seen side plus two caps (fig. 4.5).

    S_g = {q ∈ V′ : dist(q, G′) ≤ L} (sec. 4.1.2). Ignoring all obstacles but the two at the
    ends of G′ (sec. 4.2.3), it is the rectangle of width L along G′ on the side the target
    sees, and the half discs of radius L beyond either end; the parts of a half disc on the
    hidden side lie outside V′ and are cut away when S′_g is intersected with V′. With
    ``drop_ov_cap`` (sec. 4.4, fig. 4.11) the cap about O_v is left out, so the tracker never
    rounds O_v and loses sight of G′ itself.

    Parameters
    ----------
    start, end : (2,) float64
        O_v and the far end of G′ (m).
    side : int
        +1 if the seen side is counter-clockwise of start -> end, -1 if clockwise.
    lookout : float
        L (m); L <= 0 or a zero-length edge gives an empty region.
    drop_ov_cap : bool
        Leave out the cap at O_v.

    Returns
    -------
    shapely.Polygon
        S′_g (possibly empty).
    """
    a = _as_point(start, "start")
    b = _as_point(end, "end")
    g = b - a
    length = float(np.hypot(*g))
    if not lookout > 0.0 or length <= TOL.length:
        return Polygon()
    if side not in (1, -1):
        raise ValueError(f"side must be +1 or -1, got {side}")
    t_hat = g / length
    n_hat = side * np.array([-t_hat[1], t_hat[0]])  # towards the side the target sees
    rect = Polygon([a, b, b + lookout * n_hat, a + lookout * n_hat])
    phi = float(np.arctan2(t_hat[1], t_hat[0]))
    pieces = [
        rect,
        _sector(b, lookout, phi - 0.5 * np.pi, phi + 0.5 * np.pi),
    ]  # cap beyond the far end
    if not drop_ov_cap:
        pieces.append(_sector(a, lookout, phi + 0.5 * np.pi, phi + 1.5 * np.pi))  # cap about O_v
    return shapely.union_all(pieces)


def lookout_regions(
    edges: StealthEdges, lookout: float, drop_ov_cap: bool = True, supported_only: bool = True
) -> list[Polygon]:
    """S′_g for every stealth edge (:func:`lookout_region`); S is their union (sec. 4.1.2).

    With ``supported_only`` only edges cast by obstacle vertices get a region (the others are
    returned empty, keeping the list aligned with ``edges``).
    """
    return [
        lookout_region(edges.start[i], edges.end[i], int(edges.side[i]), lookout, drop_ov_cap)
        if (edges.supported[i] or not supported_only)
        else Polygon()
        for i in range(len(edges))
    ]


@dataclass(frozen=True, eq=False)
class FeasibleRegion:
    """𝓛 = R ∩ S − ∪C_j, kept inside V′ (eq. 4.2, Lemma 1).

    Attributes
    ----------
    region : shapely geometry
        𝓛 (a Polygon, MultiPolygon or empty).
    pieces : list of (3, 2) float64
        𝓛 as convex pieces (a constrained triangulation: no new vertices).
    vertices : (c, 2) float64
        Every vertex of 𝓛 (exterior and holes), the candidates of Theorem 3 (m).
    """

    region: BaseGeometry
    pieces: list[NDArray[np.float64]] = field(default_factory=list)
    vertices: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 2)))

    @property
    def is_empty(self) -> bool:
        return len(self.vertices) == 0


def geometry_rings(geom: BaseGeometry) -> list[NDArray[np.float64]]:
    """Every ring (exteriors and holes) of the polygons in ``geom``, as (k, 2) arrays without
    the closing repeat; for recordings and for the vertex candidates."""
    rings = []
    for g in getattr(geom, "geoms", [geom]):
        if isinstance(g, Polygon) and not g.is_empty:
            for r in (g.exterior, *g.interiors):
                rings.append(np.asarray(r.coords)[:-1, :2].copy())
    return rings


def feasible_region(
    reachable: BaseGeometry,
    lookouts: list[Polygon] | BaseGeometry,
    keep_in: BaseGeometry | None = None,
    avoid: BaseGeometry | None = None,
) -> FeasibleRegion:
    """𝓛 = R ∩ S − ∪C_j (eq. 4.2; Lemma 1).

    Parameters
    ----------
    reachable : shapely geometry
        R (m).
    lookouts : list of shapely.Polygon or a geometry
        The S′_g (their union is S).
    keep_in : shapely geometry, optional
        V′: S_g lies in V′ by definition, and q ∈ V′ is what keeps x′ ∈ V(q) (sec. 4.2.3).
    avoid : shapely geometry, optional
        ∪C_j (eq. 3.24).

    Returns
    -------
    FeasibleRegion
        𝓛 with its convex pieces and vertices (empty if 𝓛 is).
    """
    s = shapely.union_all(lookouts) if isinstance(lookouts, list | tuple) else lookouts
    region = reachable.intersection(s) if not s.is_empty else Polygon()
    if keep_in is not None and not region.is_empty:
        region = region.intersection(keep_in)
    if avoid is not None and not avoid.is_empty and not region.is_empty:
        region = region.difference(avoid)
    polys = [
        g
        for g in getattr(region, "geoms", [region])
        if isinstance(g, Polygon) and g.area > TOL.area
    ]
    if not polys:
        return FeasibleRegion(Polygon())
    region = shapely.MultiPolygon(polys) if len(polys) > 1 else polys[0]
    tri = shapely.constrained_delaunay_triangles(region)
    pieces = [np.asarray(t.exterior.coords)[:-1, :2].copy() for t in tri.geoms if t.area > TOL.area]
    vertices = np.vstack(geometry_rings(region))
    return FeasibleRegion(region, pieces, vertices)


# --------------------------------------------------------------------------------------
# Sec. 4.2.4: the best vertex of the linearised risk (Theorem 3)
# --------------------------------------------------------------------------------------


def best_vertex(
    vertices: ArrayLike, x: ArrayLike, gradient: ArrayLike, include_stay: bool = False
) -> tuple[NDArray[np.float64], float]:
    """Δx = argmin ∇φ(x) · Δx over the vertices of 𝓛 (eq. 3.23, Theorem 3).

    The linearised risk φ(x + Δx) ≈ φ(x) + ∇φ(x) · Δx is minimised over a union of convex
    polygons, so a minimum lies at one of their vertices; projecting every vertex on ∇φ
    finds it in O(c). Ties (within a part in 1e9 of the spread) go to the shortest step.

    Parameters
    ----------
    vertices : (c, 2) float64
        Vertices of 𝓛 (m, world frame), c >= 1.
    x : (2,) float64
        Tracker position (m).
    gradient : (2,) float64
        ∇φ at x (the negative of the unconstrained action v*).
    include_stay : bool
        Also consider Δx = 0 (when x itself lies in 𝓛).

    Returns
    -------
    dx : (2,) float64
        The step Δx = v* Δt (m).
    value : float
        ∇φ · Δx, the linearised change of the risk.
    """
    q = _as_points(vertices, "vertices")
    x = _as_point(x, "x")
    g = np.asarray(gradient, dtype=np.float64).reshape(-1)[:2]
    if len(q) == 0:
        raise ValueError("best_vertex needs at least one vertex")
    if not np.all(np.isfinite(g)):
        g = np.zeros(2)
    dx = q - x
    if include_stay:
        dx = np.vstack([np.zeros((1, 2)), dx])
    value = dx @ g  # eq. 3.23, the linear term
    spread = float(np.ptp(value)) if len(value) > 1 else 0.0
    ties = np.flatnonzero(value <= value.min() + 1e-9 * max(spread, float(np.hypot(*g)) * 1e-3))
    best = ties[np.argmin(np.hypot(*dx[ties].T))]
    return dx[best].copy(), float(value[best])
