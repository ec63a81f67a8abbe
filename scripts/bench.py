"""Foundation benchmark: laser rays/s, MuJoCo steps/s and control steps/s.

Usage::

    python scripts/bench.py [--worlds urban_blocks city_grid] [--repeats 30] [--episode-steps 200]

Prints medians over repeated runs on this machine (a benchmark, not a test: numbers are for
people). The full per-stage suite is ``aerial-vantage bench``.
"""

from __future__ import annotations

import argparse
import statistics
import time

import mujoco
import numpy as np

from aerial_vantage.experiment import run_episode
from aerial_vantage.sim import Simulation
from aerial_vantage.world.world_file import load_world


def median_seconds(fn, repeats: int) -> float:
    fn()  # warm up
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def bench_world(name: str, repeats: int, episode_steps: int) -> dict[str, float]:
    world = load_world(name)
    sim = Simulation(world, seed=0)
    n_rays = int(np.prod(sim.laser.shape))
    sweep_s = median_seconds(sim.sweep, repeats)
    m, d = sim.model, sim.data

    def physics():
        for _ in range(100):
            mujoco.mj_step(m, d)

    physics_s = median_seconds(physics, max(3, repeats // 5)) / 100
    sim.reset(0)
    step_s = median_seconds(lambda: sim.step(np.zeros(3)), repeats)
    t0 = time.perf_counter()
    result = run_episode(world, "servo", steps=episode_steps, seed=0)
    episode_s = time.perf_counter() - t0
    return {
        "buildings": len(world.buildings) + len(world.walls),
        "rays": n_rays,
        "sweep_ms": sweep_s * 1e3,
        "mrays_per_s": n_rays / sweep_s / 1e6,
        "mj_steps_per_s": 1.0 / physics_s,
        "control_steps_per_s": 1.0 / step_s,
        "episode_s": episode_s,
        "episode_steps": episode_steps,
        "step_ms_median": result.metrics["step_ms_median"],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--worlds", nargs="+", default=["urban_blocks", "city_grid"])
    parser.add_argument("--repeats", type=int, default=30)
    parser.add_argument("--episode-steps", type=int, default=200)
    args = parser.parse_args()
    header = (
        f"{'world':<14} {'static':>6} {'rays':>6} {'sweep ms':>9} {'Mrays/s':>8} "
        f"{'MuJoCo steps/s':>15} {'ctrl steps/s':>13} {'episode s':>10} {'step ms':>8}"
    )
    print(header)
    for name in args.worlds:
        r = bench_world(name, args.repeats, args.episode_steps)
        print(
            f"{name:<14} {r['buildings']:>6} {r['rays']:>6} {r['sweep_ms']:>9.2f} "
            f"{r['mrays_per_s']:>8.2f} {r['mj_steps_per_s']:>15.0f} "
            f"{r['control_steps_per_s']:>13.1f} {r['episode_s']:>10.2f} {r['step_ms_median']:>8.2f}"
        )
    print(
        "(medians; control step = target motion + physics sub-steps + laser sweep; "
        f"episode = {args.episode_steps} steps with the servo tracker, recording off)"
    )


if __name__ == "__main__":
    main()
