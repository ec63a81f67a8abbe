"""Which track is the target's: the identity rules of the range-only detector (steps 5 and
6 of :mod:`.detector`'s module docstring).

Every candidate has a track of its own (:class:`~.tracks.ObjectTracks`); the target is the
track the cue was taken on. :class:`TargetIdentity` keeps what the detector knows of the
other objects (the tracks seen beside the target, those seen running on into a surface or
slimmer than the target), where the target was last seen, and the open choice of the last
reacquisition, and decides by them:

- :meth:`TargetIdentity.eligible` -- the candidates that may be taken for the target this
  scan: while its track is followed, its own; once it is hidden, a track that passes the
  tests of :meth:`TargetIdentity.may_be_target` and moves as the hidden target is predicted
  to, the best fit of several;
- :meth:`TargetIdentity.rival` -- within ``review_time`` of a reacquisition, a track that
  comes to pass the same tests and fits the hidden target's prediction better than the one
  taken: the target, the track taken another object (a deferred decision, as in multiple
  hypothesis tracking: Reid, "An algorithm for tracking multiple targets", IEEE TAC 1979).

Where the thesis finds the target again by its bound on the target's position (V'dt, sec.
3.8), these rules are this project's.
"""

from __future__ import annotations

from collections.abc import Collection

import numpy as np
from numpy.typing import NDArray

from aerial_vantage.perception.hidden import LastSeen, Review
from aerial_vantage.perception.track_state import motion_cost, motion_d2
from aerial_vantage.perception.tracks import ObjectTracks, TrackStep


class TargetIdentity:
    """The target's identity among the tracks, and the memory it is decided by.

    Parameters
    ----------
    tracks : ObjectTracks
        Every object's track (the detector's).
    speed_bound : float
        V (m/s): the most the target can fly per second (:meth:`~.hidden.LastSeen.reaches`).
    max_extent : float
        The largest target's extent (m): the slack of that bound.
    motion_gate : float
        The 6-dof chi-square quantile a track's (position, velocity) must fall within of the
        hidden target's.
    reacquire_scans, review_time, size_sigma, wait_time
        As :class:`~.detector.ClusterDetector`'s.
    """

    def __init__(
        self,
        tracks: ObjectTracks,
        speed_bound: float,
        max_extent: float,
        motion_gate: float,
        reacquire_scans: int,
        review_time: float,
        size_sigma: float,
        wait_time: float,
    ) -> None:
        self.tracks = tracks
        self.speed_bound, self.max_extent, self.motion_gate = speed_bound, max_extent, motion_gate
        self.reacquire_scans, self.review_time = reacquire_scans, review_time
        self.size_sigma, self.wait_time = size_sigma, wait_time
        self.reset()

    def reset(self) -> None:
        """Forget everything (a new episode)."""
        self.target: int | None = None
        """The id of the target's track (None before the first detection)."""
        self.beside: set[int] = set()
        """The tracks seen in a scan beside the target's candidate: other objects."""
        self.last: LastSeen | None = None
        """The target's last detection handed out."""
        self.review: Review | None = None
        """The open choice of the last reacquisition (None: none open)."""
        self._grazing: dict[int, int] = {}  # scans each track was seen running on (grazing)
        self._slim: set[int] = set()  # tracks seen whole and slimmer than the target

    def observe(self, step: TrackStep, grazing: NDArray[np.bool_], slim: NDArray[np.bool_]) -> None:
        """Note this scan's candidates (k,) seen running on into a surface at grazing
        incidence (:func:`~.candidates.grazing_ends`) and seen whole and slimmer than the
        target (:func:`~.slices.too_slim`), by their tracks (``step``). A track seen so in
        as many scans as a track needs to be taken for the target is that surface's piece (a
        target's edge in line with a wall behind it, now and then, is not), and one seen
        slimmer once is another object: neither is taken for the hidden target."""
        for i in step.track[grazing]:
            if i >= 0:
                self._grazing[int(i)] = self._grazing.get(int(i), 0) + 1
        self._slim.update(int(i) for i in step.track[slim])
        live = set(self.tracks.ids.tolist())
        self._grazing = {i: n for i, n in self._grazing.items() if i in live}
        self._slim &= live

    def pass_to(self, taken: int, hidden: bool, time: float) -> None:
        """The target's identity passes to track ``taken`` at ``time`` (s): an acquisition,
        or a reacquisition, where the track it had hands its state on
        (:meth:`~.tracks.ObjectTracks.inherit`); after a ``hidden`` target's, the choice
        stays open for ``review_time`` (:meth:`rival`), the hidden target's state of this
        moment kept for it."""
        if self.target is not None:
            if hidden and self.review_time > 0:
                self.review = Review(
                    self.tracks.state(self.target), time + self.review_time,
                    frozenset(self.beside), self.tracks.mean_log_area(self.target), self.last,
                )  # fmt: skip
            self.tracks.inherit(taken, self.target)
        self.target = taken

    def overturn(self) -> None:
        """The track taken for the hidden target is another object (a :meth:`rival` is the
        target): it is known as one, and the rival takes the identity by :meth:`pass_to`,
        a new acquisition."""
        assert self.target is not None
        self.beside.add(self.target)
        self.target = None

    def seen_beside(self, tracks: NDArray[np.int64]) -> None:
        """Note the tracks (ids, -1 none) of the candidates seen in this scan apart from the
        target's: other objects. Tracks dropped since are forgotten."""
        self.beside.update(int(i) for i in tracks if i >= 0)
        self.beside &= set(self.tracks.ids.tolist())

    def eligible(
        self,
        step: TrackStep,
        hidden: bool,
        time: float,
        part: NDArray[np.bool_] | None,
        sized: bool,
    ) -> NDArray[np.bool_]:
        """(k,) bool: the candidates that may be taken for the target this scan (``part``
        (k,) bool: those seen in part, or None; ``sized``: the scan has more than one row,
        whose areas tell a size).

        Before any: every candidate with a track (the cue's gate decides). While the
        target's track is followed: its own candidate, unless shared with another object.
        Once it is hidden (or gone): a candidate whose track passes :meth:`may_be_target`
        and whose position and velocity are consistent with the hidden target's prediction
        (6-dof gate); of several, the one whose motion fits the target's best (least 6-dof
        d^2), even one seen in part, which is then not taken: the choice waits -- but only
        for a track younger than ``wait_time``: the target coming out from behind an edge
        is seen whole within a second, while a surface's piece at the edge of the view is
        seen in part for as long as the view stays, and would hold the choice for ever."""
        tracks, target = self.tracks, self.target
        ok = (step.track >= 0) & ~step.shared
        if target is None:
            return ok
        if not hidden:
            return ok & (step.track == target)
        if part is not None:
            rows = np.array([tracks.index(int(i)) for i in step.track.tolist()], dtype=np.int64)
            age = np.where(rows >= 0, time - tracks.first_seen[np.maximum(rows, 0)], 0.0)
            ok &= ~(part & (age > self.wait_time))
        t_row = tracks.index(target)
        fit = np.full(ok.shape, np.inf)
        for k in np.flatnonzero(ok):
            tid = int(step.track[k])
            d2 = tracks.motion_d2(tid, target) if t_row >= 0 else 0.0
            ok[k] = d2 <= self.motion_gate and self.may_be_target(
                tid, self.beside, self.last, time, sized
            )
            fit[k] = d2
        # of several, the one whose motion fits the hidden target's best
        if ok.sum() > 1:
            ok &= fit == np.min(fit[ok])
        return ok

    def rival(self, step: TrackStep, time: float, whole: NDArray[np.bool_], sized: bool) -> int:
        """The candidate (index) of a rival of the track last taken for the hidden target,
        -1 for none: within ``review_time`` of the choice, a track not seen beside the
        target before it, that now passes the tests the choice was made by
        (:meth:`may_be_target`, its candidate of this scan its own and seen whole), is not
        larger than the chosen track (its mean apparent area within ``area_ratio`` of the
        chosen track's), whose position and velocity are in the 6-dof gate of the hidden
        target's prediction and are likelier under it than the chosen track's
        (:func:`~.track_state.motion_cost`: a young track's vague state fits a vague
        prediction as well as any, and pays for it; plus :meth:`size_cost` against the
        hidden target's typical size, but in a scan of one row); of several, the likeliest.
        ``whole`` (k,) bool: the candidates seen whole (not :func:`~.candidates.clipped`);
        ``sized``: the scan has more than one row. Closes the choice once ``review_time``
        has passed."""
        review, tracks, target = self.review, self.tracks, self.target
        assert review is not None and target is not None
        if time > review.until:
            self.review = None
            return -1
        t_row = tracks.index(target)
        if t_row < 0:
            return -1
        chosen = tracks.state(target)
        prior = review.prior.predicted(chosen.time, tracks.config.accel_sigma)
        size = review.size if sized else float("nan")
        best, best_cost = -1, motion_cost(chosen, prior) + self.size_cost(target, size)
        grown = np.log(tracks.config.area_ratio)
        for k in np.flatnonzero((step.track >= 0) & ~step.shared & whole):
            tid = int(step.track[k])
            if not self.may_be_target(tid, review.known, review.seen, time, sized) or (
                # nor larger than the chosen track: the identity never passes to a larger
                # object (a surface's piece seen again where the hidden one stood)
                tracks.mean_log_area(tid) > tracks.mean_log_area(target) + grown
            ):
                continue
            state = tracks.state(tid)
            if motion_d2(state, prior) > self.motion_gate:
                continue
            cost = motion_cost(state, prior) + self.size_cost(tid, size)
            if cost < best_cost:
                best, best_cost = int(k), cost
        return best

    def size_cost(self, tid: int, size: float) -> float:
        """The size's term of twice the negative log-likelihood of track ``tid`` being
        the object of typical log apparent area ``size`` (ln m^2): the squared excess of
        its mean log area over ``size``, in ``size_sigma``; 0 for a track no larger (an
        object is seen in part more often than whole) or when either is unknown."""
        gap = (self.tracks.mean_log_area(tid) - size) / self.size_sigma
        return float(gap * gap) if np.isfinite(gap) and gap > 0 else 0.0

    def may_be_target(
        self,
        tid: int,
        others: Collection[int],
        seen: LastSeen | None,
        time: float,
        sized: bool,
    ) -> bool:
        """Whether track ``tid`` passes the tests by which a track is taken for the hidden
        target, but its motion: not the target's own, not among ``others`` (seen beside
        it), not seen running on into a surface (:func:`~.candidates.grazing_ends`) in
        ``reacquire_scans`` scans nor whole and slimmer than the target
        (:func:`~.slices.too_slim`) in any, has had ``reacquire_scans`` candidates, and its mean
        apparent area not more than ``area_ratio`` times the target's signature while that is
        fresh (NaN, unknown: no test) and the scan ``sized`` (more than one row: in one row
        an area grows with the range and tells no size), and where the target can have flown
        at ``time`` since it was last ``seen`` (:meth:`~.hidden.LastSeen.reaches`)."""
        tracks, target = self.tracks, self.target
        assert target is not None
        t_row, row = tracks.index(target), tracks.index(tid)
        fresh = t_row >= 0 and tracks.signature_age(target) <= tracks.config.signature_memory
        fresh = fresh and sized  # and a scan that tells a size (more than one row)
        grown = np.log(tracks.config.area_ratio)
        return (
            tid != target
            and tid not in others
            and self._grazing.get(tid, 0) < self.reacquire_scans
            and tid not in self._slim
            and int(tracks.hits[row]) >= self.reacquire_scans
            # larger than the target's signature, while it is fresh: not it
            and not (fresh and tracks.mean_log_area(tid) > tracks.signature[t_row] + grown)
            and (
                seen is None
                or seen.reaches(tracks.position[row], time, self.speed_bound, self.max_extent)
            )
        )
