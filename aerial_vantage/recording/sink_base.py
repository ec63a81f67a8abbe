"""What the recorder's logging methods share: the record detail and the write helpers.

:class:`RecordDetail` and its ``--record-detail`` levels (:data:`DETAILS`), the drawing
constants (:data:`ARROW_SECONDS`, :data:`PROB_MIN`, :data:`ZONES_MAX`), and
:class:`RecorderBase`: the state of an open recording that
:class:`~aerial_vantage.recording.rerun_sink.RerunRecorder` sets up (stream, column buffer,
entities on screen) and the helpers that log a row or clear an entity. The logging of each
data stream lives in :mod:`.entities`, :mod:`.thought_3d` and :mod:`.thought_planar`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import rerun as rr
from numpy.typing import NDArray

from aerial_vantage.recording.columns import ColumnBuffer
from aerial_vantage.recording.events import Event, EventDetector

ARROW_SECONDS = 2.0
"""Velocity arrows show v · ARROW_SECONDS (m), so 1 m/s draws 2 m."""
PROB_MIN = 0.01
"""Planar danger zones are drawn for the dominant gap and every gap at least this likely."""
ZONES_MAX = 6
"""Full detail: 3-D danger zones of at most this many of the most likely planes."""


@dataclass(frozen=True)
class RecordDetail:
    """How much of each step goes into a recording (and so its size)."""

    laser_voxel: float = 1.5
    """Voxel size (m) to which the laser hits are downsampled."""
    laser_every: int = 1
    """Log the laser hits every this many steps (the last cloud stays on screen between)."""
    trail_every: int = 10
    """Re-log the trails (growing polylines) every this many steps."""
    all_zones: bool = False
    """Danger zones of the :data:`ZONES_MAX` most likely planes (p >= :data:`PROB_MIN`), not
    only of the dominant plane."""
    plane_actions: bool = False
    """Arrows p_i v_i* of every plane."""
    segments: int = 8
    """Segments of a half circle of the danger-zone meshes."""
    simplify: float = 0.05
    """Tolerance (m) to which planar outlines (V, D, V′, lookout and feasible regions) are
    simplified (Douglas-Peucker); 0 keeps every vertex."""


DETAILS = {
    "low": RecordDetail(),
    "full": RecordDetail(
        laser_voxel=0.5,
        laser_every=1,
        trail_every=2,
        all_zones=True,
        plane_actions=True,
        segments=12,
        simplify=0.0,
    ),
}
"""The ``--record-detail`` levels."""


def _vec(value: Any, n: int) -> NDArray[np.float64] | None:
    """``value`` as an (n,) float array, or None if it is missing or of another size."""
    if value is None:
        return None
    a = np.asarray(value, dtype=np.float64).reshape(-1)
    return a if a.shape[0] == n else None


class RecorderBase:
    """The open recording's state and the helpers that write to it (set up by
    :class:`~aerial_vantage.recording.rerun_sink.RerunRecorder`)."""

    rec: rr.RecordingStream | None
    detail: RecordDetail
    events: list[Event]
    _out: ColumnBuffer | None
    _detector: EventDetector
    _trail: dict[str, list[tuple[float, float, float]]]
    _live: set[str]
    _state: dict[str, str]

    @property
    def _stream(self) -> rr.RecordingStream:
        """The open recording (between :meth:`start` and :meth:`close`)."""
        if self.rec is None:
            raise RuntimeError("RerunRecorder: not started (or closed)")
        return self.rec

    @property
    def _columns(self) -> ColumnBuffer:
        """The open recording's column buffer."""
        if self._out is None:
            raise RuntimeError("RerunRecorder: not started")
        return self._out

    def _log(self, path: str, archetype: type, **fields: Any) -> None:
        """A row of ``archetype`` at ``path`` that a later step may clear."""
        self._columns.log(path, archetype, **fields)
        self._live.add(path)

    def _clear(self, path: str) -> None:
        """Clear ``path`` and everything below it, once, if anything there is on screen."""
        live = {p for p in self._live if p == path or p.startswith(path + "/")}
        if live:
            self._columns.clear(path)
            self._live -= live
