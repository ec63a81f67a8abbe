"""Benchmark perception (RangeScan -> LocalScene) on synthetic city scans.

Builds a seeded grid city of box buildings, ray-casts ``--scans`` default-grid scans
(360 x 91 = 32,760 rays) from a tracker flying down a street with the target ahead, using the
analytic caster of ``tests/conftest.py`` (no MuJoCo), then times the perception call on each
scan. Prints the median (and 10/90 percentiles) in ms of the whole call (wall clock and the
thread's CPU time, which is less disturbed by other processes on a shared machine) and of its
stages (wall clock).

    python scripts/bench_perception.py [--scans 50] [--repeat 3] [--noise 0.0] [--dropout 0.0]
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from conftest import cast_scan  # noqa: E402

from aerial_vantage.perception import Perception, PerceptionConfig, TrackerState  # noqa: E402
from aerial_vantage.perception.discontinuities import find_discontinuities  # noqa: E402
from aerial_vantage.perception.pipeline import check_scan, pixel_angle  # noqa: E402
from aerial_vantage.perception.planes import occlusion_planes  # noqa: E402
from aerial_vantage.perception.rays import classify  # noqa: E402
from aerial_vantage.perception.surface import obstacle_points, range_surface  # noqa: E402
from aerial_vantage.sensing.sweep import sensor_directions  # noqa: E402


def city(seed: int = 0, blocks: int = 6, block: float = 20.0, street: float = 10.0) -> list:
    """Box buildings (lo, hi) of a grid city centred on the origin, streets on x, y = 0."""
    rng = np.random.default_rng(seed)
    pitch = block + street
    start = -pitch * blocks / 2 + street / 2
    boxes = []
    for i in range(blocks):
        for j in range(blocks):
            if rng.random() > 0.85:
                continue
            x0, y0 = start + i * pitch, start + j * pitch
            # Two buildings per block, of different heights, so roofs step.
            split = rng.uniform(0.3, 0.7) * block
            for lo, hi in ((0.0, split), (split, block)):
                height = rng.uniform(6.0, 30.0)
                boxes.append(((x0 + lo, y0, 0.0), (x0 + hi, y0 + block, height)))
    return boxes


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scans", type=int, default=50)
    parser.add_argument("--repeat", type=int, default=3, help="timed passes over the scans")
    parser.add_argument("--noise", type=float, default=0.0, help="range noise sigma (m)")
    parser.add_argument("--dropout", type=float, default=0.0, help="dropout probability")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    boxes = city(args.seed)
    rng = np.random.default_rng(args.seed)
    scans = []
    for k in range(args.scans):
        s = k / max(args.scans - 1, 1)
        tracker = np.array([-60.0 + 120.0 * s, 0.5, 8.0 + 4.0 * np.sin(3 * s)])
        target = tracker + np.array([6.0, 1.5 * np.cos(5 * s), 1.0])
        scans.append(
            (
                tracker,
                cast_scan(
                    tracker,
                    boxes,
                    target=(target, 0.5),
                    noise_sigma=args.noise,
                    dropout=args.dropout,
                    rng=rng,
                    time=0.1 * k,
                ),
            )
        )

    # As the laser does, every scan of one heading shares one read-only direction array
    # (RangeScan.validate checks such an array once).
    shared = sensor_directions(scans[0][1].azimuths, scans[0][1].elevations, 0.0)
    if np.allclose(shared, scans[0][1].directions, atol=1e-12):
        scans = [(x, dataclasses.replace(scan, directions=shared)) for x, scan in scans]

    config = PerceptionConfig()
    perception = Perception(config)
    stages: dict[str, list[float]] = {
        k: []
        for k in ("total", "total (cpu)", "classify", "discontinuities", "planes", "surface+points")
    }
    n_planes = []
    for rep in range(args.repeat):
        perception.reset()
        for k, (x, scan) in enumerate(scans):
            state = TrackerState(x, np.zeros(3), time=rep * 1000.0 + 0.1 * k)
            c0 = time.thread_time()
            t0 = time.perf_counter()
            scene = perception(scan, state)
            t1 = time.perf_counter()
            c1 = time.thread_time()
            rays = classify(check_scan(scan))
            t2 = time.perf_counter()
            disc = find_discontinuities(rays, config)
            t3 = time.perf_counter()
            occlusion_planes(disc, scan.origin, scan.max_range, pixel_angle(scan), config)
            t4 = time.perf_counter()
            range_surface(rays, config)
            obstacle_points(rays, config)
            t5 = time.perf_counter()
            for key, dt in zip(
                stages, (t1 - t0, c1 - c0, t2 - t1, t3 - t2, t4 - t3, t5 - t4), strict=True
            ):
                stages[key].append(1e3 * dt)
            n_planes.append(len(scene.planes))
    print(
        f"perception on {args.scans} synthetic city scans x {args.repeat} passes "
        f"({scans[0][1].ranges.size} rays, {len(boxes)} buildings, noise {args.noise} m, "
        f"dropout {args.dropout}); planes per scan: median {np.median(n_planes):.0f}"
    )
    for key, values in stages.items():
        v = np.asarray(values)
        print(
            f"  {key:16s} median {np.median(v):6.2f} ms   p10 {np.percentile(v, 10):6.2f}   "
            f"p90 {np.percentile(v, 90):6.2f}"
        )


if __name__ == "__main__":
    main()
