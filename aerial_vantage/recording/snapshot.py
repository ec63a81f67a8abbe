"""A one-frame recording of a single sweep, for ``aerial-vantage inspect --record``."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from aerial_vantage.config import WorldConfig
from aerial_vantage.perception.scene import LocalScene
from aerial_vantage.recording.rerun_sink import RerunRecorder
from aerial_vantage.records import StepRecord
from aerial_vantage.sensing.scan import RangeScan
from aerial_vantage.tracking.base import MODE_IDLE, TrackerOutput


def record_snapshot(
    path: str | Path,
    world: WorldConfig,
    scan: RangeScan,
    scene: LocalScene,
    target_position: np.ndarray | None = None,
) -> None:
    """Write ``scan`` and what perception made of it (``scene``) as step 0 of a recording."""
    p = scene.tracker.position
    q = target_position if target_position is not None else scene.target.position
    tracker = (float(p[0]), float(p[1]), float(p[2]))
    target = (float(q[0]), float(q[1]), float(q[2]))
    record = StepRecord(
        step=0,
        time=float(scene.tracker.time),
        tracker_pos=tracker,
        tracker_vel=(0.0, 0.0, 0.0),
        target_pos=target,
        target_vel=(0.0, 0.0, 0.0),
        command=(0.0, 0.0, 0.0),
        visible=bool(scene.target.detected),
        detected=bool(scene.target.detected),
        tracked=bool(scene.target.tracked),
        collision=False,
        los=False,
        exposure_depth=float("nan"),
        exposed=False,
        mode=MODE_IDLE,
        risk=float("nan"),
        sde=float("nan"),
        n_planes=len(scene.planes),
        sense_ms=0.0,
        perceive_ms=0.0,
        plan_ms=0.0,
    )
    recorder = RerunRecorder(path)
    recorder.start(world, {"tracker": "inspect", "seed": 0, "steps": 1})
    recorder.step(record, scan, scene, TrackerOutput(np.zeros(3), mode=MODE_IDLE))
    recorder.finish(None)
