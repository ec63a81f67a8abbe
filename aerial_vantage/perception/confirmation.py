"""The gate and the confirmation of the target's track (step 3 of :mod:`.detector`).

The caller's prediction of the target (position and covariance) gates the candidates by
Mahalanobis distance (chi-square quantile, ``scipy.stats.chi2``); the nearest eligible one in
the gate is the target's detection, and the track is confirmed after ``confirm_scans``
consecutive scans with one, dropped after ``drop_scans`` without. :class:`Detection` is the
detector's whole verdict on a scan.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.stats import chi2

from aerial_vantage.perception.candidates import Detections
from aerial_vantage.perception.scene import MovingObstacles
from aerial_vantage.perception.tracks import TrackStep


@dataclass(frozen=True)
class Association:
    """What :meth:`TrackConfirmation.update` made of one scan."""

    index: int
    """The candidate taken for the target, -1 for none in the gate."""
    confirmed: bool
    """Whether the track is confirmed after this scan."""
    d2: NDArray[np.float64]
    """(k,) float64: each candidate's squared Mahalanobis distance from the prediction."""


@dataclass(frozen=True, eq=False)
class Detection:
    """What :class:`~.detector.ClusterDetector` made of one scan."""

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
    tracks: TrackStep | None = None
    """The track of each candidate (:class:`~.tracks.ObjectTracks`), and which were shared."""
    movers: MovingObstacles = field(default_factory=MovingObstacles.empty)
    """The other objects tracked, with their velocities (:func:`~.movers.moving_obstacles`)."""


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

    def radius(self, spread: float, measurement_sigma: float = 0.3) -> float:
        """The gate's radius (m) around the prediction for an isotropic ``spread`` (m per
        axis) and centroid noise: sqrt(gate * (spread^2 + measurement_sigma^2))."""
        return float(np.sqrt(self.gate * (spread**2 + measurement_sigma**2)))

    def gated(
        self,
        detections: Detections,
        predicted: NDArray[np.float64],
        covariance: NDArray[np.float64],
        measurement_sigma: float = 0.3,
        eligible: NDArray[np.bool_] | None = None,
    ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """Each candidate's squared Mahalanobis distance d^2 (k,) from the prediction and
        whether it is in the gate (and ``eligible``) (k,) bool; the track is not touched."""
        s = np.asarray(covariance, dtype=np.float64) + measurement_sigma**2 * np.eye(3)
        v = detections.centroid - np.asarray(predicted, dtype=np.float64)
        d2 = np.einsum("ki,ki->k", v, np.linalg.solve(s, v.T).T) if len(detections) else np.zeros(0)
        ok = d2 <= self.gate
        if eligible is not None:
            ok &= np.asarray(eligible, dtype=bool)
        return d2, ok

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
        d2, ok = self.gated(detections, predicted, covariance, measurement_sigma, eligible)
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
