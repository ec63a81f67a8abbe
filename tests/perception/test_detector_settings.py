"""The world file's [detector] table (and --set detector.KEY=VALUE) reaches the range-only
detector of the episode."""

from __future__ import annotations

import dataclasses
import tomllib
from typing import Any

import pytest

from aerial_vantage import UserError
from aerial_vantage.experiment import run_episode
from aerial_vantage.perception.detector import ClusterDetector
from aerial_vantage.perception.detector_settings import (
    DETECTOR_KEYS,
    DetectorSettingError,
    check_detector_table,
    cluster_detector,
)
from aerial_vantage.world.world_file import load_world, parse_world
from aerial_vantage.world.world_writer import world_to_toml


class _Detected:
    """Whether perception had the target, step by step."""

    def start(self, world, info: dict[str, Any]) -> None:
        self.detected: list[bool] = []

    def step(self, record, scan, scene, output) -> None:
        self.detected.append(bool(scene.target.detected))

    def finish(self, result) -> None:
        pass


def test_every_detector_parameter_is_a_key_with_its_default():
    """The keys are the classes' own parameters: none left out, none invented."""
    detector = ClusterDetector((0.0, 0.0, 0.0), 1.0)
    for key, default in DETECTOR_KEYS[""].items():
        assert getattr(detector, key) == default
    assert set(DETECTOR_KEYS) == {"", "segmentation", "tracks", "confirmation"}
    assert DETECTOR_KEYS["tracks"]["part_ratio"] == detector.tracks.config.part_ratio
    assert DETECTOR_KEYS["segmentation"]["max_extent"] == detector.config.max_extent
    assert DETECTOR_KEYS["confirmation"]["confirm_scans"] == detector.confirmation.confirm_scans


def test_settings_build_the_detector_they_name():
    settings = {
        "follow_in_part": True,
        "review_time": float("inf"),
        "segmentation": {"max_extent": 3.5},
        "tracks": {"part_ratio": 3.0, "coast_scans": 4},
        "confirmation": {"confirm_scans": 2},
    }
    d = cluster_detector((1.0, 2.0, 3.0), 2.5, settings)
    assert d.follow_in_part and d.review_time == float("inf")
    assert d.config.max_extent == 3.5
    assert (d.tracks.config.part_ratio, d.tracks.config.coast_scans) == (3.0, 4)
    assert d.confirmation.confirm_scans == 2
    assert d.speed_bound == 2.5 and tuple(d.cue) == (1.0, 2.0, 3.0)
    plain = cluster_detector((1.0, 2.0, 3.0), 2.5, {})
    assert plain.config == ClusterDetector((0, 0, 0), 1.0).config
    assert plain.tracks.config == ClusterDetector((0, 0, 0), 1.0).tracks.config


def test_a_value_is_checked_by_its_type_and_by_the_class_that_takes_it():
    assert check_detector_table("tracks", {"part_ratio": 3}) == {"part_ratio": 3.0}
    with pytest.raises(DetectorSettingError, match="expected true or false") as err:
        check_detector_table("", {"follow_in_part": 1})
    assert err.value.key == "follow_in_part"
    with pytest.raises(DetectorSettingError, match="expected an integer"):
        check_detector_table("tracks", {"coast_scans": 2.0})
    # together: min_extent 4 is refused beside the default max_extent 3, not beside 5
    with pytest.raises(DetectorSettingError, match="min_extent must not exceed") as err:
        check_detector_table("segmentation", {"min_extent": 4.0})
    assert err.value.key is None
    both = {"min_extent": 4.0, "max_extent": 5.0}
    assert check_detector_table("segmentation", both) == both


def test_detector_table_loads_writes_back_and_reaches_the_episode():
    """A segmentation that admits nothing the target's size (max_extent 0.2 m) leaves the
    episode without a detection; the same world without the table detects it."""
    base = load_world("single_wall")
    assert base.sensor.detector == "cluster" and "[detector" not in world_to_toml(base)
    text = world_to_toml(base) + "\n[detector]\nwait_time = 2\n[detector.segmentation]\n"
    world = parse_world(tomllib.loads(text + "max_extent = 0.2\n"), "blind.toml")
    assert world.detector == {"wait_time": 2.0, "segmentation": {"max_extent": 0.2}}
    assert parse_world(tomllib.loads(world_to_toml(world)), world.source) == world

    blind, seeing = _Detected(), _Detected()
    run_episode(world, "servo", steps=6, seed=0, observers=[blind])
    run_episode(dataclasses.replace(world, detector={}), "servo", steps=6, seed=0,
                observers=[seeing])  # fmt: skip
    assert not any(blind.detected)
    assert all(seeing.detected)


def test_set_writes_detector_keys_and_sub_table_keys_into_every_drawn_world():
    from aerial_vantage.experiment.jobs import world_hash
    from aerial_vantage.experiment.suite import plan_suite
    from aerial_vantage.experiment.suite_parse import load_suite

    suite = load_suite("quick")
    plain = plan_suite(suite, ["servo"], families=["corner_hug"], episodes=2)
    sets = ["detector.follow_in_part=true", "detector.tracks.part_ratio=3"]
    changed = plan_suite(suite, ["servo"], families=["corner_hug"], episodes=2, sets=sets)
    for a, b in zip(plain.batch.worlds, changed.batch.worlds, strict=True):
        assert b.detector == {"follow_in_part": True, "tracks": {"part_ratio": 3.0}}
        assert dataclasses.replace(b, detector={}) == a
        assert world_hash(a) != world_hash(b)  # a run with the option never resumes one without
    with pytest.raises(UserError, match=r"detector\.tracks: values refused"):
        plan_suite(suite, ["servo"], families=["corner_hug"], episodes=1,
                   sets=["detector.tracks.part_ratio=0.5"])  # fmt: skip
    with pytest.raises(UserError, match="is a key, not a table"):
        plan_suite(suite, ["servo"], families=["corner_hug"], episodes=1,
                   sets=["detector.review_time=1", "detector.review_time.x=1"])  # fmt: skip


def test_run_and_batch_take_set_as_the_suite_does(tmp_path):
    """`run --set` and `batch --set` write the key into the world(s) they fly: a detector
    that finds no candidate above the ground misses every step."""
    import json

    from aerial_vantage.cli import main
    from aerial_vantage.experiment.batch import plan_batch
    from aerial_vantage.experiment.parameters import parse_world_sets

    blind = "detector.segmentation.ground_clearance=100"
    metrics = tmp_path / "m.json"
    argv = ["run", "single_wall", "--steps", "4", "--quiet", "--metrics", str(metrics)]
    assert main([*argv, "--set", blind]) == 0
    m = json.loads(metrics.read_text())
    assert m["detection_recall"] == 0.0 and m["missed_no_candidate_steps"] == 4
    assert main(argv) == 0
    assert json.loads(metrics.read_text())["detection_recall"] == 1.0

    sets = parse_world_sets([blind, "detector.follow_in_part=true"])
    plan = plan_batch(["single_wall"], ["servo"], [0], steps=2, sets=sets)
    want = {"follow_in_part": True, "segmentation": {"ground_clearance": 100.0}}
    assert all(ep.world.detector == want for ep in plan.episodes)
