"""The range surface and the obstacle points of a scan (thesis 5.1.2, 5.3.2, 3.6.2).

The free surfaces of the visibility region V are occlusion surfaces and range surfaces
(section 5.1.2): the range surface is the part of the sensing sphere of radius D_max seen
without a return; with a limited field of view, V is also bounded by the FoV limits
[theta_min, theta_max] (section 3.1.1). Obstacle avoidance (section 3.6.2, and 3.8, where
the constraint is applied "to the data points directly") needs the obstacle returns, here
downsampled on a voxel grid.
"""

from __future__ import annotations

import functools

import numpy as np
from numpy.typing import NDArray

from aerial_vantage.numerics import TOL
from aerial_vantage.perception.config import DEFAULT_CONFIG, PerceptionConfig
from aerial_vantage.perception.rays import Rays
from aerial_vantage.perception.scene import RangeSurface


def wrap_angle(a: NDArray[np.float64] | float) -> NDArray[np.float64]:
    """Angles (rad) wrapped to [-pi, pi)."""
    return (np.asarray(a, dtype=np.float64) + np.pi) % (2.0 * np.pi) - np.pi


def fov_bounds(heading: float, fov: float) -> NDArray[np.float64]:
    """World azimuths (rad) of the right and left FoV limits, ``heading -/+ fov / 2``.

    Returns
    -------
    (2,) float64
        [right, left] wrapped to [-pi, pi); NaN for an omnidirectional sensor
        (``fov >= 2 pi``).
    """
    if fov >= 2.0 * np.pi - TOL.full_circle:
        return np.full(2, np.nan)
    return wrap_angle(np.array([heading - fov / 2.0, heading + fov / 2.0]))


def range_surface(rays: Rays, config: PerceptionConfig = DEFAULT_CONFIG) -> RangeSurface:
    """The no-return part of the scan (section 5.3.2) and its FoV limits.

    Parameters
    ----------
    rays : Rays
        The classified scan.
    config : PerceptionConfig
        ``direction_stride``: the directions kept are those of every ``stride``-th row and
        column.

    Returns
    -------
    RangeSurface
        ``coverage`` is the fraction of all rays with no return (0.0 for an empty scan);
        dropouts and target rays are not no-return.
    """
    scan, no_return = rays.scan, rays.no_return
    k = config.direction_stride
    h, w = no_return.shape
    # The kept cells of the strided grid in row-major order, their rows taken from the flat
    # directions: several times faster than a boolean index of the strided view.
    ray, _ = _stride_grid(h, w, k)
    flat = ray.take(no_return[::k, ::k].ravel().nonzero()[0])
    dirs = np.asarray(scan.directions, dtype=np.float64).reshape(-1, 3).take(flat, axis=0)
    coverage = float(np.count_nonzero(no_return)) / no_return.size if no_return.size else 0.0
    return RangeSurface(
        mask=no_return,
        directions=dirs.reshape(-1, 3),
        coverage=coverage,
        max_range=float(scan.max_range),
        fov=float(scan.fov),
        fov_bounds=fov_bounds(float(scan.heading), float(scan.fov)),
    )


def voxel_keys(points: NDArray[np.float64], voxel: float) -> NDArray[np.int64]:
    """The voxel of each point as one integer key (equal keys: the same voxel).

    Parameters
    ----------
    points : (n, 3) float64
        Finite points (m), n > 0.
    voxel : float
        Voxel edge (m), > 0.

    Returns
    -------
    (n,) int64
        Row-major index of the point's voxel in the points' bounding grid of voxels.
    """
    q = points / voxel
    np.floor(q, out=q)
    # As (3, n), one row per axis: the reductions and the key then run over contiguous rows
    # (an axis-0 reduction of an (n, 3) array is slow).
    q = q.T.astype(np.int64, order="C")
    q -= q.min(axis=1, keepdims=True)
    q0, q1, q2 = q
    n1, n2 = (int(x) + 1 for x in q[1:].max(axis=1))
    key = q0 * n1
    key += q1
    key *= n2
    key += q2
    return key


def check_voxel_input(points: NDArray[np.float64], voxel: float) -> NDArray[np.float64]:
    """``points`` as an (n, 3) float64 array; ``ValueError`` for another shape or a voxel
    edge that is not > 0."""
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"voxel_downsample: points must have shape (n, 3), got {p.shape}")
    if not voxel > 0:
        raise ValueError(f"voxel_downsample: voxel must be > 0, got {voxel!r}")
    return p


def voxel_downsample(points: NDArray[np.float64], voxel: float) -> NDArray[np.float64]:
    """One point per occupied voxel, with a 1-D voxel key (:func:`voxel_keys`).

    Parameters
    ----------
    points : (n, 3) float64
        Points (m).
    voxel : float
        Voxel edge (m), > 0.

    Returns
    -------
    (k, 3) float64
        The kept points, ordered by voxel key.
    """
    p = check_voxel_input(points, voxel)
    if p.shape[0] == 0:
        return p.copy()
    key = voxel_keys(p, voxel)
    # np.unique(key, return_index=True) by one sort: several times faster than np.unique on
    # numpy 2.4 for the scan's few thousand keys.
    order = key.argsort()
    ks = key.take(order)
    first = np.empty(ks.size, dtype=bool)
    first[0] = True
    np.not_equal(ks[1:], ks[:-1], out=first[1:])
    return p.take(order.compress(first), axis=0)


@functools.lru_cache(maxsize=8)
def _stride_grid(h: int, w: int, k: int) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Flat index and column (both (n,) intp, read-only) of each ray of every ``k``-th row
    and column of an (h, w) image, in row-major order (cached per grid)."""
    i, j = np.meshgrid(np.arange(0, h, k), np.arange(0, w, k), indexing="ij")
    ray, column = (i * w + j).ravel(), j.ravel()
    for x in (ray, column):
        x.flags.writeable = False
    return ray, column


def obstacle_points(rays: Rays, config: PerceptionConfig = DEFAULT_CONFIG) -> NDArray[np.float64]:
    """Downsampled obstacle returns for clearance constraints (section 3.6.2).

    Every ``obstacle_stride``-th row and column of non-target hits, one per voxel of
    ``voxel_size``, at most ``max_obstacle_points`` (a regular subsample above that).

    Parameters
    ----------
    rays : Rays
        The classified scan.
    config : PerceptionConfig
        ``obstacle_stride``, ``voxel_size``, ``max_obstacle_points``.

    Returns
    -------
    (m, 3) float64
        World points (m).
    """
    scan, hit = rays.scan, rays.hit
    k = config.obstacle_stride
    h, w = hit.shape
    # The kept cells of the strided grid in row-major order (a flat nonzero on a contiguous
    # copy: several times faster than a 2-D nonzero of the strided view).
    cells = hit[::k, ::k].ravel().nonzero()[0]
    if cells.size == 0:
        return np.zeros((0, 3))
    ray, column = _stride_grid(h, w, k)
    flat = ray.take(cells)
    r = rays.ranges.ravel().take(flat)
    # np.take: several times faster than fancy indexing for rows of an (n, 3) array.
    d = np.asarray(scan.directions, dtype=np.float64).reshape(-1, 3).take(flat, axis=0)
    # r repeated per component: a product with r[:, None] runs NumPy's inner loop once per
    # row of three.
    p = r.repeat(3).reshape(-1, 3) * d
    p += np.asarray(scan.origins, dtype=np.float64).take(column.take(cells), axis=0)
    p = voxel_downsample(p, config.voxel_size)
    if p.shape[0] > config.max_obstacle_points:
        p = p[np.linspace(0, p.shape[0] - 1, config.max_obstacle_points).astype(np.intp)]
    return p
