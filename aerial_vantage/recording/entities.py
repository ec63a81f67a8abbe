"""The recorder's logging of the scene and its series: what happened, not what the tracker
thought.

Static (once, ``static=True``): the city in 3-D and in plan, the styles of every series,
event marker and state lane. Per step: the helicopters, their trails and the ground-truth
line of sight; the laser hits (voxel-downsampled, :func:`voxel_downsample`) and the target
hits; the occlusion planes as quads B_e -> O_r (:func:`plane_quads`) with their obstacle
edges B_e; the target estimate; the velocity command; the time series; the events
(:mod:`.events`) in the text log, as markers and as state lanes.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import rerun as rr
from numpy.typing import NDArray

from aerial_vantage.config import WorldConfig
from aerial_vantage.perception.scene import LocalScene, OcclusionPlanes
from aerial_vantage.perception.surface import check_voxel_input, voxel_keys
from aerial_vantage.recording import paths as P
from aerial_vantage.recording import shapes
from aerial_vantage.recording.events import (
    COLLISION,
    DOMINANT_PLANE,
    RECOVERY_ENDED,
    RECOVERY_STARTED,
    TARGET_LOST,
    TARGET_REGAINED,
)
from aerial_vantage.recording.sink_base import ARROW_SECONDS, RecorderBase
from aerial_vantage.records import StepRecord
from aerial_vantage.sensing.scan import RangeScan
from aerial_vantage.tracking.terms import TrackerTerms
from aerial_vantage.world.geometry import box_corners, world_boxes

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


class EntityLogging(RecorderBase):
    """The recorder's static scene, per-step entities, series and events."""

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

    def _log_movers(self, scene: LocalScene) -> None:
        movers = scene.movers
        if len(movers):
            self._log(
                P.MOVERS,
                rr.Arrows3D,
                origins=movers.position,
                vectors=movers.velocity * ARROW_SECONDS,
                colors=[P.COLOR_MOVER],
                radii=0.06,
            )
        else:
            self._clear(P.MOVERS)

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

    def _log_events(self, record: StepRecord, scene: LocalScene, terms: TrackerTerms) -> None:
        rec = self._stream
        for event in self._detector.update(record, scene, terms):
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
        if terms.stealth is not None:
            lanes.append((P.STATE_STEALTH, terms.stealth.status))
        for path, state in lanes:
            if self._state.get(path) != state:
                rec.log(path, rr.StateChange(state=state))
                self._state[path] = state
