"""The target followed while it passes behind a nearer edge: seen in part, it is no candidate.

A candidate must lie in front of what surrounds it (:func:`~.candidates.detect_clusters`,
``max_occluded_border``): a sliver of background seen past an edge lies behind its border.
A target passing behind the corner of a building fails that test too, as soon as the corner
hides a part of it -- in the ring of a one-row laser one of its two border rays is then
nearer, half its border. Its track then goes without a candidate, is hidden after
``coast_scans`` scans, and the target seen whole again is found only by the hidden target's
tests (``reacquire_scans`` scans of a new track at least, and the risk of another object
being taken in its place).

:func:`search_in_part` looks, for the target's track alone and only while it is followed (it
had a candidate of its own within ``coast_scans`` scans) and no candidate lies in its gate
(but one that another followed track predicts better: the edge's own object, a pillar with a
track of its own), among the groups that pass every candidate test but the border's, and
hands on the one in the track's gate (the nearest): the target seen in part, its track's
candidate and the target's detection. Such a group never starts a track
(:meth:`~.tracks.ObjectTracks.step`, ``in_part``), so the slivers of background, which made
tracks of their own when every such group was a candidate, make none; and the track's gate,
that of an object followed scan by scan, is a few tenths of a metre wide.

What lies just past the edge where the target went is not always the target: a mover coming
out from behind that edge as the target goes behind it is seen in part there too, at first.
But the part of an object going behind an edge shrinks or holds, while one coming out grows:
a part grown past ``part_ratio`` times the least part the track took since the target was
last seen whole is not taken (``ObjectTrackConfig.part_ratio``).

This project's, not the thesis', and off by default (:class:`~.detector.ClusterDetector`,
``follow_in_part``). Measured on ``suites/standard.toml`` (README, Sensing) it raises the
detection recall in every family (``planar_diffdrive`` vantage2d 0.960 to 0.977, servo2d
0.861 to 0.939), but the visible part's centroid, handed on as the target's, holds the target
estimate back at the edge by up to the target's length as it goes behind: visible % falls
(vantage ``evasive`` -1.0 pp, servo2d ``planar_diffdrive`` -5.1 pp). Handing the part on as
no detection while the track stays followed changed almost nothing; handing it on flagged,
for the target estimate to predict the centre rather than measure it, did not mend servo2d
(-7.9 pp) and cost vantage in ``movers_cluster`` (-3.4 pp).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from aerial_vantage.perception.candidates import Detections, detect_clusters
from aerial_vantage.perception.connected import DetectorConfig
from aerial_vantage.perception.tracks import ObjectTracks
from aerial_vantage.sensing.scan import RangeScan


def search_in_part(
    scan: RangeScan,
    candidates: Detections,
    tracks: ObjectTracks,
    target: int,
    time: float,
    config: DetectorConfig,
) -> tuple[Detections, NDArray[np.bool_] | None]:
    """``candidates`` with the target seen in part added (the module docstring), and which
    of them is that (k,) bool; ``candidates`` and None when the target's track ``target``
    (an id) is not followed at ``time`` (s), has a candidate of its own in its gate, or none
    is found in part there."""
    row = tracks.index(target)
    if row < 0 or not tracks.followed[row]:
        return candidates, None
    d2 = tracks.gate_d2(time, candidates.centroid)  # (n, k)
    # a candidate in the gate is the target's, unless another followed track predicts it
    # better (a pillar beside the target, say, with a track of its own)
    others = tracks.followed & (tracks.ids != target)
    theirs = (d2[others] < d2[row]).any(axis=0)
    if ((d2[row] <= tracks.gate) & ~theirs).any():
        return candidates, None
    behind = detect_clusters(scan, config, behind=True)
    near = tracks.gate_d2(time, behind.centroid)[row]
    # on rays of no candidate: the coarse and the fine segmentation can cut one object apart
    held = np.zeros(len(behind), dtype=bool)
    held[behind.labels[(behind.labels >= 0) & (candidates.labels >= 0)]] = True
    near = np.where(held, np.inf, near)
    # the part of an object going behind an edge shrinks, or holds: one that has grown past
    # part_ratio times the least part seen since the whole is another object coming out
    if behind.area is not None and np.isfinite(tracks.part_area[row]):
        grown = np.log(tracks.config.part_ratio)
        with np.errstate(divide="ignore"):
            near = np.where(np.log(behind.area) > tracks.part_area[row] + grown, np.inf, near)
    if not (near <= tracks.gate).any():
        return candidates, None
    nearest = np.arange(len(behind)) == int(np.argmin(near))
    joined = candidates.joined(behind.subset(nearest))
    return joined, np.arange(len(joined)) >= len(candidates)
