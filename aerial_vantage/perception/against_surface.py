"""The range-only detector's search for a target tied to the surface it hugs (step 4 of
:mod:`.detector`'s docstring).

A target hovering against a wall or a roof seen obliquely is tied to it by the returns of
its rim, which graze the surface a few centimetres from the surface's own, at either link
of :func:`~.connected.connected_returns`. :func:`crowded` tells when a candidate has
something just beside it in depth (it may be such a target's fragment);
:func:`detect_against_surface` finds the objects standing in front of the plane of the
surface around a point; :func:`search_against_surface` adds what it finds to a scan's
candidates, as the detector does when its gate is empty or crowded.
"""

from __future__ import annotations

import numpy as np
import scipy.ndimage as ndi
from numpy.typing import NDArray

from aerial_vantage.perception.candidates import (
    Detections,
    _in_front,
    _lone_far,
    _merge_fragments,
    _points_of,
    _ray_areas,
    _target_sized,
    _widest,
)
from aerial_vantage.perception.connected import DetectorConfig, _wraps
from aerial_vantage.sensing.scan import RangeScan


def search_against_surface(
    scan: RangeScan,
    candidates: Detections,
    gated: NDArray[np.bool_],
    centre: NDArray[np.float64],
    radius: float,
    config: DetectorConfig,
) -> Detections:
    """The ``candidates`` with those of :func:`detect_against_surface` in the ball of
    ``radius`` (m) around ``centre`` (3,), on the rays of no candidate but those ``gated``
    (k,) bool; unchanged when ``radius`` exceeds ``surface_max_radius``. A candidate found
    there that shares rays with one of the segmentation's and holds more rays replaces it
    (the whole target where only a fragment stood apart from the surface behind it); one
    that shares rays with two or more is dropped (it would join objects the segmentation
    told apart)."""
    if radius > config.surface_max_radius:
        return candidates
    others = np.isin(candidates.labels, np.flatnonzero(~gated))
    found = detect_against_surface(scan, centre, radius, config, taken=others)
    keep = np.ones(len(found), dtype=bool)
    replaced = np.zeros(len(candidates), dtype=bool)
    for j in range(len(found)):
        held = np.unique(candidates.labels[found.labels == j])
        held = held[held >= 0]
        if held.size > 1 or (held.size == 1 and found.n_rays[j] <= candidates.n_rays[held[0]]):
            keep[j] = False
        else:
            replaced[held] = True
    if not keep.any():
        return candidates
    return candidates.subset(~replaced).joined(found.subset(keep))


def detect_against_surface(
    scan: RangeScan,
    centre: NDArray[np.float64],
    radius: float,
    config: DetectorConfig | None = None,
    taken: NDArray[np.bool_] | None = None,
) -> Detections:
    """Candidates standing in front of the surface around ``centre`` (3,) (m): a target
    hugging a wall or a roof, which the range links of step 1 tie to it at either pass (the
    returns of its rim graze the surface, a few centimetres from the surface's own).

    1. The returns within ``radius`` + 1 m of ``centre`` (but for the rays ``taken`` (h, w)
       bool, already another candidate's), and the plane of most of them: RANSAC (Fischler
       and Bolles 1981; 64 fixed-seed hypotheses of three returns, inliers within
       ``surface_inlier``), refitted to its inliers by least squares. A wall, a roof or the
       ground around a target-sized object holds most of the returns there.
    2. The returns more than ``surface_offset`` in front of the plane (on the laser's side)
       are labelled in 4-connected groups of the range image. A group that reaches out of
       the ball of ``radius`` is a surface running on (another wall, a clipped patch), not
       an object in it; the others pass the tests of :func:`detect_clusters` (size, height,
       ground, border) to be candidates.

    ``radius`` should hold the gate's centroids and half the target's extent. Nothing is
    returned without a plane (fewer than 20 returns, a plane of fewer inliers than half of
    them, or one whose inliers span no more than ``max_extent``: an object of the target's
    size, not a surface)."""
    cfg = config or DetectorConfig()
    h, w = scan.shape
    empty = Detections(
        np.zeros((0, 3)),
        np.zeros((0, 3)),
        np.zeros(0, dtype=np.int64),
        np.full((h, w), -1, dtype=np.int32),
        0,
        np.zeros(0),
        np.zeros((0, 3)),
    )
    r = np.asarray(scan.ranges, dtype=np.float64).ravel()
    usable = np.isfinite(r) if taken is None else np.isfinite(r) & ~taken.ravel()
    # only the rays towards the ball can end in it
    eye = np.asarray(scan.origins, dtype=np.float64).mean(axis=0)
    towards = np.asarray(centre, dtype=np.float64) - eye
    dist = float(np.linalg.norm(towards))
    if dist > radius + 1.0:
        cone = np.sqrt(1.0 - ((radius + 1.0) / dist) ** 2)  # cos of the ball's half angle
        usable &= np.asarray(scan.directions).reshape(-1, 3) @ (towards / dist) >= cone
    rays = np.flatnonzero(usable)
    pts = _points_of(scan, rays)
    d = np.linalg.norm(pts - np.asarray(centre, dtype=np.float64), axis=1)
    near = d <= radius + 1.0
    rays, pts, d = rays[near], pts[near], d[near]
    if rays.size < 20:
        return empty
    normal, point, on = _dominant_plane(pts, cfg.surface_inlier)
    if normal is None or np.linalg.norm(np.ptp(pts[on], axis=0)) <= cfg.max_extent:
        return empty  # no plane, or one of an object of the target's size, not a surface
    if float(normal @ (eye - point)) < 0:
        normal = -normal  # towards the laser
    front = (pts - point) @ normal > cfg.surface_offset
    image = np.zeros(h * w, dtype=bool)
    image[rays[front]] = True
    labels, m = ndi.label(image.reshape(h, w))
    flat = labels.ravel()[rays]
    beyond = np.zeros(m + 1, dtype=bool)
    beyond[flat[front & (d > radius)]] = True  # groups running out of the ball
    beyond[0] = True
    inside = front & ~beyond[flat]
    if not inside.any():
        return empty
    ids, part = np.unique(flat[inside], return_inverse=True)
    p = pts[inside]
    lo = np.full((ids.size, 3), np.inf)
    hi = np.full((ids.size, 3), -np.inf)
    np.minimum.at(lo, part, p)
    np.maximum.at(hi, part, p)
    # the parts within merge_gap of each other are one object's (its rim, nearer the
    # surface than surface_offset, left out between them)
    merged = _merge_fragments(lo, hi, cfg.merge_gap, cfg.max_extent, cfg.max_height)
    group = merged[part]
    g = int(merged.max()) + 1
    lo = np.stack([lo[merged == j].min(axis=0) for j in range(g)])
    hi = np.stack([hi[merged == j].max(axis=0) for j in range(g)])
    count = np.bincount(group, minlength=g)
    total = np.zeros((g, 3))
    np.add.at(total, group, p)
    area = np.bincount(group, weights=_ray_areas(scan, rays[inside]), minlength=g)
    near = np.full(g, np.inf)
    np.minimum.at(near, group, np.asarray(scan.ranges, dtype=np.float64).ravel()[rays[inside]])
    keep = _target_sized(count, lo, hi, cfg, _widest(scan, cfg), _lone_far(scan, count, near, cfg))
    of_label = np.full(m + 1, -1, dtype=np.int64)
    of_label[ids] = merged
    ray_group = np.zeros(h * w, dtype=np.int32)
    ray_group[rays[inside]] = flat[inside]
    grouped = ray_group.reshape(h, w)
    if keep.any():
        keep &= _in_front(scan, grouped, of_label, g, cfg.max_occluded_border)
    lookup = np.full(g + 1, -1, dtype=np.int32)
    lookup[np.flatnonzero(keep)] = np.arange(int(keep.sum()), dtype=np.int32)
    return Detections(
        centroid=(total[keep] / count[keep, None]).reshape(-1, 3),
        extent=(hi - lo)[keep].reshape(-1, 3),
        n_rays=count[keep].astype(np.int64),
        labels=lookup[of_label[grouped]].astype(np.int32),
        n_components=g,
        area=area[keep].astype(np.float64),  # (bincount with weights: float already)
        lower=lo[keep].reshape(-1, 3),
    )


def _dominant_plane(
    pts: NDArray[np.float64], inlier: float, hypotheses: int = 64, scored: int = 256
) -> tuple[NDArray[np.float64] | None, NDArray[np.float64], NDArray[np.bool_]]:
    """The unit normal (3,), a point (3,) and the inliers (n,) bool of the plane most of
    ``pts`` (n, 3) lie within ``inlier`` (m) of: RANSAC with a fixed seed (the same points,
    the same plane), each hypothesis scored on the same ``scored`` of the points, the best
    refitted to all its inliers (the direction of least spread, ``numpy.linalg.svd``);
    normal None when fewer than half the points are its inliers."""
    rng = np.random.default_rng(0)
    n = pts.shape[0]
    none = np.zeros(n, dtype=bool)
    triples = rng.integers(0, n, size=(hypotheses, 3))
    a, b, c = pts[triples[:, 0]], pts[triples[:, 1]], pts[triples[:, 2]]
    normals = np.cross(b - a, c - a)
    length = np.linalg.norm(normals, axis=1)
    ok = length > 1e-9
    if not ok.any():
        return None, pts.mean(axis=0), none
    normals, a = normals[ok] / length[ok, None], a[ok]
    sample = pts[rng.choice(n, size=min(n, scored), replace=False)]
    offsets = np.einsum("hj,hj->h", normals, a)  # each plane: normal . x = offset
    support = (np.abs(sample @ normals.T - offsets) <= inlier).sum(axis=0)
    best = int(np.argmax(support))
    on = np.abs(pts @ normals[best] - offsets[best]) <= inlier
    if on.sum() < 0.5 * n:
        return None, pts.mean(axis=0), none
    point = pts[on].mean(axis=0)
    normal = np.linalg.svd(pts[on] - point, full_matrices=False)[2][-1]
    return normal, point, on


def crowded(scan: RangeScan, detections: Detections, k: int, gap: float, reach: int = 2) -> bool:
    """Whether a ray within ``reach`` rows and columns of candidate ``k``'s rays (outside
    them) returns within ``gap`` (m) of their ranges: something just behind or beside it in
    depth -- a surface, or more of the object tied to a surface (the search of
    :func:`detect_against_surface` is for those). Looked at in the candidate's window of the
    range image only."""
    mine = detections.labels == k
    flat = np.flatnonzero(mine)  # (np.nonzero on the 2-D mask is some 8x slower)
    if flat.size == 0:
        return False
    h, w = scan.shape
    rows, cols = np.divmod(flat, w)
    r = np.asarray(scan.ranges, dtype=np.float64)
    theirs = r.ravel()[flat]
    r_lo, r_hi = float(theirs.min()) - gap, float(theirs.max()) + gap
    rs = np.arange(max(rows.min() - reach, 0), min(rows.max() + reach + 1, h))
    if _wraps(scan) and cols.max() - cols.min() > w // 2:
        cs = np.arange(w)  # across the seam: every column
    elif _wraps(scan):
        cs = np.arange(cols.min() - reach, cols.max() + reach + 1) % w
    else:
        cs = np.arange(max(cols.min() - reach, 0), min(cols.max() + reach + 1, w))
    ours = mine[np.ix_(rs, cs)]
    near = ndi.binary_dilation(ours, structure=np.ones((2 * reach + 1, 2 * reach + 1), bool))
    ring = r[np.ix_(rs, cs)][near & ~ours]
    return bool(np.any((ring >= r_lo) & (ring <= r_hi)))
