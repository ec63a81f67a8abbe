"""The ground truth of a step's detection: the scan's geom labels (never read by the
range-only detector) against what the detector handed perception.

:func:`detection_truth` gives the step record's ``oracle_detected`` and
``detection_on_target``, :func:`detection_miss` its ``detection_miss`` (why a target the geom
labels see was missed, :data:`~aerial_vantage.records.DETECTION_MISSES`).
"""

from __future__ import annotations

import numpy as np

from aerial_vantage.perception.candidates import Detections
from aerial_vantage.sensing.scan import RangeScan


def detection_truth(
    scan: RangeScan, perceived: RangeScan | None, detected: bool
) -> tuple[bool, bool]:
    """Whether the geom labels of ``scan`` put a return on the target, and whether the
    detection handed to perception (``detected``, with the labels of ``perceived``) lies on
    it -- half of its returns or more on the target's geoms. ``perceived`` None or ``scan``
    itself: the oracle, its own labels."""
    truth = np.asarray(scan.target_mask, dtype=bool)
    finite = np.isfinite(scan.ranges)
    seen = bool(np.count_nonzero(truth & finite))
    if perceived is None or perceived is scan:
        return seen, detected
    mask = np.asarray(perceived.target_mask, dtype=bool) & finite
    n = np.count_nonzero(mask)
    return seen, bool(detected and n and 2 * np.count_nonzero(mask & truth) >= n)


def detection_miss(scan: RangeScan, candidates: Detections, min_rays: int) -> str:
    """Why the detector missed the target the geom labels of ``scan`` see, given the scan's
    ``candidates`` and the fewest returns a candidate needs (``min_rays``): ``"not_taken"``
    when a candidate has half of its returns or more on the target, else ``"few_returns"``
    when the target shows fewer than ``min_rays`` returns, else ``"no_candidate"``."""
    truth = np.asarray(scan.target_mask, dtype=bool) & np.isfinite(scan.ranges)
    labels = np.asarray(candidates.labels)
    n_rays = np.asarray(candidates.n_rays)
    on = labels[truth]
    on = on[on >= 0]
    if on.size and (2 * np.bincount(on, minlength=n_rays.size) >= n_rays).any():
        return "not_taken"
    if np.count_nonzero(truth) < min_rays:
        return "few_returns"
    return "no_candidate"
