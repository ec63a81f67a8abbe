"""Range discontinuities of a laser scan (thesis 3.8 and 5.5.2).

Section 3.8 finds occlusion edges "by thresholding the range value change in adjacent data
points"; section 5.5.2 does the same on a 3-D scan to extract the occlusion planes G. Here
every pair of neighbouring rays of the range image is tested -- along elevation (rows) and
along azimuth (columns, wrapping around for a 360 deg scan).

Symbols
-------
N, r_n
    The near point and its range: the ray that hits the occluding obstacle.
F, r_f
    The far ray and its range (``inf`` for no return, counted as D_max in the thresholds).
N', F'
    The next points of the near and the far surface: N's neighbour on the side away from F,
    F's neighbour on the side away from N (past target rays and up to three dropouts).
D_max
    The maximum range.

A pair (N, F) of neighbouring rays is a discontinuity when

1. ``min(r_f, D_max) - r_n > max(jump_abs_tol, jump_rel_tol * r_n)`` (the threshold of
   section 3.8, scaled with range because neighbouring rays diverge), and
2. neither the near surface, extended past N along the line N' -> N, meets the far ray near
   r_f, nor the far surface, extended back past F along F' -> F, meets the near ray near
   r_n. This keeps a slanted surface -- the ground or a wall seen at a grazing angle, whose
   range grows quickly from ray to ray, or the ground running on behind a wall's shadow --
   from firing: its next ray lands where the surface predicts. Without N' and F' the first
   test decides alone.

Rays are classified as hits (finite, not target), no return (``inf``) and unknown (dropouts
``NaN`` and the target's own rays). A dropout is neither near nor far: a pair with a dropout
is never compared. The target is transparent: its rays are never near or far either, and the
rays on both sides of a run of target rays are compared with each other, so the target's own
hits create no occlusion plane while an obstacle edge just behind it is still found.

The rays come classified (:mod:`~aerial_vantage.perception.rays`), their neighbours from
:mod:`~aerial_vantage.perception.neighbours`, and the geometry of test 2 from
:mod:`~aerial_vantage.perception.continuity`.

Each discontinuity records its edge point: where the near surface (extended from N' to N when
that step is smooth) meets the half-pixel ray between N and F -- the obstacle edge lies
between the two rays and the midpoint halves the quantisation error.
:mod:`~aerial_vantage.perception.chains` chains these points into obstacle edges B_e. The
depth of an edge point is uncertain where the near surface is seen at a grazing angle (a
pixel spans ``r * pixel / sin(incidence)`` of it); the occlusion plane through the sensor
does not depend on that depth.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from aerial_vantage.numerics import TOL, norm
from aerial_vantage.perception.config import DEFAULT_CONFIG, PerceptionConfig
from aerial_vantage.perception.continuity import ray_landing, surfaces_meet_between
from aerial_vantage.perception.neighbours import (
    AXIS_CODES,
    TargetBridges,
    cells,
    neighbour_grid,
    seam,
    surface_neighbour,
    target_bridges,
)
from aerial_vantage.perception.rays import Rays


@dataclass(frozen=True, eq=False)
class Discontinuities:
    """m range discontinuities of one scan (structure of arrays).

    Attributes
    ----------
    rays : Rays
        The classified scan they were found in.
    near, far : (m, 2) intp
        (row, column) of the near ray N and of the far ray F (its neighbour, or the first
        ray past a run of target rays).
    direction : (m,) int8
        FAR_UP, FAR_DOWN, FAR_CCW or FAR_CW (:mod:`~aerial_vantage.perception.neighbours`):
        where F lies relative to N in the image.
    near_range, far_range : (m,) float64
        r_n and r_f (m); ``far_range`` is ``inf`` for no return.
    point : (m, 3) float64
        Edge point (m, world): the near surface at the half-pixel ray between N and F.
    near_direction, far_direction : (m, 3) float64
        Unit directions of the rays N and F.
    """

    rays: Rays
    near: NDArray[np.intp]
    far: NDArray[np.intp]
    direction: NDArray[np.int8]
    near_range: NDArray[np.float64]
    far_range: NDArray[np.float64]
    point: NDArray[np.float64]
    near_direction: NDArray[np.float64]
    far_direction: NDArray[np.float64]

    def __len__(self) -> int:
        return int(self.near.shape[0])

    @property
    def shape(self) -> tuple[int, int]:
        """(h, w) of the range image."""
        return self.rays.shape

    def near_mask(self) -> NDArray[np.bool_]:
        """(h, w) bool: rays on the near (occluding) side of some discontinuity."""
        mask = np.zeros(self.shape, dtype=bool)
        mask[self.near[:, 0], self.near[:, 1]] = True
        return mask


def range_jump(
    r_n: NDArray[np.float64] | float,
    r_f: NDArray[np.float64] | float,
    max_range: float,
    abs_tol: float,
    rel_tol: float,
) -> NDArray[np.bool_]:
    """The range threshold of section 3.8, scaled with range: test 1 of the module.

    ``min(r_f, D_max) - r_n > max(abs_tol, rel_tol * r_n)``: a change of range between
    adjacent readings above a threshold (sec. 3.8), which grows with r_n because
    neighbouring rays diverge.

    Parameters
    ----------
    r_n, r_f : (...) float64
        Near and far ranges (m); ``r_f`` may be ``inf`` (no return).
    max_range : float
        D_max (m).
    abs_tol, rel_tol : float
        Absolute (m) and relative thresholds.

    Returns
    -------
    (...) bool
    """
    r_n = np.asarray(r_n, dtype=np.float64)
    r_f = np.asarray(r_f, dtype=np.float64)
    return np.minimum(r_f, max_range) - r_n > np.maximum(abs_tol, rel_tol * r_n)


def _jump_pairs(
    r: NDArray[np.float64],
    no_return: NDArray[np.bool_],
    unknown: NDArray[np.bool_],
    max_range: float,
    bridges: TargetBridges | None,
    wraps: bool,
    config: PerceptionConfig,
) -> tuple[NDArray[np.intp], NDArray[np.int8]]:
    """Flat indices (2, n) (a, b) of the neighbouring rays that pass the range threshold
    (test 1 of the module), b following a along the image axis -- across a run of target
    rays if need be --, and the direction code (n,) of b as seen from a (FAR_UP, FAR_CCW):
    first the pairs along columns, then those along rows.

    The threshold compares effective ranges: hits as measured, no return as D_max, unknown
    rays (dropouts, target) NaN -- a NaN never passes it. ``bridges`` are the target's
    (:class:`~aerial_vantage.perception.neighbours.TargetBridges`), or None without a
    target. Call under ``np.errstate(invalid="ignore")`` (inf - inf: two no-returns).

    The vectorised form of :func:`aerial_vantage.perception.reference.jump_pairs` (the same
    pairs, tested): 0.56 ms on a 32,760-ray scan of ``urban_blocks`` against 1.5 s ray by
    ray.
    """
    h, w = r.shape
    n_rays = h * w
    if n_rays == 0:
        return np.zeros((2, 0), np.intp), np.zeros(0, np.int8)
    abs_tol, rel_tol = config.jump_abs_tol, config.jump_rel_tol
    flat = r.ravel()
    # Consecutive rays along an axis are w apart in the flat image along columns and 1 apart
    # along rows, where the pair from the end of one row to the start of the next is no
    # neighbour pair (its difference is zeroed). Over the whole image only the measured
    # |ra - rb| > abs_tol is tested, which every jump of the effective ranges passes (a no
    # return is farther than D_max, an unknown ray is never a jump); the full threshold then
    # on those few candidates. One axis at a time: each pass then stays in cache.
    d0 = np.subtract(flat[:-w], flat[w:])
    np.abs(d0, out=d0)
    a0 = (d0 > abs_tol).nonzero()[0]
    d1 = np.subtract(flat[:-1], flat[1:])
    d1[w - 1 :: w] = 0.0
    np.abs(d1, out=d1)
    a1 = (d1 > abs_tol).nonzero()[0]
    a_l, b_l = [a0], [a0 + w]
    n0 = a0.size
    if bridges is not None:
        # The target is transparent: compare the rays on either side of a run of its rays.
        fa, fb = bridges.pairs[0]
        a_l += [fa]
        b_l += [fb]
        n0 += fa.size
    a_l += [a1]
    b_l += [a1 + 1]
    if wraps:
        # The seam: column w-1 borders column 0.
        seam_a, seam_b = seam(h, w)
        a_l += [seam_a]
        b_l += [seam_b]
    if bridges is not None:
        fa, fb = bridges.pairs[1]
        a_l += [fa]
        b_l += [fb]
    ab = np.concatenate(a_l + b_l)
    n = ab.size // 2
    r_e = flat.take(ab)
    np.putmask(r_e, no_return.ravel().take(ab), max_range)
    np.putmask(r_e, unknown.ravel().take(ab), np.nan)
    ra, rb = r_e[:n], r_e[n:]
    # Test 1 with the nearer of the two as N. Two no-returns are both D_max: no jump; a NaN
    # fails it.
    jump = range_jump(np.minimum(ra, rb), np.maximum(ra, rb), max_range, abs_tol, rel_tol)
    rows = jump.nonzero()[0]
    code = AXIS_CODES.repeat((n0, n - n0))
    return ab.reshape(2, n).take(rows, axis=1), code.take(rows)


_FILL = np.array([1.0, 2.0, 1.0, 1.0])
"""Stand-in ranges (m) along the rays of a missing N', F', N and F."""


def find_discontinuities(rays: Rays, config: PerceptionConfig = DEFAULT_CONFIG) -> Discontinuities:
    """All range discontinuities of a scan with their near/far sides and edge points.

    Neighbouring rays are compared along rows and columns; the target's rays are passed
    over (up to ``config.target_bridge_max`` of them), so an obstacle edge right behind the
    target is still found, while a dropout ends the comparison.

    Parameters
    ----------
    rays : Rays
        The classified scan (:func:`~aerial_vantage.perception.rays.classify`); ``(h, w)``
        may be empty.
    config : PerceptionConfig
        Thresholds (``jump_abs_tol``, ``jump_rel_tol``, ``refine_limit``,
        ``target_bridge_max``, ``ground_height``, ``ground_tol``).

    Returns
    -------
    Discontinuities
        One entry per (near ray, far ray) pair passing both tests of the module docstring.
    """
    scan = rays.scan
    h, w = rays.shape
    D = float(scan.max_range)
    target_f = rays.target.ravel()
    target_rays = target_f.nonzero()[0]
    bridges = (
        target_bridges(target_rays, h, w, rays.wraps, config.target_bridge_max)
        if target_rays.size
        else None
    )
    grid = neighbour_grid(h, w, rays.wraps)
    column = grid.column  # the column of each ray: its origin
    rf = rays.ranges.ravel()
    origins_all = np.asarray(scan.origins, dtype=np.float64)
    dirs_all = np.asarray(scan.directions, dtype=np.float64).reshape(-1, 3)
    # inf - inf (two no-returns), inf * 0 and the like: NaN, which fails every test below;
    # a division by zero only where a test is masked out (:func:`ray_landing`).
    with np.errstate(divide="ignore", invalid="ignore"):
        # Test 1 along rows (axis 0: FAR_UP / FAR_DOWN), then along columns (FAR_CCW / FAR_CW).
        ab, direction = _jump_pairs(
            rays.ranges, rays.no_return, rays.unknown, D, bridges, rays.wraps, config
        )
        r_ab = rf.take(ab)
        a_near = r_ab[0] < r_ab[1]
        nf = np.where(a_near, ab, ab[::-1])  # (near, far)
        direction += ~a_near  # the far ray before the near one: FAR_DOWN, FAR_CW
        if config.ground_height is not None and a_near.size:
            # Decided by N and F alone, so first: the tests below then run on fewer pairs.
            off = _off_ground(ab, r_ab, origins_all[:, 2].take(column.take(ab)), dirs_all, config)
            if off is not None:
                nf, direction = nf.take(off, axis=1), direction.take(off)
        m = direction.size

        # N' and F': the next rays of the near and the far surface, away from each other
        # (N' one step from N against the direction code, F' one step from F along it) --
        # past target rays and a few dropouts. Both sides in one call.
        nb, has = surface_neighbour(
            nf.ravel(),
            np.concatenate([direction ^ 1, direction]),
            grid,
            bridges,
            target_f,
            rays.unknown.ravel(),
            rays.hit.ravel(),
        )
        has = has.reshape(2, m)
        has_prev, has_next = has

        # The rays of N', F', N, F (four blocks of m, gathered at once) and their points
        # p_p, p_q, p_n, p_f. A missing N' is put one metre in front of N along its ray, a
        # missing F' (or F without a return) at 2 and 1 m along its ray: their tests below
        # are masked out.
        ray = np.concatenate([nb, nf.ravel()])
        origins = origins_all.take(column.take(ray), axis=0).reshape(4, m, 3)
        dirs = dirs_all.take(ray, axis=0).reshape(4, m, 3)
        ranges = rf.take(ray).reshape(4, m)
        has_next &= np.isfinite(ranges[3])
        given = np.concatenate([has.ravel(), np.ones(m, dtype=bool), has_next])
        scale = np.where(given, ranges.ravel(), _FILL.repeat(m)).reshape(4, m)
        points = scale[..., None] * dirs
        points += origins
        if not has_prev.all():
            np.copyto(points[0], points[2] - dirs[2], where=~has_prev[:, None])

        kept = _surface_breaks(points, origins, dirs, ranges, has, D, config).nonzero()[0]
        r_p, _, r_n, r_f = ranges.take(kept, axis=1)
        p_p, _, p_n = points[:3].take(kept, axis=1)
        o_n = origins[2].take(kept, axis=0)
        d_n, d_f = dirs[2:].take(kept, axis=1)
        point = _edge_point(p_p, p_n, o_n, d_n, d_f, r_p, r_n, r_f, has_prev.take(kept), D, config)

    near, far = cells(h, w).take(nf.take(kept, axis=1), axis=0)  # (row, column) of N and F
    return Discontinuities(
        rays=rays,
        near=near,
        far=far,
        direction=direction.take(kept),
        near_range=r_n,
        far_range=r_f,
        point=point,
        near_direction=d_n,
        far_direction=d_f,
    )


def _off_ground(
    ab: NDArray[np.intp],
    r_ab: NDArray[np.float64],
    z0: NDArray[np.float64],
    dirs: NDArray[np.float64],
    config: PerceptionConfig,
) -> NDArray[np.intp] | None:
    """The pairs (positions in ``ab`` (2, n), flat rays with ranges ``r_ab`` and origin
    heights ``z0``) that do not both end on the ground plane, or None for all of them.

    Two neighbouring rays that both reach the ground see one continuous surface (a plane
    has no occluding edge between them), however far apart their ranges."""
    assert config.ground_height is not None  # the caller asks only with a ground plane
    i_z = ab * 3
    i_z += 2  # the z component in the flat (h w 3) directions
    z = dirs.ravel().take(i_z)
    z *= r_ab  # a no-return gives inf or NaN: not ground
    z += z0
    z -= config.ground_height
    np.abs(z, out=z)
    on_ground = z <= config.ground_tol
    off = ~(on_ground[0] & on_ground[1])
    return None if off.all() else off.nonzero()[0]


def _surface_breaks(
    points: NDArray[np.float64],
    origins: NDArray[np.float64],
    dirs: NDArray[np.float64],
    ranges: NDArray[np.float64],
    has: NDArray[np.bool_],
    max_range: float,
    config: PerceptionConfig,
) -> NDArray[np.bool_]:
    """Test 2 of the module on m pairs (N, F): (m,) True where neither surface runs on.

    Does the near surface, extended past N, land on the far ray where F was measured -- or
    the far surface, extended back past F, land on N -- or do the two meet between the
    rays? Then the surface is continuous (seen at a grazing angle, running on behind a
    shadow, or folding at a concave corner) and N is no edge.

    ``points``, ``origins``, ``dirs`` (4, m, 3) and ``ranges`` (4, m) are those of N', F',
    N and F; ``has`` (2, m) whether N' and F' exist (F' only where F is a hit)."""
    r_n = ranges[2]
    tol = np.maximum(config.jump_abs_tol, config.jump_rel_tol * r_n)
    # Both landings in one call: (N' -> N onto the ray of F; F' -> F onto the ray of N), the
    # rays (F, N) the blocks 3 and 2 backwards.
    s_fn = ray_landing(points[:2], points[2:], origins[3:1:-1], dirs[3:1:-1])
    # |min(s_f, D) - min(r_f, D)| and |s_n - r_n| (inf leaves s_n and r_n as they are).
    lim = np.array([[max_range], [np.inf]])
    miss = np.minimum(s_fn, lim)
    miss -= np.minimum(ranges[3:1:-1], lim)
    np.abs(miss, out=miss)
    lands = miss <= tol
    lands &= has  # forward (from N'), backward (from F')
    keep = ~(lands[0] | lands[1])
    both = (keep & has[0] & has[1]).nonzero()[0]
    if both.size:
        pts = points.take(both, axis=1)
        keep[both] = ~surfaces_meet_between(
            pts[:2],
            pts[2:],
            origins[2].take(both, axis=0),
            dirs[2:].take(both, axis=1),
            tol.take(both),
        )
    return keep


def _edge_point(
    p_p: NDArray[np.float64],
    p_n: NDArray[np.float64],
    o_n: NDArray[np.float64],
    d_n: NDArray[np.float64],
    d_f: NDArray[np.float64],
    r_p: NDArray[np.float64],
    r_n: NDArray[np.float64],
    r_f: NDArray[np.float64],
    has_prev: NDArray[np.bool_],
    max_range: float,
    config: PerceptionConfig,
) -> NDArray[np.float64]:
    """Edge points (m, 3): the near surface N' -> N on the half-pixel ray between N and F
    (from N's origin ``o_n``), where it runs on smoothly from N' to N (no range jump
    between them); else at r_n along that ray. Within ``refine_limit`` of r_n and never
    beyond r_f. Call under ``np.errstate(divide="ignore", invalid="ignore")``."""
    d_m = d_n + d_f
    d_m /= np.maximum(norm(d_m), TOL.ray_sum)[:, None]
    s_m = ray_landing(p_p, p_n, o_n, d_m)
    smooth = ~range_jump(
        np.minimum(r_p, r_n),
        np.maximum(r_p, r_n),
        max_range,
        config.jump_abs_tol,
        config.jump_rel_tol,
    )
    smooth &= has_prev
    smooth &= np.isfinite(s_m)
    s_m = np.where(smooth, s_m, r_n)
    s_m = s_m.clip(r_n * (1.0 - config.refine_limit), r_n * (1.0 + config.refine_limit))
    np.minimum(s_m, r_f, out=s_m)
    point = s_m[:, None] * d_m
    point += o_n
    return point
