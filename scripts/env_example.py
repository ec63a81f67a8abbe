"""The Gymnasium environment with two policies: random actions, and the vantage tracker in
the loop (the package's own tracker reading the environment's LocalScene).

    python scripts/env_example.py --world two_buildings --steps 100 --seed 0
"""

from __future__ import annotations

import argparse

import gymnasium
import numpy as np

import aerial_vantage  # noqa: F401 - registers AerialVantage-v0
from aerial_vantage.experiment.episode import tracker_context
from aerial_vantage.tracking import make_tracker


def run_random(world: str, steps: int, seed: int) -> tuple[float, dict]:
    """An episode of uniformly random velocity commands (the action space's own sampler)."""
    env = gymnasium.make("AerialVantage-v0", world=world, steps=steps)
    env.action_space.seed(seed)
    env.reset(seed=seed)
    total, done, info = 0.0, False, {}
    while not done:
        _, reward, terminated, truncated, info = env.step(env.action_space.sample())
        total += float(reward)
        done = terminated or truncated
    env.close()
    return total, info["metrics"]


def run_vantage(world: str, steps: int, seed: int) -> tuple[float, dict]:
    """An episode in which the vantage tracker chooses each action from the env's scene."""
    env = gymnasium.make("AerialVantage-v0", world=world, steps=steps)
    base = env.unwrapped
    base.reset(seed=seed)
    w = base.world
    tracker = make_tracker(
        "vantage", tracker_context(w, base.stepper.sim.laser_config), w.tracker.params
    )
    tracker.reset()
    total, done, info = 0.0, False, {}
    while not done:
        velocity = np.asarray(tracker.act(base.scene, w.dt).velocity)
        _, reward, terminated, truncated, info = base.step(velocity / w.tracker.max_speed)
        total += float(reward)
        done = terminated or truncated
    env.close()
    return total, info["metrics"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--world", default="two_buildings")
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    for name, policy in (("random", run_random), ("vantage", run_vantage)):
        total, metrics = policy(args.world, args.steps, args.seed)
        print(
            f"{name:<8} return {total:7.1f}  visible {100 * metrics['visible_fraction']:5.1f}%"
            f"  collisions {metrics['collisions']}  steps {metrics['steps']}"
        )


if __name__ == "__main__":
    main()
