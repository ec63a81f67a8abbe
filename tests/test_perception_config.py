"""The world file's [perception] table reaches the episode's perception (the target filter)."""

from __future__ import annotations

import dataclasses
import tomllib
from typing import Any

import numpy as np

from aerial_vantage.experiment import run_episode
from aerial_vantage.world.world_file import load_world, parse_world
from aerial_vantage.world.world_writer import world_to_toml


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


def test_perception_option_goes_over_every_world(tmp_path):
    """--perception KEY=VALUE: over the world's table in run, batch and suite plans."""
    from aerial_vantage.cli import main
    from aerial_vantage.experiment.batch import plan_batch
    from aerial_vantage.experiment.parameters import parse_perception_args, with_perception
    from aerial_vantage.experiment.suite import plan_suite
    from aerial_vantage.experiment.suite_parse import load_suite

    items = ["target_filter=kalman", "target_accel_sigma=4", "target_hold_steps=2"]
    values = parse_perception_args(items)
    assert values == {"target_filter": "kalman", "target_accel_sigma": 4.0, "target_hold_steps": 2}
    world = with_perception(load_world("single_wall"), {"target_accel_sigma": 1.0})
    assert with_perception(world, values).perception == values
    assert with_perception(world, {}) is world

    plan = plan_batch(["single_wall"], ["servo"], [0], steps=2, perception=values)
    assert all(ep.world.perception == values for ep in plan.episodes)
    suite = plan_suite(load_suite("quick"), ["servo"], episodes=1, steps=2, perception=items)
    assert all(ep.world.perception == values for ep in suite.batch.episodes)

    metrics = tmp_path / "m.json"
    argv = ["run", "single_wall", "--steps", "3", "--perception", "target_filter=kalman"]
    assert main([*argv, "--metrics", str(metrics)]) == 0
    assert metrics.exists()


def test_the_imm_and_its_keys_are_world_keys():
    """[perception] target_filter = "imm" and its sojourns load; a sojourn of 0 is refused
    by name with what was expected."""
    import pytest

    from aerial_vantage.errors import WorldFileError

    base = world_to_toml(load_world("single_wall"))
    table = '\n[perception]\ntarget_filter = "imm"\ntarget_imm_quiet_time = 3.0\n'
    world = parse_world(tomllib.loads(base + table), "imm.toml")
    assert world.perception == {"target_filter": "imm", "target_imm_quiet_time": 3.0}
    bad = "\n[perception]\ntarget_imm_maneuver_time = 0\n"
    expected = r"bad.toml: perception.target_imm_maneuver_time: expected a number > 0 \(s\)"
    with pytest.raises(WorldFileError, match=expected):
        parse_world(tomllib.loads(base + bad), "bad.toml")
