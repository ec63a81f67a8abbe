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

Each discontinuity records its edge point: where the near surface (extended from N' to N when
that step is smooth) meets the half-pixel ray between N and F -- the obstacle edge lies
between the two rays and the midpoint halves the quantisation error. :mod:`planes` chains
these points into obstacle edges B_e. The depth of an edge point is uncertain where the near
surface is seen at a grazing angle (a pixel spans ``r * pixel / sin(incidence)`` of it); the
occlusion plane through the sensor does not depend on that depth.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from aerial_vantage.perception.config import DEFAULT_CONFIG, PerceptionConfig
from aerial_vantage.sensing.scan import RangeScan

FAR_UP = 0
"""The far ray is the next row (higher elevation)."""
FAR_DOWN = 1
"""The far ray is the previous row (lower elevation)."""
FAR_CCW = 2
"""The far ray is the next column (counter-clockwise)."""
FAR_CW = 3
"""The far ray is the previous column (clockwise)."""
_MAX_DROPOUT_STEPS = 3
"""Dropouts passed over on the way from N to N'."""
FAR_STEP = np.array([[1, 0], [-1, 0], [0, 1], [0, -1]], dtype=np.intp)
"""(row, column) step from N to F for each far direction code."""


@dataclass(frozen=True, eq=False)
class Discontinuities:
    """m range discontinuities of one scan (structure of arrays).

    Attributes
    ----------
    shape : (h, w)
        Shape of the range image.
    wraps : bool
        True when the azimuth columns close the full circle (column w-1 neighbours column 0).
    near, far : (m, 2) intp
        (row, column) of the near ray N and of the far ray F (its neighbour, or the first
        ray past a run of target rays).
    direction : (m,) int8
        FAR_UP, FAR_DOWN, FAR_CCW or FAR_CW: where F lies relative to N in the image.
    near_range, far_range : (m,) float64
        r_n and r_f (m); ``far_range`` is ``inf`` for no return.
    point : (m, 3) float64
        Edge point (m, world): the near surface at the half-pixel ray between N and F.
    near_direction, far_direction : (m, 3) float64
        Unit directions of the rays N and F.
    hit : (h, w) bool
        Rays with a (non-target) return.
    unknown : (h, w) bool
        Rays that are neither a hit nor a no-return: dropouts and target rays.
    """

    shape: tuple[int, int]
    wraps: bool
    near: NDArray[np.intp]
    far: NDArray[np.intp]
    direction: NDArray[np.int8]
    near_range: NDArray[np.float64]
    far_range: NDArray[np.float64]
    point: NDArray[np.float64]
    near_direction: NDArray[np.float64]
    far_direction: NDArray[np.float64]
    hit: NDArray[np.bool_]
    unknown: NDArray[np.bool_]

    def __len__(self) -> int:
        return int(self.near.shape[0])

    def near_masks(self) -> NDArray[np.bool_]:
        """(4, h, w) bool: near rays, one layer per far direction code."""
        mask = np.zeros((4, *self.shape), dtype=bool)
        mask[self.direction, self.near[:, 0], self.near[:, 1]] = True
        return mask

    def near_mask(self) -> NDArray[np.bool_]:
        """(h, w) bool: rays on the near (occluding) side of some discontinuity."""
        mask = np.zeros(self.shape, dtype=bool)
        mask[self.near[:, 0], self.near[:, 1]] = True
        return mask

    def far_mask(self) -> NDArray[np.bool_]:
        """(h, w) bool: rays on the far side of some discontinuity."""
        mask = np.zeros(self.shape, dtype=bool)
        mask[self.far[:, 0], self.far[:, 1]] = True
        return mask


def ray_states(scan: RangeScan) -> tuple[NDArray[np.bool_], NDArray[np.bool_], NDArray[np.bool_]]:
    """Classify the rays of ``scan``.

    Returns
    -------
    hit, no_return, unknown : (h, w) bool
        Finite non-target ranges; ``inf`` non-target ranges; everything else (``NaN``
        dropouts and the target's rays).
    """
    r = np.asarray(scan.ranges, dtype=np.float64)
    target = np.asarray(scan.target_mask, dtype=bool)
    other = ~target
    hit = np.isfinite(r)
    hit &= other
    no_return = r == np.inf
    no_return &= other
    unknown = hit | no_return
    np.logical_not(unknown, out=unknown)
    return hit, no_return, unknown


def wraps_around(scan: RangeScan) -> bool:
    """True when the scan's azimuth columns close the circle (column w-1 borders column 0).

    The FoV must be 2*pi and the angle from the last column back to the first must be one
    (mean) azimuth step, within half a step.
    """
    az = np.asarray(scan.azimuths, dtype=np.float64)
    if az.size < 3 or scan.fov < 2.0 * np.pi - 1e-6:
        return False
    span = float(az[-1]) - float(az[0])
    step = span / (az.size - 1)
    closing = 2.0 * np.pi - span
    return step > 0 and abs(closing - step) < 0.5 * step


def _dot(u: NDArray[np.float64], v: NDArray[np.float64]) -> NDArray[np.float64]:
    """Row-wise dot products (..., m) float64 of two broadcastable (..., m, 3) float64 stacks.

    Summed as ``(x + z) + y``, the order of NumPy's ``einsum("ij,ij->i")`` (its SIMD
    reduction of three lanes), in a fraction of its time on these few-thousand-row arrays:
    one product over the whole stack, then two sums of its strided columns. Stacking
    several dot products that share an operand into one call saves calls on small stacks
    (on large ones the stacked product's temporary costs more in cache than the calls
    save). An exact zero may come out as -0.0 where einsum gives +0.0; the callers only
    compare the results with zero or divide them, so neither changes an answer.
    """
    x = u * v
    s = x[..., 0] + x[..., 2]
    s += x[..., 1]
    return s


def _rows(x: NDArray[np.float64]) -> NDArray[np.float64]:
    """``x`` (...) float64 repeated along a new last axis of 3: (..., 3) float64.

    A product of a (..., 3) array with ``x[..., None]`` runs NumPy's inner loop once per
    row of three; with this copy it runs once over the whole array, several times faster
    at these sizes (same values).
    """
    return x.repeat(3).reshape(*x.shape, 3)


def range_jump(
    r_n: NDArray[np.float64],
    r_f: NDArray[np.float64],
    max_range: float,
    abs_tol: float,
    rel_tol: float,
) -> NDArray[np.bool_]:
    """The range threshold of section 3.8, scaled with range.

    ``min(r_f, D_max) - r_n > max(abs_tol, rel_tol * r_n)``.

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


def line_ray_range(
    p_prev: NDArray[np.float64],
    p_near: NDArray[np.float64],
    origin: NDArray[np.float64],
    direction: NDArray[np.float64],
) -> NDArray[np.float64]:
    """Range along a ray at which the line p_prev -> p_near, extended past p_near, meets it.

    The two lines' closest approach (they are coplanar for rays of one column and nearly so
    for neighbouring columns).

    Parameters
    ----------
    p_prev, p_near : (m, 3) float64
        Two points of the near surface, N' and N (m).
    origin : (m, 3) float64
        Ray origins (m).
    direction : (m, 3) float64
        Unit ray directions.

    Returns
    -------
    (m,) float64
        The range s (m), ``inf`` where the extended line does not reach the ray in front of
        the origin (parallel, or meeting it only behind N or behind the origin).
    """
    p_prev = np.asarray(p_prev, dtype=np.float64)
    p_near = np.asarray(p_near, dtype=np.float64)
    origin = np.asarray(origin, dtype=np.float64)
    direction = np.asarray(direction, dtype=np.float64)
    for name, x in (
        ("p_prev", p_prev),
        ("p_near", p_near),
        ("origin", origin),
        ("direction", direction),
    ):
        if x.ndim != 2 or x.shape[1] != 3 or x.shape[0] != p_near.shape[0]:
            raise ValueError(f"line_ray_range: {name} must have shape (m, 3), got {x.shape}")
    with np.errstate(divide="ignore", invalid="ignore"):
        return _line_ray_range(p_prev, p_near, origin, direction)


def _line_ray_range(
    p_prev: NDArray[np.float64],
    p_near: NDArray[np.float64],
    origin: NDArray[np.float64],
    direction: NDArray[np.float64],
) -> NDArray[np.float64]:
    """:func:`line_ray_range` on arrays already checked, or on stacks (..., m, 3) of them
    (giving (..., m)); call it under ``np.errstate(divide="ignore", invalid="ignore")``."""
    u = p_near - p_prev
    w0 = p_near - origin
    a = _dot(u, u)
    b = _dot(u, direction)
    d = _dot(u, w0)
    e = _dot(direction, w0)
    den = a - b * b
    ok = den > 1e-9 * np.maximum(a, 1e-300)
    # Where not ``ok`` (parallel) the quotients are meaningless, or inf or NaN: masked out.
    t = b * e
    t -= d
    t /= den
    s = a * e
    s -= b * d
    s /= den
    ok &= t >= 0.0
    ok &= s > 0.0
    np.logical_not(ok, out=ok)
    np.putmask(s, ok, np.inf)
    return s


def surfaces_meet_between(
    p_outer: NDArray[np.float64],
    p_inner: NDArray[np.float64],
    origin: NDArray[np.float64],
    d_inner: NDArray[np.float64],
    tol: NDArray[np.float64],
) -> NDArray[np.bool_]:
    """Whether the near surface N' -> N, extended past N, and the far surface F' -> F,
    extended back past F, meet between the rays of N and F: a concave corner (a building's
    foot on the ground seen obliquely), not an occlusion.

    The two sides come as stacks: each surface's two points in one call.

    Parameters
    ----------
    p_outer : (2, m, 3) float64
        N' and F' (m).
    p_inner : (2, m, 3) float64
        N and F (m).
    origin : (m, 3) float64
        Ray origin of N (m).
    d_inner : (2, m, 3) float64
        Unit directions of the rays of N and F.
    tol : (m,) float64
        Largest gap (m) between the two lines that still counts as meeting.

    Returns
    -------
    (m,) bool
    """
    # The lines p = N + t u and q = F + s v, u = N - N' and v = F - F', and w0 = N - F in one
    # stack: u and v against all three in one call (v.u is u.v).
    uvw = np.empty((3, *origin.shape))
    np.subtract(p_inner, p_outer, out=uvw[:2])
    np.subtract(p_inner[0], p_inner[1], out=uvw[2])
    dots = _dot(uvw[:2, None], uvw)  # (u.u, u.v, u.w0), (v.u, v.v, v.w0)
    (a, b, d), (_, c, e) = dots
    ac = a * c
    den = ac - b * b
    ok = den > 1e-9 * np.maximum(ac, 1e-300)
    safe = np.where(ok, den, 1.0)
    # (t, s) = ((b, a) e - (c, b) d) / den, the closest points: (b, a) and (c, b) are rows
    # of the dot products in the order (a, b, d, b, c, e).
    rows = dots.reshape(6, -1)
    ts = rows[1::-1] * e
    ts -= rows[4:0:-3] * d
    ts /= safe
    pq = _rows(ts) * uvw[:2]
    pq += p_inner  # p, q
    p, q = pq
    p_q = p - q
    gap = np.sqrt(_dot(p_q, p_q))
    x = 0.5 * (p + q) - origin
    # x lies in the wedge between the two rays: x = alpha d_near + beta d_far (plus an
    # out-of-plane part) with alpha, beta >= 0, i.e. x.d_near - c x.d_far and x.d_far -
    # c x.d_near are both >= 0.
    c = _dot(d_inner[0], d_inner[1])
    x_d = _dot(x, d_inner)
    x_d -= c * x_d[::-1]
    meet = x_d >= 0
    meet &= ts >= 0
    meet = meet[0] & meet[1]
    meet &= ok
    meet &= gap <= tol
    return meet


class _TargetBridges(NamedTuple):
    """How the comparisons pass over the target's rays (it is transparent)."""

    rays: NDArray[np.intp]
    """(t,) the target's rays, flat indices, sorted."""
    land: NDArray[np.intp]
    """(4, t) for each direction code (FAR_UP ... FAR_CW) and target ray: the ray past the
    run of target rays that a step in that direction enters at this ray (the run's first
    ray stepping forward, FAR_UP / FAR_CCW, its last stepping backward); -1 where no step
    enters there, where nothing lies past the run, or where the run is longer than the
    bridge limit."""
    pairs: tuple[tuple[NDArray[np.intp], NDArray[np.intp]], ...]
    """Per axis (0: within columns, 1: within rows) the rays (before, after) on either side
    of each run no longer than the bridge limit, in the order of the runs' first rays."""


class _Runs(NamedTuple):
    """Maximal runs of target rays along both image axes, as flat indices, one entry per
    run: first the runs within columns (axis 0) by column and row, then those within rows
    (axis 1) in row-major order.

    A run through the azimuth seam of a closed row is two entries: the part that ends at
    the last column stands for the whole run (entered forward at its first ray), the part
    at column 0 is no run of its own (entered backward at its last ray); both get the whole
    run's ``length`` and ``around``. A full closed row has no neighbours: it is neither a
    run of its own nor entered.
    """

    along_rows: NDArray[np.bool_]
    """(k,) whether the run lies within a row (axis 1) rather than a column (axis 0)."""
    n_columns: int
    """Number of entries within columns (they come first)."""
    ends: NDArray[np.intp]
    """(2, k) first and last target ray (the first: lowest row of a column run, first
    column of a row run)."""
    index: NDArray[np.intp]  # type: ignore[assignment]  # a field named like tuple.index
    """(2, k) positions of the first and the last ray in the sorted target rays."""
    around: NDArray[np.intp]
    """(2, k) the ray before and the ray after the run along its axis, -1 if outside the
    image."""
    length: NDArray[np.intp]
    """(k,) number of rays in the run."""
    own: NDArray[np.bool_]
    """(k,) whether the entry is a run of its own."""
    enter: NDArray[np.bool_]
    """(2, k) whether a step forward (FAR_UP, FAR_CCW) enters the run at its first ray, and
    whether a step backward (FAR_DOWN, FAR_CW) enters it at its last ray."""

    @property
    def first(self) -> NDArray[np.intp]:
        """(k,) first target ray."""
        return self.ends[0]

    @property
    def last(self) -> NDArray[np.intp]:
        """(k,) last target ray."""
        return self.ends[1]

    @property
    def before(self) -> NDArray[np.intp]:
        """(k,) the ray before the run, -1 if outside the image."""
        return self.around[0]

    @property
    def after(self) -> NDArray[np.intp]:
        """(k,) the ray after the run, -1 if outside the image."""
        return self.around[1]


def _runs(target_rays: NDArray[np.intp], h: int, w: int, wraps: bool) -> _Runs:
    """:class:`_Runs` of the target rays ``target_rays`` (sorted flat indices, not empty)
    of an (h, w) image whose rows close the circle if ``wraps``.

    Built from the target's few rays rather than from the whole image, both axes at once:
    the rays sorted line by line (columns, then rows); within a run consecutive rays are one
    stride apart (w in a column, 1 in a row, where the row's ray at column w - 1 ends it).
    The rays around a run are one step from its ends (:func:`_neighbour_grid`), across the
    seam of a closed row.
    """
    t = target_rays.size
    row, col = np.divmod(target_rays, w)
    by_col = col.argsort(kind="stable")  # within columns: by column, then row (row-major in)
    slot = np.concatenate([by_col, np.arange(t)])  # each line slot's place in target_rays
    ray = target_rays.take(slot)
    # row * (w + 1) + col: one apart within a row, two from its last column to the next row.
    key = ray.copy()
    key[t:] += row
    gap = key[1:] - key[:-1]
    brk = np.empty(2 * t, dtype=bool)
    np.not_equal(gap, w, out=brk[1:])
    np.not_equal(gap[t:], 1, out=brk[t + 1 :])
    brk[0] = brk[t] = True
    starts = brk.nonzero()[0]
    k = starts.size
    bounds = np.empty((2, k), dtype=np.intp)  # the slots of the first and the last ray
    bounds[0] = starts
    np.subtract(starts[1:], 1, out=bounds[1, :-1])
    bounds[1, -1] = 2 * t - 1
    along_rows = starts >= t
    ends = ray.take(bounds)
    length = bounds[1] - bounds[0]
    length += 1
    # One step back from the first ray (FAR_DOWN, FAR_CW) and forward from the last (FAR_UP,
    # FAR_CCW) along the run's axis.
    step_ray, inside, _, column = _neighbour_grid(h, w, wraps)
    at = along_rows * (2 * h * w)
    at = ends + at
    at[0] += h * w
    around = step_ray.take(at)
    np.putmask(around, ~inside.take(at), -1)
    flags = np.ones((3, k), dtype=bool)
    own, enter = flags[0], flags[1:]
    if wraps and (col[by_col[0]] == 0 or col[by_col[-1]] == w - 1):  # a ray at the seam
        full = along_rows & (length == w)  # a full row has no neighbours
        flags[:, full] = False
        around[:, full] = -1
        li = ends[0] // w  # the row of a row run
        first_col, last_col = column.take(ends)
        head = (along_rows & (first_col == 0) & ~full).nonzero()[0]
        tail = (along_rows & (last_col == w - 1) & ~full).nonzero()[0]
        # Per row the run at column 0 comes first and the run at w - 1 last: pair them.
        i = np.searchsorted(li[tail], li[head])
        i_ok = i < tail.size
        pair = np.zeros(head.size, dtype=bool)
        pair[i_ok] = li[tail[i[i_ok]]] == li[head[i_ok]]
        head, tail = head[pair], tail[i[pair]]
        length[tail] += length[head]
        length[head] = length[tail]
        around[1, tail], around[0, head] = around[1, head], around[0, tail]
        own[head] = enter[0, head] = enter[1, tail] = False
    return _Runs(
        along_rows, int(along_rows.argmax()), ends, slot.take(bounds), around, length, own, enter
    )


def _target_bridges(
    target_rays: NDArray[np.intp], h: int, w: int, wraps: bool, limit: int
) -> _TargetBridges:
    """:class:`_TargetBridges` of the target rays ``target_rays`` (sorted flat indices,
    not empty) of an (h, w) image whose rows close the circle if ``wraps``; runs longer
    than ``limit`` rays are not passed over."""
    runs = _runs(target_rays, h, w, wraps)
    t = target_rays.size
    short = runs.length <= limit
    # Stepping forward (FAR_UP, FAR_CCW) enters a run at its first ray and lands after it,
    # backward at its last and lands before it: code 2 * axis + (0 forward, 1 backward),
    # row 2 * axis (+ 1) of ``land``.
    at = runs.along_rows * (2 * t)
    at = runs.index + at
    at[1] += t
    land = np.empty(4 * t, dtype=np.intp)
    land.fill(-1)
    land[at] = np.where(runs.enter & short, runs.around[::-1], -1)
    bridged = runs.around >= 0
    bridged = bridged[0] & bridged[1]
    bridged &= short
    bridged &= runs.own
    bridged = bridged.nonzero()[0]
    n_cols = int(bridged.searchsorted(runs.n_columns))  # column runs come first
    in_cols = bridged[:n_cols]
    in_cols = in_cols.take(runs.first.take(in_cols).argsort())  # in the order of first rays
    before_c, after_c = runs.around.take(in_cols, axis=1)
    before_r, after_r = runs.around.take(bridged[n_cols:], axis=1)
    return _TargetBridges(
        target_rays, land.reshape(4, t), ((before_c, after_c), (before_r, after_r))
    )


def _jump_pairs(
    r: NDArray[np.float64],
    no_return: NDArray[np.bool_],
    unknown: NDArray[np.bool_],
    max_range: float,
    bridges: _TargetBridges | None,
    wraps: bool,
    config: PerceptionConfig,
) -> tuple[NDArray[np.intp], NDArray[np.int8]]:
    """Flat indices (2, n) (a, b) of the neighbouring rays that pass the range threshold
    (test 1 of the module), b following a along the image axis -- across a run of target
    rays if need be --, and the direction code (n,) of b as seen from a (FAR_UP, FAR_CCW):
    first the pairs along columns, then those along rows.

    The threshold compares effective ranges: hits as measured, no return as D_max, unknown
    rays (dropouts, target) NaN -- a NaN never passes it. ``bridges`` are the target's
    (:class:`_TargetBridges`), or None without a target. Call under
    ``np.errstate(invalid="ignore")`` (inf - inf: two no-returns).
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
        seam_a, seam_b = _seam(h, w)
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
    # |ra - rb| > max(abs_tol, rel_tol min(ra, rb)). Two no-returns are both D_max: no jump.
    # A NaN fails every comparison.
    d = np.subtract(ra, rb)
    np.abs(d, out=d)
    lo = np.minimum(ra, rb)
    lo *= rel_tol
    np.maximum(lo, abs_tol, out=lo)
    jump = (d > lo).nonzero()[0]
    code = _AXIS_CODES.repeat((n0, n - n0))
    return ab.reshape(2, n).take(jump, axis=1), code.take(jump)


_AXIS_CODES = np.array([FAR_UP, FAR_CCW], dtype=np.int8)
"""Direction code of a forward step along each image axis (0: rows, 1: columns)."""
_FILL = np.array([1.0, 2.0, 1.0, 1.0])
"""Stand-in ranges (m) along the rays of a missing N', F', N and F."""
_STEP_CODE_ROWS = np.array([1, -1, 0, 0], dtype=np.intp)
"""Row step of each direction code (FAR_UP, FAR_DOWN, FAR_CCW, FAR_CW) taken as a step."""
_STEP_CODE_COLS = np.array([0, 0, 1, -1], dtype=np.intp)
"""Column step of each direction code."""


@functools.lru_cache(maxsize=8)
def _seam(h: int, w: int) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Flat indices (h,) of the last and of the first column's rays (cached per grid)."""
    first = np.arange(0, h * w, w)
    last = first + (w - 1)
    for x in (first, last):
        x.flags.writeable = False
    return last, first


@functools.lru_cache(maxsize=8)
def _cells(h: int, w: int) -> NDArray[np.intp]:
    """(h w, 2) (row, column) of each ray, by flat index (cached per grid)."""
    cells = np.stack(np.divmod(np.arange(h * w), max(w, 1)), axis=-1)
    cells.flags.writeable = False
    return cells


@functools.lru_cache(maxsize=8)
def _neighbour_grid(
    h: int, w: int, wraps: bool
) -> tuple[NDArray[np.intp], NDArray[np.bool_], NDArray[np.intp], NDArray[np.intp]]:
    """Look-up tables for one step from a ray along the image axes (cached per grid).

    ``ray`` and ``inside`` (4 h w,) hold, at ``offset[code] + i`` for the direction code
    (FAR_UP ... FAR_CW) and the ray i, the ray one step away (across the azimuth seam of a
    closed row, the ray on the other side; outside the image, the nearest ray, with row and
    column clipped) and whether it is one; ``offset`` (4,) is ``code * h * w``. ``column``
    (h w,) is each ray's column.
    """
    i, j = np.divmod(np.arange(h * w), w)
    rows = i + _STEP_CODE_ROWS[:, None]
    cols = j + _STEP_CODE_COLS[:, None]
    if wraps:
        cols %= w
    inside = ((rows >= 0) & (rows < h) & (cols >= 0) & (cols < w)).ravel()
    ray = (rows.clip(0, h - 1) * w + cols.clip(0, w - 1)).ravel()
    offset = np.arange(4, dtype=np.intp) * (h * w)
    for x in (ray, inside, offset, j):
        x.flags.writeable = False
    return ray, inside, offset, j


def _step(
    start: NDArray[np.intp],
    code: NDArray[np.int8],
    grid: tuple,
    bridges: _TargetBridges | None,
    target_f: NDArray[np.bool_],
) -> tuple[NDArray[np.intp], NDArray[np.bool_]]:
    """Flat index of the ray one step from each ``start`` ray (never a target ray) in the
    image direction ``code`` (FAR_UP ... FAR_CW), passing over a run of target rays as
    ``bridges`` allow; and whether it exists (then it is no target ray)."""
    ray, inside, offset, _ = grid
    p = offset.take(code)
    p += start
    idx, ok = ray.take(p), inside.take(p)
    if bridges is None:  # no target in the scan
        return idx, ok
    on_target = (ok & target_f.take(idx)).nonzero()[0]
    if on_target.size == 0:
        return idx, ok
    y = idx.take(on_target)
    t = bridges.rays.size
    at = code.take(on_target).astype(np.intp) * t + np.searchsorted(bridges.rays, y)
    land = bridges.land.take(at)
    passed = land >= 0
    ok[on_target] = passed
    idx[on_target] = np.where(passed, land, y)
    return idx, ok


def _surface_neighbour(
    start: NDArray[np.intp],
    code: NDArray[np.int8],
    grid: tuple,
    bridges: _TargetBridges | None,
    target_f: NDArray[np.bool_],
    unknown_f: NDArray[np.bool_],
    hit_f: NDArray[np.bool_],
) -> tuple[NDArray[np.intp], NDArray[np.bool_]]:
    """Flat index of the next ray from each ``start`` ray one step in the direction
    ``code``, past target rays and up to a few dropouts; and whether it is a hit."""
    idx, ok = _step(start, code, grid, bridges, target_f)
    for _ in range(_MAX_DROPOUT_STEPS):
        # A ray reached (ok) is no target ray: an unknown one is a dropout.
        dropout = (ok & unknown_f.take(idx)).nonzero()[0]
        if dropout.size == 0:
            break
        idx[dropout], ok[dropout] = _step(idx[dropout], code[dropout], grid, bridges, target_f)
    ok &= hit_f.take(idx)
    return idx, ok


def find_discontinuities(
    scan: RangeScan,
    config: PerceptionConfig = DEFAULT_CONFIG,
    states: tuple[NDArray[np.bool_], NDArray[np.bool_], NDArray[np.bool_]] | None = None,
) -> Discontinuities:
    """All range discontinuities of ``scan`` with their near/far sides and edge points.

    Neighbouring rays are compared along rows and columns; the target's rays are passed
    over (up to ``config.target_bridge_max`` of them), so an obstacle edge right behind the
    target is still found, while a dropout ends the comparison.

    Parameters
    ----------
    scan : RangeScan
        A validated scan; ``(h, w)`` may be empty.
    config : PerceptionConfig
        Thresholds (``jump_abs_tol``, ``jump_rel_tol``, ``refine_limit``,
        ``target_bridge_max``).
    states : (hit, no_return, unknown), optional
        :func:`ray_states` of the scan, if already known.

    Returns
    -------
    Discontinuities
        One entry per (near ray, far ray) pair passing both tests of the module docstring.
    """
    r = np.asarray(scan.ranges, dtype=np.float64)
    h, w = r.shape
    hit, no_return, unknown = ray_states(scan) if states is None else states
    target = np.asarray(scan.target_mask, dtype=bool)
    wraps = wraps_around(scan)
    D = float(scan.max_range)
    abs_tol, rel_tol = config.jump_abs_tol, config.jump_rel_tol
    target_f = target.ravel()
    target_rays = target_f.nonzero()[0]
    bridges = (
        _target_bridges(target_rays, h, w, wraps, config.target_bridge_max)
        if target_rays.size
        else None
    )
    grid = _neighbour_grid(h, w, wraps)
    column = grid[3]  # the column of each ray: its origin

    rf = r.ravel()
    origins_all = np.asarray(scan.origins, dtype=np.float64)
    dirs_all = np.asarray(scan.directions, dtype=np.float64).reshape(-1, 3)
    # inf - inf (two no-returns), inf * 0 and the like: NaN, which fails every test below;
    # a division by zero only where a test is masked out (:func:`_line_ray_range`).
    with np.errstate(divide="ignore", invalid="ignore"):
        # Test 1 along rows (axis 0: FAR_UP / FAR_DOWN), then along columns (FAR_CCW / FAR_CW).
        ab, direction = _jump_pairs(r, no_return, unknown, D, bridges, wraps, config)
        r_ab = rf.take(ab)
        a_near = r_ab[0] < r_ab[1]
        nf = np.where(a_near, ab, ab[::-1])  # (near, far)
        direction += ~a_near  # the far ray before the near one: FAR_DOWN, FAR_CW
        if config.ground_height is not None and a_near.size:
            # Both rays end on the ground: one continuous surface (a plane has no occluding
            # edge between two neighbouring rays that both reach it). Decided by N and F
            # alone, so first: the tests below then run on fewer pairs.
            g, tol_g = config.ground_height, config.ground_tol
            i_z = ab * 3
            i_z += 2  # the z component in the flat (h w 3) directions
            z = dirs_all.ravel().take(i_z)
            z *= r_ab  # a no-return gives inf or NaN: not ground
            z += origins_all[:, 2].take(column.take(ab))
            z -= g
            np.abs(z, out=z)
            on_ground = z <= tol_g
            off = ~(on_ground[0] & on_ground[1])
            if not off.all():
                off = off.nonzero()[0]
                nf, direction = nf.take(off, axis=1), direction.take(off)
        m = direction.size

        # N' and F': the next rays of the near and the far surface, away from each other
        # (N' one step from N against the direction code, F' one step from F along it) --
        # past target rays and a few dropouts. Both sides in one call.
        hit_f, unknown_f = hit.ravel(), unknown.ravel()
        nb, has = _surface_neighbour(
            nf.ravel(),
            np.concatenate([direction ^ 1, direction]),
            grid,
            bridges,
            target_f,
            unknown_f,
            hit_f,
        )
        has = has.reshape(2, m)
        has_prev, has_next = has

        # The rays of N', F', N, F (four blocks of m, gathered at once) and their points
        # p_p, p_q, p_n, p_f. A missing N' is put one metre in front of N along its ray, a
        # missing F' (or F without a return) at 2 and 1 m along its ray: their tests below
        # are masked out.
        rays = np.concatenate([nb, nf.ravel()])
        origins = origins_all.take(column.take(rays), axis=0).reshape(4, m, 3)
        dirs = dirs_all.take(rays, axis=0).reshape(4, m, 3)
        ranges = rf.take(rays).reshape(4, m)
        r_n, r_f = ranges[2], ranges[3]
        has_next &= np.isfinite(r_f)
        given = np.concatenate([has.ravel(), np.ones(m, dtype=bool), has_next])
        scale = np.where(given, ranges.ravel(), _FILL.repeat(m))
        points = _rows(scale.reshape(4, m)) * dirs
        points += origins
        if not has_prev.all():
            np.copyto(points[0], points[2] - dirs[2], where=~has_prev[:, None])

        # Test 2: does the near surface, extended past N, land on the far ray where F was
        # measured -- or the far surface, extended back past F, land on N -- or do the two
        # meet between the rays? Then the surface is continuous (seen at a grazing angle,
        # running on behind a shadow, or folding at a concave corner) and N is no edge. Both
        # landings in one call: (N' -> N onto the ray of F; F' -> F onto the ray of N), the
        # rays (F, N) the blocks 3 and 2 backwards.
        tol = np.maximum(abs_tol, rel_tol * r_n)
        s_fn = _line_ray_range(points[:2], points[2:], origins[3:1:-1], dirs[3:1:-1])
        # |min(s_f, D) - min(r_f, D)| and |s_n - r_n| (inf leaves s_n and r_n as they are).
        lim = np.array([[D], [np.inf]])
        miss = np.minimum(s_fn, lim)
        miss -= np.minimum(ranges[3:1:-1], lim)
        np.abs(miss, out=miss)
        lands = miss <= tol
        lands &= has  # forward (from N'), backward (from F')
        keep = ~(lands[0] | lands[1])
        both = (keep & has_prev & has_next).nonzero()[0]
        if both.size:
            pts = points.take(both, axis=1)
            keep[both] = ~surfaces_meet_between(
                pts[:2],
                pts[2:],
                origins[2].take(both, axis=0),
                dirs[2:].take(both, axis=1),
                tol.take(both),
            )
        kept = keep.nonzero()[0]
        near_far = nf.take(kept, axis=1)
        direction = direction.take(kept)
        r_p, _, r_n, r_f = ranges.take(kept, axis=1)
        p_p, _, p_n = points[:3].take(kept, axis=1)
        o_n = origins[2].take(kept, axis=0)
        d_n, d_f = dirs[2:].take(kept, axis=1)
        has_prev = has_prev.take(kept)

        # Edge point: the near surface on the half-pixel ray between N and F.
        d_m = d_n + d_f
        d_m /= _rows(np.maximum(np.sqrt(_dot(d_m, d_m)), 1e-12))
        s_m = _line_ray_range(p_p, p_n, o_n, d_m)
        # Extend the near surface only where it runs on smoothly from N' to N (no range
        # jump from N' to N, the threshold of :func:`range_jump`).
        r_lo, r_hi = np.minimum(r_p, r_n), np.maximum(r_p, r_n)
        np.minimum(r_hi, D, out=r_hi)
        r_hi -= r_lo
        r_lo *= rel_tol
        np.maximum(r_lo, abs_tol, out=r_lo)
        smooth = r_hi <= r_lo
        smooth &= has_prev
    smooth &= np.isfinite(s_m)
    s_m = np.where(smooth, s_m, r_n)
    s_m = s_m.clip(r_n * (1.0 - config.refine_limit), r_n * (1.0 + config.refine_limit))
    np.minimum(s_m, r_f, out=s_m)
    point = _rows(s_m) * d_m
    point += o_n

    cells = _cells(h, w).take(near_far, axis=0)  # (row, column) of N and F, both at once
    return Discontinuities(
        shape=(h, w),
        wraps=wraps,
        near=cells[0],
        far=cells[1],
        direction=direction,
        near_range=r_n,
        far_range=r_f,
        point=point,
        near_direction=d_n,
        far_direction=d_f,
        hit=hit,
        unknown=unknown,
    )
