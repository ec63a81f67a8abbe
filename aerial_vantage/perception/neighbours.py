"""Which ray neighbours which in the range image: the image axes, the azimuth seam of a
360 deg scan, and the passes over the target's rays (thesis 3.8, 5.5.2).

Section 3.8 compares "adjacent data points"; here every ray has up to four neighbours,
along elevation (rows) and along azimuth (columns, wrapping around for a 360 deg scan). The
target is transparent: a comparison passes over a run of its rays (up to
``PerceptionConfig.target_bridge_max`` of them) to the ray on the other side, so that an
obstacle edge just behind the target is still found while the target makes no occlusion
plane of its own.

Rays are flat indices ``i * w + j`` into the (h, w) image; a step in the image is one of
the four direction codes below. The tables are cached per grid (they depend on (h, w) and
the seam only).
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

FAR_UP = 0
"""The far ray is the next row (higher elevation)."""
FAR_DOWN = 1
"""The far ray is the previous row (lower elevation)."""
FAR_CCW = 2
"""The far ray is the next column (counter-clockwise)."""
FAR_CW = 3
"""The far ray is the previous column (clockwise)."""
_STEP_CODE_ROWS = np.array([1, -1, 0, 0], dtype=np.intp)
"""Row step of each direction code (FAR_UP, FAR_DOWN, FAR_CCW, FAR_CW) taken as a step."""
_STEP_CODE_COLS = np.array([0, 0, 1, -1], dtype=np.intp)
"""Column step of each direction code."""
AXIS_CODES = np.array([FAR_UP, FAR_CCW], dtype=np.int8)
"""Direction code of a forward step along each image axis (0: rows, 1: columns)."""
MAX_DROPOUT_STEPS = 3
"""Dropouts passed over on the way from N to N'."""


@functools.lru_cache(maxsize=8)
def seam(h: int, w: int) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Flat indices (h,) of the last and of the first column's rays (cached per grid)."""
    first = np.arange(0, h * w, w)
    last = first + (w - 1)
    for x in (first, last):
        x.flags.writeable = False
    return last, first


@functools.lru_cache(maxsize=8)
def cells(h: int, w: int) -> NDArray[np.intp]:
    """(h w, 2) (row, column) of each ray, by flat index (cached per grid)."""
    cells = np.stack(np.divmod(np.arange(h * w), max(w, 1)), axis=-1)
    cells.flags.writeable = False
    return cells


class NeighbourGrid(NamedTuple):
    """Look-up tables for one step from a ray along the image axes.

    At ``offset[code] + i``, for the direction code (FAR_UP ... FAR_CW) and the ray i,
    ``ray`` holds the ray one step away (across the azimuth seam of a closed row, the ray on
    the other side; outside the image, the nearest ray, with row and column clipped) and
    ``inside`` whether it is one.
    """

    ray: NDArray[np.intp]
    """(4 h w,) the ray one step away."""
    inside: NDArray[np.bool_]
    """(4 h w,) whether that step stays in the image."""
    offset: NDArray[np.intp]
    """(4,) ``code * h * w``: where each direction code's block starts."""
    column: NDArray[np.intp]
    """(h w,) each ray's column (the index of its origin)."""


@functools.lru_cache(maxsize=8)
def neighbour_grid(h: int, w: int, wraps: bool) -> NeighbourGrid:
    """The :class:`NeighbourGrid` of an (h, w) image whose rows close the circle if
    ``wraps`` (cached per grid, read-only)."""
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
    return NeighbourGrid(ray, inside, offset, j)


class TargetBridges(NamedTuple):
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


class TargetRuns(NamedTuple):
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


def target_runs(target_rays: NDArray[np.intp], h: int, w: int, wraps: bool) -> TargetRuns:
    """:class:`TargetRuns` of the target rays ``target_rays`` (sorted flat indices, not empty)
    of an (h, w) image whose rows close the circle if ``wraps``.

    Built from the target's few rays rather than from the whole image, both axes at once:
    the rays sorted line by line (columns, then rows); within a run consecutive rays are one
    stride apart (w in a column, 1 in a row, where the row's ray at column w - 1 ends it).
    The rays around a run are one step from its ends (:func:`neighbour_grid`), across the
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
    step_ray, inside, _, column = neighbour_grid(h, w, wraps)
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
    return TargetRuns(
        along_rows, int(along_rows.argmax()), ends, slot.take(bounds), around, length, own, enter
    )


def target_bridges(
    target_rays: NDArray[np.intp], h: int, w: int, wraps: bool, limit: int
) -> TargetBridges:
    """:class:`TargetBridges` of the target rays ``target_rays`` (sorted flat indices,
    not empty) of an (h, w) image whose rows close the circle if ``wraps``; runs longer
    than ``limit`` rays are not passed over."""
    runs = target_runs(target_rays, h, w, wraps)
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
    return TargetBridges(
        target_rays, land.reshape(4, t), ((before_c, after_c), (before_r, after_r))
    )


def step(
    start: NDArray[np.intp],
    code: NDArray[np.int8],
    grid: NeighbourGrid,
    bridges: TargetBridges | None,
    target_f: NDArray[np.bool_],
) -> tuple[NDArray[np.intp], NDArray[np.bool_]]:
    """Flat index of the ray one step from each ``start`` ray (never a target ray) in the
    image direction ``code`` (FAR_UP ... FAR_CW), passing over a run of target rays as
    ``bridges`` allow; and whether it exists (then it is no target ray)."""
    p = grid.offset.take(code)
    p += start
    idx, ok = grid.ray.take(p), grid.inside.take(p)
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


def surface_neighbour(
    start: NDArray[np.intp],
    code: NDArray[np.int8],
    grid: NeighbourGrid,
    bridges: TargetBridges | None,
    target_f: NDArray[np.bool_],
    unknown_f: NDArray[np.bool_],
    hit_f: NDArray[np.bool_],
) -> tuple[NDArray[np.intp], NDArray[np.bool_]]:
    """Flat index of the next ray from each ``start`` ray one step in the direction
    ``code``, past target rays and up to a few dropouts; and whether it is a hit."""
    idx, ok = step(start, code, grid, bridges, target_f)
    for _ in range(MAX_DROPOUT_STEPS):
        # A ray reached (ok) is no target ray: an unknown one is a dropout.
        dropout = (ok & unknown_f.take(idx)).nonzero()[0]
        if dropout.size == 0:
            break
        idx[dropout], ok[dropout] = step(idx[dropout], code[dropout], grid, bridges, target_f)
    ok &= hit_f.take(idx)
    return idx, ok
