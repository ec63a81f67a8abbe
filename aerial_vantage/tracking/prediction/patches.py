"""The angular range an occlusion plane's gap zone subtends at the target (thesis section
5.4, fig. 5.11b; gap zones of eq. 3.21), and the target's distance to each patch.

Patches seen edge-on (the target near the plane of G) subtend almost no angle although the
target may well slip through them; as in eq. 3.21 each plane is widened into its gap zone,
the patch thickened by ±δ along its normal. The range a patch subtends is the (θ, φ)
bounding box of its corners, the point of B_e nearest the target and their ±δ offsets (a
box that contains a pole of the sphere spans all azimuths): a documented, deliberate
approximation.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from aerial_vantage.numerics import TOL, cross, dot
from aerial_vantage.perception.scene import OcclusionPlanes

_TWO_PI = 2.0 * np.pi


def _patch_points(
    planes: OcclusionPlanes, q: NDArray[np.float64], delta: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The patch's corners (edge_start, edge_end, far_end, far_start) and the point of B_e
    nearest q, (5, n, 3), and those points offset by +δ and then -δ along n_hat, (10, n, 3).

    The nearest point of B_e stands in for the side where the patch comes closest to the
    target, where its angular extent peaks between the corners. Points come first so that
    the reductions over them run over whole rows.
    """
    a, b = planes.edge_start, planes.edge_end
    ab = b - a
    s = dot(q - a, ab) / np.maximum(dot(ab, ab), TOL.length**2)
    nearest = a + s.clip(0.0, 1.0)[:, None] * ab
    pts = np.concatenate([a, b, planes.far_end, planes.far_start, nearest]).reshape(5, *a.shape)
    off = delta * planes.n_hat
    out = np.empty((10, *a.shape))
    np.add(pts, off, out=out[:5])
    np.subtract(pts, off, out=out[5:])
    return pts, out


POLE_MARGIN = 0.01
"""Margin (m) of the pole test's (x, y) pre-check, far above the rounding of the edge test."""


def _pole_crossing(
    planes: OcclusionPlanes,
    q: NDArray[np.float64],
    rows: NDArray[np.intp] | None = None,
    quad: NDArray[np.float64] | None = None,
) -> NDArray[np.int8]:
    """(n,) int8: +1 if the ray q + t z (t > 0) crosses the patch, -1 for t < 0, else 0;
    for the planes ``rows`` only if given (without copying the other fields). ``quad``
    (m, 4, 3): the corners of these patches (edge_start, edge_end, far_end, far_start), if
    already gathered.

    The edge test (:func:`_pole_test`) works on the patch projected along n̂ onto the plane
    through edge_start, which the vertical line through q meets at one point. It runs only
    where q's (x, y) lies within :data:`POLE_MARGIN` of the (x, y) bounds of the projected
    corners: elsewhere that point lies outside the patch.
    """
    pick = (lambda x: x) if rows is None else (lambda x: x[rows])
    n = pick(planes.n_hat)
    if quad is None:
        quad = np.stack(
            [
                pick(planes.edge_start),
                pick(planes.edge_end),
                pick(planes.far_end),
                pick(planes.far_start),
            ],
            axis=1,
        )
    rel = quad - q
    depth = np.einsum("mkj,mj->mk", rel - rel[:, :1], n)  # corners' offsets along n̂
    xy = rel[..., :2] - depth[..., None] * n[:, None, :2]  # projected corners' (x, y) - q's
    near = ((xy.min(axis=1) <= POLE_MARGIN) & (xy.max(axis=1) >= -POLE_MARGIN)).all(axis=1)
    pole = np.zeros(n.shape[0], dtype=np.int8)
    test = near.nonzero()[0]
    if test.size:
        pole[test] = _pole_test(n[test], quad[test], q)
    return pole


def _pole_test(
    n: NDArray[np.float64], quad: NDArray[np.float64], q: NDArray[np.float64]
) -> NDArray[np.int8]:
    """The edge test of :func:`_pole_crossing` for patches with normals n (m, 3) and corners
    quad (m, 4, 3): where the vertical line through q meets each patch's plane, and whether
    that point lies on the inner side of all four edges."""
    start = quad[:, 0]
    nz = n[:, 2]
    crosses = np.abs(nz) > TOL.vertical  # a vertical plane never meets the vertical line
    t = dot(start - q, n) / np.where(crosses, nz, 1.0)
    hit = np.repeat(q[None, :], t.shape[0], axis=0)  # q + t ẑ (rows of non-finite t are unused)
    hit[:, 2] += t
    edges = quad[:, [1, 2, 3, 0]] - quad
    side = np.einsum("ij,ikj->ik", n, cross(edges, hit[:, None, :] - quad))
    inside = (side >= 0.0).all(axis=1) | (side <= 0.0).all(axis=1)
    ok = inside & crosses & np.isfinite(t)
    return np.where(ok, np.sign(t), 0).astype(np.int8)


def patch_angles(planes: OcclusionPlanes, target: ArrayLike, delta: float) -> tuple[NDArray, ...]:
    """The (θ, φ) box each plane's gap zone subtends at the target (fig. 5.11b).

    Parameters
    ----------
    planes : OcclusionPlanes
        n planes; the patch of plane i is the quadrilateral edge_start, edge_end, far_end,
        far_start.
    target : (3,) float64
        Target position q (m).
    delta : float
        Gap-zone half-width δ (m), eq. 3.21.

    Returns
    -------
    theta1, theta2, phi1, phi2 : (n,) float64
        Azimuth limits (θ2 - θ1 in [0, 2π]) and zenith limits (0 <= φ1 <= φ2 <= π), rad.
    """
    q = np.asarray(target, dtype=np.float64)
    if q.shape != (3,):
        raise ValueError(f"target must have shape (3,), got {q.shape}")
    theta, phi = _patch_boxes(planes, q, delta)
    return theta[0], theta[1], phi[0], phi[1]


def _patch_boxes(
    planes: OcclusionPlanes, q: NDArray[np.float64], delta: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """:func:`patch_angles` of a (3,) float64 q, its bounds stacked: θ = (θ1, θ2) and
    φ = (φ1, φ2), each (2, n) float64."""
    corners, points = _patch_points(planes, q, delta)
    rel = points - q  # (10, n, 3)
    x, y = rel[..., 0], rel[..., 1]
    # the points' azimuths relative to the centre's and their zeniths side by side, so that
    # one reduction each gives the lower and the upper bounds of both
    angles = np.empty((2, *x.shape))
    theta = np.arctan2(y, x)
    np.arctan2(np.hypot(x, y), rel[..., 2], out=angles[1])  # φ
    centre = rel.sum(axis=0)
    theta_c = np.arctan2(centre[:, 1], centre[:, 0])
    theta -= theta_c
    theta += np.pi
    np.subtract(np.mod(theta, _TWO_PI, out=theta), np.pi, out=angles[0])
    bounds = np.empty((2, 2, theta_c.shape[0]))  # [lower, upper][θ - θ_c, φ]
    np.minimum.reduce(angles, axis=1, out=bounds[0])
    np.maximum.reduce(angles, axis=1, out=bounds[1])
    theta = theta_c + bounds[:, 0]
    phi = bounds[:, 1]
    # a patch around a pole of the target's sphere spans wide azimuths; test only those
    wide = (theta[1] - theta[0] > 0.5 * np.pi).nonzero()[0]
    if wide.size:
        pole = np.zeros(theta_c.shape, dtype=np.int8)
        pole[wide] = _pole_crossing(planes, q, wide, corners[:4, wide].swapaxes(0, 1))
        if np.count_nonzero(pole):
            full = pole != 0
            theta = np.where(full, [[-np.pi], [np.pi]], theta)
            phi = np.stack([np.where(pole > 0, 0.0, phi[0]), np.where(pole < 0, np.pi, phi[1])])
    return theta, phi


def patch_distance(planes: OcclusionPlanes, target: ArrayLike) -> NDArray[np.float64]:
    """(n,) float64: shortest distance (m) from the target to each plane's patch (quadrilateral)."""
    q = np.asarray(target, dtype=np.float64)
    quad = np.stack([planes.edge_start, planes.edge_end, planes.far_end, planes.far_start], axis=1)
    n = planes.n_hat
    h = dot(q - planes.edge_start, n)
    foot = q[None, :] - h[:, None] * n
    edges = np.roll(quad, -1, axis=1) - quad
    side = np.einsum("ij,ikj->ik", n, cross(edges, foot[:, None, :] - quad))
    inside = np.all(side >= 0, axis=1) | np.all(side <= 0, axis=1)
    w = q[None, None, :] - quad
    ee = np.maximum(np.einsum("ikj,ikj->ik", edges, edges), TOL.length**2)
    s = np.clip(np.einsum("ikj,ikj->ik", w, edges) / ee, 0.0, 1.0)
    gap = w - s[..., None] * edges
    seg = np.sqrt(np.einsum("nkj,nkj->nk", gap, gap).min(axis=1))
    return np.where(inside, np.abs(h), seg)
