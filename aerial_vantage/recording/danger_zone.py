"""The danger zone D drawn in recordings: what the tracker thought (thesis secs. 3.3, 3.4.1,
5.2).

D holds every point from which the target reaches the escape surface G before the tracker
can eliminate it (eqs. 3.2 and 5.1); with both moving at the same speed (η = 1) that is

    D = {q ∈ V : dist(q, G) < r},   r = dist(x, G) = D_safe,

where x is the tracker and r its distance to the obstacle edge (to O_v in 2-D, to the line of
B_e in 3-D). Recordings draw D by its parts.

3-D, fig. 5.3, for an occlusion plane G with obstacle edge B_e = (A, B) (the occlusion
vertices O_v), lateral occlusion edges O_e = A -> A', B -> B' and range edge O_r = A' -> B':

* D_N — the slab of thickness r over the interior O_p, on the visible side (+n̂);
* D_L — half-cylinders of radius r along each O_e, on its outer side;
* D_R — a half-cylinder of radius r along B_e, on the tracker's side;
* D_V — spherical wedges of radius r at each O_v, filling the corners between D_L and D_R
  (the normal cone of G at the vertex).

These are the Voronoi cells of G's features (the points whose nearest point of G lies in
O_p, O_e, B_e or is O_v) cut at distance r, so every vertex of the drawn surface that is off G
lies at distance exactly r from G. Points near O_r are left to the range surface, as in the
thesis (sec. 5.3.2).

The 2-D danger zone (fig. 3.7) is in :mod:`.danger_zone_2d`.

Symbols: x (tracker), A, B (O_v), A', B' (far ends), n̂ (normal of G towards the visible
side), w (in-plane outward normal of an edge of G), r (D_safe), φ (angle about an edge from
+n̂), θ (fraction of the way from one outward normal to the other at a vertex).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

EPS = 1e-9
"""Lengths (m) below this are treated as zero; planes that short are not drawn."""
SEGMENTS = 12
"""Default number of segments of a half circle."""


@dataclass(frozen=True, eq=False)
class TriangleMesh:
    """A triangle mesh of several planes' pieces.

    Attributes
    ----------
    vertices : (V, 3) float64
        Vertex positions (m).
    triangles : (T, 3) int32
        Vertex indices, counter-clockwise seen from outside where that is defined.
    plane : (V,) int32
        Index of the plane each vertex belongs to.
    boundary : (V,) bool
        True for vertices on the outer boundary of D (at distance r from G), False for
        vertices on G itself.
    wire : list of (L, 3) float64
        A few polylines on the surface (edges, end arcs, meridians) to draw it as a
        wireframe.
    """

    vertices: NDArray[np.float64]
    triangles: NDArray[np.int32]
    plane: NDArray[np.int32]
    boundary: NDArray[np.bool_]
    wire: list[NDArray[np.float64]] = field(default_factory=list)

    def __len__(self) -> int:
        return int(self.vertices.shape[0])

    @staticmethod
    def empty() -> TriangleMesh:
        """No vertices."""
        return TriangleMesh(
            np.zeros((0, 3)), np.zeros((0, 3), np.int32), np.zeros(0, np.int32), np.zeros(0, bool)
        )


@dataclass(frozen=True, eq=False)
class DangerZone3D:
    """The four parts of D (fig. 5.3) for n planes, and each plane's radius r."""

    d_n: TriangleMesh
    d_l: TriangleMesh
    d_r: TriangleMesh
    d_v: TriangleMesh
    radius: NDArray[np.float64]
    """(n,) float64: r = D_safe of each plane (m); NaN for planes too degenerate to draw."""

    def parts(self) -> dict[str, TriangleMesh]:
        """``{"D_N": ..., "D_L": ..., "D_R": ..., "D_V": ...}``."""
        return {"D_N": self.d_n, "D_L": self.d_l, "D_R": self.d_r, "D_V": self.d_v}


def unit_and_length(v: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Unit vectors of ``v`` along its last axis and their lengths; a vector shorter than
    :data:`EPS` is returned as it is (with its length)."""
    norm = np.linalg.norm(v, axis=-1)
    safe = np.where(norm > EPS, norm, 1.0)
    return v / safe[..., None], norm


def _points(value: ArrayLike, name: str) -> NDArray[np.float64]:
    a = np.asarray(value, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != 3:
        raise ValueError(f"{name} must have shape (n, 3), got {a.shape}")
    return a


def edge_distance(x: ArrayLike, a: ArrayLike, b: ArrayLike) -> NDArray[np.float64]:
    """r: distance from the tracker x to the line through each obstacle edge B_e = (a, b).

    Parameters
    ----------
    x : (3,) float64
        Tracker (sensor) position (m).
    a, b : (n, 3) float64
        Ends of B_e (m).

    Returns
    -------
    (n,) float64
        Distance (m); the distance to ``a`` where the edge has zero length.
    """
    x = np.asarray(x, dtype=np.float64).reshape(3)
    a, b = _points(a, "a"), _points(b, "b")
    if a.shape != b.shape:
        raise ValueError(f"a and b must have the same shape, got {a.shape} and {b.shape}")
    e1, length = unit_and_length(b - a)
    d = x - a
    along = np.einsum("ij,ij->i", d, e1)
    perp = d - along[:, None] * e1
    return np.where(length > EPS, np.linalg.norm(perp, axis=1), np.linalg.norm(d, axis=1))


def outward_normal(
    p: ArrayLike, q: ArrayLike, n_hat: ArrayLike, inside: ArrayLike
) -> NDArray[np.float64]:
    """w: unit normal of the edge p -> q within the plane of normal n̂, pointing away from
    ``inside`` (a point of the face).

    Parameters
    ----------
    p, q, n_hat, inside : (n, 3) float64

    Returns
    -------
    (n, 3) float64
        Unit vectors perpendicular to both (q - p) and n̂.
    """
    p, q, n_hat, inside = (
        _points(v, k) for v, k in ((p, "p"), (q, "q"), (n_hat, "n_hat"), (inside, "inside"))
    )
    w, _ = unit_and_length(np.cross(q - p, n_hat))
    flip = np.einsum("ij,ij->i", w, inside - p) > 0
    return np.where(flip[:, None], -w, w)


def plane_normal(quad: ArrayLike, n_hat: ArrayLike) -> NDArray[np.float64]:
    """Unit normal of each quad (A, B, B', A') oriented like n̂ (towards the visible side).

    The normal is recomputed from the corners so that the drawn slab is exactly
    perpendicular to the drawn plane even where n̂ carries rounding error.

    Parameters
    ----------
    quad : (n, 4, 3) float64
    n_hat : (n, 3) float64

    Returns
    -------
    (n, 3) float64
    """
    quad = np.asarray(quad, dtype=np.float64)
    if quad.ndim != 3 or quad.shape[1:] != (4, 3):
        raise ValueError(f"quad must have shape (n, 4, 3), got {quad.shape}")
    n_hat = _points(n_hat, "n_hat")
    # Newell's normal of the polygon: robust for slightly non-planar or thin quads.
    nxt = np.roll(quad, -1, axis=1)
    newell = np.cross(quad, nxt).sum(axis=1)
    n, norm = unit_and_length(newell)
    n = np.where((norm > EPS)[:, None], n, n_hat)
    return np.where((np.einsum("ij,ij->i", n, n_hat) < 0)[:, None], -n, n)


@functools.lru_cache(maxsize=16)
def _grid_triangles(rows: int, cols: int) -> NDArray[np.int32]:
    """Triangles of a (rows x cols) vertex grid, row-major, two per cell (cached,
    read-only)."""
    i, j = np.meshgrid(np.arange(rows - 1), np.arange(cols - 1), indexing="ij")
    v00 = (i * cols + j).ravel()
    v01, v10, v11 = v00 + 1, v00 + cols, v00 + cols + 1
    tris = np.concatenate([np.stack([v00, v10, v11], 1), np.stack([v00, v11, v01], 1)])
    tris = tris.astype(np.int32)
    tris.flags.writeable = False
    return tris


@functools.lru_cache(maxsize=16)
def _half_circle(segments: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """cos φ and sin φ of φ = linspace(0, π, segments + 1) (cached, read-only)."""
    phi = np.linspace(0.0, np.pi, segments + 1)
    out = np.cos(phi), np.sin(phi)
    for x in out:
        x.flags.writeable = False
    return out


def _stack(
    vertices: NDArray[np.float64],
    template: NDArray[np.int32],
    plane: NDArray[np.int64],
    boundary: NDArray[np.bool_],
    wire: list[NDArray[np.float64]],
) -> TriangleMesh:
    """Flatten (k, m, 3) per-piece vertices with a shared triangle template into one mesh;
    each entry of ``wire`` is (k, L, 3): one polyline per piece."""
    k, m = vertices.shape[:2]
    tris = (template[None] + (m * np.arange(k))[:, None, None]).reshape(-1, 3)
    lines = [w[i] for i in range(k) for w in wire]
    return TriangleMesh(
        vertices.reshape(-1, 3),
        tris.astype(np.int32),
        np.repeat(plane, m).astype(np.int32),
        np.tile(boundary, k),
        lines,
    )


def slab(
    quad: ArrayLike, n: ArrayLike, r: ArrayLike, plane: ArrayLike | None = None
) -> TriangleMesh:
    """D_N: the prism of height r over each quad on its +n side (fig. 5.3a).

    Parameters
    ----------
    quad : (k, 4, 3) float64
        Corners of O_p (m), in order around the face.
    n : (k, 3) float64
        Unit normals towards the visible side.
    r : (k,) float64
        Heights (m).
    plane : (k,) int, optional
        Plane index of each quad (default 0..k-1).

    Returns
    -------
    TriangleMesh
        8 vertices and 12 triangles per quad: the bottom face lies on G, the top face at
        distance r from it.
    """
    quad = np.asarray(quad, dtype=np.float64)
    n = _points(n, "n")
    r = np.asarray(r, dtype=np.float64).reshape(-1)
    k = quad.shape[0]
    top = quad + (r[:, None] * n)[:, None, :]
    vertices = np.concatenate([quad, top], axis=1)
    template = np.array(
        [
            [0, 2, 1],
            [0, 3, 2],
            [4, 5, 6],
            [4, 6, 7],
            [0, 1, 5],
            [0, 5, 4],
            [1, 2, 6],
            [1, 6, 5],
            [2, 3, 7],
            [2, 7, 6],
            [3, 0, 4],
            [3, 4, 7],
        ],
        dtype=np.int32,
    )
    idx = np.arange(k) if plane is None else np.asarray(plane)
    # The top face and the four posts from G up to it.
    wire = [np.concatenate([top, top[:, :1]], axis=1)] + [
        np.stack([quad[:, j], top[:, j]], axis=1) for j in range(4)
    ]
    return _stack(vertices, template, idx, np.array([False] * 4 + [True] * 4), wire)


def half_cylinder(
    p: ArrayLike,
    q: ArrayLike,
    n: ArrayLike,
    w: ArrayLike,
    r: ArrayLike,
    segments: int = SEGMENTS,
    plane: ArrayLike | None = None,
) -> TriangleMesh:
    """D_L / D_R: the half-cylinder of radius r about each edge p -> q on the side w
    (figs. 5.3b, 5.3c).

    Its curved surface is P(s, φ) = p + s (q - p) + r (cos φ n + sin φ w), s ∈ [0, 1],
    φ ∈ [0, π]: from the visible side (+n) round the outside of the edge (w) to -n.

    Parameters
    ----------
    p, q : (k, 3) float64
        Edge ends (m).
    n, w : (k, 3) float64
        Unit normal of G and the edge's in-plane outward normal.
    r : (k,) float64
        Radius (m).
    segments : int
        Segments of the half circle.
    plane : (k,) int, optional
        Plane index of each edge.

    Returns
    -------
    TriangleMesh
        2 (segments + 1) vertices per edge, all at distance r from the edge's line.
    """
    p, q, n, w = (_points(v, k) for v, k in ((p, "p"), (q, "q"), (n, "n"), (w, "w")))
    r = np.asarray(r, dtype=np.float64).reshape(-1)
    if segments < 1:
        raise ValueError(f"segments must be >= 1, got {segments}")
    cos, sin = _half_circle(segments)
    ring = cos[None, :, None] * n[:, None, :] + sin[None, :, None] * w[:, None, :]
    ring = r[:, None, None] * ring
    vertices = np.stack([p[:, None, :] + ring, q[:, None, :] + ring], axis=1).reshape(
        p.shape[0], -1, 3
    )
    template = _grid_triangles(2, segments + 1)
    idx = np.arange(p.shape[0]) if plane is None else np.asarray(plane)
    grid = vertices.reshape(p.shape[0], 2, segments + 1, 3)
    # The two end arcs and the outermost generator line (φ = π/2).
    wire = [grid[:, 0], grid[:, 1], grid[:, :, segments // 2]]
    return _stack(vertices, template, idx, np.ones(2 * (segments + 1), bool), wire)


def spherical_wedge(
    c: ArrayLike,
    n: ArrayLike,
    w0: ArrayLike,
    w1: ArrayLike,
    r: ArrayLike,
    segments: int = SEGMENTS,
    plane: ArrayLike | None = None,
    wedge_segments: int | None = None,
) -> TriangleMesh:
    """D_V: the piece of the sphere of radius r about each vertex c between the outward
    normals w0 and w1 of its two edges (fig. 5.3d).

    P(θ, φ) = c + r (cos φ n + sin φ d(θ)), φ ∈ [0, π], with d(θ) the great-circle
    interpolation from w0 (θ = 0) to w1 (θ = 1) in the plane of G.

    Parameters
    ----------
    c : (k, 3) float64
        Occlusion vertices O_v (m).
    n, w0, w1 : (k, 3) float64
        Unit normal of G and the outward normals of the two edges meeting at c.
    r : (k,) float64
        Radius (m).
    segments : int
        Segments of the half circle in φ.
    wedge_segments : int, optional
        Segments across the wedge in θ (default ``max(2, segments // 3)``: the wedge spans
        π minus the interior angle of G at c, usually about a right angle).

    Returns
    -------
    TriangleMesh
        (wedge_segments + 1)(segments + 1) vertices per vertex c, all at distance r from it.
    """
    c, n, w0, w1 = (_points(v, k) for v, k in ((c, "c"), (n, "n"), (w0, "w0"), (w1, "w1")))
    r = np.asarray(r, dtype=np.float64).reshape(-1)
    alpha = np.arccos(np.clip(np.einsum("ij,ij->i", w0, w1), -1.0, 1.0))
    m = max(2, segments // 3) if wedge_segments is None else int(wedge_segments)
    t = np.linspace(0.0, 1.0, m + 1)
    sin_a = np.sin(alpha)
    small = sin_a < 1e-6
    # Great-circle (slerp) weights; a vanishing wedge degenerates to w0.
    a0 = np.where(
        small[:, None],
        1.0 - t[None, :],
        np.sin((1.0 - t[None, :]) * alpha[:, None]) / np.where(small, 1.0, sin_a)[:, None],
    )
    a1 = np.where(
        small[:, None],
        t[None, :],
        np.sin(t[None, :] * alpha[:, None]) / np.where(small, 1.0, sin_a)[:, None],
    )
    d = a0[:, :, None] * w0[:, None, :] + a1[:, :, None] * w1[:, None, :]
    d, _ = unit_and_length(d)
    cos, sin = _half_circle(segments)
    ray = (
        cos[None, None, :, None] * n[:, None, None, :] + sin[None, None, :, None] * d[:, :, None, :]
    )
    vertices = (c[:, None, None, :] + r[:, None, None, None] * ray).reshape(c.shape[0], -1, 3)
    template = _grid_triangles(m + 1, segments + 1)
    idx = np.arange(c.shape[0]) if plane is None else np.asarray(plane)
    grid = vertices.reshape(c.shape[0], m + 1, segments + 1, 3)
    # The meridians at θ = 0 and 1 and the equator φ = π/2.
    wire = [grid[:, 0], grid[:, m], grid[:, :, segments // 2]]
    return _stack(vertices, template, idx, np.ones((m + 1) * (segments + 1), bool), wire)


def danger_zone_3d(
    origin: ArrayLike,
    edge_start: ArrayLike,
    edge_end: ArrayLike,
    far_start: ArrayLike,
    far_end: ArrayLike,
    n_hat: ArrayLike,
    radius: ArrayLike | None = None,
    segments: int = SEGMENTS,
) -> DangerZone3D:
    """D_N, D_L, D_R and D_V of n occlusion planes (eq. 5.1 with η = 1, fig. 5.3).

    Parameters
    ----------
    origin : (3,) float64
        Tracker (sensor) position x (m).
    edge_start, edge_end : (n, 3) float64
        B_e = (A, B) (m).
    far_start, far_end : (n, 3) float64
        A', B': the far ends of the lateral edges O_e (m).
    n_hat : (n, 3) float64
        Plane normals towards the visible side.
    radius : (n,) float64, optional
        r = D_safe (m); default the tracker's distance to the line of B_e
        (:func:`edge_distance`).
    segments : int
        Segments of a half circle.

    Returns
    -------
    DangerZone3D
        Planes with a zero-length edge or r = 0 are left out (their radius is NaN).
    """
    a, b = _points(edge_start, "edge_start"), _points(edge_end, "edge_end")
    a2, b2 = _points(far_start, "far_start"), _points(far_end, "far_end")
    n_hat = _points(n_hat, "n_hat")
    if not (a.shape == b.shape == a2.shape == b2.shape == n_hat.shape):
        raise ValueError(
            "edge_start, edge_end, far_start, far_end and n_hat must have the same shape (n, 3)"
        )
    r = (
        edge_distance(origin, a, b)
        if radius is None
        else np.asarray(radius, dtype=np.float64).reshape(-1)
    )
    if r.shape[0] != a.shape[0]:
        raise ValueError(f"radius must have shape ({a.shape[0]},), got {r.shape}")
    ok = (
        (np.linalg.norm(b - a, axis=1) > EPS)
        & (np.linalg.norm(a2 - a, axis=1) > EPS)
        & (np.linalg.norm(b2 - b, axis=1) > EPS)
        & np.isfinite(r)
        & (r > EPS)
    )
    idx = np.flatnonzero(ok)
    radius_out = np.where(ok, r, np.nan)
    if idx.shape[0] == 0:
        e = TriangleMesh.empty()
        return DangerZone3D(e, e, e, e, radius_out)
    a, b, a2, b2, r = a[idx], b[idx], a2[idx], b2[idx], r[idx]
    quad = np.stack([a, b, b2, a2], axis=1)
    n = plane_normal(quad, n_hat[idx])
    centre = quad.mean(axis=1)
    k = idx.shape[0]
    # The three edges' outward normals in one call: towards the tracker's side of B_e, and
    # outside of the lateral edges at A and at B.
    n3, centre3 = np.tile(n, (3, 1)), np.tile(centre, (3, 1))
    w = outward_normal(np.concatenate([a, a, b]), np.concatenate([b, a2, b2]), n3, centre3)
    w_be, w_lat = w[:k], w[k:]
    d_n = slab(quad, n, r, idx)
    # D_L: the half-cylinders about the lateral edges at A and at B, both in one call (the
    # pieces at A first); D_V: the wedges at A and at B alike.
    n2, r2, idx2 = n3[k:], np.concatenate([r, r]), np.concatenate([idx, idx])
    d_l = half_cylinder(
        np.concatenate([a, b]), np.concatenate([a2, b2]), n2, w_lat, r2, segments, idx2
    )
    d_r = half_cylinder(a, b, n, w_be, r, segments, idx)
    d_v = spherical_wedge(
        np.concatenate([a, b]), n2, np.tile(w_be, (2, 1)), w_lat, r2, segments, idx2
    )
    return DangerZone3D(d_n, d_l, d_r, d_v, radius_out)
