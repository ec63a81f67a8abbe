"""The other objects the target detector tracks, for the clearance kept in their moving frame.

The thesis' trackers share the sky with moving obstacles (figs. 3.29, 3.33), and its
clearance region C of eq. 3.24 holds the tracker off every obstacle point. Held off the
returns as they stand, a tracker hovering in the path of a passer-by is never asked to move:
hovering keeps the distance it has. The range-only detector (:mod:`.detector`) already
tracks every target-sized object it sees (:class:`~.tracks.ObjectTracks`, one
constant-velocity filter each; a larger one is no candidate and stays obstacle points
only), and its tracks say where the others are going: this module
hands them on, and :func:`~aerial_vantage.tracking.clearance.movers_feasible` keeps the
clearance of eq. 3.24 in each one's moving frame, as the target's clearance already is.
Handing the detector's tracks to the emergency actions is this project's addition.

A track is a moving obstacle when

* it holds a candidate of this scan of its own (not shared with another object's
  prediction), so the obstacle is in view now;
* it is not the target's track, nor one of the target's own fragments (a candidate that
  fits in one target-sized box with the target's, ``max_extent``);
* it has had ``min_hits`` candidates, enough for a velocity, as a track must to be taken
  for the hidden target (the detector's ``reacquire_scans``).

Its speed is not tested: an object at rest, its track's velocity near zero, is kept off
about its centre as its returns are, and a slow one still moves. (A test against twice the
velocity's standard deviation was tried first: the tracks' filter, with a white
acceleration of 2 m/s^2, settles at about 1 m/s per axis, and a box crossing at 1.4 m/s
failed it in every scan up to the collision; README.)
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from aerial_vantage.perception.candidates import Detections
from aerial_vantage.perception.scene import MOVER_POINTS, MovingObstacles
from aerial_vantage.perception.tracks import ObjectTracks, TrackStep
from aerial_vantage.sensing.scan import RangeScan


def moving_obstacles(
    scan: RangeScan,
    tracks: ObjectTracks,
    step: TrackStep,
    candidates: Detections,
    *,
    target: int | None,
    taken: int,
    max_extent: float,
    min_hits: int,
) -> MovingObstacles:
    """The moving obstacles (the module docstring) among one scan's ``candidates``.

    Parameters
    ----------
    scan : RangeScan
        The scan the candidates are of.
    tracks : ObjectTracks
        The detector's tracks, stepped to this scan.
    step : TrackStep
        What that step made of the candidates.
    candidates : Detections
        The scan's candidates.
    target : int or None
        The id of the target's track.
    taken : int
        The candidate taken for the target this scan, -1 for none.
    max_extent : float
        The largest target's box diagonal (m): the target's fragments lie within one such
        box with its candidate.
    min_hits : int
        Candidates a track must have had.

    Returns
    -------
    MovingObstacles
        Each one's track position and velocity, and its candidate's returns (at most
        :data:`~.scene.MOVER_POINTS`, evenly spaced).
    """
    if not len(candidates):
        return MovingObstacles.empty()
    mine = (step.track >= 0) & ~step.shared
    if target is not None:
        mine &= step.track != target
    if taken >= 0:  # the target's own fragments move with it
        mine &= candidates.joint_diagonal(taken) > max_extent
    rows: list[int] = []
    points: list[NDArray[np.float64]] = []
    owner: list[NDArray[np.int64]] = []
    for c in np.flatnonzero(mine):
        row = tracks.index(int(step.track[c]))
        if row < 0 or int(tracks.hits[row]) < min_hits:
            continue
        hits = scan.points_at(candidates.labels == c)
        hits = hits[np.isfinite(hits).all(axis=1)]
        hits = hits[:: max(1, math.ceil(len(hits) / MOVER_POINTS))]  # evenly, at most that
        owner.append(np.full(len(hits), len(rows), dtype=np.int64))
        points.append(hits)
        rows.append(row)
    if not rows:
        return MovingObstacles.empty()
    return MovingObstacles(
        tracks.position[rows].copy(),
        tracks.velocity[rows].copy(),
        np.concatenate(points).reshape(-1, 3),
        np.concatenate(owner),
    )
