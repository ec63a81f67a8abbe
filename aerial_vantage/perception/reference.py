"""Reference versions of perception's fast kernels, written as the thesis states them.

Each function here computes what a vectorised pass of the pipeline computes, one ray or one
row at a time, in the order of the equations; a property test
(``tests/perception/test_reference.py``) checks that the two agree exactly. They are for
reading and testing, never called by the pipeline.
"""

from __future__ import annotations

import numpy as np
import scipy.ndimage as ndi
from numpy.typing import NDArray

from aerial_vantage.numerics import cross
from aerial_vantage.perception.config import DEFAULT_CONFIG, PerceptionConfig
from aerial_vantage.perception.connected import linked
from aerial_vantage.perception.discontinuities import range_jump
from aerial_vantage.perception.neighbours import FAR_CCW, FAR_UP
from aerial_vantage.perception.rays import Rays


def jump_pairs(rays: Rays, config: PerceptionConfig = DEFAULT_CONFIG) -> list[tuple[int, int, int]]:
    """Test 1 of :mod:`~aerial_vantage.perception.discontinuities` (the range threshold of
    section 3.8), ray by ray; reference of its ``_jump_pairs``.

    For each ray a that is not the target's and each forward step -- FAR_UP (the next row)
    and FAR_CCW (the next column, across the seam of a closed row) -- b is the next ray
    that is not the target's, past a run of at most ``target_bridge_max`` target rays (the
    target is transparent). (a, b) is a pair when, with the effective ranges r (a hit's
    range, D_max for no return, a dropout never), ``range_jump(min(r_a, r_b), max(r_a,
    r_b))`` holds.

    Returns
    -------
    list of (a, b, code)
        Flat indices ``i * w + j`` of a and b and the step's direction code, sorted.
    """
    h, w = rays.shape
    d_max = float(rays.scan.max_range)
    out = []
    for a in range(h * w):
        i, j = divmod(a, w)
        if rays.target[i, j]:
            continue
        for code, (di, dj) in ((FAR_UP, (1, 0)), (FAR_CCW, (0, 1))):
            k, m, passed = i + di, j + dj, 0
            b = None
            while passed <= h * w:
                if code == FAR_CCW and rays.wraps:
                    m %= w
                if not (0 <= k < h and 0 <= m < w):
                    break
                if not rays.target[k, m]:
                    b = k * w + m
                    break
                passed += 1
                k, m = k + di, m + dj
            if b is None or passed > config.target_bridge_max:
                continue
            r_a, r_b = _effective(rays, a, d_max), _effective(rays, b, d_max)
            if r_a is None or r_b is None:
                continue
            near, far = min(r_a, r_b), max(r_a, r_b)
            jump = range_jump(near, far, d_max, config.jump_abs_tol, config.jump_rel_tol)
            if bool(jump):
                out.append((a, b, code))
    return sorted(out)


def _effective(rays: Rays, ray: int, d_max: float) -> float | None:
    """The range test 1 compares for a flat ray index: a hit's range, D_max for no return,
    None for an unknown ray (a dropout or the target's)."""
    if rays.hit.flat[ray]:
        return float(rays.ranges.flat[ray])
    if rays.no_return.flat[ray]:
        return d_max
    return None


def cross_rows(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """a x b row by row: (a_y b_z - a_z b_y, a_z b_x - a_x b_z, a_x b_y - a_y b_x);
    reference of :func:`~aerial_vantage.perception.fast.cross_rows`."""
    return cross(a, b)


def link_labels(
    r: NDArray[np.float64], link_abs: float, link_rel: float
) -> tuple[NDArray[np.int32], int]:
    """The components of the range image's link graph (step 1 of
    :mod:`~aerial_vantage.perception.detector`, no seam), labelled by ``scipy.ndimage.label``;
    reference of :func:`~aerial_vantage.perception.link_kernel.link_labels`.

    The graph is drawn as an image of rays and links interleaved, (2h - 1, 2w - 1): the rays
    that return at even (row, column), the link to the right or below between two of them
    where :func:`~aerial_vantage.perception.connected.linked`; its 4-connected components
    are the graph's, numbered in raster order.
    """
    h, w = r.shape
    big = np.zeros((2 * h - 1, 2 * w - 1), dtype=bool)
    big[::2, ::2] = np.isfinite(r)
    big[::2, 1::2] = linked(r[:, :-1], r[:, 1:], link_abs, link_rel)
    big[1::2, ::2] = linked(r[:-1], r[1:], link_abs, link_rel)
    lab, n = ndi.label(big)
    return lab[::2, ::2].astype(np.int32), int(n)
