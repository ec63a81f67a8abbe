"""Ground truth of the stealth metric (chapter 4): line of sight and exposure depth.

The thesis resolves the symmetric-visibility dilemma of stealth ("if the tracker sees the
target, the target sees the tracker") with a slack: the tracker "can operate safely near the
boundary of the target's visibility region and quickly run outside if it detects risk of
exposure" (chapter 4, "Stealth in Tracking"). The metrics therefore need, per step, the raw
line of sight (:func:`exposed`) and how deep the tracker lies inside the target's true
visibility region (:func:`exposure_depth`), from the true obstacle footprints on the planar
slice (:class:`Occluders`, prepared once per world).

This is ground truth: only the simulation and the metrics use it, never a tracker. It shares
no code with the stealth tracker's own geometry (:mod:`aerial_vantage.tracking.planar.visibility`),
so the metric does not inherit the errors of what it measures.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray
from shapely.geometry import LineString, Polygon
from shapely.geometry.base import BaseGeometry

__all__ = [
    "LocalOccluders",
    "Occluders",
    "exposed",
    "exposure_depth",
    "true_stealth_edge",
    "visibility_region",
]


@dataclass(frozen=True)
class _Tolerance:
    length: float = 1e-9
    """Points closer than this are the same point (m)."""
    turn: float = 1e-12
    """|cross(a, b)| / (|a| |b|) below this counts as collinear (dimensionless)."""
    area: float = 1e-9
    """Polygons with a smaller area are empty (m^2)."""


TOL = _Tolerance()


def _cross(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """z-component of the 2-D cross product, broadcast over leading axes."""
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _as_point(value: ArrayLike, name: str) -> NDArray[np.float64]:
    pt = np.asarray(value, dtype=np.float64)
    if pt.ndim != 1 or pt.shape[0] not in (2, 3) or not np.all(np.isfinite(pt[:2])):
        raise ValueError(f"{name} must be a finite point of shape (2,) or (3,), got {pt.shape}")
    return pt[:2].copy()


def _ring(poly: Polygon) -> NDArray[np.float64]:
    """Exterior vertices, counter-clockwise, without the closing repeat; (0, 2) if empty."""
    if poly.is_empty:
        return np.zeros((0, 2))
    return np.asarray(shapely.geometry.polygon.orient(poly, 1.0).exterior.coords)[:-1, :2].copy()


def exposed(
    tracker_xy: ArrayLike,
    target_xy: ArrayLike,
    obstacles: BaseGeometry | Occluders | None,
    max_range: float,
) -> bool:
    """True if the target could see the tracker: line of sight and range (sec. 4.1.1).

    The raw, symmetric line-of-sight test (the ``los`` of the metrics): a tracker that sees
    the target is always "exposed" by it. A line of sight that only grazes an obstacle
    (touches its boundary) counts as clear, like the closed visibility sets of the thesis.
    Ground truth for metrics only; a tracker never calls it.

    Parameters
    ----------
    tracker_xy, target_xy : (2,) float64
        Positions (m); (3,) inputs use their first two components.
    obstacles : shapely geometry, Occluders or None
        Obstacles (polygons, or lines for zero-thickness walls); None or empty = open space.
        An :class:`Occluders` tests against its prepared union.
    max_range : float
        The target's D_max (m).
    """
    a = _as_point(tracker_xy, "tracker_xy")
    b = _as_point(target_xy, "target_xy")
    geometry = obstacles.union if isinstance(obstacles, Occluders) else obstacles
    if float(np.hypot(*(a - b))) > max_range:
        return False
    if geometry is None or geometry.is_empty:
        return True
    if float(np.hypot(*(a - b))) <= TOL.length:
        return not shapely.contains_xy(geometry, *a)
    return not shapely.relate_pattern(LineString([a, b]), geometry, "T********")


@dataclass(frozen=True, eq=False)
class Occluders:
    """Ground-truth obstacles of a planar slice, prepared once for the exposure metric.

    Built once per world (the obstacles do not move), then queried every step by
    :func:`exposed` and :func:`exposure_depth`. Only the simulation's metrics hold one; a
    tracker never sees the true obstacles.

    Attributes
    ----------
    pieces : (m, k, 2) float64
        The obstacles as m convex pieces, each counter-clockwise; pieces with fewer than k
        vertices repeat their last one (a zero-length edge). A zero-thickness wall is a
        two-vertex piece.
    union : shapely geometry
        Their union, prepared (``shapely.prepare``), for the line-of-sight test.
    """

    pieces: NDArray[np.float64]
    union: BaseGeometry

    def __len__(self) -> int:
        return int(self.pieces.shape[0])

    def around(self, target_xy: ArrayLike, max_range: float) -> Occluders:
        """The occluders :func:`exposure_depth` needs for a target at ``target_xy``: all of
        them (the interface of :meth:`LocalOccluders.around`)."""
        del target_xy, max_range
        return self

    @staticmethod
    def from_geometry(obstacles: BaseGeometry | ArrayLike | None) -> Occluders:
        """Decompose obstacles into convex pieces and prepare their union.

        Parameters
        ----------
        obstacles : shapely geometry, sequence of geometries, or None
            Polygons (convex ones, e.g. box footprints, are kept whole; others are split into
            triangles by ``shapely.constrained_delaunay_triangles``) and lines (one piece per
            segment). Points and empty parts are ignored; None = open space.
        """
        if obstacles is None:
            parts = []
        elif isinstance(obstacles, BaseGeometry):
            parts = list(shapely.get_parts(obstacles))
        else:
            parts = [
                g
                for geom in np.asarray(obstacles, dtype=object).ravel()
                for g in shapely.get_parts(geom)
            ]
        rings: list[NDArray[np.float64]] = []
        kept: list[BaseGeometry] = []
        for g in parts:
            if g.is_empty:
                continue
            if isinstance(g, Polygon):
                if g.area <= TOL.area:
                    continue
                kept.append(g)
                convex = not g.interiors and g.convex_hull.area - g.area <= TOL.area
                pieces = [g] if convex else list(shapely.constrained_delaunay_triangles(g).geoms)
                rings += [_ring(shapely.geometry.polygon.orient(t, 1.0)) for t in pieces]
            elif g.geom_type in ("LineString", "LinearRing"):
                kept.append(g)
                c = np.asarray(g.coords)[:, :2]
                rings += [c[i : i + 2] for i in range(len(c) - 1)]
        rings = [r for r in rings if len(r) >= 2]
        if not rings:
            return Occluders(np.zeros((0, 2, 2)), Polygon())
        k = max(len(r) for r in rings)
        stacked = np.stack([np.vstack([r, np.repeat(r[-1:], k - len(r), axis=0)]) for r in rings])
        union = shapely.union_all(kept)
        shapely.prepare(union)
        return Occluders(stacked, union)


class LocalOccluders:
    """The :class:`Occluders` of a large world near a moving target, for :func:`exposure_depth`.

    The exposure depth at a target x′ with range D_max depends only on the obstacles within
    D_max of x′: every line of sight, stealth edge and range arc it measures lies in that
    disc. A city of many obstacles is therefore indexed once (a ``shapely.STRtree`` of its
    footprints, no union) and :meth:`around` serves the :class:`Occluders` of the footprints
    within ``reach + margin + 1 m`` of a centre, kept while x′ stays within ``margin`` of it:
    they hold every obstacle within D_max + 1 m of x′, so their union agrees with the whole
    city's in that disc, interiors included. Footprints keep their order (the depth breaks
    ties by it).

    Parameters
    ----------
    obstacles : sequence of shapely geometries
        As for :meth:`Occluders.from_geometry`.
    reach : float
        The largest D_max (m) the depth is asked for.
    margin : float
        How far (m) the target may move before the local set is gathered again.
    """

    CLEARANCE = 1.0
    """Extra distance (m) beyond D_max within which every obstacle is kept."""

    def __init__(self, obstacles: ArrayLike, reach: float, margin: float = 10.0) -> None:
        if not (np.isfinite(reach) and reach > 0):
            raise ValueError(f"LocalOccluders: reach must be a positive distance, got {reach}")
        if not (np.isfinite(margin) and margin >= 0):
            raise ValueError(f"LocalOccluders: margin must be >= 0, got {margin}")
        self.geometries = np.asarray(obstacles, dtype=object).ravel()
        self.tree = shapely.STRtree(self.geometries)
        self.reach = float(reach)
        self.margin = float(margin)
        self.gathered = 0
        """How many times a local set was gathered (a new centre)."""
        self._centre: NDArray[np.float64] | None = None
        self._local: Occluders | None = None

    def __len__(self) -> int:
        return int(self.geometries.size)

    def around(self, target_xy: ArrayLike, max_range: float) -> Occluders:
        """The occluders :func:`exposure_depth` needs for a target at ``target_xy`` with range
        ``max_range`` (at most :attr:`reach`)."""
        if max_range > self.reach:
            raise ValueError(
                f"LocalOccluders: max_range {max_range} exceeds the reach {self.reach}"
            )
        x_t = _as_point(target_xy, "target_xy")
        c = self._centre
        if c is None or self._local is None or float(np.hypot(*(x_t - c))) > self.margin:
            near = self.tree.query(
                shapely.Point(x_t),
                predicate="dwithin",
                distance=self.reach + self.margin + self.CLEARANCE,
            )
            self._local = Occluders.from_geometry(self.geometries[np.sort(near)])
            self._centre = x_t
            self.gathered += 1
        return self._local


def _boundary_segments(obstacles: BaseGeometry) -> NDArray[np.float64]:
    """(s, 2, 2) float64: every boundary segment of the obstacles (polygon rings and lines)."""
    parts = shapely.get_parts(obstacles)
    rings = []
    for g in parts:
        if isinstance(g, Polygon):
            rings += [g.exterior, *g.interiors]
        elif not g.is_empty and g.geom_type in ("LineString", "LinearRing"):
            rings.append(g)
    segs = [
        np.stack([c[:-1], c[1:]], axis=1)
        for c in (np.asarray(r.coords)[:, :2] for r in rings)
        if len(c) > 1
    ]
    return np.concatenate(segs) if segs else np.zeros((0, 2, 2))


def visibility_region(
    viewpoint: ArrayLike, obstacles: BaseGeometry | None, max_range: float, n_rays: int = 720
) -> Polygon:
    """The true visibility region of a point among obstacles, within range (sec. 3.1.1).

    Rays at ``n_rays`` even angles plus, for every obstacle vertex, its own angle and one just
    beside it on either side are cast against the obstacles' boundary segments; the first hits
    (or ``max_range``) sorted by angle form the polygon: a brute-force picture of the ground
    truth for tests and figures (the metric uses :func:`exposure_depth`), exact up to the
    arcs of the range circle, which are sampled by the even rays.

    Parameters
    ----------
    viewpoint : (2,) float64
        The point (m); (3,) inputs use x, y.
    obstacles : shapely geometry or None
        Obstacle polygons or lines (m).
    max_range : float
        D_max (m).
    n_rays : int
        Even rays for the range circle.

    Returns
    -------
    shapely.Polygon
    """
    o = _as_point(viewpoint, "viewpoint")
    segs = (
        _boundary_segments(obstacles)
        if obstacles is not None and not obstacles.is_empty
        else np.zeros((0, 2, 2))
    )
    even = np.linspace(-np.pi, np.pi, n_rays, endpoint=False)
    if len(segs):
        v = segs[:, 0] - o
        near = np.hypot(*v.T) <= max_range + np.hypot(*(segs[:, 1] - segs[:, 0]).T)
        segs = segs[near]
        base = np.arctan2(segs[:, 0, 1] - o[1], segs[:, 0, 0] - o[0])
        angles = np.sort(np.concatenate([even, base, base - 1e-6, base + 1e-6]))
    else:
        angles = even
    u = np.column_stack([np.cos(angles), np.sin(angles)])
    hit = np.full(len(angles), float(max_range))
    if len(segs):
        a, e = segs[:, 0], segs[:, 1] - segs[:, 0]
        den = _cross(u[:, None, :], e[None, :, :])
        with np.errstate(divide="ignore", invalid="ignore"):
            t = _cross((a - o)[None], e[None]) / den
            s = _cross((a - o)[None], u[:, None, :]) / den
        ok = (np.abs(den) > 1e-15) & (t > TOL.length) & (s >= 0.0) & (s <= 1.0)
        hit = np.minimum(np.where(ok, t, np.inf).min(axis=1), max_range)
    return shapely.make_valid(Polygon(o + hit[:, None] * u)).buffer(0)


def _segment_distance(
    q: NDArray[np.float64], a: NDArray[np.float64], b: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Distance from the point q (2,) to the segments a -> b (..., 2), broadcast (...,)."""
    e = b - a
    ee = np.einsum("...i,...i->...", e, e)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(ee > 0.0, np.einsum("...i,...i->...", q - a, e) / ee, 0.0)
    foot = a + np.clip(s, 0.0, 1.0)[..., None] * e
    return np.hypot(*np.moveaxis(q - foot, -1, 0))


def _silhouettes(pieces: NDArray[np.float64], x_t: NDArray[np.float64]) -> NDArray[np.float64]:
    """(m, 2, 2) float64: the two silhouette vertices of every convex piece seen from x′.

    They are the vertices of extreme bearing about x′ (measured from the mean direction of
    the piece, which lies inside its cone of bearings: no wrap-around for a point outside
    the piece). Of vertices tied in bearing (an edge seen end-on) the farther one is taken,
    so the shadow ray starts where the obstacle ends.
    """
    v = pieces - x_t
    inward = v.mean(axis=1, keepdims=True)
    phi = np.arctan2(_cross(inward, v), np.einsum("mki,mki->mk", inward, v))
    r = np.hypot(*np.moveaxis(v, -1, 0))
    rows = np.arange(len(pieces))
    out = []
    for extreme in (phi.min(axis=1), phi.max(axis=1)):
        tied = np.abs(phi - extreme[:, None]) <= 1e-12
        out.append(pieces[rows, np.argmax(np.where(tied, r, -np.inf), axis=1)])
    return np.stack(out, axis=1)


def _first_hit(
    origin: NDArray[np.float64], u: NDArray[np.float64], pieces: NDArray[np.float64]
) -> float:
    """Ray parameter t > 0 of the first crossing of ``origin + t u`` (|u| = 1) with any piece
    edge; inf if none. Edges parallel to the ray (grazing) do not stop it."""
    a = pieces.reshape(-1, 2)
    e = np.roll(pieces, -1, axis=1).reshape(-1, 2) - a
    den = _cross(u, e)
    ok = np.abs(den) > TOL.turn * np.maximum(np.hypot(*e.T), TOL.length)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = _cross(a - origin, e) / den
        s = _cross(a - origin, u) / den
    ok &= (t > TOL.length) & (s >= 0.0) & (s <= 1.0)
    return float(t[ok].min()) if np.any(ok) else float("inf")


def true_stealth_edge(
    vertex: ArrayLike, target_xy: ArrayLike, occluders: Occluders, max_range: float
) -> NDArray[np.float64] | None:
    """The target's true stealth edge at one obstacle vertex (sec. 4.1.2, ground truth).

    G′ runs from the silhouette vertex O_v away from x′, along the line of sight that grazes
    O_v, to the first obstacle it meets or to the target's range D_max.

    Returns
    -------
    (2, 2) float64 or None
        (O_v, far end); None if x′ does not see O_v, O_v is out of range, or the edge has no
        length (the grazing ray runs straight into a neighbouring obstacle).
    """
    v = _as_point(vertex, "vertex")
    x_t = _as_point(target_xy, "target_xy")
    g = v - x_t
    r = float(np.hypot(*g))
    if r <= TOL.length or r >= max_range or not exposed(v, x_t, occluders, max_range):
        return None
    u = g / r
    t = min(_first_hit(v, u, occluders.pieces), max_range - r)
    if t <= TOL.length:
        return None
    end = v + t * u
    if shapely.contains_xy(occluders.union, *(0.5 * (v + end))):
        return None  # the grazing ray enters a piece that shares O_v
    return np.stack([v, end])


def exposure_depth(
    tracker_xy: ArrayLike,
    target_xy: ArrayLike,
    obstacles: BaseGeometry | Occluders | None,
    max_range: float,
) -> float:
    """How deep (m) the tracker lies inside the target's true visibility region; 0 if hidden.

    The ground-truth counterpart of the lookout criterion dist(q, G′) <= L (sec. 4.1.2): the
    straight-line distance from the tracker q to where it would leave the target's sight —
    the nearest true stealth edge G′ (:func:`true_stealth_edge`) or arc A of the range circle
    that the target sees (:func:`_range_depth`):

        depth = min(min_G′ dist(q, G′), min_A dist(q, A))        (q seen by x′; else 0)

    which is D_max - |q - x′| when the range circle is what is nearest and the circle point
    straight behind q is in sight.

    A tracker deeper than L = V Δt could not run outside within Δt: the "slack" of the
    chapter-4 introduction ("the tracker can operate safely near the boundary of the
    target's visibility region and quickly run outside if it detects risk of exposure").
    Obstacle boundaries do not count, as in S_g: running into a wall does not hide the
    tracker. Exact (no polygon of the visibility region is built): every stealth edge lies on
    the ray from x′ through a silhouette vertex of a convex piece, so the distances to those
    full rays bound the depth from below, and only rays nearer than the best depth so far
    are clipped (:func:`true_stealth_edge`), nearest first.

    Parameters
    ----------
    tracker_xy, target_xy : (2,) float64
        Tracker q and target x′ (m); (3,) inputs use x, y.
    obstacles : Occluders, shapely geometry or None
        The true obstacles of the slice; pass an :class:`Occluders` built once when calling
        every step (a geometry is decomposed on each call).
    max_range : float
        The target's D_max (m), the same as the tracker's.

    Returns
    -------
    float
        The depth (m); 0.0 when the target cannot see the tracker (blocked, grazing counts as
        seen, or out of range); inf if the target's visibility region has neither stealth
        edges nor range arcs (a closed room: no way out of sight).
    """
    occ = obstacles if isinstance(obstacles, Occluders) else Occluders.from_geometry(obstacles)
    q = _as_point(tracker_xy, "tracker_xy")
    x_t = _as_point(target_xy, "target_xy")
    if not exposed(q, x_t, occ, max_range):
        return 0.0
    depth = _range_depth(q, x_t, occ, max_range)
    if len(occ) == 0:
        return depth
    vertex = _silhouettes(occ.pieces, x_t).reshape(-1, 2)
    g = vertex - x_t
    r = np.hypot(*g.T)
    keep = (r > TOL.length) & (r < max_range)
    vertex, g, r = vertex[keep], g[keep], r[keep]
    far = x_t + g * (max_range / r)[:, None]  # the ray through O_v, cut at D_max
    bound = _segment_distance(q, vertex, far)  # <= the distance to the edge on that ray
    for i in np.argsort(bound, kind="stable"):
        if bound[i] >= depth:
            break
        edge = true_stealth_edge(vertex[i], x_t, occ, max_range)
        if edge is not None:
            depth = min(depth, float(_segment_distance(q, edge[0], edge[1])))
    return depth


def _range_depth(
    q: NDArray[np.float64], x_t: NDArray[np.float64], occ: Occluders, max_range: float
) -> float:
    """Distance (m) from q (seen by x′) to the arcs of the range circle that x′ sees.

    Along the circle the distance from an inner point grows with the angle from its own
    bearing, so it is D_max - |q - x′| if the circle point straight behind q is seen, and
    otherwise the distance to the nearest end of a seen arc. Arcs end at stealth edges (those
    ends are on the edges, measured by the caller) or where an obstacle edge crosses the
    circle in sight of x′; inf if no arc is seen.
    """
    v = q - x_t
    r = float(np.hypot(*v))
    behind = x_t + (v / r if r > TOL.length else np.array([1.0, 0.0])) * max_range
    if exposed(behind, x_t, occ, max_range + TOL.length):
        return max(max_range - r, 0.0)
    # obstacle edges a + s e (0 <= s <= 1) that cross |p - x′| = D_max
    a = occ.pieces.reshape(-1, 2) - x_t
    e = np.roll(occ.pieces, -1, axis=1).reshape(-1, 2) - occ.pieces.reshape(-1, 2)
    ee = np.einsum("ij,ij->i", e, e)
    ae = np.einsum("ij,ij->i", a, e)
    delta = ae**2 - ee * (np.einsum("ij,ij->i", a, a) - max_range**2)
    ok = (ee > 0.0) & (delta >= 0.0)
    root = np.sqrt(np.where(ok, delta, 0.0))
    ends = []
    for sign in (-1.0, 1.0):
        with np.errstate(divide="ignore", invalid="ignore"):
            s = (-ae + sign * root) / ee
        hit = ok & (s >= 0.0) & (s <= 1.0)
        ends.append(x_t + a[hit] + s[hit, None] * e[hit])
    best = float("inf")
    for p in np.concatenate(ends):
        d = float(np.hypot(*(p - q)))
        if d < best and exposed(p, x_t, occ, max_range + TOL.length):
            best = d
    return best
