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
"""

from __future__ import annotations

import argparse
import importlib.metadata
import json
import math
import os
import platform
import statistics
import sys
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from time import perf_counter
from typing import Any

import numpy as np

from aerial_vantage.errors import UserError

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
# Synthetic scenes for the trackers
# --------------------------------------------------------------------------------------


def synthetic_scene(n_planes: int, rng: np.random.Generator, *, max_range: float = 60.0):
    """A LocalScene with ``n_planes`` well-formed occlusion planes around a tracker at
    (0, 0, 10) and a tracked target 8 m ahead, for timing trackers without perception.

    Each plane has an obstacle edge B_e of 2-10 m at 5-40 m, along z (vertical plane, 60 %),
    horizontal (30 %) or oblique; ``r_hat`` points from the tracker to the foot of the
    perpendicular on the line of B_e, ``p_hat`` along B_e, ``n_hat = r_hat x p_hat`` turned
    to the visible side (the target's, e >= 0); the lateral edges end at ``max_range``.

    Returns
    -------
    LocalScene
        With ``planes`` of length ``n_planes``, obstacle points along the edges, a range
        surface over the upper rows and a detected, tracked target.
    """
    from aerial_vantage.perception.scene import (
        PLANE_HORIZONTAL,
        PLANE_OBLIQUE,
        PLANE_VERTICAL,
        LocalScene,
        OcclusionPlanes,
        RangeSurface,
        TargetEstimate,
        TrackerState,
    )

    if n_planes < 0:
        raise ValueError(f"n_planes must be >= 0, got {n_planes}")
    o = np.array([0.0, 0.0, 10.0])
    x_t = o + np.array([8.0, 0.0, -1.0])
    n = int(n_planes)
    az = rng.uniform(-np.pi, np.pi, n)
    el = np.radians(rng.uniform(-30.0, 20.0, n))
    dist = rng.uniform(5.0, 40.0, n)
    u = np.column_stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    mid = o + dist[:, None] * u
    kind = rng.choice(
        np.array([PLANE_VERTICAL, PLANE_HORIZONTAL, PLANE_OBLIQUE], np.int8), n, p=[0.6, 0.3, 0.1]
    )
    horizontal = np.column_stack([-np.sin(az), np.cos(az), np.zeros(n)])
    vertical = np.tile([0.0, 0.0, 1.0], (n, 1))
    p_hat = np.where(
        (kind == PLANE_VERTICAL)[:, None],
        vertical,
        np.where((kind == PLANE_HORIZONTAL)[:, None], horizontal, horizontal + vertical),
    )
    p_hat /= np.linalg.norm(p_hat, axis=1, keepdims=True)
    # Foot of the perpendicular from o onto the line of B_e.
    foot = mid + np.einsum("ij,ij->i", o - mid, p_hat)[:, None] * p_hat
    r_hat = (foot - o) / np.linalg.norm(foot - o, axis=1, keepdims=True)
    n_hat = np.cross(r_hat, p_hat)
    n_hat /= np.linalg.norm(n_hat, axis=1, keepdims=True)
    # n_hat points to the visible side: the target's signed distance e must be >= 0.
    n_hat *= np.where(n_hat @ (x_t - o) < 0, -1.0, 1.0)[:, None]
    half = rng.uniform(1.0, 5.0, n)[:, None]
    start, end = mid - half * p_hat, mid + half * p_hat

    def far(p: np.ndarray) -> np.ndarray:
        return o + max_range * (p - o) / np.linalg.norm(p - o, axis=1, keepdims=True)

    planes = OcclusionPlanes(
        origin=o,
        edge_start=start,
        edge_end=end,
        r_hat=r_hat,
        n_hat=n_hat,
        p_hat=p_hat,
        far_start=far(start) if n else np.zeros((0, 3)),
        far_end=far(end) if n else np.zeros((0, 3)),
        kind=kind.astype(np.int8),
        support=rng.integers(5, 50, n).astype(np.int32),
    )
    s = np.linspace(0.0, 1.0, 8)
    points = (start[:, None] + s[None, :, None] * (end - start)[:, None]).reshape(-1, 3)
    mask = np.zeros((91, 360), dtype=bool)
    mask[60:] = True
    sky = rng.normal(size=(200, 3))
    sky[:, 2] = np.abs(sky[:, 2])
    sky /= np.linalg.norm(sky, axis=1, keepdims=True)
    target = TargetEstimate(
        detected=True,
        tracked=True,
        position=x_t.copy(),
        velocity=np.array([1.0, 0.5, 0.0]),
        velocity_sigma=0.2,
        steps_since_seen=0,
        last_seen_position=x_t.copy(),
    )
    return LocalScene(
        tracker=TrackerState(o.copy(), np.zeros(3), heading=0.0, time=0.0),
        planes=planes,
        range_surface=RangeSurface(
            mask=mask, directions=sky, coverage=float(mask.mean()), max_range=max_range
        ),
        obstacle_points=points,
        target=target,
        max_range=max_range,
    )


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
    flying its path), each timed once, in order (the target estimate is stateful)."""
    from aerial_vantage.perception import TrackerState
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
    times, planes = [], []
    for scan, state in zip(scans[:-1], states, strict=True):
        t0 = perf_counter()
        scene = perception(scan, state)
        times.append(perf_counter() - t0)
        planes.append(len(scene.planes))
    return {
        "ms_per_scan": 1e3 * statistics.median(times),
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


def moving_target_scenes(scene, steps: int, dt: float) -> list:
    """``steps`` copies of ``scene`` with the target moved along its velocity by one control
    period each: consecutive control steps, so a tracker's warm starts are as near (and as
    far) from the new optimum as in an episode."""
    from dataclasses import replace as _replace

    t = scene.target
    v = np.asarray(t.velocity, dtype=np.float64)
    out = []
    for k in range(steps):
        q = np.asarray(t.position, dtype=np.float64) + k * dt * v
        out.append(_replace(scene, target=_replace(t, position=q, last_seen_position=q.copy())))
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
    from aerial_vantage.config import load_world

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


# --------------------------------------------------------------------------------------
# Presentation
# --------------------------------------------------------------------------------------


def _fmt(x: float, digits: int = 2) -> str:
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{digits}f}"


def format_results(r: dict[str, Any]) -> str:
    """The results as a table for people: section, measurement, value."""
    rows: list[tuple[str, str, str]] = []
    w = r["world"]
    laser = r["laser"]
    for b in _BACKEND_ORDER:
        if b in laser:
            x = laser[b]
            rows.append(
                (
                    "laser",
                    f"{b} on {w} ({x['rays']:,} rays)",
                    f"{_fmt(x['mrays_per_s'])} Mrays/s ({_fmt(x['sweep_ms'])} ms/sweep)",
                )
            )
    rows.append(("laser", f"auto backend on {w}", laser["auto_backend"]))
    p = r["perception"]
    rows.append(
        (
            "perception",
            f"ms per scan ({p['scans']} scans, median {p['planes_median']:.0f} planes)",
            _fmt(p["ms_per_scan"]),
        )
    )
    for name, per_n in r["trackers"].items():
        if isinstance(per_n, str):
            rows.append(("tracker", name, per_n))
            continue
        text = ", ".join(f"{n} planes {_fmt(ms, 3)}" for n, ms in per_n.items())
        rows.append(("tracker", f"{name} ms per step", text))
    c = r["control"]
    for name in CONTROL_TRACKERS:
        x = c.get(name)
        if not isinstance(x, dict):
            rows.append(("control step", name, str(x)))
            continue
        runs = x.get("run_step_ms", [])
        per_run = f" (runs: {', '.join(_fmt(m) for m in runs)})" if len(runs) > 1 else ""
        rows.append(
            (
                "control step",
                f"{name} on {w} (sense+perceive+plan ms)",
                f"{_fmt(x['step_ms'])} = {_fmt(x['sense_ms'])} + {_fmt(x['perceive_ms'])} + "
                f"{_fmt(x['plan_ms'], 3)}{per_run}",
            )
        )
    if "ratio_vantage_servo" in c:
        rows.append(("control step", "ratio vantage / servo", _fmt(c["ratio_vantage_servo"])))
    for name in CONTROL_TRACKERS:
        x = c.get(name)
        if isinstance(x, dict):
            rows.append(
                (
                    "episode",
                    f"{name} real-time factor ({x['steps']} steps)",
                    f"{_fmt(x['real_time_factor'])}x",
                )
            )
    sc = r["city_scaling"]
    for b in _BACKEND_ORDER:
        if b in sc:
            text = ", ".join(f"{x['buildings']}: {_fmt(x['sweep_ms'])} ms" for x in sc[b])
            rows.append(("city size", f"{b} sweep", text))
            rows.append(
                (
                    "city size",
                    f"{b} cost largest / smallest",
                    f"{_fmt(sc[f'{b}_ratio_largest_smallest'])}x",
                )
            )
    rows.append(("city size", "auto backend", ", ".join(sc["auto"])))
    if "auto_sweep_ms" in sc:
        text = ", ".join(
            f"{x['buildings']}: {_fmt(ms)} ms"
            for x, ms in zip(sc["prism"], sc["auto_sweep_ms"], strict=True)
        )
        rows.append(("city size", "auto sweep", text))
        rows.append(
            (
                "city size",
                "auto cost largest / smallest",
                f"{_fmt(sc['auto_ratio_largest_smallest'])}x",
            )
        )
    rec = r.get("recording")
    if rec:
        rows.append(
            (
                "recording",
                f"vantage --record, low detail ({rec['steps']} steps)",
                f"+{_fmt(rec['extra_ms_per_step'])} ms per step "
                f"({_fmt(rec['ratio_recorded_plain'])}x the plain episode, "
                f"{rec['bytes_per_step'] / 1e3:.0f} kB per step)",
            )
        )
    m = r["machine"]
    ref = m.get("reference_ms")
    if ref:
        before_control = c.get("reference_ms")
        rows.append(
            (
                "machine",
                "reference workload ms (start / before control / end)"
                if before_control is not None
                else "reference workload ms (start / end)",
                f"{_fmt(ref['start'], 3)} / "
                + (f"{_fmt(before_control, 3)} / " if before_control is not None else "")
                + f"{_fmt(ref['end'], 3)}",
            )
        )
    head = (
        f"aerial-vantage bench{' --quick' if r['settings']['quick'] else ''}: {m['cpu']}, "
        f"{m['usable_cores']} cores, "
        f"load {_fmt(m['load_average'][0]) if m['load_average'] else '-'}; "
        f"python {m['python']}, numpy {m['numpy']}, mujoco {m['mujoco']}, "
        f"numba {m.get('numba')}, embreex {m['embreex']}"
    )
    widths = [max(len(row[k]) for row in rows) for k in range(2)]
    body = [f"{a:<{widths[0]}}  {b:<{widths[1]}}  {c_}" for a, b, c_ in rows]
    return "\n".join([head, *body, f"(medians; {r['total_s']:.0f} s in all)"])


def cmd_bench(args: argparse.Namespace) -> int:
    """``aerial-vantage bench``."""
    from aerial_vantage.experiment.bench_compare import compare, format_comparison, load_baseline

    json_path = None
    if args.json is not None:
        json_path = Path(args.json)
        if json_path.suffix.lower() != ".json":
            raise UserError(f"--save: expected a path ending in .json, got {args.json!r}")
        if not json_path.parent.exists():
            raise UserError(f"--save: directory {str(json_path.parent)!r} does not exist")
    baseline = load_baseline(args.compare) if args.compare is not None else None
    settings = QUICK if args.quick else BenchSettings()
    if args.repeats is not None:
        settings = replace(settings, repeats=args.repeats, city_repeats=args.repeats)
    settings = replace(settings, world=args.world)
    if args.city_blocks is not None:
        settings = replace(settings, city_blocks=args.city_blocks)
    from aerial_vantage.config import load_world

    load_world(settings.world)
    results = run_bench(settings, log=lambda line: print(line, file=sys.stderr, flush=True))
    print(format_results(results))
    if json_path is not None:
        json_path.write_text(json.dumps(results, indent=2) + "\n", encoding="utf-8")
    if baseline is not None:
        print()
        print(format_comparison(compare(results, baseline), results, baseline, args.compare))
    return 0


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return value


def _block_counts(text: str) -> tuple[int, ...]:
    """argparse type of ``--city-blocks``: comma-separated positive integers, sorted."""
    parts = [p.strip() for p in text.split(",")]
    if not all(p.isdigit() and int(p) > 0 for p in parts):
        raise argparse.ArgumentTypeError(
            f"expected comma-separated positive integers (blocks per side), got {text!r}"
        )
    return tuple(sorted({int(p) for p in parts}))


def register(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``bench`` sub-command."""
    p = subparsers.add_parser(
        "bench",
        help="time every stage of the control loop on this machine",
        description="Laser rays/s per backend, perception ms per scan, tracker ms against the "
        "number of planes, the full control step of vantage and servo, the episode real-time "
        "factor, and the laser's cost as the city grows. Prints medians as a table.",
    )
    p.add_argument(
        "--save",
        "--json",
        dest="json",
        metavar="PATH.json",
        help="also write the results and machine details as JSON (a baseline for --compare)",
    )
    p.add_argument(
        "--compare",
        metavar="PATH.json",
        help="report each stage as a ratio to a saved run (benchmarks/baseline.json), also "
        "normalised by the reference workload both runs timed",
    )
    p.add_argument(
        "--quick", action="store_true", help="few repeats and short episodes (seconds, noisy)"
    )
    p.add_argument("--repeats", type=_positive_int, help="timed repetitions per measurement")
    p.add_argument("--world", default="urban_blocks", help="benchmark world (default urban_blocks)")
    p.add_argument(
        "--city-blocks",
        type=_block_counts,
        metavar="N,N,...",
        help="blocks per side of the generated cities the laser is timed on (N x N "
        f"buildings; default {','.join(map(str, CITY_BLOCKS))}: 100, 1,024 and 3,025)",
    )
    p.set_defaults(func=cmd_bench)
    return p
