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
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import timedelta
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr
import shapely
from numpy.typing import NDArray

from aerial_vantage.config import WorldConfig
from aerial_vantage.perception.scene import (
    GAP_OCCLUSION,
    GAP_RANGE,
    LocalScene,
    OcclusionPlanes,
    PlanarScene,
)
from aerial_vantage.perception.surface import check_voxel_input, voxel_keys
from aerial_vantage.recording import paths as P
from aerial_vantage.recording import properties, shapes
from aerial_vantage.recording.blueprint import SceneBounds, default_blueprint
from aerial_vantage.recording.columns import ColumnBuffer
from aerial_vantage.recording.danger_zone import danger_zone_3d
from aerial_vantage.recording.danger_zone_2d import danger_zone_2d
from aerial_vantage.recording.events import (
    COLLISION,
    DOMINANT_PLANE,
    RECOVERY_ENDED,
    RECOVERY_STARTED,
    TARGET_LOST,
    TARGET_REGAINED,
    Event,
    EventDetector,
    dominant_gap,
    dominant_index,
)
from aerial_vantage.records import StepRecord
from aerial_vantage.sensing.scan import RangeScan
from aerial_vantage.tracking.base import TrackerOutput
from aerial_vantage.world.geometry import box_corners, world_boxes

SEND_EVERY = 100
"""Steps whose rows are gathered before they are sent as columns (:mod:`.columns`); an
episode stopped by an error keeps them if :meth:`RerunRecorder.close` is called."""
ARROW_SECONDS = 2.0
"""Velocity arrows show v · ARROW_SECONDS (m), so 1 m/s draws 2 m."""
PROB_MIN = 0.01
"""Planar danger zones are drawn for the dominant gap and every gap at least this likely."""
ZONES_MAX = 6
"""Full detail: 3-D danger zones of at most this many of the most likely planes."""


BATCHER = rr.ChunkBatcherConfig(flush_tick=timedelta(seconds=10), flush_num_bytes=8 << 20)
"""Chunks gather up to 10 s (wall clock) or 8 MiB of rows: a control step takes tens of ms,
and with rerun's default 0.2 s tick nearly every entity's every step became its own chunk,
whose ~2 kB of metadata then outweighed the data."""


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

EVENT_STYLE: dict[str, tuple[float, Any, Any]] = {
    TARGET_LOST: (0.0, P.COLOR_LOST, "Down"),
    TARGET_REGAINED: (1.0, P.COLOR_VISIBLE, "Up"),
    RECOVERY_STARTED: (0.25, P.MODE_COLORS["recover"], "Diamond"),
    RECOVERY_ENDED: (0.75, P.MODE_COLORS["track"], "Diamond"),
    COLLISION: (0.5, (255, 0, 0), "Cross"),
    DOMINANT_PLANE: (1.15, P.PLANE_COLORS[0], "Circle"),
}
"""Event kind -> (height on the "visible + events" plot, colour, marker shape)."""
LEVEL_COLORS = {"INFO": (200, 200, 200), "WARN": (250, 170, 40), "ERROR": (240, 60, 60)}


def voxel_downsample(points: NDArray[np.float64], voxel: float) -> NDArray[np.float64]:
    """One point per occupied voxel (the first), in input order.

    The first of each run of equal voxel keys (:func:`~aerial_vantage.perception.surface.
    voxel_keys`) is a candidate -- a voxel's first point starts a run --, and one stable
    sort of the candidates' keys finds the first per voxel: a scan's neighbouring rays
    mostly share a voxel, so the sort sees a few times fewer keys than there are points.

    Parameters
    ----------
    points : (m, 3) float64
        Finite points (m).
    voxel : float
        Edge of the voxel (m), > 0.

    Returns
    -------
    (k, 3) float64
        The first point of each occupied voxel, in input order.
    """
    points = check_voxel_input(points, voxel)
    if points.shape[0] == 0:
        return points
    key = voxel_keys(points, voxel)
    start = np.empty(key.size, dtype=bool)
    start[0] = True
    np.not_equal(key[1:], key[:-1], out=start[1:])
    runs = start.nonzero()[0]
    run_keys = key.take(runs)
    order = run_keys.argsort(kind="stable")
    sorted_keys = run_keys.take(order)
    first = np.empty(sorted_keys.size, dtype=bool)
    first[0] = True
    np.not_equal(sorted_keys[1:], sorted_keys[:-1], out=first[1:])
    keep = runs.take(order[first])
    keep.sort()
    return points.take(keep, axis=0)


def plane_quads(planes: OcclusionPlanes) -> tuple[NDArray[np.float32], NDArray[np.int32]]:
    """The occlusion-plane patches B_e -> O_r as triangles.

    Returns
    -------
    vertices : (4n, 3) float32
        edge_start, edge_end, far_end, far_start of each plane (m).
    triangles : (2n, 3) int32
    """
    n = len(planes)
    v = np.stack([planes.edge_start, planes.edge_end, planes.far_end, planes.far_start], axis=1)
    base = 4 * np.arange(n)[:, None]
    tri = np.concatenate([base + [0, 1, 2], base + [0, 2, 3]], axis=0)
    return v.reshape(-1, 3).astype(np.float32), tri.astype(np.int32)


def _vec(value: Any, n: int) -> NDArray[np.float64] | None:
    """``value`` as an (n,) float array, or None if it is missing or of another size."""
    if value is None:
        return None
    a = np.asarray(value, dtype=np.float64).reshape(-1)
    return a if a.shape[0] == n else None


def _vectors(value: Any, n: int, d: int = 3) -> NDArray[np.float64] | None:
    """``value`` as (n, d) floats, or None."""
    if value is None:
        return None
    a = np.asarray(value, dtype=np.float64)
    return a.reshape(n, d) if a.size == n * d and n > 0 else None


class RerunRecorder:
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
        diagnostics = output.diagnostics if isinstance(output.diagnostics, dict) else {}
        self._log_agents(record)
        if record.step % self.detail.laser_every == 0:
            self._log_laser(scan)
        self._log_planes(scene.planes)
        self._log_estimate(scene)
        self._log_command(record)
        if scene.planar is not None:
            self._clear(P.THOUGHT)
            self._log_planar(scene.planar, diagnostics, float(record.tracker_pos[2]))
        else:
            self._clear(P.PLANAR)
            self._clear(P.TOP_PLANAR)
            self._log_thought(record, scene.planes, diagnostics)
        self._log_series(record)
        self._log_events(record, scene, diagnostics)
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

    # -------------------------------------------------------------- helpers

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

    # -------------------------------------------------------------- static

    def _log_city(self, world: WorldConfig) -> None:
        rec = self._stream
        boxes = world_boxes(world)
        if len(boxes) == 0:
            return
        centers = np.column_stack([boxes.center, boxes.height / 2])
        half = np.column_stack([boxes.half, boxes.height / 2])
        quats = [rr.Quaternion(xyzw=[0, 0, np.sin(y / 2), np.cos(y / 2)]) for y in boxes.yaw]
        colors = [
            P.COLOR_BUILDING if n.startswith("buildings") else P.COLOR_WALL for n in boxes.names
        ]
        rec.log(
            P.CITY,
            rr.Boxes3D(
                centers=centers,
                half_sizes=half,
                quaternions=quats,
                colors=colors,
                fill_mode="solid",
            ),
            static=True,
        )
        outlines = [shapes.lift(np.vstack([c, c[:1]]), 0.0) for c in box_corners(boxes)]
        rec.log(
            P.TOP_CITY,
            rr.LineStrips3D(outlines, colors=colors, radii=rr.Radius.ui_points(1.5)),
            static=True,
        )

    def _log_styles(self) -> None:
        rec = self._stream
        for path, color, name in (
            (P.VISIBLE, P.COLOR_VISIBLE, "visible (ground truth)"),
            (P.DETECTED, P.COLOR_ESTIMATE, "detected by the laser"),
            (P.TRACKER_SPEED, P.COLOR_TRACKER, "tracker"),
            (P.TARGET_SPEED, P.COLOR_TARGET, "target"),
            (P.ALTITUDE, P.COLOR_TRACKER, "tracker"),
            (P.TARGET_ALTITUDE, P.COLOR_TARGET, "target"),
            (P.RISK, P.COLOR_RISK, "risk Φ"),
            (P.SDE, P.COLOR_SDE, "SDE"),
            (P.N_PLANES, P.PLANE_COLORS[0], "occlusion planes"),
            (P.STEP_MS, (200, 200, 200), "sense + perceive + plan (ms)"),
            (P.EXPOSED, P.COLOR_LOST, "exposed (deeper than L, ground truth)"),
            (P.EXPOSURE_DEPTH, P.COLOR_LOST, "depth in the target's view (ground truth)"),
        ):
            rec.log(path, rr.SeriesLines(colors=[color], names=name), static=True)
        for kind, (_, color, marker) in EVENT_STYLE.items():
            rec.log(
                f"{P.EVENTS}/{kind}",
                rr.SeriesPoints(
                    colors=[color],
                    markers=[marker],
                    names=kind.replace("_", " "),
                    marker_sizes=[6.0],
                ),
                static=True,
            )
        rec.log(
            P.STATE_VISIBILITY,
            rr.StateConfiguration(
                values=["visible", "lost"],
                labels=["visible", "lost"],
                colors=[P.COLOR_VISIBLE, P.COLOR_LOST],
            ),
            static=True,
        )
        modes = list(P.MODE_COLORS)
        rec.log(
            P.STATE_MODE,
            rr.StateConfiguration(
                values=modes, labels=modes, colors=[P.MODE_COLORS[m] for m in modes]
            ),
            static=True,
        )

    # -------------------------------------------------------------- per step

    def _log_agents(self, record: StepRecord) -> None:
        out = self._columns
        every = self.detail.trail_every
        for path, top, pos, color, label in (
            (P.TRACKER, P.TOP_TRACKER, record.tracker_pos, P.COLOR_TRACKER, "tracker"),
            (P.TARGET, P.TOP_TARGET, record.target_pos, P.COLOR_TARGET, "target"),
        ):
            out.log(path, rr.Points3D, positions=[pos], colors=[color], radii=0.6, labels=[label])
            out.log(top, rr.Points3D, positions=[(pos[0], pos[1], 0.0)], colors=[color], radii=0.9)
            self._trail[path].append(pos)
            if record.step % every == 0:
                trail = np.asarray(self._trail[path], dtype=np.float32)
                out.log(
                    f"{path}/trail", rr.LineStrips3D, strips=[trail], colors=[color], radii=0.08
                )
                out.log(
                    f"{top}/trail",
                    rr.LineStrips3D,
                    strips=[shapes.lift(trail[:, :2], 0.0)],
                    colors=[color],
                    radii=0.15,
                )
        color = P.COLOR_VISIBLE if record.visible else P.COLOR_LOST
        a, b = np.asarray(record.tracker_pos), np.asarray(record.target_pos)
        out.log(
            P.LINE_OF_SIGHT, rr.LineStrips3D, strips=[np.stack([a, b])], colors=[color], radii=0.05
        )
        out.log(
            P.TOP_LINE_OF_SIGHT,
            rr.LineStrips3D,
            strips=[shapes.lift(np.stack([a[:2], b[:2]]), 0.0)],
            colors=[color],
            radii=0.1,
        )

    def _log_laser(self, scan: RangeScan) -> None:
        target = np.asarray(scan.target_mask, dtype=bool)
        finite = np.isfinite(scan.ranges)
        cloud = voxel_downsample(scan.points_at(finite & ~target), self.detail.laser_voxel)
        self._columns.log(P.LASER, rr.Points3D, positions=cloud, colors=[P.COLOR_LASER], radii=0.06)
        self._columns.log(
            f"{P.LASER}/target_hits",
            rr.Points3D,
            positions=scan.points_at(finite & target),
            colors=[P.COLOR_ESTIMATE],
            radii=0.1,
        )

    def _log_planes(self, planes: OcclusionPlanes) -> None:
        if len(planes) == 0:
            self._clear(P.PLANES)
            self._clear(P.PLANE_EDGES)
            return
        verts, tris = plane_quads(planes)
        colors = np.array(
            [P.PLANE_COLORS.get(int(k), (200, 200, 200)) for k in planes.kind], dtype=np.uint8
        )
        vcolors = np.repeat(
            np.concatenate([colors, np.full((len(colors), 1), 90, np.uint8)], axis=1), 4, axis=0
        )
        self._log(
            P.PLANES,
            rr.Mesh3D,
            vertex_positions=verts,
            triangle_indices=tris,
            vertex_colors=vcolors,
        )
        edges = np.stack([planes.edge_start, planes.edge_end], axis=1).astype(np.float32)
        self._log(P.PLANE_EDGES, rr.LineStrips3D, strips=edges, colors=colors, radii=0.12)

    def _log_estimate(self, scene: LocalScene) -> None:
        est = scene.target
        if est.tracked and np.all(np.isfinite(est.position)):
            self._log(
                P.TARGET_ESTIMATE,
                rr.Points3D,
                positions=[est.position],
                colors=[P.COLOR_ESTIMATE],
                radii=0.35,
                labels=["estimate"],
            )
        else:
            self._clear(P.TARGET_ESTIMATE)

    def _log_command(self, record: StepRecord) -> None:
        p = np.asarray(record.tracker_pos)
        v = np.asarray(record.command) * ARROW_SECONDS
        out = self._columns
        out.log(
            P.COMMAND, rr.Arrows3D, origins=[p], vectors=[v], colors=[P.COLOR_COMMAND], radii=0.08
        )
        out.log(
            P.TOP_COMMAND,
            rr.Arrows3D,
            origins=[(p[0], p[1], 0.0)],
            vectors=[(v[0], v[1], 0.0)],
            colors=[P.COLOR_COMMAND],
            radii=0.15,
        )

    # -------------------------------------------------------------- tracker's thoughts (3-D)

    def _log_thought(
        self, record: StepRecord, planes: OcclusionPlanes, diag: dict[str, Any]
    ) -> None:
        n = len(planes)
        dom = dominant_index(diag, n)
        x = np.asarray(record.tracker_pos, dtype=np.float64)
        v_star = _vec(diag.get("v_star", diag.get("unconstrained")), 3)
        if v_star is not None and np.all(np.isfinite(v_star)):
            self._log(
                P.V_STAR,
                rr.Arrows3D,
                origins=[x],
                vectors=[v_star * ARROW_SECONDS],
                colors=[P.COLOR_V_STAR],
                radii=0.06,
                labels=["v*"],
            )
        else:
            self._clear(P.V_STAR)
        if dom < 0:
            for path in (P.DANGER_ZONE, P.DOMINANT_EDGE, P.COMPONENTS, P.PLANE_ACTIONS):
                self._clear(path)
            return
        prob = _vec(diag.get("plane_prob"), n)
        if self.detail.all_zones and prob is not None:
            likely = np.argsort(-np.nan_to_num(prob, nan=0.0))[:ZONES_MAX]
            sel = np.union1d(likely[prob[likely] >= PROB_MIN], [dom]).astype(np.int64)
        else:
            sel = np.array([dom])
        zone = danger_zone_3d(
            planes.origin,
            planes.edge_start[sel],
            planes.edge_end[sel],
            planes.far_start[sel],
            planes.far_end[sel],
            planes.n_hat[sel],
            segments=self.detail.segments,
        )
        for name, mesh in zone.parts().items():
            path = f"{P.DANGER_ZONE}/{name}"
            if len(mesh) == 0:
                self._clear(path)
                continue
            rgba = P.DANGER_COLORS[name]
            self._log(
                path,
                rr.Mesh3D,
                vertex_positions=mesh.vertices,
                triangle_indices=mesh.triangles,
                albedo_factor=rgba,
            )
            self._log(
                f"{path}/wire", rr.LineStrips3D, strips=mesh.wire, colors=[rgba[:3]], radii=0.03
            )
        kind_color = P.PLANE_COLORS.get(int(planes.kind[dom]), (200, 200, 200))
        self._log(
            P.DOMINANT_EDGE,
            rr.LineStrips3D,
            strips=[np.stack([planes.edge_start[dom], planes.edge_end[dom]])],
            colors=[kind_color],
            radii=0.3,
            labels=["dominant B_e"],
        )
        comp = _vec(diag.get("components"), 3)
        if comp is not None and np.all(np.isfinite(comp)):
            axes = np.stack([planes.r_hat[dom], planes.n_hat[dom], planes.p_hat[dom]])
            vectors = comp[:, None] * axes * ARROW_SECONDS
            names = ("v_r", "v_n", "v_p")
            self._log(
                P.COMPONENTS,
                rr.Arrows3D,
                origins=np.repeat(x[None], 3, axis=0),
                vectors=vectors,
                colors=[P.COMPONENT_COLORS[k] for k in names],
                radii=0.05,
                labels=[f"{k} = {c:+.2f} m/s" for k, c in zip(names, comp, strict=True)],
            )
        else:
            self._clear(P.COMPONENTS)
        actions = _vectors(diag.get("plane_action"), n)
        if self.detail.plane_actions and actions is not None and prob is not None:
            mid = 0.5 * (planes.edge_start + planes.edge_end)
            colors = [P.PLANE_COLORS.get(int(k), (200, 200, 200)) for k in planes.kind]
            self._log(
                P.PLANE_ACTIONS,
                rr.Arrows3D,
                origins=mid,
                vectors=prob[:, None] * actions * ARROW_SECONDS,
                colors=colors,
                radii=0.05,
            )

    # -------------------------------------------------------------- tracker's thoughts (planar)

    def _log_planar(self, planar: PlanarScene, diag: dict[str, Any], z: float) -> None:
        origin = np.asarray(planar.origin, dtype=np.float64)[:2]
        polygon = np.asarray(planar.polygon, dtype=np.float64).reshape(-1, 2)
        if polygon.shape[0] >= 3:
            ring = self._simplified(np.vstack([polygon, polygon[:1]]))
            self._both("visibility", [ring], z, [(230, 230, 230)], radius=0.05)
        gaps = planar.gaps
        kinds = np.asarray(gaps.kind, dtype=np.int64)
        if len(gaps):
            lines = self._gap_lines(planar)
            self._both(
                "gaps",
                lines,
                z,
                [P.GAP_COLORS.get(int(k), (200, 200, 200)) for k in kinds],
                radius=0.12,
            )
        else:
            self._clear_both("gaps")
        occl = np.flatnonzero(kinds == GAP_OCCLUSION)
        prob = _vec(diag.get("gap_prob"), len(gaps)) if "gap_prob" in diag else None
        dom = dominant_gap(diag, kinds)
        if prob is not None:
            occl = occl[(prob[occl] >= PROB_MIN) | (occl == dom)]
        if occl.shape[0] and polygon.shape[0] >= 3:
            zone = danger_zone_2d(polygon, origin, gaps.start[occl], gaps.end[occl], quad_segs=6)
            for name, parts in (("D_N", zone.d_n), ("D_R", zone.d_r)):
                geom = shapely.simplify(shapely.union_all(parts), self.detail.simplify)
                self._both(
                    f"danger_zone/{name}",
                    shapes.outlines(geom),
                    z,
                    [P.DANGER_COLORS[name][:3]],
                    radius=0.06,
                    fill=geom,
                    rgba=P.DANGER_COLORS[name],
                )
        else:
            self._clear_both("danger_zone")
        seg = diag.get("prob_segments")
        if seg is None and prob is not None:
            seg = self._probability_segments(planar, prob)
        if seg is not None and np.size(seg) and np.asarray(seg).shape[-2:] == (2, 2):
            seg = np.asarray(seg, dtype=np.float64).reshape(-1, 2, 2)
            kind_all = np.asarray(diag.get("gap_kind", kinds), dtype=np.int64).reshape(-1)
            colors = [
                P.GAP_COLORS.get(int(kind_all[i]) if i < kind_all.shape[0] else 3, (200, 200, 200))
                for i in range(seg.shape[0])
            ]
            self._both("heading_probability", list(seg), z, colors, radius=0.2)
        else:
            self._clear_both("heading_probability")
        self._log_stealth(diag, z)

    @staticmethod
    def _probability_segments(
        planar: PlanarScene, prob: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """Fig. 3.16 segments of a planar tracker that reports ``gap_prob`` but not
        ``prob_segments``: towards each gap edge's nearest point, length p · 5 m."""
        from aerial_vantage.tracking.planar.gaps import gap_geometries, probability_segments

        return probability_segments(planar.origin, gap_geometries(planar)[: prob.shape[0]], prob)

    def _log_stealth(self, diag: dict[str, Any], z: float) -> None:
        if "v_prime" not in diag and "feasible_region" not in diag:
            self._clear_both("stealth")
            return
        v_prime = diag.get("v_prime")
        if v_prime is not None and np.size(v_prime) >= 6:
            ring = self._simplified(np.asarray(v_prime, dtype=np.float64).reshape(-1, 2))
            self._both(
                "stealth/v_prime",
                [np.vstack([ring, ring[:1]])],
                z,
                [P.STEALTH_COLORS["v_prime"]],
                radius=0.08,
            )
        for key, name in (("lookout_regions", "lookout"), ("feasible_region", "feasible")):
            rings = [np.asarray(r, dtype=np.float64).reshape(-1, 2) for r in diag.get(key) or []]
            rings = [self._simplified(np.vstack([r, r[:1]])) for r in rings if r.shape[0] >= 3]
            if rings:
                fill = (
                    shapely.union_all([shapes.ring_polygon(r) for r in rings])
                    if name == "feasible"
                    else None
                )
                color = P.STEALTH_COLORS[name]
                self._both(
                    f"stealth/{name}", rings, z, [color], radius=0.06, fill=fill, rgba=(*color, 90)
                )
            else:
                self._clear_both(f"stealth/{name}")
        edges = diag.get("stealth_edges")
        if edges is not None and np.size(edges):
            self._both(
                "stealth/stealth_edges",
                list(np.asarray(edges, dtype=np.float64).reshape(-1, 2, 2)),
                z,
                [P.STEALTH_COLORS["stealth_edges"]],
                radius=0.12,
            )
        else:
            self._clear_both("stealth/stealth_edges")

    def _simplified(self, line: NDArray[np.float64]) -> NDArray[np.float64]:
        """``line`` (k, 2) simplified to the detail's tolerance."""
        if self.detail.simplify <= 0 or line.shape[0] < 4:
            return line
        return np.asarray(shapely.simplify(shapely.LineString(line), self.detail.simplify).coords)[
            :, :2
        ]

    def _gap_lines(self, planar: PlanarScene) -> list[NDArray[np.float64]]:
        """Each gap edge as a polyline: segments for occlusion and FoV gaps, the arc at D_max
        for range gaps (as the planar trackers see them)."""
        gaps = planar.gaps
        lines = [
            np.stack([gaps.start[i], gaps.end[i]]).astype(np.float64) for i in range(len(gaps))
        ]
        range_gaps = np.flatnonzero(np.asarray(gaps.kind) == GAP_RANGE)
        if range_gaps.size:
            from aerial_vantage.tracking.planar.gaps import range_arc

            for i in range_gaps:
                geom = range_arc(planar, int(i))
                if isinstance(geom, shapely.LineString):
                    lines[i] = np.asarray(geom.coords, dtype=np.float64)[:, :2]
        return lines

    def _both(
        self,
        name: str,
        lines: list[NDArray[np.float64]],
        z: float,
        colors: list,
        *,
        radius: float,
        fill: Any = None,
        rgba: tuple | None = None,
    ) -> None:
        """Log flat polylines (and an optional translucent fill) at altitude z in 3-D and at
        z = 0 in the plan view, under ``world/planar/<name>`` and ``top/planar/<name>``."""
        v, t = shapes.triangulate(fill) if fill is not None else (None, None)
        for root, height in ((P.PLANAR, z), (P.TOP_PLANAR, 0.0)):
            path = f"{root}/{name}"
            if not lines:
                self._clear(path)
                continue
            self._log(
                path,
                rr.LineStrips3D,
                strips=[shapes.lift(ln, height) for ln in lines],
                colors=colors,
                radii=radius,
            )
            if t is not None and v is not None:
                if t.shape[0]:
                    self._log(
                        f"{path}/fill",
                        rr.Mesh3D,
                        vertex_positions=shapes.lift(v, height),
                        triangle_indices=t,
                        albedo_factor=rgba,
                    )
                else:
                    self._clear(f"{path}/fill")

    def _clear_both(self, name: str) -> None:
        self._clear(f"{P.PLANAR}/{name}")
        self._clear(f"{P.TOP_PLANAR}/{name}")

    # -------------------------------------------------------------- series and events

    def _log_series(self, record: StepRecord) -> None:
        series: list[tuple[str, Any]] = [
            (P.VISIBLE, record.visible),
            (P.DETECTED, record.detected),
            (P.TRACKER_SPEED, np.linalg.norm(record.tracker_vel)),
            (P.TARGET_SPEED, np.linalg.norm(record.target_vel)),
            (P.ALTITUDE, record.tracker_pos[2]),
            (P.TARGET_ALTITUDE, record.target_pos[2]),
            (P.N_PLANES, record.n_planes),
            (P.STEP_MS, record.sense_ms + record.perceive_ms + record.plan_ms),
            (P.EXPOSED, record.exposed),
        ]
        for path, value in (
            (P.EXPOSURE_DEPTH, record.exposure_depth),
            (P.RISK, record.risk),
            (P.SDE, record.sde),
        ):
            if np.isfinite(value):
                series.append((path, value))
        for path, value in series:
            self._columns.log(path, rr.Scalars, scalars=float(value))

    def _log_events(self, record: StepRecord, scene: LocalScene, diag: dict[str, Any]) -> None:
        rec = self._stream
        for event in self._detector.update(record, scene, diag):
            self.events.append(event)
            rec.log(
                P.LOG,
                rr.TextLog(event.text, level=event.level, color=LEVEL_COLORS.get(event.level)),
            )
            self._columns.log(
                f"{P.EVENTS}/{event.kind}", rr.Scalars, scalars=EVENT_STYLE[event.kind][0]
            )
        lanes = [
            (P.STATE_VISIBILITY, "visible" if record.visible else "lost"),
            (P.STATE_MODE, record.mode),
        ]
        if isinstance(diag.get("stealth_status"), str):
            lanes.append((P.STATE_STEALTH, diag["stealth_status"]))
        for path, state in lanes:
            if self._state.get(path) != state:
                rec.log(path, rr.StateChange(state=state))
                self._state[path] = state
