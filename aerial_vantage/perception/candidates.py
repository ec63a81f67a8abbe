"""The range-only detector's step 2: the target candidates of a scan (sec. 3.8, in 3-D).

:func:`detect_clusters` takes the components of :func:`~.connected.connected_returns`
(labelled again at the finer ``fine_link_rel`` and ``fine_link_abs`` where they are too
large for a target), merges the small ones whose boxes come within ``merge_gap`` (one
object's fragments), and keeps a group as a candidate when it is target-sized, clear of the
ground and in front of what surrounds it; :class:`Detections` holds the candidates. The
detector as a whole is described in :mod:`.detector`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from aerial_vantage.perception.connected import DetectorConfig, _wraps, connected_returns
from aerial_vantage.sensing.scan import RangeScan


@dataclass(frozen=True, eq=False)
class Detections:
    """The candidates of one scan (k of them)."""

    centroid: NDArray[np.float64]
    """(k, 3) float64: mean of each candidate's hit points (m, world frame)."""
    extent: NDArray[np.float64]
    """(k, 3) float64: sides of each candidate's axis-aligned bounding box (m)."""
    n_rays: NDArray[np.int64]
    """(k,) int64: returns in each candidate."""
    labels: NDArray[np.int32]
    """(h, w) int32: the candidate of each ray, -1 for none."""
    n_components: int
    """Components of the whole scan (candidates or not)."""
    area: NDArray[np.float64] | None = None
    """(k,) float64: each candidate's apparent area (m^2), the solid angle of its rays
    times their range squared, sum of r^2 cos(e) da de: how much of the view it fills at
    unit distance (independent of range); None for hand-made candidates."""
    lower: NDArray[np.float64] | None = None
    """(k, 3) float64: low corner of each candidate's bounding box (m); None for
    hand-made candidates, whose boxes are then centred on their centroids
    (:attr:`box_lower`)."""

    def __len__(self) -> int:
        return self.centroid.shape[0]

    @property
    def box_lower(self) -> NDArray[np.float64]:
        """(k, 3) float64: :attr:`lower`, or ``centroid - extent / 2`` without it."""
        if self.lower is not None:
            return self.lower
        return np.asarray(self.centroid) - 0.5 * np.asarray(self.extent)

    def joint_diagonal(self, k: int) -> NDArray[np.float64]:
        """(n,) float64: the diagonal (m) of the bounding box holding both candidate ``k``
        and each candidate: whether the two can be fragments of one object of that size."""
        lo, hi = self.box_lower, self.box_lower + np.asarray(self.extent)
        return np.linalg.norm(np.maximum(hi, hi[k]) - np.minimum(lo, lo[k]), axis=1)

    def mask(self, k: int | None = None) -> NDArray[np.bool_]:
        """(h, w) bool: the rays of candidate ``k``, or of every candidate."""
        return self.labels >= 0 if k is None else self.labels == k


def _max_rays(scan: RangeScan, extent: float, r_min: NDArray[np.float64]) -> NDArray[np.float64]:
    """The most rays an object within a box of diagonal ``extent`` (m) can return when its
    nearest point is at ``r_min`` (m): its angular size over the grid's steps (the columns
    closest where the elevation is steepest), plus one row and column."""
    de = float(np.min(np.diff(scan.elevations))) if len(scan.elevations) > 1 else np.pi
    da = float(np.min(np.abs(np.diff(scan.azimuths)))) if len(scan.azimuths) > 1 else np.pi
    cos_e = max(float(np.min(np.cos(scan.elevations))), 1e-3)
    ang = 2.0 * np.arctan2(0.5 * extent, np.maximum(r_min, 1e-6))
    return (ang / (da * cos_e) + 2.0) * (ang / de + 2.0)


def _merge_fragments(lo, hi, gap: float) -> NDArray[np.int64]:
    """Group candidates whose bounding boxes come within ``gap`` (m) of each other (a
    helicopter's rotor and fuselage, split by the background seen between them); the group
    of each candidate, 0..g-1."""
    k = lo.shape[0]
    if k < 2:
        return np.zeros(k, dtype=np.int64)
    apart = np.maximum(lo[:, None] - hi[None], lo[None] - hi[:, None]).clip(min=0.0)
    near = np.linalg.norm(apart, axis=2) <= gap
    # Each candidate takes the smallest index it reaches (at most k rounds, a few in practice).
    least = np.arange(k)
    while True:
        step = np.where(near, least[None, :], k).min(axis=1)
        if np.array_equal(step, least):
            break
        least = step
    return np.unique(least, return_inverse=True)[1].astype(np.int64)


def detect_clusters(
    scan: RangeScan, config: DetectorConfig | None = None, *, fine: bool = True
) -> Detections:
    """Target candidates of ``scan`` from its ranges alone (steps 1 and 2 of the module
    docstring); ``scan.target_mask`` and ``scan.geom_ids`` are not read. ``fine = False``
    leaves out the second, finer segmentation of the large components (the first pass
    alone).

    Components with too many rays for a target-sized object at their nearest range
    (:func:`_max_rays`) are dropped before any hit point is computed; of the rest, those
    within ``merge_gap`` of each other are merged (fragments of one object), and a merged
    group is kept if it passes the size, ground and border tests.
    """
    cfg = config or DetectorConfig()
    labels, n = connected_returns(scan, cfg)
    r = np.asarray(scan.ranges, dtype=np.float64).ravel()
    few, count, rays = _few_rays(scan, labels, n, r, cfg)
    if fine and (cfg.fine_link_rel < cfg.link_rel or cfg.fine_link_abs < cfg.link_abs):
        # The rays of the large components, segmented again at the finer link: a target
        # within d_link of a surface behind it separates from that surface.
        finer = dataclasses.replace(cfg, link_rel=cfg.fine_link_rel, link_abs=cfg.fine_link_abs)
        relabelled, m = connected_returns(scan, finer)
        labels = np.where(few[labels] | (relabelled == 0), labels, relabelled + n).astype(np.int32)
        n += m
        few, count, rays = _few_rays(scan, labels, n, r, cfg)
    flat = labels.ravel()
    small_labels = np.flatnonzero(few)
    ray_label = flat[rays]
    order = np.argsort(ray_label, kind="stable")
    rays, ray_label = rays[order], ray_label[order]
    pts = _points_of(scan, rays)
    k = small_labels.size
    if k:
        starts = np.searchsorted(ray_label, small_labels)
        lo = np.minimum.reduceat(pts, starts, axis=0)
        hi = np.maximum.reduceat(pts, starts, axis=0)
        total = np.add.reduceat(pts, starts, axis=0)
        area = np.add.reduceat(_ray_areas(scan, rays), starts)
    else:
        lo = hi = total = np.zeros((0, 3))
        area = np.zeros(0)
    small_count = count[small_labels]
    diag = np.linalg.norm(hi - lo, axis=1)
    small = np.flatnonzero(diag <= cfg.max_extent)
    group = _merge_fragments(lo[small], hi[small], cfg.merge_gap)
    g = int(group.max()) + 1 if group.size else 0
    g_count = np.bincount(group, weights=small_count[small], minlength=g)
    g_lo = np.full((g, 3), np.inf)
    g_hi = np.full((g, 3), -np.inf)
    np.minimum.at(g_lo, group, lo[small])
    np.maximum.at(g_hi, group, hi[small])
    g_sum = np.zeros((g, 3))
    np.add.at(g_sum, group, total[small])
    g_area = np.zeros(g)
    np.add.at(g_area, group, area[small])
    g_diag = np.linalg.norm(g_hi - g_lo, axis=1)
    keep = (g_count >= cfg.min_rays) & (g_diag >= cfg.min_extent) & (g_diag <= cfg.max_extent)
    keep &= g_hi[:, 2] - g_lo[:, 2] <= cfg.max_height
    keep &= g_lo[:, 2] > cfg.ground_z + cfg.ground_clearance
    of_label = np.full(n + 1, -1, dtype=np.int64)  # the group of each component, or -1
    of_label[small_labels[small]] = group
    if keep.any():
        keep &= _in_front(scan, labels, of_label, g, cfg.max_occluded_border, rays)
    lookup = np.full(g + 1, -1, dtype=np.int32)
    lookup[np.flatnonzero(keep)] = np.arange(int(keep.sum()), dtype=np.int32)
    cand = lookup[of_label]  # of_label -1 indexes lookup[g] = -1
    return Detections(
        centroid=(g_sum[keep] / g_count[keep, None]).reshape(-1, 3),
        extent=(g_hi - g_lo)[keep].reshape(-1, 3),
        n_rays=g_count[keep].astype(np.int64),
        labels=cand[labels].astype(np.int32),
        n_components=n,
        area=g_area[keep],
        lower=g_lo[keep].reshape(-1, 3),
    )


def _few_rays(
    scan: RangeScan, labels: NDArray[np.int32], n: int, r: NDArray[np.float64], cfg: DetectorConfig
) -> tuple[NDArray[np.bool_], NDArray[np.int64], NDArray[np.int64]]:
    """few (n + 1,) bool: the components with no more rays than a target-sized object at
    their nearest range can return (:func:`_max_rays`), label 0 (no return) never; count
    (n + 1,) int64, the rays of each component; and rays (m,) int64, the flat indices of
    the rays of the ``few`` components, ascending.

    The nearest range is looked up only for the components within the bound at the scan's
    nearest return, the most rays any component can have (with one ray of slack for the
    rounding of :func:`_max_rays`): the rays of the ground and of large walls, most of the
    scan, are not visited."""
    flat = labels.ravel()
    count = np.bincount(flat, minlength=n + 1)
    r_near = np.min(r, where=flat > 0, initial=np.inf)
    maybe = count <= _max_rays(scan, cfg.max_extent, np.array([r_near]))[0] + 1.0
    maybe[0] = False
    on = np.flatnonzero(maybe[flat])
    r_min = np.full(n + 1, np.inf)
    np.minimum.at(r_min, flat[on], r[on])
    few = maybe & (count >= 1) & (count <= _max_rays(scan, cfg.max_extent, r_min))
    return few, count, on[few[flat[on]]]


def _points_of(scan: RangeScan, rays: NDArray[np.int64]) -> NDArray[np.float64]:
    """(k, 3) float64: hit points (m) of the flat ray indices ``rays``, in their order."""
    w = scan.shape[1]
    r = np.asarray(scan.ranges, dtype=np.float64).ravel()[rays]
    d = np.asarray(scan.directions, dtype=np.float64).reshape(-1, 3)[rays]
    return np.asarray(scan.origins, dtype=np.float64)[rays % w] + r[:, None] * d


def _ray_areas(scan: RangeScan, rays: NDArray[np.int64]) -> NDArray[np.float64]:
    """(k,) float64: the area (m^2) each ray of the flat indices ``rays`` covers at its
    range, r^2 cos(e) da de (da, de the grid's azimuth and elevation steps)."""
    w = scan.shape[1]
    de = float(np.min(np.diff(scan.elevations))) if len(scan.elevations) > 1 else np.pi
    da = float(np.min(np.abs(np.diff(scan.azimuths)))) if len(scan.azimuths) > 1 else np.pi
    r = np.asarray(scan.ranges, dtype=np.float64).ravel()[rays]
    e = np.asarray(scan.elevations, dtype=np.float64)[rays // w]
    return r * r * np.cos(e) * da * de


def _in_front(
    scan, labels, of_label, g: int, max_occluded: float, rays: NDArray[np.int64] | None = None
) -> NDArray[np.bool_]:
    """(g,) bool: whether at most ``max_occluded`` of each group's border pairs (a ray of the
    group beside a ray of something else, or of no return; dropouts left out) have the
    outside ray nearer. Only the four neighbours of the groups' rays are looked at:
    ``rays`` (flat indices), when given, holds every ray of every group (the others among
    them are ignored); without it the groups' rays are found in ``labels``."""
    h, w = scan.shape
    flat = labels.ravel()
    if rays is None:
        rays = np.flatnonzero(of_label[flat] >= 0)
    far = np.asarray(scan.ranges, dtype=np.float64).ravel()
    mine = of_label[flat[rays]]
    rays, mine = rays[mine >= 0], mine[mine >= 0]
    i, j = np.divmod(rays, w)
    # above, below, left, right (the azimuth wraps for a 360 deg laser)
    beside = np.stack([rays - w, rays + w, rays - 1, rays + 1])
    inside = np.stack([i > 0, i < h - 1, j > 0, j < w - 1])
    if _wraps(scan):
        beside[2, j == 0] += w
        beside[3, j == w - 1] -= w
        inside[2:] = True
    beside = np.where(inside, beside, rays)  # none: the ray itself, no border of its group
    theirs = far[beside]
    usable = (of_label[flat[beside]] != mine) & ~np.isnan(theirs)  # the group's rays return
    on = np.broadcast_to(mine, beside.shape)[usable]
    border = np.bincount(on, minlength=g)
    occluded = np.bincount(on, weights=(theirs < far[rays])[usable], minlength=g)
    return occluded <= max_occluded * np.maximum(border, 1.0)
