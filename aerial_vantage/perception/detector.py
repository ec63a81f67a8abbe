"""A target detector that reads only the ranges, and the association that confirms its track.

The oracle (``RangeScan.target_mask``, MuJoCo's geom labels) is ground truth; this module
finds the target as a real laser tracker would, after the segmentation of sec. 3.8 (fig.
3.27b: "data points into clusters ... one of the clusters is the target"), extended to the
3-D range image:

1. **Connected returns.** Two neighbouring rays of the range image (left/right, up/down; the
   azimuth wraps for a 360 deg laser) belong together when both return and their ranges
   differ by at most ``d_link = link_abs + link_rel * max(r, r')`` -- the step between
   returns of one surface grows with range and obliquity, the step from an object to what
   lies behind it does not. The components (``scipy.ndimage.label``) are the objects in
   view; a building and the ground it stands on form one large component. The rays of the
   components too large for a target are labelled again at the finer ``fine_link_rel``: a
   target hovering just in front of a wall or a roof, linked to it by its rim rays, then
   stands apart (the surface falls into patches that the tests below leave out). Small components
   whose boxes come within ``merge_gap`` are one object's fragments (the rotor and the
   fuselage, with background seen between them) and are merged.
2. **Candidates.** A component is kept when it is target-sized (``min_rays`` returns, its
   bounding box diagonal within ``[min_extent, max_extent]``, its height at most
   ``max_height``), clear of the ground (its lowest
   point above ``ground_z + ground_clearance``) and in front of what surrounds it: of the
   neighbour pairs across its border, at most ``max_occluded_border`` may have the outside ray
   nearer (a sliver of background seen past an edge lies behind its border; a helicopter in
   the air lies in front of it).
3. **Association** (:class:`TrackConfirmation`): the caller's prediction of the target
   (position and covariance, e.g. the target filter's) gates the candidates by Mahalanobis
   distance (chi-square quantile, ``scipy.stats.chi2``); the nearest in the gate is the
   target's detection, and the track is confirmed after ``confirm_scans`` consecutive scans
   with one, dropped after ``drop_scans`` without.

4. **The stage** (:class:`ClusterDetector`): each scan, the gate is centred on perception's
   previous target estimate (its position, the centroid of the last detection handed out)
   with a spread ``s = spread + V * dt`` per axis, V the tracker's speed bound (which bounds
   the target's, V' <= V) and dt the time since that detection; before any detection, on
   the cue (the target's designated start). The rays of the associated candidate are the
   target's -- for perception's target estimate and for the rays its discontinuity search
   treats as transparent -- once the track is confirmed; the other candidates stay
   obstacles. The centre moves on by the estimate's velocity (clipped to V) when it has
   one. A candidate that the previous scan's other candidates explain better than the
   prediction does (nearer, in the same metric, to one of them than to the gate's centre)
   is that other object moving on, not the target, and is not eligible: a passer-by that
   hides the target is not taken for it when the gate grows. The other candidates are
   those of the last scan in which one was taken (only then are they known not to be it),
   but for those within half the largest target extent of it (its fragments).

The episode stepper (:class:`~aerial_vantage.experiment.episode.EpisodeStepper`) runs the
stage when the world's ``[sensor] detector`` is ``"cluster"`` and hands perception
``scan.relabelled(mask)``: a scan without geom labels.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import scipy.ndimage as ndi
from numpy.typing import NDArray
from scipy.stats import chi2

from aerial_vantage.perception.scene import TargetEstimate
from aerial_vantage.sensing.scan import RangeScan


@dataclass(frozen=True)
class DetectorConfig:
    """Parameters of :func:`detect_clusters` (lengths in m)."""

    link_abs: float = 0.3
    """Constant part of the neighbour link distance d_link (m)."""
    link_rel: float = 0.06
    """Range-proportional part of d_link (per m of range): about three times the 1 deg
    spacing, so a surface seen obliquely still holds together."""
    min_rays: int = 2
    """Fewest returns of a candidate."""
    min_extent: float = 0.1
    """Smallest bounding-box diagonal of a candidate (m)."""
    max_extent: float = 3.0
    """Largest bounding-box diagonal of a candidate (m): the helicopter is 1.9 m long with a
    1.5 m rotor."""
    fine_link_rel: float = 0.02
    """link_rel of a second pass over the rays of the components too large for a target
    (per m of range): a target within d_link of a wall or roof behind it joins that
    surface's component, and separates from it at this finer link (``link_rel`` or more: no
    second pass)."""
    max_height: float = 1.0
    """Largest vertical side of a candidate's bounding box (m): the helicopter stands 0.62 m
    from skids to rotor, and its 1.5 m rotor tilted by 15 deg adds 0.4 m; a person, a
    lamp post or a box of a crowd stands taller."""
    ground_z: float = 0.0
    """Height of the ground (m, world frame)."""
    ground_clearance: float = 0.3
    """A candidate's lowest point must be this far above the ground (m)."""
    max_occluded_border: float = 0.25
    """Largest fraction of a candidate's border pairs where the outside ray is nearer."""
    merge_gap: float = 0.5
    """Small components whose bounding boxes come this close (m) are one object's fragments."""

    def __post_init__(self) -> None:
        names = (
            "link_abs",
            "link_rel",
            "fine_link_rel",
            "min_extent",
            "max_extent",
            "max_height",
            "ground_clearance",
            "merge_gap",
        )
        for name in names:
            if not getattr(self, name) >= 0:
                raise ValueError(f"DetectorConfig.{name} must be >= 0, got {getattr(self, name)}")
        if self.min_extent > self.max_extent:
            raise ValueError("DetectorConfig.min_extent must not exceed max_extent")
        if self.min_rays < 1 or not 0 <= self.max_occluded_border <= 1:
            raise ValueError("DetectorConfig: min_rays >= 1, max_occluded_border in [0, 1]")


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

    def __len__(self) -> int:
        return self.centroid.shape[0]

    def mask(self, k: int | None = None) -> NDArray[np.bool_]:
        """(h, w) bool: the rays of candidate ``k``, or of every candidate."""
        return self.labels >= 0 if k is None else self.labels == k


def connected_returns(scan: RangeScan, config: DetectorConfig) -> tuple[NDArray[np.int32], int]:
    """Step 1: the components of the range image's link graph.

    Two neighbouring rays are linked when both return and their ranges differ by at most
    ``link_abs + link_rel * max(r, r')``: the step between two returns of one surface grows
    with range (and with the obliquity of the surface), a step from an object to what lies
    behind it does not.

    Returns
    -------
    labels : (h, w) int32
        Component of each ray, in 1..n; 0 for a ray without a return.
    n : int
        Largest label (components joined across the seam leave their larger labels unused).

    The graph is labelled by ``scipy.ndimage.label`` on the image of nodes and links
    interleaved, (2h - 1, 2w - 1): rays at even (row, column), the link to the right or above
    between them, 4-connected -- one C pass instead of a sparse graph of 65,000 edges. The
    seam of a 360 deg laser (last column to first) is joined afterwards on the labels.
    """
    h, w = scan.shape
    r = np.asarray(scan.ranges, dtype=np.float64)
    a, b = config.link_abs, config.link_rel

    def linked(r0, r1):
        with np.errstate(invalid="ignore"):
            d = np.abs(r0 - r1)  # finite exactly when both rays return
            return (d <= a + b * np.fmax(r0, r1)) & np.isfinite(d)

    big = np.zeros((2 * h - 1, 2 * w - 1), dtype=bool)
    big[::2, ::2] = np.isfinite(r)
    big[::2, 1::2] = linked(r[:, :-1], r[:, 1:])
    big[1::2, ::2] = linked(r[:-1], r[1:])
    lab, n = ndi.label(big)
    labels = lab[::2, ::2].astype(np.int32)
    if w > 2 and _wraps(scan):
        seam = linked(r[:, -1], r[:, 0])
        pairs = {(int(u), int(v)) for u, v in zip(labels[seam, -1], labels[seam, 0], strict=True)}
        pairs = {p for p in pairs if p[0] != p[1]}
        if pairs:  # a few dozen at most (one per row): a union-find over them
            root = np.arange(n + 1, dtype=np.int32)

            def find(x: int) -> int:
                while root[x] != x:
                    x = int(root[x])
                return x

            for u, v in pairs:
                ru, rv = find(u), find(v)
                root[max(ru, rv)] = min(ru, rv)
            for x in range(n + 1):
                root[x] = find(x)
            labels = root[labels]  # labels with gaps (the merged ones' numbers unused)
    return labels, int(n)


def _wraps(scan: RangeScan) -> bool:
    """Whether the first and last columns are neighbours (a 360 deg laser)."""
    return bool(scan.fov >= 2 * np.pi - 1e-9)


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


def detect_clusters(scan: RangeScan, config: DetectorConfig | None = None) -> Detections:
    """Target candidates of ``scan`` from its ranges alone (steps 1 and 2 of the module
    docstring); ``scan.target_mask`` and ``scan.geom_ids`` are not read.

    Components with too many rays for a target-sized object at their nearest range
    (:func:`_max_rays`) are dropped before any hit point is computed; of the rest, those
    within ``merge_gap`` of each other are merged (fragments of one object), and a merged
    group is kept if it passes the size, ground and border tests.
    """
    cfg = config or DetectorConfig()
    labels, n = connected_returns(scan, cfg)
    r = np.asarray(scan.ranges, dtype=np.float64).ravel()
    few = _few_rays(scan, labels, n, r, cfg)
    if cfg.fine_link_rel < cfg.link_rel:
        # The rays of the large components, segmented again at the finer link: a target
        # within d_link of a surface behind it separates from that surface.
        fine, m = connected_returns(scan, dataclasses.replace(cfg, link_rel=cfg.fine_link_rel))
        labels = np.where(few[labels] | (fine == 0), labels, fine + n).astype(np.int32)
        n += m
        few = _few_rays(scan, labels, n, r, cfg)
    flat = labels.ravel()
    count = np.bincount(flat, minlength=n + 1)
    small_labels = np.flatnonzero(few)
    rays = np.flatnonzero(few[flat])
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
    else:
        lo = hi = total = np.zeros((0, 3))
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
    g_diag = np.linalg.norm(g_hi - g_lo, axis=1)
    keep = (g_count >= cfg.min_rays) & (g_diag >= cfg.min_extent) & (g_diag <= cfg.max_extent)
    keep &= g_hi[:, 2] - g_lo[:, 2] <= cfg.max_height
    keep &= g_lo[:, 2] > cfg.ground_z + cfg.ground_clearance
    of_label = np.full(n + 1, -1, dtype=np.int64)  # the group of each component, or -1
    of_label[small_labels[small]] = group
    if keep.any():
        keep &= _in_front(scan, labels, of_label, g, cfg.max_occluded_border)
    lookup = np.full(g + 1, -1, dtype=np.int32)
    lookup[np.flatnonzero(keep)] = np.arange(int(keep.sum()), dtype=np.int32)
    cand = lookup[of_label]  # of_label -1 indexes lookup[g] = -1
    return Detections(
        centroid=(g_sum[keep] / g_count[keep, None]).reshape(-1, 3),
        extent=(g_hi - g_lo)[keep].reshape(-1, 3),
        n_rays=g_count[keep].astype(np.int64),
        labels=cand[labels].astype(np.int32),
        n_components=n,
    )


def _few_rays(
    scan: RangeScan, labels: NDArray[np.int32], n: int, r: NDArray[np.float64], cfg: DetectorConfig
) -> NDArray[np.bool_]:
    """(n + 1,) bool: the components with no more rays than a target-sized object at their
    nearest range can return (:func:`_max_rays`); label 0 (no return) never."""
    flat = labels.ravel()
    count = np.bincount(flat, minlength=n + 1)
    r_min = np.full(n + 1, np.inf)
    np.minimum.at(r_min, flat, np.where(flat > 0, r, np.inf))
    few = (count >= 1) & (count <= _max_rays(scan, cfg.max_extent, r_min))
    few[0] = False
    return few


def _points_of(scan: RangeScan, rays: NDArray[np.int64]) -> NDArray[np.float64]:
    """(k, 3) float64: hit points (m) of the flat ray indices ``rays``, in their order."""
    w = scan.shape[1]
    r = np.asarray(scan.ranges, dtype=np.float64).ravel()[rays]
    d = np.asarray(scan.directions, dtype=np.float64).reshape(-1, 3)[rays]
    return np.asarray(scan.origins, dtype=np.float64)[rays % w] + r[:, None] * d


def _in_front(scan, labels, of_label, g: int, max_occluded: float) -> NDArray[np.bool_]:
    """(g,) bool: whether at most ``max_occluded`` of each group's border pairs (a ray of the
    group beside a ray of something else, or of no return; dropouts left out) have the
    outside ray nearer."""
    grp_all = of_label[labels]  # (h, w): the group of each ray, -1 for none
    rows = np.flatnonzero((grp_all >= 0).any(axis=1))
    i0, i1 = max(int(rows[0]) - 1, 0), int(rows[-1]) + 2  # the rows of groups and beside
    grp = grp_all[i0:i1]
    far = np.asarray(scan.ranges, dtype=np.float64)[i0:i1]
    occluded = np.zeros(g)
    border = np.zeros(g)
    # (this side, that side) of each pair of neighbouring cells
    pairs: list[tuple[tuple[slice, slice], tuple[slice, slice]]] = [
        (np.s_[:, :-1], np.s_[:, 1:]),
        (np.s_[:-1, :], np.s_[1:, :]),
    ]
    if _wraps(scan):
        pairs.append((np.s_[:, -1:], np.s_[:, :1]))
    for sa, sb in pairs:
        ga, gb = grp[sa], grp[sb]
        ra, rb = far[sa], far[sb]
        usable = (ga != gb) & ~np.isnan(ra) & ~np.isnan(rb)
        for mine, ours, theirs in ((ga, ra, rb), (gb, rb, ra)):
            on = usable & (mine >= 0)
            border += np.bincount(mine[on], minlength=g)
            occluded += np.bincount(mine[on], weights=theirs[on] < ours[on], minlength=g)
    return occluded <= max_occluded * np.maximum(border, 1.0)


@dataclass(frozen=True)
class Association:
    """What :meth:`TrackConfirmation.update` made of one scan."""

    index: int
    """The candidate taken for the target, -1 for none in the gate."""
    confirmed: bool
    """Whether the track is confirmed after this scan."""
    d2: NDArray[np.float64]
    """(k,) float64: each candidate's squared Mahalanobis distance from the prediction."""


class TrackConfirmation:
    """Gate candidates against a predicted target position and confirm a track.

    Parameters
    ----------
    gate_probability : float
        The gate is the chi-square (3 dof) quantile of this probability: a candidate is
        consistent when d^2 = (c - x)^T S^-1 (c - x) is below it.
    confirm_scans : int
        Consecutive scans with a consistent candidate before the track is confirmed.
    drop_scans : int
        Consecutive scans without one before a confirmed track is dropped.
    """

    def __init__(
        self, gate_probability: float = 0.99, confirm_scans: int = 3, drop_scans: int = 5
    ) -> None:
        if not 0 < gate_probability < 1 or confirm_scans < 1 or drop_scans < 1:
            raise ValueError("TrackConfirmation: gate_probability in (0, 1), scans >= 1")
        self.gate = float(chi2.ppf(gate_probability, df=3))
        self.confirm_scans, self.drop_scans = int(confirm_scans), int(drop_scans)
        self.reset()

    def reset(self) -> None:
        self.hits = 0
        self.misses = 0
        self.confirmed = False

    def update(
        self,
        detections: Detections,
        predicted: NDArray[np.float64],
        covariance: NDArray[np.float64],
        measurement_sigma: float = 0.3,
        eligible: NDArray[np.bool_] | None = None,
    ) -> Association:
        """Gate ``detections`` against ``predicted`` (3,) (m) with the prediction's
        ``covariance`` (3, 3) (m^2) plus a centroid noise of ``measurement_sigma`` (m) per
        axis, take the nearest consistent candidate (of the ``eligible`` ones (k,) bool, if
        given) and update the confirmation."""
        s = np.asarray(covariance, dtype=np.float64) + measurement_sigma**2 * np.eye(3)
        v = detections.centroid - np.asarray(predicted, dtype=np.float64)
        d2 = np.einsum("ki,ki->k", v, np.linalg.solve(s, v.T).T) if len(detections) else np.zeros(0)
        ok = d2 <= self.gate
        if eligible is not None:
            ok &= np.asarray(eligible, dtype=bool)
        inside = np.flatnonzero(ok)
        index = int(inside[np.argmin(d2[inside])]) if inside.size else -1
        if index >= 0:
            self.hits, self.misses = self.hits + 1, 0
            if self.hits >= self.confirm_scans:
                self.confirmed = True
        else:
            self.hits, self.misses = 0, self.misses + 1
            if self.misses >= self.drop_scans:
                self.confirmed = False
        return Association(index, self.confirmed, d2)


@dataclass(frozen=True, eq=False)
class Detection:
    """What :class:`ClusterDetector` made of one scan."""

    mask: NDArray[np.bool_]
    """(h, w) bool: the rays handed to perception as the target's (none unless the track is
    confirmed and a candidate lay in the gate)."""
    candidates: Detections
    """Every candidate of the scan."""
    association: Association
    """The gate's verdict (the candidate taken, the confirmation)."""
    predicted: NDArray[np.float64]
    """(3,) float64: the centre of the gate (m)."""
    spread: float
    """Standard deviation of the gate per axis (m)."""


class ClusterDetector:
    """The range-only detector as a stage of perception (step 4 of the module docstring).

    Parameters
    ----------
    cue : (3,) float
        Where the target is designated at the first scan (m): the gate's centre until a
        detection is handed out.
    speed_bound : float
        V (m/s), the most the target can move per second (the tracker's speed bound).
    config : DetectorConfig, optional
        The segmentation's parameters.
    confirmation : TrackConfirmation, optional
        The gate and the confirmation (default: :class:`TrackConfirmation`'s).
    spread : float
        The gate's standard deviation per axis at dt = 0 (m): the centroid's offset from the
        target's centre (up to its radius) and the noise of the estimate.
    """

    def __init__(
        self,
        cue: NDArray[np.float64] | tuple[float, float, float],
        speed_bound: float,
        config: DetectorConfig | None = None,
        confirmation: TrackConfirmation | None = None,
        spread: float = 0.3,
    ) -> None:
        c = np.asarray(cue, dtype=np.float64)
        if c.shape != (3,) or not np.isfinite(c).all():
            raise ValueError(f"ClusterDetector: cue must be a finite (3,) vector, got {cue!r}")
        if not speed_bound >= 0 or not spread > 0:
            raise ValueError("ClusterDetector: speed_bound >= 0 and spread > 0")
        self.cue, self.speed_bound, self.spread = c, float(speed_bound), float(spread)
        self.config = config or DetectorConfig()
        self.confirmation = confirmation or TrackConfirmation()
        self.reset()

    def reset(self) -> None:
        """Forget the track (a new episode): the next scan is gated on the cue."""
        self.confirmation.reset()
        self._start: float | None = None  # time of the first scan (the cue's)
        self._seen: float | None = None  # time of the last detection handed out
        self._others = np.zeros((0, 3))  # the candidates beside the last one taken (m)
        self._last: float | None = None  # the time of their scan

    def predict(
        self, estimate: TargetEstimate | None, time: float
    ) -> tuple[NDArray[np.float64], float]:
        """The gate's centre (3,) (m) and spread per axis (m) at ``time`` (s): the estimate's
        position (or the cue before any detection) and ``spread + V * dt``."""
        if self._start is None:
            self._start = float(time)
        known = estimate is not None and bool(np.isfinite(estimate.position).all())
        if not (known and estimate is not None and self._seen is not None):
            return self.cue, self.spread + self.speed_bound * max(float(time) - self._start, 0.0)
        dt = max(float(time) - self._seen, 0.0)
        centre = np.asarray(estimate.position, dtype=np.float64)
        v = np.asarray(estimate.velocity, dtype=np.float64)
        speed = float(np.linalg.norm(v))
        if np.isfinite(estimate.velocity_sigma) and np.isfinite(speed) and speed > 0:
            centre = centre + v * (min(1.0, self.speed_bound / speed) * dt)
        return centre, self.spread + self.speed_bound * dt

    def __call__(self, scan: RangeScan, estimate: TargetEstimate | None, time: float) -> Detection:
        """Detect, gate and confirm on ``scan`` taken at ``time`` (s), with perception's
        previous target ``estimate`` (None before the first scan); the scan's labels are not
        read."""
        centre, s = self.predict(estimate, time)
        candidates = detect_clusters(scan, self.config)
        eligible = self._unexplained(candidates.centroid, centre, s, float(time))
        a = self.confirmation.update(candidates, centre, s**2 * np.eye(3), eligible=eligible)
        if a.index >= 0:  # the others are known not to be the target only beside it
            c = candidates.centroid
            apart = np.linalg.norm(c - c[a.index], axis=1) > 0.5 * self.config.max_extent
            self._others = c[apart]
            self._last = float(time)
        if a.index >= 0 and a.confirmed:
            mask = candidates.mask(a.index)
            self._seen = float(time)
        else:
            mask = np.zeros(scan.shape, dtype=bool)
        return Detection(mask, candidates, a, centre, s)

    def _unexplained(
        self, centroid: NDArray[np.float64], centre: NDArray[np.float64], s: float, time: float
    ) -> NDArray[np.bool_]:
        """(k,) bool: the candidates nearer the gate's ``centre`` (spread ``s``) than any of
        the other candidates of the last scan with an association (each spread ``spread + V
        dt``, dt since that scan) in Mahalanobis distance -- those not explained as another
        object moving on."""
        k = centroid.shape[0]
        if not k or not self._others.shape[0] or self._last is None:
            return np.ones(k, dtype=bool)
        s_other = self.spread + self.speed_bound * max(time - self._last, 0.0)
        to_target = np.sum((centroid - centre) ** 2, axis=1) / s**2
        gap = centroid[:, None, :] - self._others[None, :, :]
        to_other = np.min(np.sum(gap * gap, axis=2), axis=1) / s_other**2
        return to_target <= to_other
