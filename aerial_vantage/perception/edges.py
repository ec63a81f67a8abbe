"""Step 2 from discontinuities to occlusion planes: straight obstacle edges B_e
(thesis 5.1.2, 5.5.2).

Each chain of edge points (:mod:`~aerial_vantage.perception.chains`) is split recursively
into straight pieces -- the obstacle edges B_e of fig. 5.1b -- by a PCA line fit with a
residual threshold: a bent piece is split at the point farthest from the chord between its
extreme points (Douglas-Peucker), all pieces at once per round.

A point's residual from its piece's line has two parts, each against its own tolerance
(:func:`line_tolerances`): out of the plane G through the sensor and the line -- the angular
error, which tilts G -- and within G -- mostly the depth error along the line of sight,
large where an edge's face is seen at a grazing angle, but leaving G unchanged.
:mod:`~aerial_vantage.perception.planes` turns each B_e into its occlusion plane.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from aerial_vantage.numerics import TOL, dot, norm, unit
from aerial_vantage.perception.config import DEFAULT_CONFIG, PerceptionConfig
from aerial_vantage.perception.fast import cross_rows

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
    out = dot(X, n)
    np.abs(out, out=out)
    out /= tol_perp
    r_n = dot(R, n)
    r_n *= r_n
    within = dot(R, R)
    within -= r_n
    np.maximum(within, 0.0, out=within)
    np.sqrt(within, out=within)
    within /= tol_along
    return np.maximum(out, within, out=out)


class EdgeFit(NamedTuple):
    """Straight pieces of the chains: per point its piece, per piece its PCA line."""

    piece: NDArray[np.intp]
    """(m,) piece index of each point, 0..k-1."""
    count: NDArray[np.intp]  # type: ignore[assignment]  # a field named like tuple.count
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
    pieces = split_pieces(
        V, line_tolerances(V, pixel_angle, config), seg, int(seg.max()) + 1, config
    )
    order, renumber = pieces_by_id(pieces.ids, pieces.final & (pieces.count > 0))
    t_lo, t_hi = pieces.t.take(order, axis=1)
    return EdgeFit(
        renumber.take(pieces.piece),
        pieces.count.take(order),
        pieces.mean.take(order, axis=0),
        pieces.axis.take(order, axis=0),
        t_lo,
        t_hi,
    )


def line_tolerances(
    V: NDArray[np.float64], pixel_angle: float, config: PerceptionConfig
) -> NDArray[np.float64]:
    """Line tolerances (2, n) of the points V (n, 3) relative to the origin (m), out of G and
    within G, as :func:`split_chains` states them (one array: the points' rows are taken
    together)."""
    dist = norm(V)
    tol = np.empty((2, dist.size))
    np.maximum(config.line_tol_abs, config.line_tol_px * pixel_angle * dist, out=tol[0])
    np.maximum(config.jump_abs_tol, config.line_tol_along_rel * dist, out=tol[1])
    return tol


def pieces_by_id(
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


class Pieces(NamedTuple):
    """Every piece of every round of :func:`split_pieces` (a piece split in a round comes
    again in the next), with the piece of each point."""

    piece: NDArray[np.intp]
    """(m,) piece id of each point."""
    ids: NDArray[np.intp]
    """(p,) the pieces' ids."""
    count: NDArray[np.intp]  # type: ignore[assignment]  # a field named like tuple.count
    """(p,) points per piece."""
    mean: NDArray[np.float64]
    """(p, 3) centroid, relative to the origin (m)."""
    axis: NDArray[np.float64]
    """(p, 3) unit direction of the line."""
    t: NDArray[np.float64]
    """(2, p) smallest and largest coordinate along ``axis`` from ``mean`` (m)."""
    final: NDArray[np.bool_]
    """(p,) whether the piece is final: not split (empty pieces included)."""


def split_pieces(
    V: NDArray[np.float64],
    tol: NDArray[np.float64],
    seg: NDArray[np.intp],
    k: int,
    config: PerceptionConfig,
    min_count: int = 0,
) -> Pieces:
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
    Pieces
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
        t = dot(Y, ax_s)
        n_g = unit(cross_rows(mean, ax)).take(s, axis=0)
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
        n_bad = int(np.count_nonzero(bad))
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
        lam = dot(Q, ab) / np.maximum(dot(ab, ab), TOL.tiny)
        n_c = unit(cross_rows(x_min, x_max)).take(s_b, axis=0)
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
            side = dot(Y.take(b, axis=0), ax2.take(s_b, axis=0)) > 0.0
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
    return Pieces(
        seg,
        np.concatenate(ids),
        np.concatenate(cnt),
        np.concatenate(mean),
        np.concatenate(ax),
        np.concatenate(t, axis=1),
        np.concatenate(fin),
    )
