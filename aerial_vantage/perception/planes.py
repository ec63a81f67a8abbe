"""Obstacle edges B_e and occlusion planes G from range discontinuities (thesis 5.1.2, 5.5.2).

Section 5.5.2 extracts the occlusion planes "obtained by the range discontinuity upon
thresholding" from the 3-D scan; fig. 5.1b names their parts. Here:

1. the near sides of the discontinuities (:mod:`discontinuities`) are chained into connected
   components with ``scipy.ndimage.label``, one layer per far direction (up, down, CCW, CW)
   -- and apart the near rays that are also far rays (depth staircases) --, bridging single
   unknown rays (dropouts, target) so that one dropout does not split an edge, and across the
   azimuth seam of a 360 deg scan;
2. each chain is split recursively into straight pieces -- the obstacle edges B_e -- by a
   PCA line fit with a residual threshold; a bent chain is split at the point farthest from
   the chord between its extreme points (Douglas-Peucker), all chains at once per round;
3. each B_e gives one occlusion plane G through the sensor origin x and B_e.

Frame and orientation convention of each plane (see also :mod:`scene`):

* ``n_hat`` is the unit normal of G, the plane through x and the fitted line of B_e,
  oriented to the **visible side**: the far rays of the
  discontinuities -- the rays that pass B_e and see beyond it -- lie on the ``+n_hat`` side,
  the region the obstacle hides lies on the ``-n_hat`` side;
* ``r_hat`` lies in G, from x towards the foot of the perpendicular from x onto B_e's line;
* ``p_hat = n_hat x r_hat`` lies along B_e, and ``edge_start -> edge_end`` runs along
  ``+p_hat``: (r_hat, p_hat, n_hat) is right-handed;
* the lateral occlusion edges O_e run from the occlusion vertices O_v (the ends of B_e) along
  the rays from x to ``far_start`` / ``far_end`` at D_max; O_r joins those two.

Kinds: n_hat within ``kind_tolerance_deg`` of vertical gives PLANE_HORIZONTAL (a roof edge or
wall top), within that angle of horizontal gives PLANE_VERTICAL (a vertical corner), else
PLANE_OBLIQUE.
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from aerial_vantage.perception.config import DEFAULT_CONFIG, PerceptionConfig
from aerial_vantage.perception.discontinuities import Discontinuities
from aerial_vantage.perception.scene import (
    PLANE_HORIZONTAL,
    PLANE_OBLIQUE,
    PLANE_VERTICAL,
    OcclusionPlanes,
)

_OFFSETS_PAD = np.array(
    [(dr + 1, dc + 1) for dr in (-1, 0, 1) for dc in (-1, 0, 1) if dr or dc], dtype=np.intp
)
"""(row, column) steps to the 8 neighbours of a ray, plus 1 (in an image padded by one ray)."""
_LAYER_BIT = (1 << np.arange(8)).astype(np.uint8)
"""Bit of each of the 8 chain layers (far direction, and near ray also a far ray)."""
_EIGHT = np.ones((3, 3), dtype=bool)


def _norm(v: NDArray[np.float64]) -> NDArray[np.float64]:
    """Euclidean norms over the last axis (cheaper than np.linalg.norm for small arrays)."""
    return np.sqrt(np.einsum("...j,...j->...", v, v))


def _unit(v: NDArray[np.float64]) -> NDArray[np.float64]:
    n = _norm(v)
    np.maximum(n, 1e-300, out=n)
    return v / n[..., None]


_CROSS_A = np.array([1, 2, 0])
_CROSS_B = np.array([2, 0, 1])
"""Cyclic component orders of a cross product: (a x b)_i = a_{A_i} b_{B_i} - a_{B_i} b_{A_i}."""


def _cross(
    a: NDArray[np.float64], b: NDArray[np.float64], out: NDArray[np.float64] | None = None
) -> NDArray[np.float64]:
    """Row-wise cross products of (n, 3) arrays, all components at once by a column
    permutation (np.cross's axis handling, or one assignment per component, costs more);
    into ``out`` if given."""
    out = np.multiply(a.take(_CROSS_A, axis=1), b.take(_CROSS_B, axis=1), out=out)
    out -= a.take(_CROSS_B, axis=1) * b.take(_CROSS_A, axis=1)
    return out


def _merge_labels(n: int, a: NDArray[np.intp], b: NDArray[np.intp]) -> NDArray[np.intp]:
    """Map (n + 1,) from each label to the smallest label joined to it by the pairs (a, b)
    (union-find: hook roots to the smaller root, then compress paths)."""
    root = np.arange(n + 1)
    while True:
        ra, rb = root[a], root[b]
        if np.array_equal(ra, rb):
            return root
        lo = np.minimum(ra, rb)
        np.minimum.at(root, ra, lo)
        np.minimum.at(root, rb, lo)
        while True:
            nxt = root[root]
            if np.array_equal(nxt, root):
                break
            root = nxt


def _label_image(img: NDArray[np.bool_], out: NDArray[np.int32], w: int) -> int:
    """8-connected labels 1..n of the image ``img`` (flat, rows of ``w``) into ``out``
    (flat, as long); returns n."""
    if img.size == 0:
        return 0
    shape = (img.size // w, w)
    return int(ndimage.label(img.reshape(shape), structure=_EIGHT, output=out.reshape(shape)))


def label_chains(disc: Discontinuities) -> tuple[NDArray[np.intp], int]:
    """Connected chains of near-side rays, one label per chain (step 1 of the module).

    Parameters
    ----------
    disc : Discontinuities
        The scan's discontinuities.

    Returns
    -------
    labels : (m,) intp
        Chain index of each discontinuity, 0..n-1.
    n : int
        Number of chains.
    """
    m = len(disc)
    if m == 0:
        return np.zeros(0, dtype=np.intp), 0
    h, w = disc.shape
    # Layers: far direction, and whether the near ray is itself the far ray of another
    # discontinuity of that direction -- a depth staircase (a corner seen at a grazing angle
    # next to the far end of its face) must not chain two edges side by side.
    direction = disc.direction.astype(np.intp)
    row, col = disc.near[:, 0], disc.near[:, 1]
    # (Flat indices into the (4, h, w) far masks: cheaper than three index arrays.)
    base = direction * (h * w)
    far_mask = np.zeros(4 * h * w, dtype=bool)
    far_mask[base + disc.far[:, 0] * w + disc.far[:, 1]] = True
    layer = 2 * direction + far_mask[base + row * w + col]
    n_layers = _LAYER_BIT.size
    px_layer, px_row, px_col = layer, row, col
    unknown = disc.unknown.ravel().nonzero()[0]
    if unknown.size:
        # An unknown ray next to a chain joins it, so a single dropout does not cut it. The
        # layers of the near rays as bits of one image, padded by an empty ray on every side
        # (across the seam of a 360 deg scan by the column on the other side).
        code = np.zeros((h + 2, w + 2), dtype=np.uint8)
        np.bitwise_or.at(code, (row + 1, col + 1), _LAYER_BIT.take(layer))
        if disc.wraps:
            code[:, 0] = code[:, w]
            code[:, w + 1] = code[:, 1]
        ur, uc = np.divmod(unknown, w)
        bits = np.bitwise_or.reduce(code[ur + _OFFSETS_PAD[:, 0:1], uc + _OFFSETS_PAD[:, 1:2]])
        li, ui = np.unpackbits(bits[None], axis=0, bitorder="little").nonzero()
        px_layer = np.concatenate([layer, li])
        px_row = np.concatenate([row, ur.take(ui)])
        px_col = np.concatenate([col, uc.take(ui)])
    # The layers stacked in one image, each cropped to its rows, with a blank row between
    # layers, so that one 8-connected labelling never joins two layers. Most of that image
    # is empty: in each layer every run of empty rows or columns is shrunk to one, which
    # keeps 8-connectivity (and the raster order of the labels) exactly and makes the
    # labelling several times cheaper. A blank row h closes every layer.
    rows = np.zeros((n_layers, h + 1), dtype=bool)
    rows[px_layer, px_row] = True
    keep = rows.copy()
    keep[:, 1:] |= rows[:, :-1]
    rmap = keep.ravel().cumsum()
    rmap -= 1
    n_rows = int(rmap[-1]) + 1
    px_img_row = rmap.take(px_layer * (h + 1) + px_row)
    # Column 0 stays image column 0 in every layer.
    cols = np.zeros((n_layers, w), dtype=bool)
    cols[px_layer, px_col] = True
    keep_c = cols.copy()
    keep_c[:, 1:] |= cols[:, :-1]
    keep_c[:, 0] = True
    cmap = keep_c.cumsum(axis=1)
    cmap -= 1
    px_img_col = cmap.ravel().take(px_layer * w + px_col)
    # The stack in two images, labelled one after the other: layers 0-3 (far ray up or down:
    # edges along the rows, wide and short) and layers 4-7 (CCW or CW: edges along the
    # columns, tall and narrow). One image would be as wide as the first and as tall as
    # both, and the labelling's cost is its area; the second image's labels follow the
    # first's, as in one image.
    n_rows_a = int(rmap[4 * (h + 1) - 1]) + 1
    width = cmap[:, -1].reshape(2, 4).max(axis=1) + 1
    w_a, w_b = int(width[0]), int(width[1])
    size_a = n_rows_a * w_a
    in_b = px_img_row >= n_rows_a
    px_flat = px_img_row * np.where(in_b, w_b, w_a)
    px_flat += px_img_col
    px_flat += in_b * (size_a - n_rows_a * w_b)
    img = np.zeros(size_a + (n_rows - n_rows_a) * w_b, dtype=bool)
    img[px_flat] = True
    lab = np.empty(img.size, dtype=np.int32)
    n_a = _label_image(img[:size_a], lab[:size_a], w_a)
    n = n_a + _label_image(img[size_a:], lab[size_a:], w_b)
    px_lab = lab.take(px_flat)
    px_lab += in_b * n_a
    chain = px_lab[:m]
    if disc.wraps and w > 2:
        # Column w-1 borders column 0: merge chains touching across the seam. The labels
        # at column 0 and at column w-1 of each image row (0 where the ray is empty).
        left = np.zeros(n_rows, dtype=px_lab.dtype)
        right = np.zeros(n_rows, dtype=px_lab.dtype)
        at = px_col == 0
        left[px_img_row[at]] = px_lab[at]
        at = px_col == w - 1
        right[px_img_row[at]] = px_lab[at]
        a = np.concatenate([right[1:], right, right[:-1]])
        b = np.concatenate([left[:-1], left, left[1:]])
        pair = (a > 0) & (b > 0) & (a != b)
        if pair.any():
            chain = _merge_labels(n, a[pair], b[pair])[chain]
            present = np.zeros(int(chain.max()) + 1, dtype=bool)
            present[chain] = True
            labels = (present.cumsum() - 1)[chain].astype(np.intp)
            return labels, int(present.sum())
    # Every chain holds a near ray (an unknown ray joins only a chain it touches): the labels
    # 1..n are all there.
    return (chain - 1).astype(np.intp), int(n)


_COV_PAIRS = np.array([[0, 0, 0, 1, 1, 2], [0, 1, 2, 1, 2, 2]])
"""The (a, b) entries (2, 6) of the upper triangle of a 3 x 3 covariance, row by row."""
_COV_FULL = np.array([0, 1, 2, 1, 3, 4, 2, 4, 5])
"""Where each of the 9 entries of the 3 x 3 covariance is in the upper triangle."""
_SIX = np.arange(6)[:, None]
"""Column numbers 0..5 of the upper triangle, as a column for broadcasting."""
_T_EXTREMES_START = np.array([[np.inf], [-np.inf]])
"""Start values of a piece's smallest and largest t."""


def _moments(
    X: NDArray[np.float64], seg: NDArray[np.intp], k: int
) -> tuple[
    NDArray[np.intp],
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.bool_],
]:
    """Per-segment count (k,) intp, mean (k, 3) and covariance (k, 3, 3) of the points
    X (n, 3), the points relative to their segment's mean (n, 3), and which covariances are
    non-zero and finite (k,) (the rows :func:`_principal_axis` decomposes).

    The per-segment sums are one ``bincount`` per moment over all columns at once, column
    by column (bin ``column * k + segment``): each sum is in the order of the rows, as a
    per-column ``bincount`` adds them. An empty segment has count 0, mean 0 and a zero
    covariance."""
    cnt = np.bincount(seg, minlength=k)
    safe = np.maximum(cnt, 1)
    bins = seg + _SIX * k
    mean = (np.bincount(bins[:3].ravel(), X.T.ravel(), minlength=3 * k).reshape(3, k) / safe).T
    Y = X - mean.take(seg, axis=0)
    ab = Y.T.take(_COV_PAIRS, axis=0)
    products = ab[0] * ab[1]
    upper = np.bincount(bins.ravel(), products.ravel(), minlength=6 * k).reshape(6, k) / safe
    # A diagonal entry is a sum of squares: all three are 0 only if every product is (an
    # off-diagonal product of two numbers whose squares underflow underflows too), so the
    # covariance is zero exactly when its diagonal is -- when the diagonal's sum is, as the
    # entries are not negative; NaN counts as non-zero, then as not finite.
    good = (upper[0] + upper[3] + upper[5]) != 0
    if not math.isfinite(upper.sum()):
        good &= np.isfinite(upper).all(axis=0)
    return cnt, mean, upper.T.take(_COV_FULL, axis=1).reshape(k, 3, 3), Y, good


def principal_axis(C: NDArray[np.float64]) -> NDArray[np.float64]:
    """Unit eigenvector of the largest eigenvalue of each symmetric PSD matrix.

    ``numpy.linalg.eigh`` over the stack (exact, also when the two largest eigenvalues are
    close), with the sign fixed so that the vector's largest component is positive.

    Parameters
    ----------
    C : (k, 3, 3) float64
        Symmetric positive semi-definite matrices.

    Returns
    -------
    (k, 3) float64
        Unit vectors (e_x for a zero or non-finite matrix).
    """
    C = np.asarray(C, dtype=np.float64)
    if C.ndim != 3 or C.shape[1:] != (3, 3):
        raise ValueError(f"principal_axis: C must have shape (k, 3, 3), got {C.shape}")
    return _principal_axis(C)


def _principal_axis(
    C: NDArray[np.float64], good: NDArray[np.bool_] | None = None
) -> NDArray[np.float64]:
    """:func:`principal_axis` of a (k, 3, 3) float64 array already checked; ``good`` (k,)
    marks the matrices that are non-zero and finite, if already known."""
    k = C.shape[0]
    if k == 0:
        return np.zeros((0, 3))
    if good is None:
        # Per-row checks only when needed: the zero test where the trace does not settle it
        # (a PSD matrix with a non-zero trace is not zero), the finite test if any entry is
        # not.
        good = C.trace(axis1=1, axis2=2) != 0
        n_good = np.count_nonzero(good)
        if n_good < k:
            good |= np.any(C != 0, axis=(1, 2))
        if not np.isfinite(C).all():
            good &= np.all(np.isfinite(C), axis=(1, 2))
    n_good = np.count_nonzero(good)
    if n_good == 0:
        v = np.zeros((k, 3))
        v[:, 0] = 1.0
        return v
    w = np.linalg.eigh(C if n_good == k else C[good])[1][:, :, 2]
    # The sign of each vector's largest component, picked from the flat copy.
    w = np.ascontiguousarray(w)
    i = np.abs(w).argmax(axis=1)
    i += np.arange(0, 3 * n_good, 3)
    w *= np.sign(w.ravel().take(i))[:, None]
    if n_good == k:
        return w
    v = np.zeros((k, 3))
    v[:, 0] = 1.0
    v[good] = w
    return v


def _line_error(
    X: NDArray[np.float64],
    R: NDArray[np.float64],
    n: NDArray[np.float64],
    tol_perp: NDArray[np.float64],
    tol_along: NDArray[np.float64],
) -> NDArray[np.float64]:
    """Deviation of points from a line in units of their tolerances, the larger of two parts.

    Out of the plane G through the origin and the line -- the angular error that tilts G --
    against ``tol_perp``; within G -- mostly the depth error along the line of sight, which
    leaves G unchanged -- against ``tol_along``.

    Parameters
    ----------
    X : (n, 3) float64
        Points relative to the origin (m).
    R : (n, 3) float64
        Their residual vectors from the line (m).
    n : (n, 3) float64
        Unit normal of each point's plane G.
    tol_perp, tol_along : (n,) float64
        Tolerances (m).

    Returns
    -------
    (n,) float64
    """
    out = np.einsum("ij,ij->i", X, n)
    np.abs(out, out=out)
    out /= tol_perp
    r_n = np.einsum("ij,ij->i", R, n)
    r_n *= r_n
    within = np.einsum("ij,ij->i", R, R)
    within -= r_n
    np.maximum(within, 0.0, out=within)
    np.sqrt(within, out=within)
    within /= tol_along
    return np.maximum(out, within, out=out)


class EdgeFit(NamedTuple):
    """Straight pieces of the chains: per point its piece, per piece its PCA line."""

    piece: NDArray[np.intp]
    """(m,) piece index of each point, 0..k-1."""
    count: NDArray[np.intp]
    """(k,) points per piece."""
    mean: NDArray[np.float64]
    """(k, 3) centroid, relative to the origin (m)."""
    axis: NDArray[np.float64]
    """(k, 3) unit direction of the line."""
    t_lo: NDArray[np.float64]
    """(k,) smallest coordinate of the piece's points along ``axis`` from ``mean`` (m)."""
    t_hi: NDArray[np.float64]
    """(k,) largest such coordinate (m)."""


def split_chains(
    points: NDArray[np.float64],
    labels: NDArray[np.intp],
    origin: NDArray[np.float64],
    pixel_angle: float,
    config: PerceptionConfig = DEFAULT_CONFIG,
) -> EdgeFit:
    """Split chains into straight pieces and fit their lines (step 2 of the module).

    A piece is straight when every point lies within its tolerance of the piece's PCA line:
    out of the plane G through the origin and the line (an angular error, which tilts G)
    ``max(line_tol_abs, line_tol_px * pixel_angle * range)``, within G
    ``max(jump_abs_tol, line_tol_along_rel * range)`` (mostly the depth error of an edge
    point seen at a grazing angle, which is large but leaves G unchanged). A bent piece is
    split at the point farthest from the chord between its two extreme points along the PCA
    axis; when that
    point is an extreme itself, or the chord fits (folded or parallel chains), it is split
    by the side of the PCA line instead. All bent pieces are split once per round; pieces
    with fewer than ``max(3, min_support)`` points are not split.

    Parameters
    ----------
    points : (m, 3) float64
        Edge points (m).
    labels : (m,) intp
        Chain index of each point, 0..n-1.
    origin : (3,) float64
        Sensor origin x (m).
    pixel_angle : float
        Angular grid step (rad).
    config : PerceptionConfig
        ``line_tol_abs``, ``line_tol_px``, ``line_tol_along_rel``, ``jump_abs_tol``,
        ``max_split_rounds``, ``min_support``.

    Returns
    -------
    EdgeFit
        The pieces and their lines (coordinates relative to ``origin``).
    """
    P = np.asarray(points, dtype=np.float64)
    seg = np.asarray(labels, dtype=np.intp).copy()
    o = np.asarray(origin, dtype=np.float64)
    if P.ndim != 2 or P.shape[1] != 3 or seg.shape != (P.shape[0],) or o.shape != (3,):
        raise ValueError(
            "split_chains: points (m, 3), labels (m,), origin (3,); "
            f"got {P.shape}, {seg.shape}, {o.shape}"
        )
    if P.shape[0] == 0:
        z = np.zeros((0, 3))
        return EdgeFit(seg, np.zeros(0, np.intp), z, z, np.zeros(0), np.zeros(0))
    V = P - o
    seg, ids, cnt, mean, ax, t, fin = _split_pieces(
        V, _tolerances(V, pixel_angle, config), seg, int(seg.max()) + 1, config
    )
    order, renumber = _by_id(ids, fin & (cnt > 0))
    t = t.take(order, axis=1)
    return EdgeFit(
        renumber.take(seg),
        cnt.take(order),
        mean.take(order, axis=0),
        ax.take(order, axis=0),
        t[0],
        t[1],
    )


def _tolerances(
    V: NDArray[np.float64], pixel_angle: float, config: PerceptionConfig
) -> NDArray[np.float64]:
    """Line tolerances (2, n) of the points V (n, 3) relative to the origin (m), out of G and
    within G, as :func:`split_chains` states them (one array: the points' rows are taken
    together)."""
    dist = _norm(V)
    tol = np.empty((2, dist.size))
    np.maximum(config.line_tol_abs, config.line_tol_px * pixel_angle * dist, out=tol[0])
    np.maximum(config.jump_abs_tol, config.line_tol_along_rel * dist, out=tol[1])
    return tol


def _by_id(
    ids: NDArray[np.intp], chosen: NDArray[np.bool_]
) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """The positions of the ``chosen`` pieces in the order of their ``ids`` (unique), and
    the map (max id + 1,) from an id to its rank in that order (-1 for the others)."""
    sel = chosen.nonzero()[0]
    order = sel.take(ids.take(sel).argsort())
    renumber = np.empty(int(ids.max()) + 1, dtype=np.intp)
    renumber.fill(-1)
    renumber[ids.take(order)] = np.arange(order.size)
    return order, renumber


def _split_pieces(
    V: NDArray[np.float64],
    tol: NDArray[np.float64],
    seg: NDArray[np.intp],
    k: int,
    config: PerceptionConfig,
    min_count: int = 0,
) -> tuple[NDArray, ...]:
    """:func:`split_chains` of the points V (m, 3) relative to the origin, with their
    tolerances (2, m) and chain labels 0..k-1 (m,), already checked; ``seg`` is overwritten.

    Every piece has an id: the chains 0..k-1, then each round's new pieces in the order of
    the pieces they split from. A round works on the undecided pieces, numbered 0..k-1 in
    the order of their ids: the pieces split in the round before, then the new pieces split
    off them. A piece may be empty (a label without points, or a degenerate split): it is
    never bent. Pieces with fewer than ``min_count`` points (never bent if ``min_count <=
    max(3, min_support)``) get no line fit: axis e_x, for callers that drop them.

    Returns
    -------
    seg : (m,) intp
        Piece id of each point.
    ids, cnt, mean, ax : (p,) intp, (p,) intp, (p, 3), (p, 3)
        Every piece of every round (a piece split in a round comes again in the next): its
        id, count and line, as in :class:`EdgeFit`.
    t : (2, p) float64
        Their ``t_lo`` and ``t_hi``.
    fin : (p,) bool
        Which of them are final: not split (empty pieces included).
    """
    min_split = max(3, config.min_support)
    ids = np.arange(k)
    next_id = k
    # The undecided points: their positions in V (``active``, None for all), their points
    # relative to the origin, their tolerances and their pieces' local numbers.
    active = None
    X, tp, ta, s = V, tol[0], tol[1], seg
    done: list[tuple[NDArray, ...]] = []
    for round_ in range(config.max_split_rounds + 1):
        cnt, mean, cov, Y, nonzero = _moments(X, s, k)
        if min_count:
            nonzero &= cnt >= min_count
        ax = _principal_axis(cov, nonzero)
        ax_s = ax.take(s, axis=0)
        t = np.einsum("ij,ij->i", Y, ax_s)
        n_g = _unit(_cross(mean, ax)).take(s, axis=0)
        R = t[:, None] * ax_s
        np.subtract(Y, R, out=R)
        err = _line_error(X, R, n_g, tp, ta)
        emax = np.zeros(k)
        np.maximum.at(emax, s, err)
        bad = emax > 1.0
        bad &= cnt >= min_split
        if round_ == config.max_split_rounds:
            bad[:] = False
        # The smallest and the largest t of each piece (rows t_min, t_max).
        t_ext = np.empty((2, k))
        t_ext[:] = _T_EXTREMES_START
        t_min, t_max = t_ext[0], t_ext[1]
        np.minimum.at(t_min, s, t)
        np.maximum.at(t_max, s, t)
        n_bad = np.count_nonzero(bad)
        # Every piece of the round, and which of them are finished (taken out at the end).
        done.append((ids, cnt, mean, ax, t_ext, ~bad))
        if n_bad == 0:
            break
        # Chord between the extreme points of each bent piece; split at the farthest point.
        # Only the points of bent pieces (``b``, positions in the round's points) take part;
        # of equal extremes (or farthest points) the last one counts.
        b = bad.take(s).nonzero()[0]
        s_b, t_b, X_b = s.take(b), t.take(b), X.take(b, axis=0)
        tp_b, ta_b = tp.take(b), ta.take(b)
        i_min = np.zeros(k, dtype=np.intp)
        i_max = np.zeros(k, dtype=np.intp)
        at = (t_b == t_min.take(s_b)).nonzero()[0]
        i_min[s_b.take(at)] = at
        at = (t_b == t_max.take(s_b)).nonzero()[0]
        i_max[s_b.take(at)] = at
        x_min, x_max = X_b.take(i_min, axis=0), X_b.take(i_max, axis=0)
        A = x_min.take(s_b, axis=0)
        ab = x_max.take(s_b, axis=0)
        ab -= A
        Q = X_b - A
        lam = np.einsum("ij,ij->i", Q, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300)
        n_c = _unit(_cross(x_min, x_max)).take(s_b, axis=0)
        ab *= lam[:, None]
        np.subtract(Q, ab, out=ab)
        chord_err = _line_error(X_b, ab, n_c, tp_b, ta_b)
        cmax = np.empty(k)
        cmax.fill(-1.0)
        np.maximum.at(cmax, s_b, chord_err)
        i_split = np.zeros(k, dtype=np.intp)
        at = (chord_err == cmax.take(s_b)).nonzero()[0]
        i_split[s_b.take(at)] = at
        by_side = bad & ((i_split == i_min) | (i_split == i_max) | (cmax <= 1.0))
        move = t_b > t_b.take(i_split).take(s_b)
        if np.count_nonzero(by_side):
            # Second axis: the principal axis of the covariance without the first.
            lam1 = np.einsum("ki,kij,kj->k", ax, cov, ax)
            ax2 = _principal_axis(cov - lam1[:, None, None] * ax[:, :, None] * ax[:, None, :])
            side = np.einsum("ij,ij->i", Y.take(b, axis=0), ax2.take(s_b, axis=0)) > 0.0
            move = np.where(by_side.take(s_b), side, move)
        # The j-th bent piece keeps local number j and id, its moved points form the piece
        # n_bad + j with the id next_id + j.
        rank = bad.cumsum() - 1
        r_b = rank.take(s_b)
        active = b if active is None else active.take(b)
        seg[active[move]] = r_b[move] + next_id
        ids = np.concatenate([ids.compress(bad), np.arange(next_id, next_id + n_bad)])
        next_id += n_bad
        k = 2 * n_bad
        X, tp, ta, s = X_b, tp_b, ta_b, r_b + move * n_bad
    ids, cnt, mean, ax, t, fin = zip(*done, strict=True)
    return (
        seg,
        np.concatenate(ids),
        np.concatenate(cnt),
        np.concatenate(mean),
        np.concatenate(ax),
        np.concatenate(t, axis=1),
        np.concatenate(fin),
    )


def plane_kinds(n_hat: NDArray[np.float64], tolerance_deg: float) -> NDArray[np.int8]:
    """Kind of each plane from the angle between n_hat and the vertical.

    Parameters
    ----------
    n_hat : (n, 3) float64
        Unit plane normals.
    tolerance_deg : float
        Angle (deg) from vertical (horizontal planes) or from horizontal (vertical planes).

    Returns
    -------
    (n,) int8
        PLANE_HORIZONTAL, PLANE_VERTICAL or PLANE_OBLIQUE.
    """
    n_hat = np.asarray(n_hat, dtype=np.float64)
    if n_hat.ndim != 2 or n_hat.shape[1] != 3:
        raise ValueError(f"plane_kinds: n_hat must have shape (n, 3), got {n_hat.shape}")
    nz = np.abs(n_hat[:, 2])
    cos_tol, sin_tol = _cos_sin_deg(tolerance_deg)
    kind = np.empty(n_hat.shape[0], dtype=np.int8)
    kind.fill(PLANE_OBLIQUE)
    kind[nz >= cos_tol] = PLANE_HORIZONTAL
    kind[nz <= sin_tol] = PLANE_VERTICAL
    return kind


@functools.lru_cache(maxsize=16)
def _cos_sin_deg(angle_deg: float) -> tuple[np.float64, np.float64]:
    """cos and sin of an angle in degrees, as NumPy computes them; cached, since the
    configured angles are few."""
    angle = np.deg2rad(angle_deg)
    return np.cos(angle), np.sin(angle)


def _point_segment_distance(
    q: NDArray[np.float64], a: NDArray[np.float64], b: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Distance (...) from points q to segments ab, broadcasting (..., 3)."""
    ab = b - a
    s = np.einsum("...j,...j->...", q - a, ab) / np.maximum(
        np.einsum("...j,...j->...", ab, ab), 1e-300
    )
    s = np.clip(s, 0.0, 1.0)
    return _norm(q - (a + s[..., None] * ab))


def occlusion_planes(
    disc: Discontinuities,
    origin: NDArray[np.float64],
    max_range: float,
    pixel_angle: float,
    config: PerceptionConfig = DEFAULT_CONFIG,
) -> OcclusionPlanes:
    """Occlusion planes G of one scan (steps 1-3 of the module).

    Parameters
    ----------
    disc : Discontinuities
        The scan's discontinuities.
    origin : (3,) float64
        Sensor origin x (m) the planes pass through.
    max_range : float
        D_max (m), the distance of the range edge O_r.
    pixel_angle : float
        Angular grid step (rad).
    config : PerceptionConfig
        Tolerances.

    Returns
    -------
    OcclusionPlanes
        Ordered by decreasing support.
    """
    o = np.asarray(origin, dtype=np.float64)
    if o.shape != (3,) or not np.isfinite(o).all():
        raise ValueError(f"occlusion_planes: origin must be a finite (3,) vector, got {origin!r}")
    if len(disc) == 0:
        return OcclusionPlanes.empty(o)
    chains, n_chains = label_chains(disc)
    V = disc.point - o
    # split_chains, without the pieces too small to become planes.
    piece, ids, cnt, mean, axis, t, fin = _split_pieces(
        V, _tolerances(V, pixel_angle, config), chains, n_chains, config, config.min_support
    )
    # Only pieces with enough support become planes.
    good, renumber = _by_id(ids, fin & (cnt >= config.min_support))
    if good.size == 0:
        return OcclusionPlanes.empty(o)
    k = good.size
    seg = renumber.take(piece)
    on = seg >= 0
    cnt = cnt.take(good)
    axis = axis.take(good, axis=0)
    # The two ends e0, e1 of each B_e, stacked (2, k, 3) -- as are the other pairs of
    # vectors below: one operation for both.
    E = mean.take(good, axis=0) + t.take(good, axis=1)[:, :, None] * axis

    # G through x and B_e; visible side: the far rays (which pass B_e) lie on +n_hat. With
    # the normal, the edge vector and their lengths.
    G = np.empty_like(E)
    _cross(E[0], E[1], out=G[0])
    np.subtract(E[1], E[0], out=G[1])
    norms = _norm(G)
    n_len, length = norms[0], norms[1]
    G_hat = G / np.maximum(norms, 1e-300)[:, :, None]
    n_hat, p_dir = G_hat[0], G_hat[1]
    far_offset = (disc.far_direction - disc.near_direction).compress(on, axis=0)
    seg_on = seg.compress(on)
    side = np.bincount(
        seg_on, np.einsum("ij,ij->i", far_offset, n_hat.take(seg_on, axis=0)), minlength=k
    )
    # e0, e1, r_hat, n_hat, p_hat of every plane, in one array (5, k, 3).
    F = np.empty((5, k, 3))
    np.copyto(F[3], np.where((side < 0)[:, None], -n_hat, n_hat))
    n_hat = F[3]

    # The frame (coordinates relative to x from here on).
    e0, edge = E[0], G[1]
    foot = e0 - np.einsum("ij,ij->i", e0, p_dir)[:, None] * p_dir
    r_len = _norm(foot)
    r_hat = np.divide(foot, np.maximum(r_len, 1e-300)[:, None], out=F[2])
    p_hat = _cross(n_hat, r_hat, out=F[4])
    flip = np.einsum("ij,ij->i", edge, p_hat) < 0
    np.copyto(F[:2], np.where(flip[:, None], E[::-1], E))

    keep = (
        (length >= config.min_edge_length)
        & (r_len > 1e-6)
        & (n_len > 1e-9 * r_len * length)
        & (side != 0)
    )
    idx = keep.nonzero()[0]
    idx = idx.take((-cnt.take(idx)).argsort(kind="stable"))
    F = F.take(idx, axis=1)
    cnt = cnt.take(idx)

    # One edge seen by both the azimuth and the elevation test gives two planes: a plane
    # whose edge lies in a better supported plane's G (ends within twice the angular
    # tolerance) and whose middle lies on that plane's edge (within the depth tolerance) is
    # dropped, and the better plane is extended over it.
    q = len(idx)
    if q > 1:
        n_hat = F[3]
        ii, jj = (n_hat @ n_hat.T >= _cos_sin_deg(config.duplicate_angle_deg)[0]).nonzero()
        upper = jj > ii  # each pair once, the better supported plane first
        ii, jj = ii.compress(upper), jj.compress(upper)
        if ii.size:
            # The ends a0, a1 of the better plane's edge, b0, b1 of the other's.
            a, b = F[:2].take(ii, axis=1), F[:2].take(jj, axis=1)
            mid = 0.5 * (b[0] + b[1])
            out = np.einsum("kij,ij->ki", b, n_hat.take(ii, axis=0))
            np.abs(out, out=out)
            tol = _tolerances(mid, pixel_angle, config)
            same = (np.maximum(out[0], out[1]) <= 2.0 * tol[0]) & (
                _point_segment_distance(mid, a[0], a[1]) <= tol[1]
            )
            pair = same.nonzero()[0]
            ii, jj = ii.take(pair), jj.take(pair)
            drop = np.zeros(q, dtype=bool)
            drop[jj] = True
            ext = ~drop.take(ii)
            if ext.any():
                # The better plane's edge from e0 along p_hat, from lo to hi: over both
                # ends of each plane it absorbs (b0's then b1's, in the order of the pairs).
                pair, ii = pair.compress(ext), ii.compress(ext)
                b = b.take(pair, axis=1)
                b -= a[0].take(pair, axis=0)
                s_ = np.einsum("kij,ij->ki", b, F[4].take(ii, axis=0)).ravel()
                ii = np.concatenate((ii, ii))
                lo_hi = np.zeros((2, q))
                lo_hi[1] = _norm(F[1] - F[0])
                np.minimum.at(lo_hi[0], ii, s_)
                np.maximum.at(lo_hi[1], ii, s_)
                F[:2] = F[0] + lo_hi[:, :, None] * F[4]
            F = F.compress(~drop, axis=1)
            cnt = cnt.compress(~drop)

    edge_ends = o + F[:2]
    far_ends = o + max_range * _unit(F[:2])
    # Valid by construction: finite (a piece with a non-finite point fails ``keep``), edges of
    # at least min_edge_length, r_hat and n_hat normalised by norms checked above zero, p_hat =
    # n_hat x r_hat with n_hat normal to the plane holding r_hat.
    return OcclusionPlanes.trusted(
        origin=o,
        edge_start=edge_ends[0],
        edge_end=edge_ends[1],
        r_hat=F[2],
        n_hat=F[3],
        p_hat=F[4],
        far_start=far_ends[0],
        far_end=far_ends[1],
        kind=plane_kinds(F[3], config.kind_tolerance_deg),
        support=cnt.astype(np.int32),
    )
