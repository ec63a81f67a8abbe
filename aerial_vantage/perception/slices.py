"""What a scan of one row tells of an object's width: a slice seen whole is as wide as the
object there.

In the ring of a one-row laser an object is a slice at the laser's height. Seen end-on from
a doorway, a wall's end face stands apart from the side behind it (which the ring does not
see) and from what lies beyond: a flat 0.2 m piece, target-sized by every test of
:func:`~.candidates.detect_clusters`, stationary, where a hidden target may be. A
helicopter cut by the ring is never that thin where it is seen whole: its fuselage is 0.44 m
wide nose-on and 0.9 m long, and a cut up to 0.14 m off its centre still shows 0.3 m
(``DetectorConfig.min_slice_width``).

Seen whole: not :func:`~.candidates.clipped` (off the view, past the range, past a grazing
step), and no ray beside it returns nearer or drops out (nothing hides a part of it). Its
returns can then fall short of its silhouette by up to one ray spacing at either side.

This project's, not the thesis': :class:`~.detector.ClusterDetector` never takes a track
seen so in a scan for the hidden target, nor gives a candidate seen so to the target's own
track while it is followed.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from aerial_vantage.perception.candidates import Detections, clipped
from aerial_vantage.perception.connected import DetectorConfig, _wraps
from aerial_vantage.perception.neighbours import neighbour_grid
from aerial_vantage.sensing.scan import RangeScan


def too_slim(scan: RangeScan, candidates: Detections, config: DetectorConfig) -> NDArray[np.bool_]:
    """(k,) bool: the candidates of a scan of one row seen whole (the module docstring)
    whose bounding box diagonal, with one ray spacing at their nearest range added at either
    side, is narrower than ``min_slice_width``: not the target. None in a scan of more
    rows, where an object falls into pieces (a skid, the tail boom) that are seen whole."""
    k = len(candidates)
    out = np.zeros(k, dtype=bool)
    h, w = scan.shape
    if not k or h != 1 or w < 2:
        return out
    r = np.asarray(scan.ranges, dtype=np.float64).ravel()
    flat = candidates.labels.ravel()
    rays = np.flatnonzero(flat >= 0)
    mine = flat[rays]
    grid = neighbour_grid(h, w, _wraps(scan))
    steps = grid.offset[:, None] + rays[None]
    beside = np.where(grid.inside[steps], grid.ray[steps], rays)  # none: the ray itself
    theirs = r[beside]
    with np.errstate(invalid="ignore"):
        hiding = (flat[beside] != mine) & ~(theirs >= r[rays])  # nearer, or a dropout (NaN)
    hidden = np.bincount(np.broadcast_to(mine, beside.shape)[hiding], minlength=k) > 0
    nearest = np.full(k, np.inf)
    np.minimum.at(nearest, mine, r[rays])
    spacing = nearest * float(np.min(np.abs(np.diff(scan.azimuths))))
    width = np.linalg.norm(np.asarray(candidates.extent), axis=1) + 2.0 * spacing
    return (width < config.min_slice_width) & ~hidden & ~clipped(scan, candidates, config)
