"""The ground truth of a step's detection: the scan's geom labels (never read by the
range-only detector) against what the detector handed perception.

:func:`detection_truth` gives the step record's ``oracle_detected`` and
``detection_on_target``, :func:`detection_on_mover` its ``detection_on_mover``,
:func:`detection_miss` its ``detection_miss`` (why a target the geom labels see was missed,
:data:`~aerial_vantage.records.DETECTION_MISSES`).
"""

from __future__ import annotations

from collections.abc import Collection

import numpy as np
from numpy.typing import NDArray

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
    return seen, detected and _mostly_on(perceived, truth)


def detection_on_mover(
    scan: RangeScan, perceived: RangeScan | None, detected: bool, mover_geoms: Collection[int]
) -> bool:
    """Whether the detection handed to perception (``detected``, with the labels of
    ``perceived``) lies on a moving obstacle: half of its returns or more on ``mover_geoms``
    (the simulation's ground truth, :attr:`~aerial_vantage.sim.state.SimulationState.mover_geoms`)
    by the geom labels of ``scan``. False for the oracle (``perceived`` None or ``scan``),
    which detects the target's geoms only."""
    if not detected or perceived is None or perceived is scan or not mover_geoms:
        return False
    on = np.isin(scan.geom_ids, np.fromiter(mover_geoms, dtype=np.int64))
    return _mostly_on(perceived, on)


def _mostly_on(perceived: RangeScan, hits: NDArray[np.bool_]) -> bool:
    """Whether half or more of the returns ``perceived`` labels as the target's (the
    detection handed on) are ``hits`` (h, w) bool; False for a detection of no return."""
    mask = np.asarray(perceived.target_mask, dtype=bool) & np.isfinite(perceived.ranges)
    n = np.count_nonzero(mask)
    return bool(n and 2 * np.count_nonzero(mask & hits) >= n)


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
