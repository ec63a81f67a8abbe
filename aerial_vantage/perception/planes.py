"""Step 3 from discontinuities to occlusion planes: one plane G per obstacle edge B_e
(thesis 5.1.2, fig. 5.1; 5.5.2).

Section 5.5.2 extracts the occlusion planes "obtained by the range discontinuity upon
thresholding" from the 3-D scan; fig. 5.1b names their parts. The near sides of the
discontinuities are chained (:mod:`~aerial_vantage.perception.chains`, step 1) and split
into straight obstacle edges B_e (:mod:`~aerial_vantage.perception.edges`, step 2); here each
B_e with enough support gives one occlusion plane G through the sensor origin x and B_e, and
one edge seen by both the azimuth and the elevation test is kept once.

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

import numpy as np
from numpy.typing import NDArray

from aerial_vantage.numerics import TOL, dot, norm, unit
from aerial_vantage.perception.chains import label_chains
from aerial_vantage.perception.config import DEFAULT_CONFIG, PerceptionConfig
from aerial_vantage.perception.discontinuities import Discontinuities
from aerial_vantage.perception.edges import line_tolerances, pieces_by_id, split_pieces
from aerial_vantage.perception.fast import cross_rows
from aerial_vantage.perception.scene import (
    PLANE_HORIZONTAL,
    PLANE_OBLIQUE,
    PLANE_VERTICAL,
    OcclusionPlanes,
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
    s = dot(q - a, ab) / np.maximum(dot(ab, ab), TOL.tiny)
    s = np.clip(s, 0.0, 1.0)
    return norm(q - (a + s[..., None] * ab))


def occlusion_planes(
    disc: Discontinuities,
    origin: NDArray[np.float64],
    max_range: float,
    pixel_angle: float,
    config: PerceptionConfig = DEFAULT_CONFIG,
) -> OcclusionPlanes:
    """Occlusion planes G of one scan (section 5.1.2, fig. 5.1b, from the discontinuities of
    section 5.5.2; steps 1-3: chains, edges, planes).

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
    pieces = split_pieces(
        V, line_tolerances(V, pixel_angle, config), chains, n_chains, config, config.min_support
    )
    # Only pieces with enough support become planes.
    good, renumber = pieces_by_id(pieces.ids, pieces.final & (pieces.count >= config.min_support))
    if good.size == 0:
        return OcclusionPlanes.empty(o)
    k = good.size
    seg = renumber.take(pieces.piece)
    on = seg >= 0
    cnt = pieces.count.take(good)
    axis = pieces.axis.take(good, axis=0)
    mean = pieces.mean.take(good, axis=0)
    t_lo, t_hi = pieces.t.take(good, axis=1)
    # The ends e0, e1 of each B_e, relative to x from here on.
    e0 = mean + t_lo[:, None] * axis
    e1 = mean + t_hi[:, None] * axis

    # G through x and B_e: its normal, and the edge's direction.
    normal = cross_rows(e0, e1)
    edge = e1 - e0
    n_len, length = norm(normal), norm(edge)
    n_hat = normal / np.maximum(n_len, TOL.tiny)[:, None]
    p_dir = edge / np.maximum(length, TOL.tiny)[:, None]
    # Visible side: the far rays (which pass B_e) lie on +n_hat.
    far_offset = (disc.far_direction - disc.near_direction).compress(on, axis=0)
    seg_on = seg.compress(on)
    side = np.bincount(seg_on, dot(far_offset, n_hat.take(seg_on, axis=0)), minlength=k)
    n_hat = np.where((side < 0)[:, None], -n_hat, n_hat)
    # The frame: r_hat towards the foot of the perpendicular from x onto B_e's line,
    # p_hat = n_hat x r_hat along B_e, and e0 -> e1 along +p_hat.
    foot = e0 - dot(e0, p_dir)[:, None] * p_dir
    r_len = norm(foot)
    r_hat = foot / np.maximum(r_len, TOL.tiny)[:, None]
    p_hat = cross_rows(n_hat, r_hat)
    flip = (dot(edge, p_hat) < 0)[:, None]
    e0, e1 = np.where(flip, e1, e0), np.where(flip, e0, e1)

    keep = (
        (length >= config.min_edge_length)
        & (r_len > TOL.edge_offset)
        & (n_len > TOL.plane_normal * r_len * length)
        & (side != 0)
    )
    idx = keep.nonzero()[0]
    idx = idx.take((-cnt.take(idx)).argsort(kind="stable"))  # by decreasing support
    e0, e1, r_hat, n_hat, p_hat = (x.take(idx, axis=0) for x in (e0, e1, r_hat, n_hat, p_hat))
    cnt = cnt.take(idx)
    if idx.size > 1:
        e0, e1, kept = _absorb_duplicates(e0, e1, n_hat, p_hat, pixel_angle, config)
        if kept is not None:
            e0, e1, r_hat, n_hat, p_hat = (
                x.compress(kept, axis=0) for x in (e0, e1, r_hat, n_hat, p_hat)
            )
            cnt = cnt.compress(kept)

    # Valid by construction: finite (a piece with a non-finite point fails ``keep``), edges of
    # at least min_edge_length, r_hat and n_hat normalised by norms checked above zero, p_hat =
    # n_hat x r_hat with n_hat normal to the plane holding r_hat.
    return OcclusionPlanes.trusted(
        origin=o,
        edge_start=o + e0,
        edge_end=o + e1,
        r_hat=r_hat,
        n_hat=n_hat,
        p_hat=p_hat,
        far_start=o + max_range * unit(e0),
        far_end=o + max_range * unit(e1),
        kind=plane_kinds(n_hat, config.kind_tolerance_deg),
        support=cnt.astype(np.int32),
    )


def _absorb_duplicates(
    e0: NDArray[np.float64],
    e1: NDArray[np.float64],
    n_hat: NDArray[np.float64],
    p_hat: NDArray[np.float64],
    pixel_angle: float,
    config: PerceptionConfig,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_] | None]:
    """One edge seen by both the azimuth and the elevation test gives two planes: a plane
    whose edge lies in a better supported plane's G (ends within twice the angular
    tolerance), with normals within ``duplicate_angle_deg``, and whose middle lies on that
    plane's edge (within the depth tolerance) is dropped, and the better plane's edge is
    extended over it.

    ``e0``, ``e1``, ``n_hat``, ``p_hat`` (q, 3) are the planes' edge ends (relative to the
    sensor) and frames, by decreasing support. Returns the edge ends after the extensions
    and which planes stay (q,) bool, or None when no plane is dropped."""
    q = e0.shape[0]
    ii, jj = (n_hat @ n_hat.T >= _cos_sin_deg(config.duplicate_angle_deg)[0]).nonzero()
    upper = jj > ii  # each pair once, the better supported plane first
    ii, jj = ii.compress(upper), jj.compress(upper)
    if ii.size == 0:
        return e0, e1, None
    # The ends a0, a1 of the better plane's edge, b0, b1 of the other's.
    ends = np.stack((e0, e1))
    a, b = ends.take(ii, axis=1), ends.take(jj, axis=1)
    mid = 0.5 * (b[0] + b[1])
    out = dot(b, n_hat.take(ii, axis=0))
    np.abs(out, out=out)
    tol = line_tolerances(mid, pixel_angle, config)
    same = (np.maximum(out[0], out[1]) <= 2.0 * tol[0]) & (
        _point_segment_distance(mid, a[0], a[1]) <= tol[1]
    )
    pair = same.nonzero()[0]
    ii, jj = ii.take(pair), jj.take(pair)
    drop = np.zeros(q, dtype=bool)
    drop[jj] = True
    ext = ~drop.take(ii)
    if ext.any():
        # The better plane's edge from e0 along p_hat, from lo to hi: over both ends of each
        # plane it absorbs (b0's then b1's, in the order of the pairs).
        pair, ii = pair.compress(ext), ii.compress(ext)
        b = b.take(pair, axis=1)
        b -= a[0].take(pair, axis=0)
        s = dot(b, p_hat.take(ii, axis=0)).ravel()
        ii = np.concatenate((ii, ii))
        lo, hi = np.zeros(q), norm(e1 - e0)
        np.minimum.at(lo, ii, s)
        np.maximum.at(hi, ii, s)
        e0, e1 = e0 + lo[:, None] * p_hat, e0 + hi[:, None] * p_hat
    return e0, e1, ~drop
