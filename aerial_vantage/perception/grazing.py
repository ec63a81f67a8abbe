"""Surfaces seen at grazing incidence, parted from their continuation by the range step.

The link of :func:`~.connected.connected_returns` parts two neighbouring returns whose ranges
differ by more than ``link_abs + link_rel * r``. Along a surface seen at grazing incidence
the step between returns grows without bound, so the surface falls apart there: in the ring
of a one-row laser a wall seen end-on becomes its end face and the first metres of its side,
1.9 m by 0.3 m, target-sized, and in one row no height tells it from the target. What gives
it away is that the return past its end lies on the line its side runs along; past a
helicopter's silhouette, which recedes too, lies what is behind it.

This project's, not the thesis': :func:`~.candidates.clipped` and
:class:`~.detector.ClusterDetector` use it through :func:`~.candidates.grazing_ends`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from aerial_vantage.perception.connected import _wraps
from aerial_vantage.sensing.scan import RangeScan


def grazing_end_labels(scan: RangeScan, labels: NDArray[np.int32], tol: float) -> NDArray[np.int64]:
    """The labels of ``labels`` ((h, w) int, -1 for none) whose objects are seen in one row
    only (their height unmeasured, as in the ring of a planar scan) and run on past an end at
    grazing incidence.

    At the end ray b of the row, with the ray a before it (the same label's) and the ray o
    after it (not the label's), the ranges recede, r_a < r_b < r_o, and o's hit point lies
    beyond b within ``tol`` (m) of the line through the hit points of a and b
    (:func:`continues_line`): the return beyond the end lies where the surface's line runs
    to, and only the range step parted them.
    """
    h, w = scan.shape
    none = np.zeros(0, dtype=np.int64)
    flat = np.flatnonzero(labels.ravel() >= 0)
    if w < 3 or not flat.size:
        return none
    lab, row_of = labels.ravel()[flat], flat // w
    first = np.full(int(lab.max()) + 1, h)
    last = np.full(int(lab.max()) + 1, -1)
    np.minimum.at(first, lab, row_of)
    np.maximum.at(last, lab, row_of)
    one_row = first == last
    if not one_row.any():
        return none
    r = np.asarray(scan.ranges, dtype=np.float64)
    d = np.asarray(scan.directions, dtype=np.float64)
    origins = np.asarray(scan.origins, dtype=np.float64)
    cols = np.arange(w) if _wraps(scan) else np.arange(1, w - 1)
    found = []
    for step in (1, -1):  # the ends towards increasing, then decreasing, columns
        b, a, o = cols, (cols - step) % w, (cols + step) % w
        with np.errstate(invalid="ignore"):
            end = (
                (labels[:, b] >= 0)
                & (labels[:, a] == labels[:, b])
                & (labels[:, o] != labels[:, b])
            )
            end &= (r[:, a] < r[:, b]) & (r[:, b] < r[:, o]) & np.isfinite(r[:, o])
        end &= one_row[np.maximum(labels[:, b], 0)]
        row, k = np.nonzero(end)
        if not row.size:
            continue
        cb, ca, co = b[k], a[k], o[k]
        pa, pb, po = (origins[c] + r[row, c, None] * d[row, c] for c in (ca, cb, co))
        runs_on = continues_line(pa, pb, po, tol)
        found.append(labels[row[runs_on], cb[runs_on]])
    return np.unique(np.concatenate(found)).astype(np.int64) if found else none


def continues_line(
    pa: NDArray[np.float64], pb: NDArray[np.float64], po: NDArray[np.float64], tol: float
) -> NDArray[np.bool_]:
    """(n,) bool: whether each point ``po`` ((n, 3), m) lies beyond ``pb`` on the line from
    ``pa`` through ``pb``, within ``tol`` (m) of it."""
    with np.errstate(invalid="ignore", divide="ignore"):
        u = (pb - pa) / np.linalg.norm(pb - pa, axis=1, keepdims=True)
        ahead = np.sum((po - pb) * u, axis=1)
        off = np.linalg.norm(po - pb - ahead[:, None] * u, axis=1)
        return (ahead > 0) & (off <= tol)
