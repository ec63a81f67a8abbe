"""Recording: rerun logging (the only package that imports rerun) and videos.

* :mod:`.rerun_sink` — :class:`RerunRecorder`, the episode observer writing ``.rrd`` files;
  its logging per stream in :mod:`.entities` (scene, series, events), :mod:`.thought_3d` and
  :mod:`.thought_planar` (what the tracker thought), its detail levels in :mod:`.sink_base`;
* :mod:`.blueprint`, :mod:`.paths` — the default layout, entity paths and colours;
* :mod:`.events` — lost / regained, recovery, collision, new dominant plane;
* :mod:`.danger_zone`, :mod:`.danger_zone_2d`, :mod:`.shapes` — the geometry of what the
  tracker thought;
* :mod:`.video` — :class:`VideoRecorder` (MuJoCo offscreen frames, imageio);
* :mod:`.readback`, :mod:`.view` — reading a recording back, opening the viewer.

Names are imported on first use (PEP 562): :mod:`.video` must be importable before mujoco
is, to choose the GL backend, and rerun is only loaded when a recording is made.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "RerunRecorder": "rerun_sink",
    "RecordDetail": "sink_base",
    "DETAILS": "sink_base",
    "VideoRecorder": "video",
    "read_recording": "readback",
    "view_recording": "view",
    "record_snapshot": "snapshot",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f"{__name__}.{_EXPORTS[name]}"), name)


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
