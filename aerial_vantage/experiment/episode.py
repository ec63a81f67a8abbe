"""The episode runner: reset(seed) -> [perceive -> plan -> act -> physics + sweep -> ground
truth] x steps.

The tracker sees only the LocalScene that perception builds from the laser sweep; ground
truth (visibility, collisions) is measured by the simulation for metrics and recordings.
Observers (e.g. the rerun recorder) receive each step's data; the core runs without them.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from time import perf_counter
from typing import Any, Protocol

import numpy as np

from aerial_vantage.config import LaserConfig, WorldConfig, load_world
from aerial_vantage.experiment.metrics import StepRecord, episode_metrics, is_exposed
from aerial_vantage.perception import LocalScene, TrackerState
from aerial_vantage.perception.pipeline import Perception
from aerial_vantage.perception.scene import GAP_OCCLUSION
from aerial_vantage.sensing.scan import RangeScan
from aerial_vantage.sim import Simulation
from aerial_vantage.sim.odometry import OdometryNoise
from aerial_vantage.tracking import Tracker, TrackerOutput, make_tracker
from aerial_vantage.tracking.mobility import diffdrive_command
from aerial_vantage.tracking.registry import TrackerContext

MOBILITIES = ("point", "diffdrive")
"""``point``: holonomic (the command is flown as it is); ``diffdrive``: a unicycle base with
speed and turn-rate bounds whose low-level controller follows the command (section 3.8)."""
DIFFDRIVE_TURN_RATE = 1.5
"""Turn-rate bound (rad/s) of the differential-drive base."""

PLANAR_ALTITUDE_GAIN = 2.0
"""Gain (1/s) that holds a planar tracker at the world's planar altitude."""


class Observer(Protocol):
    """Receives an episode as it runs (recordings, live plots)."""

    def start(self, world: WorldConfig, info: dict[str, Any]) -> None: ...

    def step(
        self, record: StepRecord, scan: RangeScan, scene: LocalScene, output: TrackerOutput
    ) -> None: ...

    def finish(self, result: EpisodeResult) -> None: ...


@dataclass
class EpisodeResult:
    """Per-step records and the summary metrics of one episode."""

    world: str
    tracker: str
    seed: int
    records: list[StepRecord]
    metrics: dict[str, Any]
    warnings: list[str] = field(default_factory=list)

    def array(self, name: str) -> np.ndarray:
        """The field ``name`` of every record stacked into an array (steps, ...)."""
        return np.array([getattr(r, name) for r in self.records])

    def summary_line(self) -> str:
        """One line for people."""
        m = self.metrics
        first = "never" if m["first_loss_step"] is None else f"step {m['first_loss_step']}"
        return (
            f"{self.world} / {self.tracker} / seed {self.seed}: "
            f"visible {100 * m['visible_fraction']:.1f}% "
            f"of {m['steps']} steps, lost {m['times_lost']}x (first {first}), "
            f"collisions {m['collisions']}, max altitude {m['max_tracker_altitude']:.1f} m, "
            f"step {m['step_ms_median']:.2f} ms"
        )


def tracker_context(world: WorldConfig, laser: LaserConfig) -> TrackerContext:
    """What the tracker is told about its own platform."""
    return TrackerContext(
        max_speed=world.tracker.max_speed,
        max_accel=world.tracker.max_accel,
        radius=world.tracker.radius,
        dt=world.dt,
        max_range=laser.max_range,
        fov=min(math.radians(laser.fov_deg), 2 * math.pi),
        elevation_min=math.radians(laser.elevation_min_deg),
        elevation_max=math.radians(laser.elevation_max_deg),
    )


def tracker_exposure_slack(tracker: Tracker, max_speed: float, dt: float) -> float:
    """The slack L (m) of the ``exposed_steps`` metric: the tracker's own lookout distance if
    it has one (the stealth tracker, sec. 4.1.2), else the default L = V Δt of the stealth
    tracker (Δt = :data:`~aerial_vantage.tracking.stealth.DEFAULT_LOOKOUT_TIME`)."""
    from aerial_vantage.tracking.stealth import DEFAULT_LOOKOUT_TIME

    lookout = getattr(tracker, "lookout_distance", None)
    return float(lookout(dt)) if callable(lookout) else float(max_speed) * DEFAULT_LOOKOUT_TIME


def occluders(scene: LocalScene, planar: bool) -> int:
    """The occluders the tracker planned against (``StepRecord.n_planes``): the scene's
    occlusion planes, or for a planar tracker the occlusion gaps of its planar slice (the
    3-D planes are then not computed unless something else reads them)."""
    if planar and scene.planar is not None:
        return int(np.count_nonzero(scene.planar.gaps.kind == GAP_OCCLUSION))
    return len(scene.planes)


def run_episode(
    world: WorldConfig | str,
    tracker: str | Tracker = "servo",
    *,
    steps: int | None = None,
    seed: int = 0,
    dynamics: str = "dynamic",
    mobility: str = "point",
    tracker_params: dict[str, Any] | None = None,
    observers: Sequence[Observer] = (),
    scene_filter: Callable[[LocalScene], LocalScene] | None = None,
    progress: Callable[[int], None] | None = None,
    frame_observers: Sequence[Callable[[Simulation], None]] = (),
    exposure_slack: float | None = None,
) -> EpisodeResult:
    """Run one episode and return its records and metrics.

    Parameters
    ----------
    world : WorldConfig or str
        A world, or a bundled world name / file path.
    tracker : str or Tracker
        A registered tracker name, or a tracker object.
    steps : int, optional
        Control steps (default: the world's ``steps``).
    seed : int
        Seed of every random source (laser noise, target random walk).
    dynamics : str
        ``"dynamic"`` or ``"point"``.
    mobility : str
        ``"point"`` (holonomic) or ``"diffdrive"`` (see :data:`MOBILITIES`).
    tracker_params : dict, optional
        Overrides of the world's ``[tracker]`` planner parameters.
    scene_filter : callable, optional
        Applied to each LocalScene before the tracker sees it (tests use it to keep a
        single occlusion plane, as in fig. 5.12).
    progress : callable, optional
        Called with the step index after each step.
    frame_observers : sequence of callables, optional
        Called with the Simulation after each step (and after the observers), to read the
        new state, e.g. render a video frame; they must not change it.
    exposure_slack : float, optional
        The slack L (m) of the ``exposed`` metric, the same for every tracker (a benchmark
        compares them at one common slack); default: :func:`tracker_exposure_slack`.
    """
    if mobility not in MOBILITIES:
        raise ValueError(f"mobility must be one of {MOBILITIES}, got {mobility!r}")
    if isinstance(world, str):
        world = load_world(world)
    n_steps = int(world.steps if steps is None else steps)
    sim = Simulation(world, seed=seed, dynamics=dynamics)
    if isinstance(tracker, str):
        params = {**world.tracker.params, **(tracker_params or {})}
        tracker = make_tracker(tracker, tracker_context(world, sim.laser_config), params)
    tracker.reset()
    perception = Perception()
    planar = bool(getattr(tracker, "planar", False))
    altitude = world.planar.altitude if (planar and world.planar is not None) else None
    info = {
        "tracker": tracker.name,
        "seed": seed,
        "steps": n_steps,
        "dt": sim.dt,
        "dynamics": dynamics,
        "mobility": mobility,
        "laser": sim.laser_config,
    }
    slack = (
        tracker_exposure_slack(tracker, world.tracker.max_speed, sim.dt)
        if exposure_slack is None
        else float(exposure_slack)
    )
    safety = sim.safety_separation
    for obs in observers:
        obs.start(world, info)

    # The position the tracker is told (world key [tracker] odometry_*); the laser casts from
    # the true one.
    odometry = OdometryNoise.for_episode(world.tracker, sim.dt, seed)
    # The base's yaw set-point: the integral of the yaw rates it was commanded.
    heading_setpoint = sim.heading("tracker")
    t0 = perf_counter()
    scan = sim.sweep()
    sense_ms = (perf_counter() - t0) * 1e3
    records: list[StepRecord] = []
    for k in range(n_steps):
        tracker_pos = sim.body_position("tracker")
        tracker_vel = sim.body_velocity("tracker")
        state = TrackerState(
            odometry.told(tracker_pos), tracker_vel, sim.heading("tracker"), sim.time
        )
        t1 = perf_counter()
        scene = perception(scan, state, planar=planar)
        if scene_filter is not None:
            scene = scene_filter(scene)
        t2 = perf_counter()
        output = tracker.act(scene, sim.dt)
        t3 = perf_counter()
        command = np.asarray(output.velocity, dtype=np.float64)
        yaw_rate = float(output.yaw_rate)
        if mobility == "diffdrive":
            speed, yaw_rate = diffdrive_command(
                command[:2],
                state.heading,
                world.tracker.max_speed,
                DIFFDRIVE_TURN_RATE,
                sim.dt,
                fov_yaw_rate=yaw_rate,
                heading_setpoint=heading_setpoint,
            )
            heading_setpoint = float(heading_setpoint + yaw_rate * sim.dt)
            command = np.array(
                [speed * math.cos(state.heading), speed * math.sin(state.heading), command[2]]
            )
        if altitude is not None:
            command = np.array(
                [command[0], command[1], PLANAR_ALTITUDE_GAIN * (altitude - tracker_pos[2])]
            )
        los, depth = sim.tracker_los(), sim.tracker_exposure_depth()
        loss_reason = sim.target_loss_reason()
        separation = sim.separation()
        record = StepRecord(
            step=k,
            time=sim.time,
            tracker_pos=tuple(tracker_pos),
            tracker_vel=tuple(tracker_vel),
            target_pos=tuple(sim.body_position("target")),
            target_vel=tuple(sim.body_velocity("target")),
            command=tuple(command),
            visible=loss_reason == "",
            detected=bool(scene.target.detected),
            tracked=bool(scene.target.tracked),
            collision=False,
            los=los,
            exposure_depth=depth,
            exposed=is_exposed(los, depth, slack),
            mode=output.mode,
            risk=float(output.diagnostics.get("risk", float("nan"))),
            sde=float(output.diagnostics.get("sde", float("nan"))),
            n_planes=occluders(scene, planar),
            sense_ms=sense_ms,
            perceive_ms=(t2 - t1) * 1e3,
            plan_ms=(t3 - t2) * 1e3,
            separation=separation,
            near_miss=separation < safety,
            loss_reason=loss_reason,
        )
        collisions_before = sim.collisions
        sense_before = sim.laser.sense_seconds
        scan_next = sim.step(command, yaw_rate)
        sense_ms = (sim.laser.sense_seconds - sense_before) * 1e3
        if sim.collisions > collisions_before:
            record = replace(record, collision=True)
        records.append(record)
        for obs in observers:
            obs.step(record, scan, scene, output)
        for frame in frame_observers:
            frame(sim)
        scan = scan_next
        if progress is not None:
            progress(k)

    result = EpisodeResult(
        world.name,
        tracker.name,
        seed,
        records,
        episode_metrics(records, slack, sim.dt),
        sim.warnings(),
    )
    for obs in observers:
        obs.finish(result)
    return result
