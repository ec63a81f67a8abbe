"""The world file's [perception] table reaches the episode's perception (the target filter)."""

from __future__ import annotations

import dataclasses
import tomllib
from typing import Any

import numpy as np

from aerial_vantage.config import load_world, parse_world, world_to_toml
from aerial_vantage.experiment import run_episode


class _Estimates:
    """Keeps the perception config the episode announces and every target estimate."""

    def start(self, world, info: dict[str, Any]) -> None:
        self.config, self.estimates = info["perception"], []

    def step(self, record, scan, scene, output) -> None:
        self.estimates.append(scene.target)

    def finish(self, result) -> None:
        pass


def test_perception_table_loads_writes_back_and_reaches_the_episode():
    base = load_world("single_wall")
    table = '\n[perception]\ntarget_filter = "kalman"\ntarget_accel_sigma = 3\n'
    text = world_to_toml(base) + table
    world = parse_world(tomllib.loads(text), "kalman.toml")
    assert world.perception == {"target_filter": "kalman", "target_accel_sigma": 3.0}
    assert parse_world(tomllib.loads(world_to_toml(world)), world.source) == world
    assert "[perception]" not in world_to_toml(base)

    kalman, centroid = _Estimates(), _Estimates()
    run_episode(world, "servo", steps=8, seed=0, observers=[kalman])
    run_episode(base, "servo", steps=8, seed=0, observers=[centroid])
    assert kalman.config.target_filter == "kalman" and kalman.config.target_accel_sigma == 3.0
    assert centroid.config.target_filter == "centroid"
    assert kalman.config.target_radius == 0.5  # the target model's hull
    seen = [e for e in kalman.estimates if e.detected]
    assert seen and all(e.covariance is not None for e in seen)
    assert all(e.covariance is None for e in centroid.estimates)
    # The same world without the table is the default: nothing else changes.
    plain = dataclasses.replace(world, perception={})
    again = _Estimates()
    run_episode(plain, "servo", steps=8, seed=0, observers=[again])
    for a, b in zip(again.estimates, centroid.estimates, strict=True):
        np.testing.assert_array_equal(a.position, b.position)
