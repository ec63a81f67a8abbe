"""The episode runner: reset(seed) -> [perceive -> plan -> act -> physics + sweep -> ground
truth] x steps.

The tracker sees only the LocalScene that perception builds from the laser sweep; ground
truth (visibility, collisions) is measured by the simulation for metrics and recordings.
Observers (e.g. the rerun recorder) receive each step's data; the core runs without them.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from time import perf_counter
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from aerial_vantage.config import LaserConfig, WorldConfig
from aerial_vantage.experiment.detection_truth import (
    detection_miss,
    detection_on_mover,
    detection_truth,
)
from aerial_vantage.experiment.metrics import StepRecord, episode_metrics, is_exposed
from aerial_vantage.perception import LocalScene, TrackerState
from aerial_vantage.perception.candidates import Detections
from aerial_vantage.perception.config import PerceptionConfig
from aerial_vantage.perception.detector_settings import cluster_detector
from aerial_vantage.perception.pipeline import Perception
from aerial_vantage.perception.planar import ring_row
from aerial_vantage.perception.scene import GAP_OCCLUSION, TargetEstimate
from aerial_vantage.sensing.scan import RangeScan
from aerial_vantage.sim import Simulation
from aerial_vantage.sim.odometry import OdometryNoise
from aerial_vantage.tracking import Tracker, TrackerOutput, make_tracker
from aerial_vantage.tracking.mobility import diffdrive_command, guarded_speed
from aerial_vantage.tracking.registry import TrackerContext
from aerial_vantage.world.world_file import load_world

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
        min_range=laser.min_range,
        fov=min(math.radians(laser.fov_deg), 2 * math.pi),
        elevation_min=math.radians(laser.elevation_min_deg),
        elevation_max=math.radians(laser.elevation_max_deg),
    )


def perception_config(
    world: WorldConfig, laser: LaserConfig, target_radius: float
) -> PerceptionConfig:
    """What perception is told: the world's ``[perception]`` keys over the defaults, with
    the target's size (its model's hull radius, m) and the laser's range noise (m) -- the
    configuration of the platform, not its state."""
    return PerceptionConfig(
        **world.perception,
        target_radius=float(target_radius),
        range_noise_sigma=float(laser.noise_sigma),
    )


def tracker_exposure_slack(tracker: Tracker | None, max_speed: float, dt: float) -> float:
    """The slack L (m) of the ``exposed_steps`` metric: the tracker's own lookout distance if
    it has one (the stealth tracker, sec. 4.1.2), else the default L = V Δt of the stealth
    tracker (Δt = :data:`~aerial_vantage.tracking.planar.stealth.DEFAULT_LOOKOUT_TIME`)."""
    from aerial_vantage.tracking.planar.stealth import DEFAULT_LOOKOUT_TIME

    lookout = getattr(tracker, "lookout_distance", None)
    return float(lookout(dt)) if callable(lookout) else float(max_speed) * DEFAULT_LOOKOUT_TIME


def tracker_parameter_values(tracker: Tracker | None) -> dict[str, Any]:
    """Every planner parameter of ``tracker`` (its ``params`` dataclass, defaults included),
    or {} if it has none."""
    params = getattr(tracker, "params", None)
    if params is None or not dataclasses.is_dataclass(params) or isinstance(params, type):
        return {}
    return dataclasses.asdict(params)


def occluders(scene: LocalScene, planar: bool) -> int:
    """The occluders the tracker planned against (``StepRecord.n_planes``): the scene's
    occlusion planes, or for a planar tracker the occlusion gaps of its planar slice (the
    3-D planes are then not computed unless something else reads them)."""
    if planar and scene.planar is not None:
        return int(np.count_nonzero(scene.planar.gaps.kind == GAP_OCCLUSION))
    return len(scene.planes)


class EpisodeStepper:
    """One episode, one control step at a time: the loop of :func:`run_episode` opened up, so
    that a caller chooses each step's command (:func:`run_episode` asks its tracker; the
    Gymnasium environment, :mod:`aerial_vantage.env`, its policy).

    Each step is :meth:`perceive` (the LocalScene of the current sweep), a
    :class:`TrackerOutput` chosen from it, and :meth:`advance` (the base's command, the ground
    truth of the step, the physics and the next sweep), until :attr:`done`.

    Parameters
    ----------
    world : WorldConfig or str
        A world, or a bundled world name / file path.
    tracker : str, Tracker or None
        A registered tracker name, a tracker object, or None when the caller chooses the
        commands itself (then ``planar`` says which scene to build and ``name`` names it).
    steps, seed, dynamics, mobility, tracker_params, scene_filter, exposure_slack
        As in :func:`run_episode`.
    planar : bool
        Without a tracker: build the planar slice and hold the world's planar altitude.
    name : str
        Without a tracker: the name the records and the result give the commands' author.
    """

    def __init__(
        self,
        world: WorldConfig | str,
        tracker: str | Tracker | None = "servo",
        *,
        steps: int | None = None,
        seed: int = 0,
        dynamics: str = "dynamic",
        mobility: str = "point",
        tracker_params: dict[str, Any] | None = None,
        scene_filter: Callable[[LocalScene], LocalScene] | None = None,
        exposure_slack: float | None = None,
        planar: bool = False,
        name: str = "external",
    ) -> None:
        if mobility not in MOBILITIES:
            raise ValueError(f"mobility must be one of {MOBILITIES}, got {mobility!r}")
        if isinstance(world, str):
            world = load_world(world)
        self.world = world
        self.steps = int(world.steps if steps is None else steps)
        self.seed = seed
        self.mobility = mobility
        self.scene_filter = scene_filter
        self.sim = sim = Simulation(world, seed=seed, dynamics=dynamics)
        if isinstance(tracker, str):
            from aerial_vantage.experiment.parameters import check_world_params, episode_params

            check_world_params(world, [tracker])
            params = episode_params(world, tracker, tracker_params)
            tracker = make_tracker(tracker, tracker_context(world, sim.laser_config), params)
        self.tracker = tracker
        if tracker is not None:
            tracker.reset()
            planar = bool(getattr(tracker, "planar", False))
            name = tracker.name
        self.name = name
        self.perception_config = perception_config(world, sim.laser_config, sim.target_radius)
        self.perception = Perception(self.perception_config)
        # [sensor] detector = "cluster": the target's rays come from the range-only detector,
        # cued on the target's designated start; "oracle": from the geom labels.
        self.detector = (
            cluster_detector(world.target.start, world.tracker.max_speed, world.detector)
            if sim.laser_config.detector == "cluster"
            else None
        )
        self.planar = planar
        self.altitude = world.planar.altitude if (planar and world.planar is not None) else None
        self.info = {
            "tracker": name,
            "params": tracker_parameter_values(tracker),
            "seed": seed,
            "steps": self.steps,
            "dt": sim.dt,
            "dynamics": dynamics,
            "mobility": mobility,
            "laser": sim.laser_config,
            "perception": self.perception_config,
        }
        self.slack = (
            tracker_exposure_slack(tracker, world.tracker.max_speed, sim.dt)
            if exposure_slack is None
            else float(exposure_slack)
        )
        self.safety = sim.safety_separation
        # The position the tracker is told (world keys [tracker] odometry_*); the laser casts
        # from the true one.
        self.odometry = OdometryNoise.for_episode(world.tracker, sim.dt, seed)

        # The base's yaw set-point: the integral of the yaw rates it was commanded.
        self.heading_setpoint = sim.heading("tracker")
        t0 = perf_counter()
        self.scan = sim.sweep()
        """The sweep the next step perceives."""
        self.sense_ms = (perf_counter() - t0) * 1e3
        self.records: list[StepRecord] = []
        self.scene: LocalScene | None = None
        """The scene of the last :meth:`perceive` (None once :meth:`advance` used it)."""
        self.state: TrackerState | None = None
        """The tracker's own state that scene was built with."""
        self._perceive_ms = 0.0
        self._true_position: NDArray[Any] = np.zeros(3)  # the true position of perceive()
        self.perceived_scan: RangeScan | None = None
        """The scan the last :meth:`perceive` handed perception: :attr:`scan` itself with the
        oracle, else relabelled by the detector (no geom labels)."""
        self._estimate: TargetEstimate | None = None  # perception's last target estimate
        self._candidates: Detections | None = None  # the detector's last candidates

    @property
    def done(self) -> bool:
        """Every step of the episode has been taken."""
        return len(self.records) >= self.steps

    def perceive(self) -> LocalScene:
        """The LocalScene of the current sweep (what the tracker may see)."""
        sim = self.sim
        tracker_pos = sim.body_position("tracker")
        tracker_vel = sim.body_velocity("tracker")
        self._true_position = tracker_pos
        self.state = TrackerState(
            self.odometry.told(tracker_pos), tracker_vel, sim.heading("tracker"), sim.time
        )
        t1 = perf_counter()
        scan, movers = self.scan, None
        if self.detector is not None:
            detection = self.detector(scan, self._estimate, sim.time)
            scan, movers = scan.relabelled(detection.mask), detection.movers
            self._candidates = detection.candidates
        self.perceived_scan = scan
        scene = self.perception(scan, self.state, planar=self.planar, movers=movers)
        self._estimate = scene.target
        if self.scene_filter is not None:
            scene = self.scene_filter(scene)
        t2 = perf_counter()
        self._perceive_ms = (t2 - t1) * 1e3
        self.scene = scene
        return scene

    def plan(self, scene: LocalScene) -> tuple[TrackerOutput, float]:
        """The tracker's decision on ``scene`` and the milliseconds it took."""
        if self.tracker is None:
            raise ValueError("EpisodeStepper.plan: this episode has no tracker")
        t2 = perf_counter()
        output = self.tracker.act(scene, self.sim.dt)
        t3 = perf_counter()
        return output, (t3 - t2) * 1e3

    def _forward_bound(self, scan: RangeScan, state: TrackerState) -> float:
        """The diff-drive base's forward-speed guard (``[tracker] forward_guard``,
        :func:`~aerial_vantage.tracking.mobility.guarded_speed`), inf without it: from every
        return of the laser's horizontal ring relative to the laser (whatever perception made
        of it -- the target's returns, or what the detector took for them, are as solid as a
        wall's), and the base's own heading and velocity."""
        if not self.world.tracker.forward_guard:
            return math.inf
        tracker = self.world.tracker
        row = ring_row(scan.elevations)
        r = np.where(np.isfinite(scan.ranges[row]), scan.ranges[row], np.nan)
        ring = scan.origins + r[:, None] * scan.directions[row]  # the ring of hit_points()
        gain = math.inf if self.sim.dynamics == "point" else self.sim.controllers["tracker"].kp
        return guarded_speed(
            ring[:, :2] - scan.origin[:2],
            float(state.heading),
            np.asarray(state.velocity, dtype=np.float64)[:2],
            tracker.guard_radius,
            gain,
            tracker.max_accel,
            tracker.max_speed,
            self.sim.dt,
        )

    def advance(self, output: TrackerOutput, plan_ms: float = 0.0) -> StepRecord:
        """Fly ``output`` for one control period after :meth:`perceive`: the base's command
        (diff drive, planar altitude), the step's ground truth, the physics and the next
        sweep. Returns the step's record."""
        if self.scene is None or self.state is None or self.perceived_scan is None:
            raise ValueError("EpisodeStepper.advance: call perceive() first")
        sim, world, state, scene = self.sim, self.world, self.state, self.scene
        # Ground truth in the record and for the base's altitude hold; the plan saw the told
        # position.
        tracker_pos, tracker_vel = self._true_position, state.velocity
        k = len(self.records)
        command = np.asarray(output.velocity, dtype=np.float64)
        yaw_rate = float(output.yaw_rate)
        if self.mobility == "diffdrive":
            speed, turn = diffdrive_command(
                command[:2],
                state.heading,
                world.tracker.max_speed,
                DIFFDRIVE_TURN_RATE,
                sim.dt,
                fov_yaw_rate=yaw_rate,
                heading_setpoint=self.heading_setpoint,
                max_forward=self._forward_bound(self.perceived_scan, state),
            )
            yaw_rate = float(turn)
            self.heading_setpoint = float(self.heading_setpoint + yaw_rate * sim.dt)
            command = np.array(
                [speed * math.cos(state.heading), speed * math.sin(state.heading), command[2]]
            )
        if self.altitude is not None:
            command = np.array(
                [command[0], command[1], PLANAR_ALTITUDE_GAIN * (self.altitude - tracker_pos[2])]
            )
        los, depth = sim.tracker_los(), sim.tracker_exposure_depth()
        loss_reason = sim.target_loss_reason()
        separation = sim.separation()
        detected = bool(scene.target.detected)
        oracle_detected, on_target = detection_truth(self.scan, self.perceived_scan, detected)
        on_mover = detection_on_mover(self.scan, self.perceived_scan, detected, sim.mover_geoms)
        miss = ""
        candidates, detector = self._candidates, self.detector
        if oracle_detected and not on_target and detector is not None and candidates is not None:
            miss = detection_miss(self.scan, candidates, detector.config.min_rays)
        record = StepRecord(
            step=k,
            time=sim.time,
            tracker_pos=tuple(tracker_pos),
            tracker_vel=tuple(tracker_vel),
            target_pos=tuple(sim.body_position("target")),
            target_vel=tuple(sim.body_velocity("target")),
            command=tuple(command),
            visible=loss_reason == "",
            detected=detected,
            tracked=bool(scene.target.tracked),
            collision=False,
            los=los,
            exposure_depth=depth,
            exposed=is_exposed(los, depth, self.slack),
            mode=output.mode,
            risk=float(output.terms.risk),
            sde=float(output.terms.sde),
            n_planes=occluders(scene, self.planar),
            sense_ms=self.sense_ms,
            perceive_ms=self._perceive_ms,
            plan_ms=plan_ms,
            separation=separation,
            near_miss=separation < self.safety,
            loss_reason=loss_reason,
            oracle_detected=oracle_detected,
            detection_on_target=on_target,
            detection_on_mover=on_mover,
            detection_miss=miss,
        )
        collisions_before, mover_before = sim.collisions, sim.mover_collisions
        sense_before = sim.laser.sense_seconds
        self.scan = sim.step(command, yaw_rate)
        self.sense_ms = (sim.laser.sense_seconds - sense_before) * 1e3
        if sim.collisions > collisions_before:
            record = replace(record, collision=True)
        if sim.mover_collisions > mover_before:
            record = replace(record, mover_collision=True)
        self.records.append(record)
        self.scene = None
        return record

    def result(self) -> EpisodeResult:
        """The records so far and their metrics."""
        return EpisodeResult(
            self.world.name,
            self.name,
            self.seed,
            list(self.records),
            episode_metrics(self.records, self.slack, self.sim.dt),
            self.sim.warnings(),
        )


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
        Overrides of the world's planner parameters (``[tracker]``, then
        ``[tracker.params.NAME]``).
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
    stepper = EpisodeStepper(
        world,
        tracker,
        steps=steps,
        seed=seed,
        dynamics=dynamics,
        mobility=mobility,
        tracker_params=tracker_params,
        scene_filter=scene_filter,
        exposure_slack=exposure_slack,
    )
    for obs in observers:
        obs.start(stepper.world, stepper.info)
    for k in range(stepper.steps):
        scan = stepper.scan
        scene = stepper.perceive()
        output, plan_ms = stepper.plan(scene)
        record = stepper.advance(output, plan_ms)
        for obs in observers:
            obs.step(record, scan, scene, output)
        for frame in frame_observers:
            frame(stepper.sim)
        if progress is not None:
            progress(k)

    result = stepper.result()
    for obs in observers:
        obs.finish(result)
    return result
