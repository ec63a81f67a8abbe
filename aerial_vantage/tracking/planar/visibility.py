"""Chapter 4 (2-D stealth tracker): the target's visibility on the planar slice.

Sections 4.1.1-4.1.2 (target visibility, stealth constraint) and 4.2.2 (Theorem 2: the
target's visibility inside the tracker's); the lookout regions, the feasible region and the
best vertex built on it are in :mod:`aerial_vantage.tracking.planar.lookout`.

Symbols
-------
x, x′
    Tracker R and target T positions (``x``, ``x_t``).
V
    The tracker's star-shaped visibility polygon (counter-clockwise).
V′
    The target's visibility computed inside V: ``{q ∈ V : segment x′q ⊂ V, |q - x′| ≤ D_max}``
    (sec. 4.1.1).
G′
    A stealth edge: an occlusion edge of V′ inside V, from the supporting obstacle vertex O_v
    to the far boundary of V (sec. 4.1.2).
L
    Lookout distance (m); the thesis takes L = V Δt.
S_g, S′_g, S
    Lookout region of one stealth edge, its O(1) approximation (a clipped rectangle of width L
    and two circular caps, fig. 4.5) and the union over all stealth edges.
R, C_j, 𝓛
    Reachable disc of radius V Δt, obstacle clearance regions (eq. 3.24; both built by
    :mod:`aerial_vantage.tracking.planar.constraints`) and the feasible region
    𝓛 = R ∩ S − ∪C_j (eq. 4.2).
D_max
    Sensing range, the same for tracker and target.

Everything here is pure: arrays in, arrays or shapely geometry out. The ground truth of the
stealth metric (the true exposure of the tracker) lives apart, in
:mod:`aerial_vantage.sim.exposure`: the simulation owns it, and no tracker sees it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray
from shapely.geometry import Point, Polygon
from shapely.geometry.base import BaseGeometry

from aerial_vantage.numerics import TOL, cross2

ARC_SEGMENTS = 16
"""Segments per quarter circle when discs and caps are made polygons."""


def _as_points(value: ArrayLike, name: str) -> NDArray[np.float64]:
    pts = np.asarray(value, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise ValueError(f"{name} must have shape (n, 2), got {pts.shape}")
    return pts


def _as_point(value: ArrayLike, name: str) -> NDArray[np.float64]:
    pt = np.asarray(value, dtype=np.float64)
    if pt.ndim != 1 or pt.shape[0] not in (2, 3) or not np.all(np.isfinite(pt[:2])):
        raise ValueError(f"{name} must be a finite point of shape (2,) or (3,), got {pt.shape}")
    return pt[:2].copy()


# --------------------------------------------------------------------------------------
# Sec. 4.2.2: the target's visibility inside the tracker's (Theorem 2)
# --------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class StealthEdges:
    """g stealth edges G′ (sec. 4.1.2), vectorised.

    Attributes
    ----------
    start : (g, 2) float64
        The supporting vertex O_v: the end nearer the target, where the target's line of
        sight grazes an obstacle (m).
    end : (g, 2) float64
        The far end, on the boundary of V or at the target's range D_max (m).
    side : (g,) int8
        +1 if V′ (the side the target sees) lies counter-clockwise (left) of start -> end,
        -1 if clockwise.
    supported : (g,) bool
        True if O_v is an obstacle return; False for shadows cast by the free-space boundary
        of V (e.g. the tracker's own FoV corner), which hide nothing for sure.
    """

    start: NDArray[np.float64]
    end: NDArray[np.float64]
    side: NDArray[np.int8]
    supported: NDArray[np.bool_]

    def __len__(self) -> int:
        return int(self.start.shape[0])

    @staticmethod
    def empty() -> StealthEdges:
        """No stealth edges."""
        z = np.zeros((0, 2))
        return StealthEdges(z, z.copy(), np.zeros(0, np.int8), np.zeros(0, bool))

    def subset(self, index: NDArray | slice | list[int]) -> StealthEdges:
        """The edges selected by ``index`` (a mask, index array or slice)."""
        return StealthEdges(
            self.start[index], self.end[index], self.side[index], self.supported[index]
        )

    @property
    def length(self) -> NDArray[np.float64]:
        """(g,) float64: |G′| (m)."""
        return np.linalg.norm(self.end - self.start, axis=1)


@dataclass(frozen=True, eq=False)
class TargetVisibility:
    """V′ and its stealth edges.

    Attributes
    ----------
    polygon : (m, 2) float64
        V′, counter-clockwise, clipped to the target's range (m). Empty (0, 2) if V′ is
        empty (a degenerate V).
    edges : StealthEdges
        The stealth edges G′ of V′.
    target : (2,) float64
        The target position used (the estimate, pulled inside V if it lay outside).
    """

    polygon: NDArray[np.float64]
    edges: StealthEdges
    target: NDArray[np.float64]

    def shape(self) -> Polygon:
        """V′ as a shapely polygon (empty if V′ is)."""
        return Polygon(self.polygon) if len(self.polygon) >= 3 else Polygon()


def ray_boundary_hit(
    polygon: ArrayLike, origin: ArrayLike, direction: ArrayLike
) -> tuple[NDArray[np.float64], int, float, float]:
    """First crossing of the ray ``origin + t * direction`` (t > 0) with the polygon boundary.

    Parameters
    ----------
    polygon : (k, 2) float64
        Closed polygon (the last vertex connects to the first).
    origin, direction : (2,) float64
        The ray; ``direction`` need not be unit.

    Returns
    -------
    point : (2,) float64
        The hit point (NaN if the ray misses).
    edge : int
        Index e of the edge from vertex e to e + 1 that was hit (-1 if none).
    s : float
        Position along that edge, in [0, 1].
    t : float
        Ray parameter of the hit (inf if none).
    """
    p = _as_points(polygon, "polygon")
    o = np.asarray(origin, dtype=np.float64)
    u = np.asarray(direction, dtype=np.float64)
    a, b = p, np.roll(p, -1, axis=0)
    e = b - a
    den = cross2(u, e)
    ok = np.abs(den) > TOL.turn * np.linalg.norm(u) * np.maximum(
        np.linalg.norm(e, axis=1), TOL.length
    )
    # Near-parallel edges (tiny den: overflow) are masked out by ``ok`` below.
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        t = cross2(a - o, e) / den
        s = cross2(a - o, u) / den
    scale = TOL.length / max(float(np.linalg.norm(u)), TOL.length)
    ok &= (t > scale) & (s >= -TOL.fraction) & (s <= 1.0 + TOL.fraction)
    if not np.any(ok):
        return np.full(2, np.nan), -1, float("nan"), float("inf")
    t = np.where(ok, t, np.inf)
    i = int(np.argmin(t))
    return o + t[i] * u, i, float(np.clip(s[i], 0.0, 1.0)), float(t[i])


def _dedupe(
    points: NDArray[np.float64], flags: NDArray[np.bool_]
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Drop consecutive repeats (a repeated vertex would read as a collinear, hidden turn).

    A point within ``TOL.length`` of the last point kept is dropped, its flag or-ed into
    that point's. Vectorised by comparing each point with its predecessor, which decides
    the same as long as each point's distance to the last point kept is on the same side
    of the tolerance (checked; otherwise a loop decides, as for a slowly drifting run)."""
    p = np.asarray(points, dtype=np.float64)
    f = np.asarray(flags, dtype=bool)
    new = np.ones(len(p), dtype=bool)
    new[1:] = np.hypot(*(p[1:] - p[:-1]).T) > TOL.length
    start = new.nonzero()[0]
    if start.size < len(p):
        # The last point kept before each point: the first of its predecessor's run.
        anchor = start.take(new.cumsum()[:-1] - 1)
        if not np.array_equal(np.hypot(*(p[1:] - p.take(anchor, axis=0)).T) > TOL.length, new[1:]):
            return _dedupe_loop(p, f)
    return p.take(start, axis=0), np.logical_or.reduceat(f, start)


def _dedupe_loop(
    p: NDArray[np.float64], f: NDArray[np.bool_]
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """:func:`_dedupe`, one point after the other."""
    keep_p, keep_f = [p[0]], [bool(f[0])]
    for q, flag in zip(p[1:], f[1:].tolist(), strict=True):
        if np.hypot(*(q - keep_p[-1])) > TOL.length:
            keep_p.append(q)
            keep_f.append(flag)
        else:
            keep_f[-1] = keep_f[-1] or flag
    return np.array(keep_p), np.array(keep_f, dtype=bool)


def _split_chains(
    p: NDArray[np.float64], flags: NDArray[np.bool_], x: NDArray[np.float64], u: NDArray[np.float64]
) -> tuple[tuple[NDArray, NDArray], tuple[NDArray, NDArray]] | None:
    """Split ∂V by the line through x and x′ (fig. 4.3) into the chains of P and P′.

    Both chains run from p_0 (where the ray x -> x′ leaves V) to q_0 (where the opposite ray
    leaves V, or x itself when x is a vertex of V, as with a limited FoV): the left one
    counter-clockwise, the right one clockwise. Returns None for a degenerate V.
    """
    k = len(p)
    p0, e, s, _ = ray_boundary_hit(p, x, u)
    if e < 0:
        return None
    q0, f, _, _ = ray_boundary_hit(p, x, -u)
    near_x = np.flatnonzero(np.hypot(*(p - x).T) <= TOL.length)
    at_x = f < 0 and len(near_x) > 0
    if at_x:
        # x is a vertex of V (limited FoV) and the opposite ray leaves V at once: q_0 = x
        h = int(near_x[0])
        q0, f_lo, f_hi = p[h], h, h
    elif f < 0:
        return None
    else:
        f_lo, f_hi = f, (f + 1) % k  # q_0 lies on edge f, between vertices f and f + 1
    p0_flag = bool(flags[e] and flags[(e + 1) % k])
    q0_flag = bool(flags[f_lo] and flags[f_hi])

    # Counter-clockwise from vertex e + 1 to f_lo, clockwise from e to f_hi (both included;
    # without the last one when q_0 is x, as q_0 is appended below).
    left_idx = (e + 1 + np.arange((f_lo - e - 1) % k + 1 - at_x)) % k
    right_idx = (e - np.arange((e - f_hi) % k + 1 - at_x)) % k

    def chain(idx: NDArray[np.intp]) -> tuple[NDArray, NDArray]:
        pts = np.concatenate([p0[None], p.take(idx, axis=0), q0[None]])
        fl = np.concatenate([[p0_flag], flags.take(idx), [q0_flag]])
        return _dedupe(pts, fl)

    return chain(left_idx), chain(right_idx)


def _walk(
    chain: NDArray[np.float64], flags: NDArray[np.bool_], x_t: NDArray[np.float64], sense: int
) -> tuple[list[tuple[float, float]], list[tuple[NDArray, NDArray, bool]]]:
    """The boundary walk of Theorem 2 over one half of V (sec. 4.2.2).

    ``sense`` = +1 walks P counter-clockwise, -1 walks P′ clockwise (mirrored tests). Let
    p_i be the latest vertex visible to T. A new vertex p_j whose ray from x′ turns the
    walk's way of the ray x′p_i is visible: the ray x′p_i re-enters ∂V on edge p_{j-1}p_j
    (if p_{j-1} was hidden) and that crossing plus p_j join V′. Any other p_j is hidden
    behind the edges at p_i. Each vertex is visited once: O(n), on Python floats (the rays
    from x′ and their lengths computed for all vertices at once beforehand).

    Returns the V′ vertices of this half (from p_0 to q_0) and the stealth edges
    (O_v, far end, O_v is an obstacle vertex).
    """
    w = chain - x_t  # the rays x′ -> p_j
    wx, wy = w.T.tolist()
    norm = np.hypot(*w.T).tolist()
    px, py = chain.T.tolist()
    fl = np.asarray(flags, dtype=bool).tolist()
    out = [(px[0], py[0])]
    stealth: list[tuple[NDArray, NDArray, bool]] = []
    # p_i and the ray x′ -> p_i, the shadow ray while vertices are hidden.
    i, dx, dy = 0, wx[0], wy[0]
    hidden = False
    last = len(px) - 1
    tol = TOL.turn
    for j in range(1, last + 1):
        turn = sense * (dx * wy[j] - dy * wx[j])
        # q_0 is always seen: x′ sees x, and x sees q_0 along one line
        if turn > tol * norm[i] * norm[j] or j == last:
            if hidden:
                ax, ay = px[j - 1], py[j - 1]
                ex, ey = px[j] - ax, py[j] - ay
                den = dx * ey - dy * ex
                # the ray x′p_i meets edge p_{j-1}p_j where it re-enters ∂V
                t = 1.0
                if abs(den) > 0.0:
                    t = float(np.clip((wx[j - 1] * dy - wy[j - 1] * dx) / den, 0.0, 1.0))
                c = (ax + t * ex, ay + t * ey)
                stealth.append((chain[i], np.array(c), fl[i]))
                out.append(c)
            out.append((px[j], py[j]))
            i, dx, dy, hidden = j, wx[j], wy[j], False
        else:
            hidden = True
    return out, stealth


def _clip_edges_to_range(
    edges: list[tuple[NDArray, NDArray, bool, int]], x_t: NDArray[np.float64], d_max: float
) -> StealthEdges:
    """Cut each stealth edge at the target's range (an edge beyond D_max hides nothing new)."""
    rows = []
    for a, b, flag, side in edges:
        ra, rb = np.hypot(*(a - x_t)), np.hypot(*(b - x_t))
        if ra >= d_max or rb - ra <= TOL.length:
            continue
        if rb > d_max:
            # a and b lie on one ray from x′, so the range circle cuts it at distance d_max
            b = x_t + (b - x_t) * (d_max / rb)
        rows.append((a, b, side, flag))
    if not rows:
        return StealthEdges.empty()
    start, end, side, sup = zip(*rows, strict=True)
    return StealthEdges(
        np.array(start), np.array(end), np.array(side, np.int8), np.array(sup, bool)
    )


def disc(center: ArrayLike, radius: float, segments: int | None = None) -> Polygon:
    """A disc as a polygon inscribed in the circle (empty for a radius <= 0)."""
    c = np.asarray(center, dtype=np.float64)[:2]
    if not radius > 0.0:
        return Polygon()
    return Point(c).buffer(radius, quad_segs=segments or ARC_SEGMENTS)


def _largest_polygon(geom: BaseGeometry, near: NDArray[np.float64]) -> Polygon:
    """The polygon part of ``geom`` containing (or nearest) ``near``; drops slivers."""
    parts = [
        g for g in getattr(geom, "geoms", [geom]) if isinstance(g, Polygon) and g.area > TOL.area
    ]
    if not parts:
        return Polygon()
    pt = Point(near)
    return min(parts, key=lambda g: (g.distance(pt), -g.area))


def target_visibility(
    polygon: ArrayLike,
    x: ArrayLike,
    x_t: ArrayLike,
    max_range: float,
    is_obstacle: ArrayLike | None = None,
) -> TargetVisibility:
    """V′, the target's visibility inside the tracker's star-shaped V (sec. 4.2.2, Theorem 2).

    V′ = {q ∈ V : segment x′q ⊂ V and |q - x′| ≤ D_max} (sec. 4.1.1). The line through x and
    x′ splits V into P and P′ (fig. 4.3); each half is walked once from p_0 (:func:`_walk`),
    the halves are merged, and the result is clipped to the target's range.

    Parameters
    ----------
    polygon : (k, 2) float64
        V, counter-clockwise and star-shaped about ``x`` (``x`` may be a vertex, as with a
        limited FoV).
    x, x_t : (2,) float64
        Tracker and target positions (m); (3,) inputs use their first two components. A target
        outside V is pulled back along the ray from x to just inside ∂V.
    max_range : float
        The target's range D_max (m), taken equal to the tracker's.
    is_obstacle : (k,) bool, optional
        True where a vertex of V is an obstacle return (default: all of them). Decides
        :attr:`StealthEdges.supported`.

    Returns
    -------
    TargetVisibility
        V′ (counter-clockwise) and its stealth edges. Degenerate inputs (fewer than three
        distinct vertices, zero area) give an empty V′ and no edges.
    """
    p = _as_points(polygon, "polygon")
    x = _as_point(x, "x")
    x_t = _as_point(x_t, "x_t")
    if not max_range > 0.0:
        raise ValueError(f"max_range must be positive, got {max_range}")
    flags = np.ones(len(p), bool) if is_obstacle is None else np.asarray(is_obstacle, dtype=bool)
    if flags.shape != (len(p),):
        raise ValueError(f"is_obstacle must have shape ({len(p)},), got {flags.shape}")
    finite = np.all(np.isfinite(p), axis=1)
    p, flags = p[finite], flags[finite]
    empty = TargetVisibility(np.zeros((0, 2)), StealthEdges.empty(), x_t)
    if len(p) < 3:
        return empty
    p, flags = _dedupe(p, flags)
    if len(p) >= 2 and np.hypot(*(p[0] - p[-1])) <= TOL.length:
        p, flags = p[:-1], flags[:-1]
    if len(p) < 3 or abs(0.5 * np.sum(cross2(p, np.roll(p, -1, axis=0)))) <= TOL.area:
        return empty

    u = x_t - x
    dist = float(np.hypot(*u))
    if dist <= TOL.length:
        # x′ = x: the target sees all that the tracker sees, and no line through both exists
        v_prime = Polygon(p).intersection(disc(x_t, max_range, 4 * ARC_SEGMENTS))
        return TargetVisibility(_ring(_largest_polygon(v_prime, x_t)), StealthEdges.empty(), x_t)
    p0, _, _, t0 = ray_boundary_hit(p, x, u)
    if not np.isfinite(t0):
        return empty
    if t0 <= 1.0 + TOL.pull_inside:
        x_t = x + u * (t0 * (1.0 - TOL.pull_inside))
    chains = _split_chains(p, flags, x, u)
    if chains is None:
        return empty
    (left, left_f), (right, right_f) = chains
    left_out, left_edges = _walk(left, left_f, x_t, +1)
    right_out, right_edges = _walk(right, right_f, x_t, -1)
    ring = np.array(left_out + right_out[::-1][1:-1])
    edges = [(a, b, f, 1) for a, b, f in left_edges] + [(a, b, f, -1) for a, b, f in right_edges]

    v_prime = shapely.make_valid(Polygon(ring)) if len(ring) >= 3 else Polygon()
    if np.max(np.hypot(*(ring - x_t).T)) > max_range:
        v_prime = v_prime.intersection(disc(x_t, max_range, 4 * ARC_SEGMENTS))
    return TargetVisibility(
        _ring(_largest_polygon(v_prime, x_t)), _clip_edges_to_range(edges, x_t, max_range), x_t
    )


def _ring(poly: Polygon) -> NDArray[np.float64]:
    """Exterior vertices, counter-clockwise, without the closing repeat; (0, 2) if empty."""
    if poly.is_empty:
        return np.zeros((0, 2))
    return np.asarray(shapely.geometry.polygon.orient(poly, 1.0).exterior.coords)[:-1, :2].copy()
