"""Every candidate's own track: the bookkeeping that keeps each object's identity.

The range-only detector (:mod:`.detector`) sees, each scan, a handful of target-sized
candidates: the target, the moving obstacles that look like it, and patches of the city.
Gating them against the target's prediction alone takes the nearest, and a look-alike that
passes close to the target, merges with it or enters its grown gate while it is hidden, is
taken for it. :class:`ObjectTracks` follows *every* candidate instead (a global nearest
neighbour multi-object tracker, e.g. Bar-Shalom and Li, "Multitarget-Multisensor Tracking",
ch. 6): each object has its own constant-velocity Kalman filter, and each scan:

1. **Predict** every track to the scan's time (white acceleration ``accel_sigma``).
2. **Assign** the candidates to the tracks, jointly: the assignment that minimises the sum of
   the pairs' negative log-likelihoods, d^2 + 3 ln S (d^2 the squared Mahalanobis distance
   of the candidate's centroid from the track's prediction, S the innovation variance per
   axis), over the pairs with d^2 in the chi-square gate (``scipy.optimize.
   linear_sum_assignment``); a track may go without a candidate and a candidate without a
   track, each at gate/2, so that no far pair is made to complete a match. A mover keeps
   its track as long as it is seen, and a candidate is explained by the object that best
   predicts it, not by whether it is nearest to the target.
3. **Merges.** A candidate whose bounding box (grown by ``merge_margin``) holds the
   prediction of a second track, seen within ``merge_time`` and left without a candidate,
   is two objects seen as one (the target and a mover side by side): it is *shared*, and
   neither track is updated with its centroid (both coast, seen but not on their own: a
   miss), so that each is itself when they part.
4. **Signatures.** Each track learns its object's apparent area (the largest of its recent
   candidates, forgetting at ``signature_decay``); a candidate more than ``area_ratio``
   times that is the object with another merged into it (a mover never tracked on its
   own, come out beside the target), shared as well.
5. **Update** the other assigned tracks (one that went unseen for more than ``coast_scans``
   scans is not back on a candidate within ``fragment_radius`` of the candidate of a track
   seen until then, a fragment of that object in view; back on a candidate that an
   excluded track could explain as well, it takes a new identity: it may be that other
   object come out where it was predicted);
   an unassigned candidate starts a track unless it lies within ``fragment_radius`` of a
   candidate with one (another fragment of that object) and is seen whole: one the caller
   says may run on out of sight (``clipped``) is of unknown size, and starts its own.
   A track without a candidate for ``timeout`` seconds is dropped, but for those the caller
   keeps.

The tracks are isotropic: one 2 x 2 (position, velocity) covariance per track serves every
axis, since the process and measurement noise are the same on each.
"""

from __future__ import annotations

from collections.abc import Collection
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linear_sum_assignment
from scipy.stats import chi2

from aerial_vantage.perception.candidates import Detections
from aerial_vantage.perception.track_state import TrackState, motion_d2, transition

_INFEASIBLE = 1e9
"""Assignment cost of a pair outside the gate (never kept)."""


@dataclass(frozen=True)
class ObjectTrackConfig:
    """Parameters of :class:`ObjectTracks` (lengths in m, times in s)."""

    accel_sigma: float = 2.0
    """White acceleration of each object's constant-velocity model (m/s^2): the target
    turning at a street corner at 2-3 m/s, a mover changing its course."""
    measurement_sigma: float = 0.3
    """Noise of a candidate's centroid per axis (m): the centroid of the visible part of an
    object moves by up to its radius as the view changes."""
    part_ratio: float = 2.0
    """The part of an object going behind an edge shrinks or holds; one of more than this
    times the least part its track took since it was last seen whole is another object
    coming out from behind that edge (:func:`~.in_part.search_in_part`)."""
    gate_probability: float = 0.99
    """A candidate may be assigned to a track when its d^2 is below the chi-square (3 dof)
    quantile of this probability."""
    coast_scans: int = 2
    """Scans a track may go unseen and keep its identity for sure: one that takes a
    candidate after more, on a candidate that an excluded track (the detector's hidden
    target) could explain as well, may be that other object come out where it was
    predicted, and starts a new identity (a new id, its scans counted afresh) with its
    state. A track merged into another's candidate is seen but not on its own: the
    detector's hidden target is one without a candidate of its own for more than this."""
    timeout: float = 1.5
    """A track without a candidate for this long is dropped (s)."""
    fragment_radius: float = 1.5
    """An unassigned candidate within this distance (m) of a candidate with a track starts
    none (half the largest target extent: another fragment of that object)."""
    merge_margin: float = 0.3
    """A candidate's bounding box grown by this (m) holds the predictions of the objects
    merged into it."""
    merge_time: float = 0.8
    """Only a track seen this recently (s) can be merged into another's candidate: a track
    coasting longer has too loose a prediction to say where it is. A track seen steadily
    (``accel_sigma`` = 2) has spread to 1.3 m per axis 0.8 s after its last candidate,
    under half the largest target's extent (``max_extent`` = 3 m), and to 1.6 m at 1 s."""

    area_ratio: float = 2.0
    """A candidate of more than this times its track's apparent area (its signature, from
    :attr:`~.candidates.Detections.area`) is that object grown by another merged into it."""
    signature_decay: float = 0.2
    """How fast a track's signature, the largest apparent area of its recent candidates,
    forgets (ln units per second, a factor of about 1.2 a second): an object whose view
    shrinks is learnt smaller within seconds, while a merge teaches it nothing (a grown
    candidate does not update it)."""
    signature_scans: int = 3
    """A track's candidates are tested against its signature only after this many scans
    (an object coming out from behind an edge grows into view)."""
    signature_memory: float = 2.0
    """How long (s) after it was last taught a hidden track's signature still bars a larger
    track from being taken for it (:class:`~.detector.ClusterDetector`): the apparent area
    of a helicopter changes some fourfold with the view, and a stale signature, learnt from
    another view, would bar the object itself for ever."""

    def __post_init__(self) -> None:
        names = (
            "accel_sigma", "timeout", "fragment_radius", "merge_margin", "merge_time",
            "signature_memory",
        )  # fmt: skip
        for name in names:
            if not getattr(self, name) >= 0:
                value = getattr(self, name)
                raise ValueError(f"ObjectTrackConfig.{name} must be >= 0, got {value}")
        if not self.area_ratio >= 1 or not self.part_ratio >= 1 or not self.signature_decay >= 0:
            raise ValueError(
                "ObjectTrackConfig: area_ratio >= 1, part_ratio >= 1, signature_decay >= 0"
            )
        if self.coast_scans < 1 or self.signature_scans < 1:
            raise ValueError("ObjectTrackConfig: coast_scans >= 1, signature_scans >= 1")
        if not self.measurement_sigma > 0 or not 0 < self.gate_probability < 1:
            raise ValueError("ObjectTrackConfig: measurement_sigma > 0, gate_probability in (0, 1)")


@dataclass(frozen=True, eq=False)
class TrackStep:
    """What :meth:`ObjectTracks.step` made of one scan's k candidates."""

    track: NDArray[np.int64]
    """(k,) int64: the id of each candidate's track, -1 for a fragment without one."""
    shared: NDArray[np.bool_]
    """(k,) bool: candidates holding two or more objects (steps 3 and 4 of the module
    docstring: another track's prediction in the box, or grown past the signature)."""
    merged: dict[int, int]
    """Track id -> the candidate it was merged into this scan (both tracks of a shared
    candidate, the one it was assigned to included)."""
    log_area: NDArray[np.float64]
    """(k,) float64: each candidate's log apparent area (ln m^2), NaN where unknown."""


class ObjectTracks:
    """Tracks of every object seen (the module docstring).

    Parameters
    ----------
    speed_bound : float
        The most any tracked object is assumed to move (m/s): the velocity's standard
        deviation of a new track.
    config : ObjectTrackConfig, optional
    """

    def __init__(self, speed_bound: float, config: ObjectTrackConfig | None = None) -> None:
        if not speed_bound >= 0:
            raise ValueError(f"ObjectTracks: speed_bound must be >= 0, got {speed_bound}")
        self.speed_bound = float(speed_bound)
        self.config = config or ObjectTrackConfig()
        self.gate = float(chi2.ppf(self.config.gate_probability, df=3))
        self.reset()

    def reset(self) -> None:
        """Forget every track."""
        self.ids = np.zeros(0, dtype=np.int64)
        self.position = np.zeros((0, 3))
        """(n, 3) float64: each track's position (m), predicted to the last scan."""
        self.velocity = np.zeros((0, 3))
        """(n, 3) float64: each track's velocity (m/s)."""
        self.covariance = np.zeros((0, 2, 2))
        """(n, 2, 2) float64: each track's (position, velocity) covariance per axis."""
        self.first_seen = np.zeros(0)
        """(n,) float64: time each track started (s)."""
        self.last_seen = np.zeros(0)
        """(n,) float64: time of each track's last candidate (its own or a shared one) (s)."""
        self.hits = np.zeros(0, dtype=np.int64)
        """(n,) int64: scans in which each track had a candidate."""
        self.misses = np.zeros(0, dtype=np.int64)
        """(n,) int64: consecutive scans without a candidate of its own (none, or shared),
        up to the last."""
        self.unseen = np.zeros(0, dtype=np.int64)
        """(n,) int64: consecutive scans without any candidate (not even a shared one)."""
        self.signature = np.zeros(0)
        """(n,) float64: each track's log apparent area (ln m^2), NaN when unknown."""
        self._signed = np.zeros(0)  # time of each signature
        self._area_sum = np.zeros(0)  # sum of the log areas of each track's own candidates
        self._area_n = np.zeros(0)  # and their number
        self.part_area = np.zeros(0)
        """(n,) float64: the least log apparent area (ln m^2) of each track's candidates seen
        in part since its last one seen whole, NaN when none."""
        self._next_id = 0
        self._time: float | None = None

    def __len__(self) -> int:
        return int(self.ids.size)

    def index(self, track_id: int) -> int:
        """Row of track ``track_id`` in the arrays, -1 if there is none."""
        rows = np.flatnonzero(self.ids == track_id)
        return int(rows[0]) if rows.size else -1

    def inherit(self, heir: int, track_id: int) -> None:
        """Track ``heir`` takes over track ``track_id``'s identity (the object found again
        in another track): it keeps its own state, takes the larger signature of the two,
        and ``track_id`` is dropped."""
        i, j = self.index(heir), self.index(track_id)
        if i >= 0 and j >= 0:
            sig_i = self.signature[i] - self.config.signature_decay * (self._time_of(i))
            sig_j = self.signature[j] - self.config.signature_decay * (self._time_of(j))
            if sig_j > sig_i:
                self.signature[i], self._signed[i] = self.signature[j], self._signed[j]
        self.drop(track_id)

    def signature_age(self, track_id: int) -> float:
        """Seconds since track ``track_id``'s signature was last taught (to the last scan)."""
        return self._time_of(self.index(track_id))

    def _time_of(self, row: int) -> float:
        """Seconds since track ``row``'s signature was last taught (to the last scan)."""
        return (self._time or 0.0) - float(self._signed[row])

    def drop(self, track_id: int) -> None:
        """Forget track ``track_id`` (e.g. when its identity passed to another)."""
        self._keep_rows(self.ids != track_id)

    def mean_log_area(self, track_id: int) -> float:
        """Mean log apparent area (ln m^2) of track ``track_id``'s own candidates, NaN when
        none had one: the object's typical size, steadier than one scan's."""
        i = self.index(track_id)
        n = self._area_n[i]
        return float(self._area_sum[i] / n) if n > 0 else float("nan")

    def state(self, track_id: int) -> TrackState:
        """A copy of track ``track_id``'s state, predicted to the last scan."""
        i = self.index(track_id)
        return TrackState(
            self.position[i].copy(), self.velocity[i].copy(), self.covariance[i].copy(),
            float(self._time or 0.0),
        )  # fmt: skip

    @property
    def followed(self) -> NDArray[np.bool_]:
        """(n,) bool: the tracks with a candidate of their own within ``coast_scans`` scans."""
        return np.asarray(self.misses <= self.config.coast_scans, dtype=bool)

    def gate_d2(self, time: float, points: NDArray[np.float64]) -> NDArray[np.float64]:
        """(n, k) float64: the squared Mahalanobis distance of each of ``points`` (k, 3) (m)
        from each track's position predicted to ``time`` (s), on its innovation variance:
        those within :attr:`gate` may be its candidates."""
        return self._gate(time, points)[0]

    def _gate(
        self, time: float, points: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """:meth:`gate_d2` (n, k) and each track's innovation variance per axis S (n,)."""
        dt = max(float(time) - self._time, 0.0) if self._time is not None else 0.0
        f, q = transition(dt, self.config.accel_sigma)
        s = (f @ self.covariance @ f.T + q)[:, 0, 0] + self.config.measurement_sigma**2
        gap = (
            np.asarray(points, dtype=np.float64).reshape(1, -1, 3)
            - (self.position + dt * self.velocity)[:, None, :]
        )
        return np.sum(gap * gap, axis=2) / s[:, None], s

    def motion_d2(self, a: int, b: int) -> float:
        """Squared Mahalanobis distance (6 dof) between the states (position, velocity) of
        tracks ``a`` and ``b`` (ids), on the sum of their covariances: whether they can be
        one object (:func:`motion_d2`)."""
        return motion_d2(self.state(a), self.state(b))

    def step(
        self,
        detections: Detections,
        time: float,
        *,
        exclude: Collection[int] = (),
        keep: Collection[int] = (),
        in_part: NDArray[np.bool_] | None = None,
        clipped: NDArray[np.bool_] | None = None,
        barred: NDArray[np.bool_] | None = None,
    ) -> TrackStep:
        """Predict, assign, update and start tracks on one scan's ``detections`` taken at
        ``time`` (s). Tracks
        in ``exclude`` (ids) take no candidate (they coast); those in ``keep`` are not
        dropped however long they go unseen. The candidates ``in_part`` (k,) bool (objects
        seen past a nearer edge) may be assigned only to a track followed until now (one
        not more than ``coast_scans`` scans without a candidate of its own), start none,
        and teach no signature. The candidates ``clipped`` (k,) bool (seen running on out of
        sight, :func:`~.candidates.clipped`) are not another's fragments: their size is not
        known, and a wall's piece beside an object would be taken for a part of it. The
        candidates ``barred`` (k,) bool (known not to be the object of the tracks in
        ``keep``: seen whole, and slimmer than it can be) are assigned to none of those."""
        cfg = self.config
        self._predict(float(time))
        stale = (float(time) - self.last_seen > cfg.timeout) & ~np.isin(self.ids, list(keep))
        self._keep_rows(~stale)
        c = np.asarray(detections.centroid, dtype=np.float64).reshape(-1, 3)
        k, n = c.shape[0], len(self)
        track = np.full(k, -1, dtype=np.int64)
        shared = np.zeros(k, dtype=bool)
        merged: dict[int, int] = {}
        areas = _log_areas(detections)
        rows = np.zeros(0, dtype=np.int64)
        cols = np.zeros(0, dtype=np.int64)
        if k and n:
            d2, s = self._gate(float(time), c)  # predicted to this scan above: dt = 0
            feasible = (d2 <= self.gate) & ~np.isin(self.ids, list(exclude))[:, None]
            if in_part is not None:  # an object seen in part: only a followed track's
                feasible &= ~in_part[None, :] | self.followed[:, None]
            if barred is not None:  # never the kept tracks' object
                feasible &= ~(np.isin(self.ids, list(keep))[:, None] & barred[None, :])
            rows, cols = _assign(np.where(feasible, d2, np.inf), 3.0 * np.log(s), self.gate)
            # a track back after going unseen too long, on a fragment of an object in view
            # (within fragment_radius of the candidate of a track seen until now), is not
            # back: the fragment is that object's, and takes no track
            back = self.unseen[rows] > cfg.coast_scans
            if back.any() and (~back).any():
                apart = np.linalg.norm(c[cols[back]][:, None] - c[cols[~back]][None], axis=2)
                fragment = np.zeros(rows.shape, dtype=bool)
                fragment[back] = apart.min(axis=1) <= cfg.fragment_radius
                rows, cols = rows[~fragment], cols[~fragment]
            # a track back after going unseen too long, on a candidate an excluded track
            # (the hidden target) could explain as well, is a new identity
            held = np.isin(self.ids, list(exclude))
            ambiguous = (
                np.asarray((d2[held] <= self.gate).any(axis=0))
                if held.any()
                else np.zeros(k, dtype=bool)
            )
            for r in rows[(self.unseen[rows] > cfg.coast_scans) & ambiguous[cols]]:
                self.ids[r], self._next_id = self._next_id, self._next_id + 1
                self.hits[r], self.first_seen[r] = 0, float(time)
                self._area_sum[r] = self._area_n[r] = 0.0
            track[cols] = self.ids[rows]
            # merges: an unassigned, recently seen track inside an assigned candidate's box
            free = np.ones(n, dtype=bool)
            free[rows] = False
            free &= float(time) - self.last_seen <= cfg.merge_time
            free &= ~np.isin(self.ids, list(exclude))
            lower = detections.box_lower
            upper = lower + np.asarray(detections.extent)
            for r, col in zip(rows, cols, strict=True):
                lo, hi = lower[col] - cfg.merge_margin, upper[col] + cfg.merge_margin
                inside = free & np.all((self.position >= lo) & (self.position <= hi), axis=1)
                if inside.any():
                    shared[col] = True
                    for j in (r, *np.flatnonzero(inside)):
                        merged[int(self.ids[j])] = int(col)
                    free &= ~inside
        # signatures: a candidate grown past its track's is shared too; the others teach it
        ratio = np.log(cfg.area_ratio)
        for r, col in zip(rows, cols, strict=True):
            la = areas[col]
            sig = self.signature[r] - cfg.signature_decay * (float(time) - self._signed[r])
            if self.hits[r] >= cfg.signature_scans and la > sig + ratio and not shared[col]:
                shared[col] = True
                merged[int(self.ids[r])] = int(col)
            if in_part is not None and in_part[col]:  # a part tells nothing of the whole
                self.part_area[r] = np.fmin(self.part_area[r], la)
            elif np.isfinite(la) and not shared[col]:
                self.part_area[r] = np.nan
                self.signature[r] = np.fmax(sig, la)
                self._signed[r] = float(time)
                self._area_sum[r] += la
                self._area_n[r] += 1
        # update: the tracks of unshared candidates; a merged track coasts, seen
        seen = np.zeros(n, dtype=bool)
        for r, col in zip(rows, cols, strict=True):
            seen[r] = True
            if not shared[col]:
                self._update(int(r), c[col])
        merged_rows = np.isin(self.ids, list(merged))
        seen |= merged_rows
        self.last_seen[seen] = float(time)
        alone = seen & ~merged_rows  # seen on its own: a merged track counts a miss
        self.hits[alone] += 1
        self.misses[alone] = 0
        self.misses[~alone] += 1
        self.unseen[seen] = 0
        self.unseen[~seen] += 1
        # new tracks: the unassigned candidates that are not another's fragments, largest first
        claimed = list(c[track >= 0])
        for col in np.argsort(-np.asarray(detections.n_rays), kind="stable"):
            if track[col] >= 0 or shared[col] or (in_part is not None and in_part[col]):
                continue
            whole = clipped is None or not clipped[col]  # of a known size
            if whole and claimed:  # another fragment of an object with a track
                gap = np.linalg.norm(np.asarray(claimed) - c[col], axis=1)
                if gap.min() <= cfg.fragment_radius:
                    continue
            track[col] = self._start(c[col], float(time), float(areas[col]))
            claimed.append(c[col])
        return TrackStep(track, shared, merged, areas)

    # ------------------------------------------------------------------ the filter

    def _predict(self, time: float) -> None:
        """Every track to ``time`` (constant velocity, white acceleration)."""
        if self._time is not None and len(self):
            dt = max(time - self._time, 0.0)
            f, q = transition(dt, self.config.accel_sigma)
            self.position = self.position + dt * self.velocity
            self.covariance = f @ self.covariance @ f.T + q
        self._time = time

    def _update(self, row: int, z: NDArray[np.float64]) -> None:
        """Kalman update of track ``row`` with the centroid ``z`` (3,) (m)."""
        p = self.covariance[row]
        s = p[0, 0] + self.config.measurement_sigma**2
        gain = p[:, 0] / s  # (2,): position and velocity gains
        innovation = z - self.position[row]
        self.position[row] = self.position[row] + gain[0] * innovation
        self.velocity[row] = self.velocity[row] + gain[1] * innovation
        self.covariance[row] = p - np.outer(gain, p[0, :])

    def _start(self, z: NDArray[np.float64], time: float, log_area: float) -> int:
        """A new track at ``z`` (3,) (m), at rest with the speed bound's spread, its
        signature ``log_area`` (ln m^2, NaN if unknown)."""
        tid = self._next_id
        self._next_id += 1
        p = np.diag([self.config.measurement_sigma**2, max(self.speed_bound, 1e-3) ** 2])
        self.ids = np.append(self.ids, tid)
        self.position = np.vstack([self.position, z[None]])
        self.velocity = np.vstack([self.velocity, np.zeros((1, 3))])
        self.covariance = np.concatenate([self.covariance, p[None]], axis=0)
        self.first_seen = np.append(self.first_seen, time)
        self.last_seen = np.append(self.last_seen, time)
        self.hits = np.append(self.hits, 1)
        self.misses = np.append(self.misses, 0)
        self.unseen = np.append(self.unseen, 0)
        self.signature = np.append(self.signature, log_area)
        self._signed = np.append(self._signed, time)
        self._area_sum = np.append(self._area_sum, log_area if np.isfinite(log_area) else 0.0)
        self._area_n = np.append(self._area_n, float(np.isfinite(log_area)))
        self.part_area = np.append(self.part_area, np.nan)
        return tid

    def _keep_rows(self, keep: NDArray[np.bool_]) -> None:
        """Keep the tracks of the rows ``keep`` (n,) bool, in every per-track array."""
        for name in _TRACK_COLUMNS:
            setattr(self, name, getattr(self, name)[keep])


_TRACK_COLUMNS = (
    "ids", "position", "velocity", "covariance", "first_seen", "last_seen", "hits", "misses",
    "unseen", "signature", "_signed", "_area_sum", "_area_n", "part_area",
)  # fmt: skip
"""The per-track arrays of :class:`ObjectTracks`, one row per track, in lockstep."""


def _assign(
    d2: NDArray[np.float64], log_det: NDArray[np.float64], gate: float
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """The joint assignment of step 2: (rows, cols) of the pairs kept.

    ``d2`` (n, k) holds each track-candidate pair's squared Mahalanobis distance (inf
    outside the gate), ``log_det`` (n,) each track's 3 ln S, and a pair's cost is their
    sum, twice its negative log-likelihood. Every track may also go without a candidate
    and every candidate without a track: the assignment is over the matrix padded with
    those choices (Blackman and Popoli, "Design and Analysis of Modern Tracking Systems",
    sec. 6.5), each costing gate/2, so that a pair is made only when it is likelier than
    leaving both alone, d^2 + 3 ln S < gate, and the assignment never has to take a far
    pair to complete a match: a young track beside a new candidate (a wall's piece turned
    into view next to the target) is not handed to it because another, looser track could
    take the young track's own candidate from afar.
    """
    n, k = d2.shape
    half = 0.5 * gate
    padded = np.full((n + k, k + n), _INFEASIBLE)
    padded[:n, :k] = np.where(np.isfinite(d2), d2 + log_det[:, None], _INFEASIBLE)
    padded[np.arange(n), k + np.arange(n)] = half  # the track goes without
    padded[n + np.arange(k), np.arange(k)] = half  # the candidate goes without
    padded[n:, k:] = 0.0
    rows, cols = linear_sum_assignment(padded)
    # a pair out of the gate is never kept: leaving both alone costs gate < _INFEASIBLE
    pair = (rows < n) & (cols < k)
    return rows[pair].astype(np.int64), cols[pair].astype(np.int64)


def _log_areas(detections: Detections) -> NDArray[np.float64]:
    """(k,) float64: the candidates' log apparent areas (ln m^2), NaN where unknown."""
    k = len(detections)
    if detections.area is None:
        return np.full(k, np.nan)
    a = np.asarray(detections.area, dtype=np.float64)
    with np.errstate(divide="ignore"):
        return np.where(a > 0, np.log(np.maximum(a, 1e-300)), np.nan)
