"""Rerun recordings of episodes: a sink, one method per data stream.

Static geometry (the city, in 3-D and in plan) is logged once with ``static=True``, with the
styles of every series, event marker and state lane. Per control step, on a ``step``
sequence timeline and a ``sim_time`` duration timeline:

* the helicopters, their trails and the ground-truth line of sight (green visible, red lost);
* the laser hits, voxel-downsampled, and the target hits;
* the occlusion planes (quads B_e -> O_r coloured by kind) and their obstacle edges B_e;
* the target estimate and the velocity command;
* what the tracker thought: for a 3-D tracker the danger zone D of the dominant plane in its
  four parts D_N, D_L, D_R, D_V (sec. 5.2, fig. 5.3; :mod:`.danger_zone`), v* and the
  dominant plane's components v_r r̂, v_n n̂, v_p p̂; for a planar tracker the visibility
  polygon V, the gap edges by kind, the 2-D danger zones (fig. 3.7), the heading-probability
  segments (fig. 3.16) and, for the stealth tracker, V′, the lookout regions and the feasible
  region 𝓛 (sec. 4.2);
* the time series (visible, detected, risk Φ, SDE, altitude, speed, planes, step time);
* events (:mod:`.events`) in the text log, as markers under ``events/`` and as state lanes.

The per-step rows are gathered by a :class:`~.columns.ColumnBuffer` and sent as columns
every :data:`SEND_EVERY` steps and at the end (the same rows at the same times as one
``log`` each, at a fraction of the cost); text-log lines and state changes are logged at once.
Velocity arrows are drawn as the displacement over :data:`ARROW_SECONDS`. The recording's
size is set by its :class:`RecordDetail` (``--record-detail low|full``): ``low`` (the
default) keeps a 500-step ``urban_blocks`` recording well under 50 MB.

:class:`RerunRecorder` (this module) opens, feeds and closes the recording; the logging of
each stream is in :mod:`.entities` (the scene, series and events), :mod:`.thought_3d` and
:mod:`.thought_planar` (what the tracker thought), and the shared state and detail levels in
:mod:`.sink_base`.
"""

from __future__ import annotations

from datetime import timedelta
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr

from aerial_vantage.config import WorldConfig
from aerial_vantage.perception.scene import LocalScene
from aerial_vantage.recording import paths as P
from aerial_vantage.recording import properties
from aerial_vantage.recording.blueprint import SceneBounds, default_blueprint
from aerial_vantage.recording.columns import ColumnBuffer
from aerial_vantage.recording.entities import EntityLogging
from aerial_vantage.recording.events import Event, EventDetector
from aerial_vantage.recording.sink_base import DETAILS
from aerial_vantage.recording.thought_3d import Thought3DLogging
from aerial_vantage.recording.thought_planar import PlanarThoughtLogging
from aerial_vantage.records import StepRecord
from aerial_vantage.sensing.scan import RangeScan
from aerial_vantage.tracking.base import TrackerOutput
from aerial_vantage.world.geometry import box_corners, world_boxes

SEND_EVERY = 100
"""Steps whose rows are gathered before they are sent as columns (:mod:`.columns`); an
episode stopped by an error keeps them if :meth:`RerunRecorder.close` is called."""

BATCHER = rr.ChunkBatcherConfig(flush_tick=timedelta(seconds=10), flush_num_bytes=8 << 20)
"""Chunks gather up to 10 s (wall clock) or 8 MiB of rows: a control step takes tens of ms,
and with rerun's default 0.2 s tick nearly every entity's every step became its own chunk,
whose ~2 kB of metadata then outweighed the data."""


class RerunRecorder(EntityLogging, Thought3DLogging, PlanarThoughtLogging):
    """Episode observer that writes a rerun ``.rrd`` file with the default blueprint.

    Parameters
    ----------
    path : str or Path
        The ``.rrd`` file to write.
    detail : str
        ``"low"`` (default) or ``"full"``, see :data:`DETAILS`.
    application_id : str
        Rerun application id.
    """

    def __init__(
        self, path: str | Path, *, detail: str = "low", application_id: str = "aerial_vantage"
    ) -> None:
        if detail not in DETAILS:
            raise ValueError(f"detail must be one of {', '.join(DETAILS)}, got {detail!r}")
        self.path = Path(path)
        self.detail_name = detail
        self.detail = DETAILS[detail]
        self.application_id = application_id
        self.rec: rr.RecordingStream | None = None
        self._out: ColumnBuffer | None = None
        self._unsent = 0
        self.events: list[Event] = []
        """Every event logged so far (for callers and tests)."""
        self._detector = EventDetector()
        self._trail: dict[str, list[tuple[float, float, float]]] = {P.TRACKER: [], P.TARGET: []}
        self._live: set[str] = set()
        self._state: dict[str, str] = {}

    # -------------------------------------------------------------- episode hooks

    def start(self, world: WorldConfig, info: dict[str, Any]) -> None:
        """Open the file, send the blueprint and log everything static."""
        self.rec = rr.RecordingStream(self.application_id, batcher_config=BATCHER)
        boxes = world_boxes(world)
        pts = [np.asarray(world.tracker.start)[:2], np.asarray(world.target.start)[:2]]
        pts += [np.asarray(w)[:2] for w in world.target.waypoints]
        if len(boxes):
            pts += list(box_corners(boxes).reshape(-1, 2))
        height = float(boxes.height.max()) if len(boxes) else 10.0
        bounds = SceneBounds.from_points(np.array(pts), height=height)
        self.rec.save(
            str(self.path),
            default_blueprint=default_blueprint(bounds, planar=world.planar is not None),
        )
        self._detector.reset()
        self.events = []
        self._trail = {P.TRACKER: [], P.TARGET: []}
        self._live = set()
        self._state = {}
        self._out = ColumnBuffer(self.rec)
        self._unsent = 0
        rec = self.rec
        properties.send_episode(rec, world, info, self.detail_name)
        rec.log(P.WORLD, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        rec.log(P.TOP, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self._log_city(world)
        self._log_styles()
        rec.log(
            P.LOG,
            rr.TextLog(
                f"episode: world {world.name}, tracker {info.get('tracker')}, "
                f"seed {info.get('seed')}, {info.get('steps')} steps of "
                f"{info.get('dt', world.dt)} s, dynamics {info.get('dynamics')}, "
                f"record detail {self.detail_name}",
                level=rr.TextLogLevel.INFO,
            ),
            static=True,
        )

    def step(
        self, record: StepRecord, scan: RangeScan, scene: LocalScene, output: TrackerOutput
    ) -> None:
        """Log one control step."""
        rec = self.rec
        if rec is None:
            raise RuntimeError("RerunRecorder.step() before start()")
        rec.set_time("step", sequence=record.step)
        rec.set_time("sim_time", duration=record.time)
        self._columns.set_time(record.step, record.time)
        terms = output.terms
        self._log_agents(record)
        if record.step % self.detail.laser_every == 0:
            self._log_laser(scan)
        self._log_planes(scene.planes)
        self._log_estimate(scene)
        self._log_movers(scene)
        self._log_command(record)
        if scene.planar is not None:
            self._clear(P.THOUGHT)
            self._log_planar(scene.planar, terms, float(record.tracker_pos[2]))
        else:
            self._clear(P.PLANAR)
            self._clear(P.TOP_PLANAR)
            self._log_thought(record, scene.planes, terms)
        self._log_series(record)
        self._log_events(record, scene, terms)
        self._unsent += 1
        if self._unsent >= SEND_EVERY:
            self._columns.flush()
            self._unsent = 0

    def finish(self, result: Any) -> None:
        """Log the summary and close the file."""
        if self.rec is None:
            return
        self._columns.flush()
        m = getattr(result, "metrics", {}) or {}
        if m:
            properties.send_metrics(self.rec, m)
            self.rec.log(
                P.LOG,
                rr.TextLog(
                    f"finished: visible {100 * m.get('visible_fraction', 0.0):.1f}%, "
                    f"lost {m.get('times_lost')}x, exposed {m.get('exposed_steps')} steps, "
                    f"collisions {m.get('collisions')}, "
                    f"events {len(self.events)}",
                    level=rr.TextLogLevel.INFO,
                ),
            )
        self.close()

    def close(self) -> None:
        """Send what is gathered and close the file (after :meth:`finish`, or when the episode
        stopped with an error: the steps it ran stay in the recording). Idempotent."""
        if self.rec is None:
            return
        rec, out = self.rec, self._out
        self.rec, self._out = None, None  # closed even if a flush below fails
        if out is not None:  # None: start() failed before the stream was set up
            out.flush()
        rec.flush()
        rec.disconnect()
