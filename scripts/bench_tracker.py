"""Benchmark the 3-D vantage tracker's own computation: median ms per act() by plane count.

Hand-made scenes (no simulation, no perception): n random occlusion planes around the
tracker, a target estimate with a velocity, a range surface of 1,000 no-return directions
and 2,000 obstacle points. Target from the project brief: <= 1 ms per act() for 50 planes
on one core.

Usage::

    python scripts/bench_tracker.py [--planes 10 50 200] [--repeat 200] [--tracker vantage]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from conftest import planes_from_edges  # noqa: E402

from aerial_vantage.experiment.bench_scenes import moving_target_scenes  # noqa: E402
from aerial_vantage.perception.scene import LocalScene, RangeSurface, TargetEstimate, TrackerState  # noqa: E402
from aerial_vantage.tracking.registry import TrackerContext, make_tracker  # noqa: E402


def random_scene(n: int, rng: np.random.Generator) -> LocalScene:
    """A tracker at (0, 0, 10) among n random edges 5-40 m away, target 12 m ahead."""
    x = np.array([0.0, 0.0, 10.0])
    centre = x + rng.uniform(-40, 40, size=(n, 3)) * np.array([1, 1, 0.3])
    along = rng.normal(size=(n, 3))
    along /= np.linalg.norm(along, axis=1, keepdims=True)
    half = rng.uniform(2, 10, size=(n, 1))
    hidden = centre + rng.normal(size=(n, 3))
    planes = planes_from_edges(x, centre - half * along, centre + half * along, hidden)
    d = rng.normal(size=(1000, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    mask = np.zeros((91, 360), dtype=bool)
    mask[60:, :] = True
    surface = RangeSurface(mask, d, float(mask.mean()), 60.0)
    q = x + np.array([12.0, 3.0, -2.0])
    target = TargetEstimate(True, True, q, np.array([2.0, 1.0, 0.0]), 0.5, 0, q)
    obstacles = x + rng.uniform(-30, 30, size=(2000, 3))
    return LocalScene(TrackerState(x, np.zeros(3)), planes, surface, obstacles, target)


def bench(tracker_name: str, n: int, repeat: int, seed: int = 0) -> tuple[float, float]:
    """Median wall and CPU (this thread) time, ms, of act() over consecutive steps of a random
    scene with n planes whose target moves one control period per step (as in an episode:
    the warm starts are one step old, not already converged).

    The CPU time excludes waiting for the core, which matters on a shared machine.
    """
    rng = np.random.default_rng(seed)
    steps = moving_target_scenes(random_scene(n, rng), repeat + 5, 0.1)
    tracker = make_tracker(tracker_name, TrackerContext(max_speed=6.0))
    for scene in steps[:5]:
        tracker.act(scene, 0.1)
    wall = np.empty(repeat)
    cpu = np.empty(repeat)
    for i, scene in enumerate(steps[5:]):
        t0, c0 = time.perf_counter(), time.thread_time()
        tracker.act(scene, 0.1)
        wall[i], cpu[i] = time.perf_counter() - t0, time.thread_time() - c0
    return float(np.median(wall) * 1e3), float(np.median(cpu) * 1e3)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--planes", type=int, nargs="+", default=[10, 50, 200])
    parser.add_argument("--repeat", type=int, default=200)
    parser.add_argument("--tracker", default="vantage")
    args = parser.parse_args()
    for n in args.planes:
        wall, cpu = bench(args.tracker, n, args.repeat)
        print(
            f"{args.tracker}: {n:4d} planes  median {wall:.3f} ms wall, {cpu:.3f} ms CPU per act()"
        )


if __name__ == "__main__":
    main()
