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
   components too large for a target are labelled again at the finer ``fine_link_rel`` and
   ``fine_link_abs``: a
   target hovering just in front of a wall or a roof, linked to it by its rim rays, then
   stands apart (the surface falls into patches that the tests below leave out). Small components
   whose boxes come within ``merge_gap`` are one object's fragments (the rotor and the
   fuselage, with background seen between them) and are merged.
2. **Candidates.** A component is kept when it is target-sized (``min_rays`` returns, its
   bounding box diagonal within ``[min_extent, max_extent]`` -- in a scan of one row, which
   cuts the target along a chord, at most ``max_slice_width`` --, its height at most
   ``max_height``; a lone return where the grid's rays lie more than the target's smallest
   side ``min_side`` apart, as a whole target far away may return no more), clear of the
   ground (its lowest point above ``ground_z + ground_clearance``) and in front of what
   surrounds it: of the neighbour pairs across its border, at most ``max_occluded_border``
   may have the outside ray nearer (a sliver of background seen past an edge lies behind
   its border; a helicopter in the air lies in front of it).
3. **Association** (:class:`TrackConfirmation`): the caller's prediction of the target
   (position and covariance, e.g. the target filter's) gates the candidates by Mahalanobis
   distance (chi-square quantile, ``scipy.stats.chi2``); the nearest eligible one in the
   gate (step 5) is the target's detection, and the track is confirmed after
   ``confirm_scans`` consecutive scans with one, dropped after ``drop_scans`` without --
   but on the first scan, where the cue (the target's designation: "we start with a known
   target", sec. 3.8) confirms the candidate in its gate at once. While searching (the
   target hidden, or not found on the first scan), a candidate that may run on out of
   sight (:func:`~.candidates.clipped`: off the edge of a laser's limited view, past its
   range, or past a grazing step of its surface) is not taken: its size and centre are its
   visible part's; while it is the best fit of step 5, no other is taken: the choice waits,
   for a track younger than ``wait_time``.

4. **The stage** (:class:`ClusterDetector`): coarse to fine, the candidates of the first
   segmentation pass alone are gated first, and the finer second pass of step 1 is run only
   when none of them lies in the gate (the target against a wall is the case it is for).
   When the gate is still empty, or its candidate has returns of something else just
   beside it in depth (:func:`~.against_surface.crowded`, ``surface_touch``: it may be a
   fragment, the rest of the target tied to a surface), and the gate is small
   (``surface_max_radius``), the target is searched for in front of the plane of the
   surface around the gate (:func:`~.against_surface.detect_against_surface`: a target hugging
   a wall seen obliquely, its rim's returns grazing the wall, is tied to it at either
   link); a candidate found there replaces the one it overlaps when it holds more rays
   (one overlapping two is dropped: it would join objects the segmentation told apart).
   Each scan, the gate is centred on perception's
   previous target estimate (its position, the centroid of the last detection handed out)
   with a spread ``s = spread + V * dt`` per axis, V the tracker's speed bound (which bounds
   the target's, V' <= V) and dt the time since that detection; before any detection, on
   the cue (the target's designated start). The centre moves on by the estimate's velocity
   (clipped to V) when it has one. The rays of the associated candidate, and of the
   target's own fragments beside it (candidates of no track, seen whole, that fit in one
   target-sized box with it), are the target's -- for perception's target estimate and
   for the rays its discontinuity search treats as transparent -- once the track is
   confirmed; the other candidates stay obstacles.
5. **Identities** (:mod:`.tracks`): every candidate, not only the target's, has a track of
   its own (:class:`~.tracks.ObjectTracks`, one constant-velocity filter per object,
   assigned jointly each scan), and the target is the track the cue was taken on: a
   look-alike keeps its own track as long as it is seen, and a candidate is the target's
   only when it is assigned to the target's track, on its own (not shared with another
   object: another track's prediction in its box, or grown past the target's apparent
   area). With ``follow_in_part`` (off by default), while the target's track is followed
   and no candidate lies in its gate but another track's, the target seen in part past a
   nearer edge -- a group that fails the border test alone -- is its candidate
   (:func:`~.in_part.search_in_part`). A target without a candidate of its own for more
   than ``coast_scans`` scans is hidden: its track coasts and takes no candidate, and the
   target is found again only in a track that was never seen in a scan beside it (those
   are other objects; beside: not
   within one box of the target's size, ``max_extent``, with its candidate, as the target's
   own fragments are -- its tail and its rotor's tip can lie 2 m apart), was not seen
   running on into a surface at grazing incidence in ``reacquire_scans`` scans
   (:func:`~.candidates.grazing_ends`: a wall's end face and the first metres of its side,
   target-sized in a scan of one row) nor seen whole and slimmer than the target there in
   any (:func:`~.slices.too_slim`: the end face alone, seen end-on from a doorway), has had
   ``reacquire_scans`` candidates, moves as
   the hidden target is predicted to (position and velocity in a 6-dof chi-square gate),
   lies where it can have flown since it was last seen (sec. 3.8's bound V'dt, here
   ``V * dt + max_extent`` from that detection's centroid: the gate's Gaussian grows past
   any speed) and is not larger than it (``area_ratio``; only while its size signature is
   fresh, ``signature_memory``: a stale one, learnt from another view, would bar the
   target itself for ever; and not in a scan of one row, whose areas grow with the range
   and tell no size, as in step 6): a passer-by that hides the target, or comes out where
   it was, is not taken for it.
6. **The choice stays open** (``review_time``): a look-alike that moves as the hidden target
   is predicted to may be taken for it a few scans before the target itself comes out,
   whose young track cannot yet be tested (``reacquire_scans``), or seconds before, the
   target behind a building and a mover come out where it hid. For ``review_time`` after
   a track was taken for the hidden target, the hidden target's state at that moment is
   kept and predicted on; a track not seen beside the target before the choice that comes
   to pass the same tests, is no larger than the chosen track (``area_ratio``: the
   identity never passes to a larger object) and whose state is likelier under that
   prediction than the chosen track's (the Gaussian density of the 6-dof difference, d^2
   and the determinant, times a likelihood of its size: a track whose typical apparent area
   exceeds the hidden target's pays ``((ln a - ln a_T) / size_sigma)^2``; one smaller pays
   nothing, as an object coming out from behind an edge is seen in part; not in a scan of
   one row, where the area grows with the range) is the target, the chosen track another
   object. A deferred decision, as in multiple hypothesis tracking (Reid, "An algorithm
   for tracking multiple targets", IEEE TAC 1979): two hypotheses, a window of seconds.

7. **The others' motion** (:mod:`.movers`): the tracks of this scan's other objects, with
   their velocities, are handed on (:attr:`Detection.movers`, then
   ``LocalScene.movers``): the trackers keep their clearance in each one's moving frame.

The episode stepper (:class:`~aerial_vantage.experiment.episode.EpisodeStepper`) runs the
stage when the world's ``[sensor] detector`` is ``"cluster"`` and hands perception
``scan.relabelled(mask)``: a scan without geom labels.

Steps 1 and 2 are in :mod:`.connected` (:func:`~.connected.connected_returns`,
:class:`~.connected.DetectorConfig`) and :mod:`.candidates`
(:func:`~.candidates.detect_clusters`, :class:`~.candidates.Detections`), the gate and the
confirmation of step 3 in :mod:`.confirmation` (:class:`~.confirmation.TrackConfirmation`),
the tracks of step 5 in :mod:`.tracks`, the identity rules of steps 5 and 6 in
:mod:`.identity` (:class:`~.identity.TargetIdentity`), step 7 in :mod:`.movers`; this module
holds step 4.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.stats import chi2

from aerial_vantage.perception.against_surface import crowded, search_against_surface
from aerial_vantage.perception.candidates import (
    clipped,
    detect_clusters,
    grazing_ends,
)
from aerial_vantage.perception.confirmation import Association, Detection, TrackConfirmation
from aerial_vantage.perception.connected import DetectorConfig
from aerial_vantage.perception.hidden import LastSeen
from aerial_vantage.perception.identity import TargetIdentity
from aerial_vantage.perception.in_part import search_in_part
from aerial_vantage.perception.movers import moving_obstacles
from aerial_vantage.perception.scene import TargetEstimate
from aerial_vantage.perception.slices import too_slim
from aerial_vantage.perception.tracks import ObjectTrackConfig, ObjectTracks
from aerial_vantage.sensing.scan import RangeScan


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
    tracks : ObjectTrackConfig, optional
        The parameters of every object's track (:class:`~.tracks.ObjectTracks`).
    reacquire_scans : int
        Scans a track must have had a candidate before it can be taken for the hidden
        target (step 5 of the module docstring): enough for its own velocity, to be tested
        against the target's. The hidden target is one without a candidate of its own for
        more than ``tracks.coast_scans`` scans.
    review_time : float
        How long (s) after a track was taken for the hidden target the choice stays open
        (step 6 of the module docstring): a track that comes to fit the hidden target's
        prediction better within it -- one too young to be tested when the choice was made
        -- is the target instead. 3 s: the prediction, with the tracks' white acceleration
        of 2 m/s^2, has spread to some 6 m per axis by then (1.3 m at 1 s), still narrower
        than the streets between the objects it weighs. 0: the choice is final.
    size_sigma : float
        The spread (ln units) of the target's typical apparent area, in the review (step 6
        of the module docstring): a track whose mean log area exceeds the hidden target's
        by ``size_sigma`` counts one standard deviation against it (a smaller one nothing:
        seen in part). A helicopter's apparent area changes some fourfold with the view,
        ln 4 = 2 ``size_sigma``. It holds where the signature's test has lapsed
        (``signature_memory``). inf: not weighed; nor in a scan of one row (step 6).
    wait_time : float
        How long (s) a track seen in part may hold the choice of the hidden target while it
        is the best fit (step 3 of the module docstring): the target coming out from behind
        an edge is seen whole within it; a wall's piece at the edge of the view, seen in part
        for as long as the view stays, holds it no longer. inf: as long as it is the best
        fit.
    follow_in_part : bool
        Whether the target's followed track takes the target seen in part past a nearer
        edge (:func:`~.in_part.search_in_part`; off: why, in its module's docstring).
    """

    def __init__(
        self,
        cue: NDArray[np.float64] | tuple[float, float, float],
        speed_bound: float,
        config: DetectorConfig | None = None,
        confirmation: TrackConfirmation | None = None,
        spread: float = 0.3,
        tracks: ObjectTrackConfig | None = None,
        reacquire_scans: int = 3,
        review_time: float = 3.0,
        size_sigma: float = 0.69,
        wait_time: float = 1.0,
        follow_in_part: bool = False,
    ) -> None:
        c = np.asarray(cue, dtype=np.float64)
        if c.shape != (3,) or not np.isfinite(c).all():
            raise ValueError(f"ClusterDetector: cue must be a finite (3,) vector, got {cue!r}")
        if not speed_bound >= 0 or not spread > 0:
            raise ValueError("ClusterDetector: speed_bound >= 0 and spread > 0")
        if reacquire_scans < 1 or not review_time >= 0 or not size_sigma > 0:
            raise ValueError(
                "ClusterDetector: reacquire_scans >= 1, review_time >= 0 and size_sigma > 0"
            )
        if not wait_time >= 0:
            raise ValueError(f"ClusterDetector: wait_time must be >= 0, got {wait_time}")
        self.cue, self.speed_bound, self.spread = c, float(speed_bound), float(spread)
        self.config = config or DetectorConfig()
        self.confirmation = confirmation or TrackConfirmation()
        self.tracks = ObjectTracks(self.speed_bound, tracks)
        self.follow_in_part = bool(follow_in_part)
        self.identity = TargetIdentity(
            self.tracks, self.speed_bound, self.config.max_extent,
            float(chi2.ppf(self.tracks.config.gate_probability, df=6)),
            int(reacquire_scans), float(review_time), float(size_sigma), float(wait_time),
        )  # fmt: skip
        """Which track is the target's (steps 5 and 6 of the module docstring)."""
        self.reset()

    def reset(self) -> None:
        """Forget the track (a new episode): the next scan is gated on the cue."""
        self.confirmation.reset()
        self.tracks.reset()
        self.identity.reset()
        self._start: float | None = None  # time of the first scan (the cue's)

    @property
    def reacquire_scans(self) -> int:
        """As the parameter (held by :attr:`identity`, which decides by it)."""
        return self.identity.reacquire_scans

    @property
    def review_time(self) -> float:
        """As the parameter (held by :attr:`identity`)."""
        return self.identity.review_time

    @property
    def size_sigma(self) -> float:
        """As the parameter (held by :attr:`identity`)."""
        return self.identity.size_sigma

    @property
    def wait_time(self) -> float:
        """As the parameter (held by :attr:`identity`)."""
        return self.identity.wait_time

    @property
    def target_track(self) -> int | None:
        """The id of the track taken for the target's (None before the first)."""
        return self.identity.target

    @property
    def others(self) -> frozenset[int]:
        """The ids of the tracks seen in a scan beside the target's candidate, not its
        fragments: other objects, never taken for the target."""
        return frozenset(self.identity.beside)

    def predict(
        self, estimate: TargetEstimate | None, time: float
    ) -> tuple[NDArray[np.float64], float]:
        """The gate's centre (3,) (m) and spread per axis (m) at ``time`` (s): the estimate's
        position (or the cue before any detection) and ``spread + V * dt``."""
        if self._start is None:
            self._start = float(time)
        known = estimate is not None and bool(np.isfinite(estimate.position).all())
        last = self.identity.last
        if not (known and estimate is not None and last is not None):
            return self.cue, self.spread + self.speed_bound * max(float(time) - self._start, 0.0)
        dt = max(float(time) - last.time, 0.0)
        centre = np.asarray(estimate.position, dtype=np.float64)
        v = np.asarray(estimate.velocity, dtype=np.float64)
        speed = float(np.linalg.norm(v))
        if np.isfinite(estimate.velocity_sigma) and np.isfinite(speed) and speed > 0:
            centre = centre + v * (min(1.0, self.speed_bound / speed) * dt)
        return centre, self.spread + self.speed_bound * dt

    def __call__(self, scan: RangeScan, estimate: TargetEstimate | None, time: float) -> Detection:
        """Detect, track, gate and confirm on ``scan`` taken at ``time`` (s), with
        perception's previous target ``estimate`` (None before the first scan); the scan's
        labels are not read."""
        t = float(time)
        centre, s = self.predict(estimate, t)
        covariance = s**2 * np.eye(3)
        # coarse to fine: the first segmentation pass alone, unless it leaves the gate empty
        candidates = detect_clusters(scan, self.config, fine=False)
        d2, gated = self.confirmation.gated(candidates, centre, covariance)
        if not gated.any():
            candidates = detect_clusters(scan, self.config)
            d2, gated = self.confirmation.gated(candidates, centre, covariance)
        nearest = int(np.argmin(np.where(gated, d2, np.inf))) if gated.any() else -1
        identity = self.identity
        if identity.last is not None and (
            nearest < 0 or crowded(scan, candidates, nearest, self.config.surface_touch)
        ):
            radius = self.confirmation.radius(s) + 0.5 * self.config.max_extent
            candidates = search_against_surface(
                scan, candidates, gated, centre, radius, self.config
            )
        tracks, target = self.tracks, identity.target
        row = tracks.index(target) if target is not None else -1
        hidden = row >= 0 and int(tracks.misses[row]) > tracks.config.coast_scans
        kept = () if target is None else (target,)
        in_part = None
        if target is not None and self.follow_in_part:  # followed behind a nearer edge
            candidates, in_part = search_in_part(scan, candidates, tracks, target, t, self.config)
        # seen running on out of sight, of unknown size: never another's fragment (a wall's
        # piece beside the target would be handed out as its rays), nor the target searched
        seen_in_part = clipped(scan, candidates, self.config)
        # seen whole and slimmer than the target can be: never the target's, even followed
        slim = too_slim(scan, candidates, self.config)
        step = tracks.step(
            candidates, t, exclude=kept if hidden else (), keep=kept, in_part=in_part,
            clipped=seen_in_part, barred=slim,
        )  # fmt: skip
        identity.observe(step, grazing_ends(scan, candidates, self.config), slim)
        searching = target is None and self._start is not None and t > self._start
        # searching: a candidate seen in part only is not compared with the target, and it
        # holds the choice of another only while its track is young (``wait_time``)
        part = seen_in_part if hidden or searching else None
        # a scan of one row has no elevation: its candidates' areas grow with the range
        # (Detections.area) and tell no size
        sized = scan.shape[0] > 1
        eligible = identity.eligible(step, hidden, t, part, sized)
        if part is not None:
            eligible &= ~part
        a = self.confirmation.update(candidates, centre, covariance, eligible=eligible)
        if hidden:
            identity.review = None
        elif identity.review is not None:
            rival = identity.rival(step, t, ~seen_in_part, sized)
            if rival >= 0:  # the target is the rival; the track taken for it, another object
                identity.overturn()  # the rival takes the identity below
                a = Association(rival, a.confirmed, a.d2)
        apart = np.zeros(step.track.shape, dtype=bool)
        if a.index >= 0:
            taken = int(step.track[a.index])
            if taken != identity.target:  # (re)acquired: the target's identity passes to it
                # the track's own scans count towards the confirmation, and on the first
                # scan the cue is the confirmation: the target is designated there ("we
                # start with a known target", sec. 3.8)
                conf = self.confirmation
                hits = int(tracks.hits[tracks.index(taken)])
                if identity.target is None and t == self._start:
                    hits = max(hits, conf.confirm_scans)
                identity.pass_to(taken, hidden, t)
                conf.hits = max(conf.hits, hits)
                conf.confirmed = conf.confirmed or conf.hits >= conf.confirm_scans
                a = Association(a.index, conf.confirmed, a.d2)
            # the other objects of this scan are known not to be the target, but for its own
            # fragments: those that fit in one target-sized box with its candidate
            apart = candidates.joint_diagonal(a.index) > self.config.max_extent
        identity.seen_beside(step.track[apart])
        if a.index >= 0 and a.confirmed:
            # the target's rays: its candidate's, and those of its own fragments (candidates
            # of no track that fit in one target-sized box with it), which would otherwise
            # stand as obstacles beside it and edge occlusion planes of their own; a candidate
            # seen running on out of sight is none (it has a track of its own, see above)
            own = (step.track < 0) & (candidates.joint_diagonal(a.index) <= self.config.max_extent)
            own &= ~seen_in_part
            own[a.index] = True
            mask = np.isin(candidates.labels, np.flatnonzero(own))
            identity.last = LastSeen(t, candidates.centroid[a.index])
        else:
            mask = np.zeros(scan.shape, dtype=bool)
        movers = moving_obstacles(
            scan, tracks, step, candidates, target=identity.target, taken=a.index,
            max_extent=self.config.max_extent, min_hits=self.reacquire_scans,
        )  # fmt: skip
        return Detection(mask, candidates, a, centre, s, step, movers)
