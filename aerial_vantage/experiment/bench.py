"""The benchmark suite behind ``aerial-vantage bench``: every stage of the control loop, timed
on this machine, in one run.

Measured (medians over repeated runs, wall clock, one process):

1. laser rays/s on the benchmark world for each backend (``prism``, ``mujoco``, ``embree``),
   and which one ``backend="auto"`` picks;
2. perception ms per scan (RangeScan -> LocalScene) over scans of a short flight;
3. tracker ms per step against the number of occlusion planes (10, 50, 200) for each
   registered 3-D tracker, on synthetic LocalScenes (:func:`synthetic_scene`) whose target
   moves from step to step (:func:`moving_target_scenes`);
4. the full control step (sense + perceive + plan) of vantage and servo episodes on the
   benchmark world (three of each, alternating; medians over all their steps), and their
   ratio; sense is all the laser's work for the step's scan (ray directions, casts, sensor
   model), not the physics;
5. the episode real-time factor (simulated time / wall time) of the same episodes;
6. the laser's cost as the city grows (about 100, 1,000 and 3,000 buildings from the city
   generator, or the sizes of ``--city-blocks``) for each backend and for the one
   ``backend="auto"`` picks at each size, and the ratio of the largest to the smallest;
7. what a rerun recording (``--record``, low detail) adds to a vantage episode: ms per step
   and the recorded / plain wall-time ratio, plain and recorded episodes alternating.

Machine details (CPU model, cores, load average, python / numpy / mujoco versions) go into
the JSON. The machine may be shared: load averages at start and end are recorded, and a
fixed reference workload (:func:`reference_workload`) is timed before and after the suite,
so that a slow machine can be told from slow code when two runs are compared.

The synthetic tracker scenes are in :mod:`.bench_scenes`, the command line and the table in
:mod:`aerial_vantage.cli.bench`, the comparison with a saved baseline in :mod:`.bench_compare`.
"""

from __future__ import annotations

import importlib.metadata
import os
import platform
import statistics
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from time import perf_counter
from typing import Any

import numpy as np

from aerial_vantage.experiment.bench_scenes import moving_target_scenes, synthetic_scene

PLANE_COUNTS = (10, 50, 200)
CITY_BLOCKS = (10, 32, 55)
"""Blocks per side of the scaling cities: 100, 1,024 and 3,025 buildings (fill 1)."""
CONTROL_TRACKERS = ("vantage", "servo")


@dataclass(frozen=True)
class BenchSettings:
    """How long each measurement runs."""

    world: str = "urban_blocks"
    """Benchmark world (bundled name or path)."""
    repeats: int = 40
    """Timed repetitions per measurement (after one warm-up)."""
    perception_scans: int = 40
    """Scans of the flight perception is timed on."""
    control_steps: int = 200
    """Control steps of each vantage / servo episode (control step and real-time factor)."""
    control_runs: int = 3
    """Episodes per tracker for the control step, vantage and servo alternating; the step
    times are the medians over the steps of all of them."""
    city_repeats: int = 20
    """Sweeps timed per city size and backend."""
    recording_runs: int = 2
    """Pairs of plain and recorded vantage episodes of ``control_steps`` steps."""
    city_blocks: tuple[int, ...] = CITY_BLOCKS
    """Blocks per side of the scaling cities (``--city-blocks``), smallest first."""
    quick: bool = False


QUICK = BenchSettings(
    repeats=3,
    perception_scans=4,
    control_steps=10,
    control_runs=1,
    city_repeats=2,
    recording_runs=1,
    quick=True,
)
"""``--quick``: few repeats, so that the test suite can run the whole suite."""


def median_seconds(fn: Callable[[], Any], repeats: int, warmup: int = 1) -> float:
    """Median wall time (s) of ``fn()`` over ``repeats`` calls after ``warmup`` calls."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(max(1, repeats)):
        t0 = perf_counter()
        fn()
        times.append(perf_counter() - t0)
    return statistics.median(times)


# --------------------------------------------------------------------------------------
# Machine
# --------------------------------------------------------------------------------------


def _version(dist: str) -> str | None:
    try:
        return importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:
        return None


def cpu_model() -> str:
    """The CPU model name (``/proc/cpuinfo`` on Linux, else ``platform.processor()``)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def machine_info() -> dict[str, Any]:
    """CPU, cores, load and library versions."""
    usable: int | None
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:
        usable = os.cpu_count()
    return {
        "cpu": cpu_model(),
        "logical_cores": os.cpu_count(),
        "usable_cores": usable,
        "load_average": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
        "platform": platform.platform(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "mujoco": _version("mujoco"),
        "scipy": _version("scipy"),
        "embreex": _version("embreex"),
        "numba": _version("numba"),
    }


def reference_workload(rng_seed: int = 0) -> float:
    """A fixed NumPy workload shaped like the control loop's (a sort and a few element-wise
    passes over a 32,760-ray image, a hundred small-array calls); returns a checksum.

    Its time says how fast the machine is right now: the stages' times divided by it can be
    compared between runs on a shared machine whose speed drifts.
    """
    rng = np.random.default_rng(rng_seed)
    image = rng.random((91, 360))
    total = float(np.sort(image, axis=None)[16380])
    total += float(np.count_nonzero(np.abs(np.diff(image, axis=1)) > 0.5))
    small = rng.random((19, 3))
    for _ in range(100):
        small = small / np.linalg.norm(small, axis=1)[:, None] + 0.01
    return total + float(small.sum())


def reference_ms(repeats: int, warmup_s: float = 0.5) -> float:
    """Median ms of :func:`reference_workload`, after running it for ``warmup_s`` seconds
    (an idle virtual CPU runs the first fraction of a second up to 1.4x slower here)."""
    t0 = perf_counter()
    while perf_counter() - t0 < warmup_s:
        reference_workload()
    return 1e3 * median_seconds(reference_workload, max(5, repeats))


# --------------------------------------------------------------------------------------
# The measurements
# --------------------------------------------------------------------------------------


_BACKEND_ORDER = ("prism", "mujoco", "embree")
"""The laser backends the bench times, in the order it reports them."""


def _backends() -> list[str]:
    from aerial_vantage.sensing.embree_caster import embree_available

    return ["prism", "mujoco", "embree"] if embree_available() else ["prism", "mujoco"]


def bench_laser(world, s: BenchSettings) -> dict[str, Any]:
    """Rays/s of a whole sweep from the start pose, per backend."""
    from aerial_vantage.sim.simulation import Simulation, choose_backend

    out: dict[str, Any] = {"auto_backend": choose_backend(world)}
    for backend in _backends():
        sim = Simulation(world, seed=0, backend=backend)
        rays = int(np.prod(sim.laser.shape))
        t = median_seconds(sim.sweep, s.repeats)
        out[backend] = {
            "rays": rays,
            "sweep_ms": 1e3 * t,
            "mrays_per_s": rays / t / 1e6,
            "groups": sim.laser.n_groups,
        }
    return out


def bench_perception(world, s: BenchSettings) -> dict[str, Any]:
    """Perception ms per scan over the scans of a short flight (tracker hovering, target
    flying its path), each timed once, in order (the target estimate is stateful); and, on
    the same scans, the range-only target detector's (``[sensor] detector = "cluster"``,
    which runs before perception), timed alternately with it."""
    from aerial_vantage.perception import TrackerState
    from aerial_vantage.perception.detector_settings import cluster_detector
    from aerial_vantage.perception.pipeline import Perception
    from aerial_vantage.sim.simulation import Simulation

    sim = Simulation(world, seed=0)
    scans = [sim.sweep()]
    states = []
    for _ in range(s.perception_scans):
        states.append(
            TrackerState(
                sim.body_position("tracker"),
                sim.body_velocity("tracker"),
                sim.heading("tracker"),
                sim.time,
            )
        )
        scans.append(sim.step(np.zeros(3)))
    perception = Perception()
    perception(scans[0], states[0])
    detector = cluster_detector(world.target.start, world.tracker.max_speed, world.detector)
    times, detector_times, planes = [], [], []
    estimate = None
    for scan, state in zip(scans[:-1], states, strict=True):
        t0 = perf_counter()
        detector(scan, estimate, state.time)
        t1 = perf_counter()
        scene = perception(scan, state)
        times.append(perf_counter() - t1)
        detector_times.append(t1 - t0)
        planes.append(len(scene.planes))
        estimate = scene.target
    return {
        "ms_per_scan": 1e3 * statistics.median(times),
        "detector_ms_per_scan": 1e3 * statistics.median(detector_times),
        "scans": len(times),
        "planes_median": float(np.median(planes)),
    }


def three_d_trackers() -> dict[str, Any]:
    """Registered trackers that are 3-D (``planar`` False), by name; a tracker whose module
    cannot be imported yet is reported with the error instead."""
    from aerial_vantage.tracking.registry import TRACKERS

    out: dict[str, Any] = {}
    for name, target in TRACKERS.items():
        module, _, cls_name = target.partition(":")
        try:
            cls = getattr(importlib.import_module(module), cls_name)
        except Exception as err:  # noqa: BLE001 - a tracker being written must not stop the bench
            out[name] = f"unavailable ({type(err).__name__}: {err})"
            continue
        if not getattr(cls, "planar", False):
            out[name] = cls
    return out


def bench_trackers(world, s: BenchSettings) -> dict[str, Any]:
    """Tracker ms per ``act`` on synthetic scenes of 10, 50 and 200 planes, over consecutive
    steps of a target moving at its estimated velocity (:func:`moving_target_scenes`)."""
    from aerial_vantage.experiment.episode import tracker_context
    from aerial_vantage.tracking.registry import make_tracker

    context = tracker_context(world, world.sensor)
    rng = np.random.default_rng(0)
    scenes = {
        n: moving_target_scenes(
            synthetic_scene(n, rng, max_range=world.sensor.max_range), s.repeats + 1, context.dt
        )
        for n in PLANE_COUNTS
    }
    out: dict[str, Any] = {}
    for name, cls in three_d_trackers().items():
        if isinstance(cls, str):
            out[name] = cls
            continue
        tracker = make_tracker(name, context, {})
        per_n = {}
        for n, steps in scenes.items():
            tracker.reset()
            tracker.act(steps[0], context.dt)  # warm-up: the first step has no warm start
            times = []
            for scene in steps[1:]:
                t0 = perf_counter()
                tracker.act(scene, context.dt)
                times.append(perf_counter() - t0)
            per_n[str(n)] = 1e3 * statistics.median(times)
        out[name] = per_n
    return out


def bench_control(world, s: BenchSettings) -> dict[str, Any]:
    """Full control steps (sense + perceive + plan, medians per step) and the real-time
    factor of ``s.control_runs`` episodes each of vantage and of servo, the two trackers
    alternating (so that both see the same moments of a machine whose speed drifts); the
    step times are medians over the steps of all runs, the real-time factor that of the
    median run. The reference workload is timed just before."""
    from aerial_vantage.experiment.episode import run_episode
    from aerial_vantage.tracking.registry import TRACKERS

    out: dict[str, Any] = {"reference_ms": reference_ms(s.repeats)}
    records: dict[str, list] = {}
    walls: dict[str, list[float]] = {}
    run_medians: dict[str, list[float]] = {}
    for name in CONTROL_TRACKERS:
        if name not in TRACKERS:
            out[name] = "not registered"
    for _ in range(s.control_runs):
        for name in CONTROL_TRACKERS:
            if name in out:  # not registered, or failed in an earlier run
                continue
            t0 = perf_counter()
            try:
                result = run_episode(world, name, steps=s.control_steps, seed=0)
            except Exception as err:  # noqa: BLE001 - report and go on with the other tracker
                out[name] = f"unavailable ({type(err).__name__}: {err})"
                continue
            walls.setdefault(name, []).append(perf_counter() - t0)
            records.setdefault(name, []).extend(result.records)
            run_medians.setdefault(name, []).append(
                statistics.median(r.step_ms for r in result.records)
            )
    for name, rec in records.items():
        if name in out:
            continue
        wall = statistics.median(walls[name])
        out[name] = {
            "step_ms": statistics.median(r.step_ms for r in rec),
            "sense_ms": statistics.median(r.sense_ms for r in rec),
            "perceive_ms": statistics.median(r.perceive_ms for r in rec),
            "plan_ms": statistics.median(r.plan_ms for r in rec),
            "steps": len(rec) // len(walls[name]),
            "runs": len(walls[name]),
            "run_step_ms": run_medians[name],
            "episode_wall_s": wall,
            "real_time_factor": len(rec) // len(walls[name]) * world.dt / wall,
        }
    v, sv = out.get("vantage"), out.get("servo")
    if isinstance(v, dict) and isinstance(sv, dict):
        out["ratio_vantage_servo"] = v["step_ms"] / sv["step_ms"]
    return out


def bench_recording(world, s: BenchSettings) -> dict[str, Any]:
    """Wall time per step of ``s.recording_runs`` plain and as many recorded (low detail)
    vantage episodes, alternating; the recording's extra ms per step and the ratio of the
    medians, and the file's bytes per step."""
    import tempfile

    from aerial_vantage.experiment.episode import run_episode
    from aerial_vantage.recording import RerunRecorder

    steps = s.control_steps
    plain: list[float] = []
    recorded: list[float] = []
    sizes: list[int] = []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(s.recording_runs):
            t0 = perf_counter()
            run_episode(world, "vantage", steps=steps, seed=0)
            plain.append((perf_counter() - t0) / steps)
            path = Path(tmp) / f"bench{k}.rrd"
            t0 = perf_counter()
            run_episode(world, "vantage", steps=steps, seed=0, observers=[RerunRecorder(path)])
            recorded.append((perf_counter() - t0) / steps)
            sizes.append(path.stat().st_size)
    p, r = statistics.median(plain), statistics.median(recorded)
    return {
        "steps": steps,
        "runs": s.recording_runs,
        "plain_ms_per_step": 1e3 * p,
        "recorded_ms_per_step": 1e3 * r,
        "extra_ms_per_step": 1e3 * (r - p),
        "ratio_recorded_plain": r / p,
        "bytes_per_step": statistics.median(sizes) / steps,
    }


def scaling_world(blocks: int, seed: int = 0):
    """A city of ``blocks`` x ``blocks`` generated blocks (every block built, jittered
    footprints), with the tracker over a street crossing near the middle."""
    from aerial_vantage.config import TargetConfig, TrackerConfig, WorldConfig
    from aerial_vantage.world.generator import generate_city, street_lines

    buildings = generate_city(seed, kind="jittered", blocks=(blocks, blocks), fill=1.0)
    X, Y = street_lines((blocks, blocks), 20.0, 10.0)
    x, y = float(X[blocks // 2]), float(Y[blocks // 2])
    return WorldConfig(
        name=f"city_{len(buildings)}",
        tracker=TrackerConfig(start=(x, y, 10.0), max_speed=3.0),
        target=TargetConfig(
            start=(x, y + 8.0, 8.0), max_speed=2.0, waypoints=((x, y + 20.0, 8.0),)
        ),
        buildings=tuple(buildings),
    )


def bench_city_scaling(s: BenchSettings) -> dict[str, Any]:
    """Sweep time per backend for cities of ``s.city_blocks`` blocks per side (about 100,
    1,000 and 3,000 buildings by default), and of the backend ``"auto"`` picks for each
    (``auto_sweep_ms``, the one a user gets)."""
    from aerial_vantage.sim.simulation import Simulation, choose_backend, clear_world_cache

    out: dict[str, Any] = {b: [] for b in _backends()}
    out["auto"] = []
    for blocks in s.city_blocks:
        world = scaling_world(blocks)
        out["auto"].append(choose_backend(world))
        for backend in _backends():
            clear_world_cache()  # build_ms: compiled from scratch, not from the cache
            t0 = perf_counter()
            sim = Simulation(world, seed=0, backend=backend)
            build = perf_counter() - t0
            rays = int(np.prod(sim.laser.shape))
            t = median_seconds(sim.sweep, s.city_repeats)
            out[backend].append(
                {
                    "buildings": len(world.buildings),
                    "sweep_ms": 1e3 * t,
                    "mrays_per_s": rays / t / 1e6,
                    "build_ms": 1e3 * build,
                }
            )
    for backend in _backends():
        rows = out[backend]
        out[f"{backend}_ratio_largest_smallest"] = rows[-1]["sweep_ms"] / rows[0]["sweep_ms"]
    out["auto_sweep_ms"] = [out[b][i]["sweep_ms"] for i, b in enumerate(out["auto"])]
    out["auto_ratio_largest_smallest"] = out["auto_sweep_ms"][-1] / out["auto_sweep_ms"][0]
    return out


def run_bench(
    settings: BenchSettings = BenchSettings(), log: Callable[[str], None] | None = None
) -> dict[str, Any]:
    """Every measurement of the module docstring; returns the JSON-ready results."""
    from aerial_vantage.world.world_file import load_world

    log = log or (lambda _line: None)
    world = load_world(settings.world)
    t0 = perf_counter()
    reference_start = reference_ms(settings.repeats)
    results: dict[str, Any] = {
        "machine": machine_info(),
        "settings": asdict(settings),
        "world": world.name,
        "buildings": len(world.buildings) + len(world.walls),
    }
    steps = (
        ("laser", lambda: bench_laser(world, settings)),
        ("perception", lambda: bench_perception(world, settings)),
        ("trackers", lambda: bench_trackers(world, settings)),
        ("control", lambda: bench_control(world, settings)),
        ("city_scaling", lambda: bench_city_scaling(settings)),
        ("recording", lambda: bench_recording(world, settings)),
    )
    for key, fn in steps:
        log(f"bench: {key} ...")
        results[key] = fn()
    results["machine"]["load_average_end"] = (
        list(os.getloadavg()) if hasattr(os, "getloadavg") else None
    )
    results["machine"]["reference_ms"] = {
        "start": reference_start,
        "end": reference_ms(settings.repeats),
    }
    results["total_s"] = perf_counter() - t0
    return results
