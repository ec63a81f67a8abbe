"""Target motions: the evasive target keeps evading once hidden, its seed varies the
evasion, and on a ``[planar]`` world every motion stays on the slice."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from aerial_vantage.sim import Simulation
from aerial_vantage.world.world_file import load_world


def fly(world, seed: int, steps: int, dynamics: str = "point"):
    """The target's positions (steps, 3) and whether the tracker could see it (steps,)
    while the tracker hovers at its start."""
    sim = Simulation(world, seed=seed, dynamics=dynamics)
    pos, hidden = [], []
    for _ in range(steps):
        sim.step(np.zeros(3))
        pos.append(sim.body_position("target"))
        hidden.append(not sim.segment_clear(sim.sensor_position(), pos[-1]))
    return np.array(pos), np.array(hidden)


def evasive(name: str):
    world = load_world(name)
    return replace(world, target=replace(world.target, motion="evasive"))


@pytest.mark.parametrize("seed", [0, 1])
def test_evasive_target_keeps_moving_once_hidden(seed):
    world = evasive("city_grid")
    pos, hidden = fly(world, seed, 90)
    first = int(np.argmax(hidden))
    assert hidden[first] and first < 60
    step = np.linalg.norm(np.diff(pos[first:], axis=0), axis=1)
    # it no longer stops for good: every step after hiding goes on (at most a step or two
    # slow, where it turns to a new goal), and it stays out of sight
    speed_step = world.target.max_speed * world.dt
    assert np.mean(step > 0.5 * speed_step) >= 0.95
    assert step.sum() > 0.8 * speed_step * len(step)
    assert hidden[first:].mean() >= 0.9


def test_evasive_seeds_evade_differently():
    world = evasive("city_grid")
    a, _ = fly(world, 0, 60)
    b, _ = fly(world, 1, 60)
    np.testing.assert_array_equal(a, fly(world, 0, 60)[0])
    assert np.abs(a - b).max() > 1.0


@pytest.mark.parametrize("motion", ["random", "evasive", "waypoints"])
@pytest.mark.parametrize("dynamics", ["dynamic", "point"])
def test_planar_motions_stay_on_the_slice(motion, dynamics):
    world = load_world("maze")
    altitude = world.planar.altitude
    # waypoints off the slice are flown on it, too
    waypoints = tuple((x, y, z + 2.0) for x, y, z in world.target.waypoints)
    target = replace(world.target, motion=motion, waypoints=waypoints)
    pos, _ = fly(replace(world, target=target), 3, 80, dynamics)
    assert np.abs(pos[:, 2] - altitude).max() < 0.05
    assert np.linalg.norm(pos[-1, :2] - pos[0, :2]) > 1.0  # and it did move
