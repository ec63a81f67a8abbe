"""Recordings say what they are: world, tracker, seed, parameters, version and the final
metrics as rerun recording properties, read back by `aerial-vantage view --info`."""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys

from aerial_vantage import __version__
from aerial_vantage.experiment import run_episode
from aerial_vantage.recording import RerunRecorder
from aerial_vantage.recording.properties import read_properties
from aerial_vantage.tracking.vantage3d import VantageParams


def test_a_recording_carries_its_episode_parameters_and_metrics(tmp_path):
    path = tmp_path / "r.rrd"
    recorder = RerunRecorder(path)
    result = run_episode(
        "single_wall",
        "vantage",
        steps=4,
        seed=5,
        tracker_params={"newton_steps": 1},
        observers=[recorder],
    )
    recorder.close()
    props = read_properties(path)
    assert props["name"] == "single_wall / vantage / seed 5"
    episode = props["episode"]
    assert (episode["world"], episode["tracker"], episode["seed"]) == ("single_wall", "vantage", 5)
    assert episode["steps"] == 4 and episode["version"] == __version__
    assert episode["world_source"].endswith("single_wall.toml")
    params = props["tracker_params"]
    assert set(params) == {f.name for f in dataclasses.fields(VantageParams)}
    assert params["newton_steps"] == 1 and params["azimuth"] == "uniform"
    expected = {k: v for k, v in result.metrics.items() if v is not None and v != []}
    assert props["metrics"] == expected


def test_view_info_prints_the_properties(tmp_path):
    path = tmp_path / "r.rrd"
    env = dict(os.environ)
    run = [sys.executable, "-m", "aerial_vantage"]
    proc = subprocess.run(
        [*run, "run", "single_wall", "--steps", "3", "--record", str(path)],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    proc = subprocess.run(
        [*run, "view", str(path), "--info"], capture_output=True, text=True, env=env, timeout=120
    )
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert lines[0] == "recording: single_wall / servo / seed 0"
    assert "  tracker = servo" in lines and "  steps = 3" in lines
    assert "  standoff = 6.0" in lines  # a servo parameter, at its default
    assert "  steps = 3" in lines[lines.index("metrics:") :]
    missing = subprocess.run(
        [*run, "view", str(tmp_path / "none.rrd"), "--info"], capture_output=True, text=True
    )
    assert missing.returncode == 2 and "does not exist" in missing.stderr
