"""What the detector (:class:`~.detector.ClusterDetector`) keeps of the target while it is
hidden: where it was last seen, and so where it can be (step 5 of the detector's module
docstring), and the open choice of the track last taken for it (step 6)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from aerial_vantage.perception.track_state import TrackState


@dataclass(frozen=True)
class LastSeen:
    """The target's last detection: its time (s) and its candidate's centroid (m)."""

    time: float
    centroid: NDArray[np.float64]

    def reaches(
        self, position: NDArray[np.float64], time: float, speed: float, size: float
    ) -> bool:
        """Whether the target, seen here, can be at ``position`` (3,) (m) at ``time`` (s):
        within ``speed * dt + size`` of the centroid (the thesis' bound on the target's
        position, V'dt, sec. 3.8; the ``size`` term is this project's). ``speed`` bounds the
        target's (V' <= V, the tracker's speed bound), and ``size`` is the largest target's
        extent: each of two centroids lies within half of it of the target's centre, whatever
        part was seen."""
        reach = speed * max(float(time) - self.time, 0.0) + size
        return bool(np.linalg.norm(np.asarray(position) - self.centroid) <= reach)


@dataclass(frozen=True)
class Review:
    """The open choice of a track for the hidden target (step 6)."""

    prior: TrackState
    """The hidden target's state when the track was taken for it."""
    until: float
    """Until when (s) a rival may replace the track."""
    known: frozenset[int]
    """The tracks seen beside the target before the choice: other objects."""
    size: float
    """The hidden target's mean log apparent area (ln m^2, NaN unknown) at the choice."""
    seen: LastSeen | None
    """The hidden target's last detection before the choice (None: none)."""
