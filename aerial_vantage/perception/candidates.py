"""The range-only detector's step 2: the target candidates of a scan (sec. 3.8, in 3-D).

:func:`detect_clusters` takes the components of :func:`~.connected.connected_returns`
(labelled again at the finer ``fine_link_rel`` and ``fine_link_abs`` where they are too
large for a target), merges the small ones whose boxes come within ``merge_gap`` (one
object's fragments), and keeps a group as a candidate when it is target-sized, clear of the
ground and in front of what surrounds it (a lone return counts as target-sized only as far
away as a whole target may return no more, ``min_side``); :func:`clipped` tells the
candidates that may run on out of sight; :class:`Detections` holds the candidates. The
search for a target tied to the surface it hugs is in :mod:`.against_surface`; the detector
as a whole is described in :mod:`.detector`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from aerial_vantage.perception.connected import DetectorConfig, _wraps, connected_returns
from aerial_vantage.perception.grazing import grazing_end_labels
from aerial_vantage.perception.neighbours import neighbour_grid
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
    unit distance (independent of range). A scan of one row has no elevation step and
    takes de = pi, so there the sum, pi r times the width, grows with the range (a width
    instead was tried on the planar families and not kept: README, Sensing). None for
    hand-made candidates."""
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

    def joined(self, other: Detections) -> Detections:
        """These candidates and ``other``'s (of the same scan, on rays none of these holds),
        ``other``'s numbered after these."""
        k = len(self)
        labels = np.where(other.labels >= 0, other.labels + k, self.labels).astype(np.int32)
        return Detections(
            centroid=np.vstack([self.centroid, other.centroid]),
            extent=np.vstack([self.extent, other.extent]),
            n_rays=np.concatenate([self.n_rays, other.n_rays]),
            labels=labels,
            n_components=self.n_components + other.n_components,
            area=None
            if self.area is None or other.area is None
            else np.concatenate([self.area, other.area]),
            lower=np.vstack([self.box_lower, other.box_lower]),
        )

    def subset(self, keep: NDArray[np.bool_]) -> Detections:
        """The candidates ``keep`` (k,) bool, renumbered in order; the others' rays are no
        candidate's."""
        keep = np.asarray(keep, dtype=bool)
        number = np.full(len(self) + 1, -1, dtype=np.int32)  # [-1] for the rays of none
        number[:-1][keep] = np.arange(int(keep.sum()), dtype=np.int32)
        return Detections(
            centroid=self.centroid[keep].reshape(-1, 3),
            extent=np.asarray(self.extent)[keep].reshape(-1, 3),
            n_rays=self.n_rays[keep],
            labels=number[self.labels],
            n_components=self.n_components,
            area=None if self.area is None else self.area[keep],
            lower=self.box_lower[keep].reshape(-1, 3),
        )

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


def _merge_fragments(
    lo, hi, gap: float, max_extent: float = np.inf, max_height: float = np.inf
) -> NDArray[np.int64]:
    """Group candidates whose bounding boxes come within ``gap`` (m) of each other (a
    helicopter's rotor and fuselage, split by the background seen between them); the group
    of each candidate, 0..g-1. The pairs are joined nearest first, and only while the
    joined box stays within ``max_extent`` (its diagonal, m) and ``max_height`` (its
    vertical side, m): the fragments of one object of the target's size, not the target
    and the sliver of a wall beside it."""
    k = lo.shape[0]
    if k < 2:
        return np.zeros(k, dtype=np.int64)
    apart = np.maximum(lo[:, None] - hi[None], lo[None] - hi[:, None]).clip(min=0.0)
    dist = np.linalg.norm(apart, axis=2)
    a, b = np.nonzero(np.triu(dist <= gap, 1))
    root = np.arange(k)
    box_lo, box_hi = np.array(lo, dtype=np.float64), np.array(hi, dtype=np.float64)

    def find(x: int) -> int:
        while root[x] != x:
            x = int(root[x])
        return x

    for n in np.argsort(dist[a, b], kind="stable"):
        ra, rb = find(int(a[n])), find(int(b[n]))
        if ra == rb:
            continue
        joined_lo = np.minimum(box_lo[ra], box_lo[rb])
        joined_hi = np.maximum(box_hi[ra], box_hi[rb])
        size = joined_hi - joined_lo
        if np.linalg.norm(size) > max_extent or size[2] > max_height:
            continue
        keep, gone = min(ra, rb), max(ra, rb)
        root[gone] = keep
        box_lo[keep], box_hi[keep] = joined_lo, joined_hi
    groups = np.array([find(x) for x in range(k)])
    return np.unique(groups, return_inverse=True)[1].astype(np.int64)


def detect_clusters(
    scan: RangeScan,
    config: DetectorConfig | None = None,
    *,
    fine: bool = True,
    behind: bool = False,
) -> Detections:
    """Target candidates of ``scan`` from its ranges alone (steps 1 and 2 of the module
    docstring); ``scan.target_mask`` and ``scan.geom_ids`` are not read. ``fine = False``
    leaves out the second, finer segmentation of the large components (the first pass
    alone). ``behind = True`` gives, in place of the candidates, the groups that pass every
    test but the border's: objects seen past a nearer edge, in part (or slivers of
    background between two edges).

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
        near = np.minimum.reduceat(r[rays], starts)
    else:
        lo = hi = total = np.zeros((0, 3))
        area = near = np.zeros(0)
    small_count = count[small_labels]
    diag = np.linalg.norm(hi - lo, axis=1)
    small = np.flatnonzero(diag <= cfg.max_extent)
    group = _merge_fragments(lo[small], hi[small], cfg.merge_gap, cfg.max_extent, cfg.max_height)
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
    g_near = np.full(g, np.inf)
    np.minimum.at(g_near, group, near[small])
    keep = _target_sized(
        g_count, g_lo, g_hi, cfg, _widest(scan, cfg), _lone_far(scan, g_count, g_near, cfg)
    )
    of_label = np.full(n + 1, -1, dtype=np.int64)  # the group of each component, or -1
    of_label[small_labels[small]] = group
    if keep.any():
        front = _in_front(scan, labels, of_label, g, cfg.max_occluded_border, rays)
        keep &= ~front if behind else front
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


def _target_sized(
    count: NDArray[np.integer] | NDArray[np.floating],
    lo: NDArray[np.float64],
    hi: NDArray[np.float64],
    cfg: DetectorConfig,
    widest: float,
    lone: NDArray[np.bool_] | None = None,
) -> NDArray[np.bool_]:
    """(g,) bool: the groups of ``count`` (g,) returns in the boxes ``lo`` .. ``hi`` (g, 3)
    (m) that pass the candidate tests of size (``min_rays``, the diagonal within
    ``[min_extent, widest]``, :func:`_widest` of the scan, the height at most ``max_height``)
    and of the ground (the lowest point above ``ground_z + ground_clearance``). The groups
    ``lone`` (g,) bool, single returns as far as a whole target may return
    (:func:`_lone_far`), need not pass the first two."""
    diag = np.linalg.norm(hi - lo, axis=1)
    keep = (count >= cfg.min_rays) & (diag >= cfg.min_extent)
    if lone is not None:
        keep |= lone
    keep &= diag <= widest
    keep &= hi[:, 2] - lo[:, 2] <= cfg.max_height
    keep &= lo[:, 2] > cfg.ground_z + cfg.ground_clearance
    return keep


def _widest(scan: RangeScan, cfg: DetectorConfig) -> float:
    """The largest diagonal (m) of a candidate in ``scan``: ``max_extent``, and in a scan of
    one row, which cuts the target along a chord, ``max_slice_width`` if less."""
    if scan.shape[0] == 1:
        return min(cfg.max_extent, cfg.max_slice_width)
    return cfg.max_extent


def _lone_far(
    scan: RangeScan,
    count: NDArray[np.integer] | NDArray[np.floating],
    r_near: NDArray[np.float64],
    cfg: DetectorConfig,
) -> NDArray[np.bool_]:
    """(g,) bool: the groups of a single return (``count`` (g,)) whose range ``r_near`` (g,)
    (m) puts the grid's neighbouring rays more than the target's smallest side
    (``min_side``) apart in both directions, so that the whole target may return no more.
    A single-row laser has no rows to fall between: never there."""
    if len(scan.elevations) < 2 or len(scan.azimuths) < 2:
        return np.zeros(count.shape, dtype=bool)
    de = float(np.min(np.diff(scan.elevations)))
    da = float(np.min(np.abs(np.diff(scan.azimuths))))
    return (count == 1) & (r_near * min(de, da) >= cfg.min_side)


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
    range, r^2 cos(e) da de (da, de the grid's azimuth and elevation steps; pi for a grid of
    one row or column)."""
    w = scan.shape[1]
    de = float(np.min(np.diff(scan.elevations))) if len(scan.elevations) > 1 else np.pi
    da = float(np.min(np.abs(np.diff(scan.azimuths)))) if len(scan.azimuths) > 1 else np.pi
    r = np.asarray(scan.ranges, dtype=np.float64).ravel()[rays]
    e = np.asarray(scan.elevations, dtype=np.float64)[rays // w]
    return r * r * np.cos(e) * da * de


def clipped(scan: RangeScan, candidates: Detections, config: DetectorConfig) -> NDArray[np.bool_]:
    """(k,) bool: the candidates that may run on out of sight, so that their size and
    centre are those of a visible part only (a wall entering the view of a 180 deg laser,
    or reaching beyond its range, is a short line):

    * off the side of the view: a ray of theirs in the image's first or last column (none
      where the azimuth wraps round, a 360 deg laser). Not its first or last row: a target
      flying close above or below the laser runs off them, and is the one object there;
    * past the range: a ray of theirs beside a ray with no return, within the link distance
      ``link_abs + link_rel * r`` of ``max_range`` (the surface may go on just beyond it);
    * past a grazing step (:func:`grazing_ends`): at an end of one of their rows, the
      surface recedes along the row and the return beyond the end lies on its line, so
      that only the range step of a surface seen at grazing incidence parted them (a
      wall's end face and the first metres of its side, the rest of that side beyond).
    """
    labels = candidates.labels
    out = np.zeros(len(candidates), dtype=bool)
    if not len(candidates):
        return out
    edge = [] if _wraps(scan) else [labels[:, 0], labels[:, -1]]
    for line in edge:
        out[line[line >= 0]] = True
    r = np.asarray(scan.ranges, dtype=np.float64).ravel()
    flat = labels.ravel()
    near_limit = r + config.link_abs + config.link_rel * r >= scan.max_range
    rays = np.flatnonzero((flat >= 0) & near_limit)
    if rays.size:
        h, w = scan.shape
        grid = neighbour_grid(h, w, _wraps(scan))
        steps = grid.offset[:, None] + rays[None]  # the four neighbours of each such ray
        none = np.isposinf(r[grid.ray[steps]]) & grid.inside[steps]
        out[flat[rays[none.any(axis=0)]]] = True
    out |= grazing_ends(scan, candidates, config)
    return out


def grazing_ends(
    scan: RangeScan, candidates: Detections, config: DetectorConfig
) -> NDArray[np.bool_]:
    """(k,) bool: the candidates seen in one row whose surface runs on past an end at
    grazing incidence, within ``fine_link_abs`` of its line
    (:func:`~.grazing.grazing_end_labels`): the piece of a larger surface, such as a wall's
    end with the first metres of its side."""
    out = np.zeros(len(candidates), dtype=bool)
    if len(candidates):
        out[grazing_end_labels(scan, candidates.labels, config.fine_link_abs)] = True
    return out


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
    # the four neighbours (across the azimuth seam of a 360 deg laser)
    grid = neighbour_grid(h, w, _wraps(scan))
    steps = grid.offset[:, None] + rays[None]
    beside = np.where(grid.inside[steps], grid.ray[steps], rays)  # none: the ray itself
    theirs = far[beside]
    usable = (of_label[flat[beside]] != mine) & ~np.isnan(theirs)  # the group's rays return
    on = np.broadcast_to(mine, beside.shape)[usable]
    border = np.bincount(on, minlength=g)
    occluded = np.bincount(on, weights=(theirs < far[rays])[usable], minlength=g)
    return occluded <= max_occluded * np.maximum(border, 1.0)
