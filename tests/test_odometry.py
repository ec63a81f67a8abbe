"""Own-pose noise ([tracker] odometry_sigma / odometry_drift): the keys, the error model, and
an episode whose tracker is told a noisy position while the laser casts from the true one."""

from __future__ import annotations

import copy
import tomllib

import numpy as np
import pytest

from aerial_vantage.errors import WorldFileError
from aerial_vantage.experiment import run_episode
from aerial_vantage.sim.odometry import OdometryNoise
from aerial_vantage.world.world_file import parse_world
from aerial_vantage.world.world_writer import world_to_toml

BASE = {
    "name": "odometry",
    "buildings": [{"center": [0.0, 0.0], "size": [10.0, 10.0, 12.0]}],
    "tracker": {"start": [-12.0, -9.0, 6.0], "max_speed": 3.0},
    "target": {"start": [-2.0, -9.0, 6.0], "max_speed": 2.0, "waypoints": [[6.0, -9.0, 6.0]]},
}


def world(**tracker):
    data = copy.deepcopy(BASE)
    data["tracker"].update(tracker)
    return parse_world(data, "w.toml")


def test_keys_are_tracker_fields_not_planner_parameters():
    w = world(odometry_sigma=0.05, odometry_drift=0.02)
    assert (w.tracker.odometry_sigma, w.tracker.odometry_drift) == (0.05, 0.02)
    assert "odometry_sigma" not in w.tracker.params
    assert parse_world(tomllib.loads(world_to_toml(w)), w.source) == w
    assert "odometry_" not in world_to_toml(world())  # zero noise writes nothing


@pytest.mark.parametrize(
    ("key", "value", "words"),
    [
        ("odometry_sigma", -0.1, "in [0, 10]"),
        ("odometry_sigma", 11.0, "in [0, 10]"),
        ("odometry_drift", 4.0, "in [0, max_speed]"),
        ("odometry_drift", "a lot", "in [0, max_speed]"),
    ],
)
def test_bad_noise_names_file_and_key(key, value, words):
    with pytest.raises(WorldFileError) as err:
        world(**{key: value})
    assert str(err.value).startswith(f"w.toml: tracker.{key}: expected ") and words in str(
        err.value
    )


def test_without_noise_the_told_position_is_the_true_one_and_nothing_is_drawn():
    rng = np.random.default_rng(0)
    noise = OdometryNoise(0.0, 0.0, 0.1, rng)
    p = np.array([1.0, 2.0, 3.0])
    assert noise.told(p) is p
    assert rng.bit_generator.state == np.random.default_rng(0).bit_generator.state


def test_white_noise_has_sigma_and_drift_grows_as_sqrt_time():
    n_runs, steps, dt = 2000, 100, 0.1
    white = np.array(
        [
            OdometryNoise(0.05, 0.0, dt, np.random.default_rng(s)).told(np.zeros(3))
            for s in range(n_runs)
        ]
    )
    assert white.std() == pytest.approx(0.05, rel=0.05)
    ends = []
    for s in range(n_runs):
        drift = OdometryNoise(0.0, 0.2, dt, np.random.default_rng(s))
        for _ in range(steps):
            e = drift.told(np.zeros(3))
        ends.append(e)
    # std after t = 10 s: 0.2 * sqrt(10)
    assert np.std(ends) == pytest.approx(0.2 * np.sqrt(steps * dt), rel=0.05)


class _Told:
    def __init__(self):
        self.errors, self.scan_gap = [], []

    def start(self, world, info):
        pass

    def step(self, record, scan, scene, output):
        true = np.asarray(record.tracker_pos)
        self.errors.append(np.asarray(scene.tracker.position) - true)
        self.scan_gap.append(float(np.linalg.norm(np.asarray(scan.origin) - true)))

    def finish(self, result):
        pass


def test_episode_tells_a_noisy_position_and_casts_from_the_true_one():
    obs = _Told()
    a = run_episode(world(odometry_sigma=0.5), "servo", steps=40, seed=3, observers=[obs])
    errors = np.array(obs.errors)
    assert errors.std() == pytest.approx(0.5, rel=0.3)
    assert max(obs.scan_gap) < 0.1  # the laser's origin is the true one (the site is 5 cm below)
    b = run_episode(world(odometry_sigma=0.5), "servo", steps=40, seed=3)
    np.testing.assert_array_equal(a.array("tracker_pos"), b.array("tracker_pos"))
    quiet, clean = _Told(), run_episode(world(), "servo", steps=40, seed=3)
    run_episode(world(), "servo", steps=40, seed=3, observers=[quiet])
    assert np.all(np.array(quiet.errors) == 0.0)
    assert not np.array_equal(a.array("tracker_pos"), clean.array("tracker_pos"))
