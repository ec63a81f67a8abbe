"""Tracker parameters: --param and --sweep, the world file's per-tracker tables, the
listing of `aerial-vantage trackers`, and variants in a batch."""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from aerial_vantage.cli.trackers import describe_trackers
from aerial_vantage.errors import UserError, WorldFileError
from aerial_vantage.experiment import run_episode
from aerial_vantage.experiment.batch import plan_batch
from aerial_vantage.experiment.jobs import run_job
from aerial_vantage.experiment.parameters import (
    TrackerVariant,
    check_world_params,
    episode_params,
    parse_param_args,
    parse_sweeps,
    tracker_variants,
)
from aerial_vantage.tracking.params import tracker_parameters, unit_and_meaning
from aerial_vantage.tracking.registry import TRACKERS, tracker_class
from aerial_vantage.tracking.vantage3d import VantageParams
from aerial_vantage.world.world_file import load_world, parse_world
from aerial_vantage.world.world_writer import world_to_toml

WORLD = """
name = "tables"
steps = 20
[[walls]]
start = [-20.0, 12.0]
end = [20.0, 12.0]
[tracker]
start = [0.0, 0.0, 4.0]
max_speed = 3.0
clearance = 1.5
[tracker.params.vantage]
ground_clearance = 6.0
clearance = 2.0
[target]
start = [3.0, 7.0, 4.0]
max_speed = 2.0
waypoints = [[3.0, 10.0, 6.0], [8.0, 10.0, 6.0]]
"""
TABLE_TEXT = "[tracker.params.vantage]\nground_clearance = 6.0\nclearance = 2.0\n"
VANTAGE_TABLE = {"ground_clearance": 6.0, "clearance": 2.0}


@pytest.fixture
def tables_world(tmp_path: Path) -> Path:
    path = tmp_path / "tables.toml"
    path.write_text(WORLD)
    return path


def test_param_args_go_to_their_tracker_and_bare_keys_to_runs_one():
    got = parse_param_args(
        ["vantage.newton_steps=1", "servo.gain=2.5", "vantage.azimuth=gaussian"],
        ["vantage", "servo"],
    )
    assert got == {"vantage": {"newton_steps": 1, "azimuth": "gaussian"}, "servo": {"gain": 2.5}}
    assert parse_param_args(["sigma=0.5", "avoid=true"], ["vantage"], bare_to="vantage") == {
        "vantage": {"sigma": 0.5, "avoid": True}
    }
    for items, fragment in (
        (["sigma=0.5"], "expected TRACKER.KEY=VALUE"),
        (["sde.gain=1"], "tracker 'sde' is not run"),
        (["vantage.newton_steps"], "expected TRACKER.KEY=VALUE"),
        ([".gain=1"], "expected TRACKER.KEY=VALUE"),
    ):
        with pytest.raises(UserError, match=fragment):
            parse_param_args(items, ["vantage", "servo"])


def test_sweeps_make_one_named_variant_per_value_and_combination():
    sweeps = parse_sweeps(
        ["vantage.newton_steps=0,1,3", "vantage.sigma=0.2,0.4"], ["vantage", "servo"]
    )
    variants = tracker_variants(["vantage", "servo"], {"servo": {"gain": 2}}, sweeps)
    labels = [v.label for v in variants]
    assert labels == [
        "vantage[newton_steps=0,sigma=0.2]",
        "vantage[newton_steps=0,sigma=0.4]",
        "vantage[newton_steps=1,sigma=0.2]",
        "vantage[newton_steps=1,sigma=0.4]",
        "vantage[newton_steps=3,sigma=0.2]",
        "vantage[newton_steps=3,sigma=0.4]",
        "servo[gain=2]",
    ]
    assert variants[2].params_dict() == {"newton_steps": 1, "sigma": 0.2}
    assert TrackerVariant("vantage").label == "vantage"
    with pytest.raises(UserError, match="also set by --param"):
        tracker_variants(["vantage"], {"vantage": {"sigma": 1.0}}, sweeps)
    for item, fragment in (
        ("vantage.newton_steps=1,1", "listed twice"),
        ("newton_steps=1,2", "expected TRACKER.KEY=V1,V2"),
        ("vantage.newton_steps=", "expected TRACKER.KEY=V1,V2"),
    ):
        with pytest.raises(UserError, match=fragment):
            parse_sweeps([item], ["vantage"])


def test_world_tables_load_write_back_and_stack(tables_world: Path):
    world = load_world(str(tables_world))
    assert world.tracker.params == {"clearance": 1.5}
    assert world.tracker.tracker_params == {"vantage": VANTAGE_TABLE}
    assert parse_world(tomllib.loads(world_to_toml(world)), world.source) == world
    assert episode_params(world, "vantage") == {"clearance": 2.0, "ground_clearance": 6.0}
    assert episode_params(world, "servo") == {"clearance": 1.5}
    assert episode_params(world, "vantage", {"clearance": 3.0})["clearance"] == 3.0


def test_a_world_table_reaches_only_its_tracker(tables_world: Path):
    from_table = run_episode(str(tables_world), "vantage", steps=6, seed=1)
    plain = dataclasses.replace(
        load_world(str(tables_world)),
        tracker=dataclasses.replace(load_world(str(tables_world)).tracker, tracker_params={}),
    )
    by_hand = run_episode(
        plain,
        "vantage",
        steps=6,
        seed=1,
        tracker_params={"ground_clearance": 6.0, "clearance": 2.0},
    )
    default = run_episode(plain, "vantage", steps=6, seed=1)
    np.testing.assert_array_equal(from_table.array("command"), by_hand.array("command"))
    assert not np.array_equal(from_table.array("command"), default.array("command"))
    # the vantage table is not servo's
    assert run_episode(str(tables_world), "servo", steps=2, seed=1).metrics["steps"] == 2


@pytest.mark.parametrize(
    ("table", "fragment"),
    [
        ("[tracker.params.vantage]\nnewton_step = 1\n", "params.vantage.newton_step: unknown"),
        ("[tracker.params.vantag]\nsigma = 1\n", "tracker.params.vantag: unknown tracker"),
        ("[tracker.params.vantage]\nsigma = [1, 2]\n", "tracker.params.vantage.sigma: expected"),
    ],
)
def test_bad_world_tables_name_file_and_table(tmp_path: Path, table: str, fragment: str):
    text = WORLD.replace(
        "[tracker.params.vantage]\nground_clearance = 6.0\nclearance = 2.0\n", table
    )
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(WorldFileError) as err:
        check_world_params(load_world(str(path)), ["vantage"])
    assert str(err.value).startswith(str(path)) and fragment in str(err.value)


def test_a_shared_key_one_tracker_lacks_points_to_the_tables(tmp_path: Path):
    path = tmp_path / "shared.toml"
    path.write_text(WORLD.replace("clearance = 1.5", "newton_steps = 3"))
    world = load_world(str(path))
    check_world_params(world, ["vantage"])
    with pytest.raises(WorldFileError, match=r"tracker.newton_steps: .*'servo'.*params"):
        check_world_params(world, ["servo"])


def test_every_builtin_parameter_is_listed_with_default_and_meaning():
    for name in TRACKERS:
        params = tracker_parameters(tracker_class(name))
        assert params, name
        for p in params:
            assert p.meaning, f"{name}.{p.name} has no docstring"
    vantage = {p.name: p for p in tracker_parameters(tracker_class("vantage"))}
    assert set(vantage) == {f.name for f in dataclasses.fields(VantageParams)}
    assert vantage["newton_steps"].default == 3 and vantage["newton_steps"].unit == ""
    assert vantage["delta"].unit == "m" and vantage["horizon"].unit == "s"
    assert vantage["sigma"].unit == "rad" and vantage["clearance"].unit == "m"
    assert unit_and_meaning("Gap-zone half-width δ (m), eq. 3.21.") == (
        "m",
        "Gap-zone half-width δ, eq. 3.21",
    )
    assert unit_and_meaning("Lowest allowed altitude (m above z = 0).") == (
        "m",
        "Lowest allowed altitude (m above z = 0)",
    )
    lines = describe_trackers()
    assert any(line.startswith("vantage (3-D: ") for line in lines)
    assert any(line.split()[:3] == ["newton_steps", "3", "-"] for line in lines)


def test_trackers_command_prints_every_tracker():
    proc = subprocess.run(
        [sys.executable, "-m", "aerial_vantage", "trackers"],
        capture_output=True,
        text=True,
        timeout=120,
        env=dict(os.environ),
    )
    assert proc.returncode == 0, proc.stderr
    heads = [line.split()[0] for line in proc.stdout.splitlines() if not line.startswith(" ")]
    assert set(TRACKERS) <= set(heads)


def test_a_swept_variant_runs_with_its_values(tables_world: Path):
    variants = tracker_variants(
        ["vantage"], None, parse_sweeps(["vantage.newton_steps=1,2"], ["vantage"])
    )
    plan = plan_batch([str(tables_world)], [], [0], steps=4, variants=variants)
    assert plan.trackers == ("vantage[newton_steps=1]", "vantage[newton_steps=2]")
    row = run_job(plan.episodes[0])
    assert row["status"] == "ok" and row["tracker"] == "vantage[newton_steps=1]"
    ref = run_episode(
        str(tables_world), "vantage", steps=4, seed=0, tracker_params={"newton_steps": 1}
    )
    assert row["visible_steps"] == ref.metrics["visible_steps"]
    bad = tracker_variants(["vantage"], {"vantage": {"newton_stepz": 1}})
    with pytest.raises(UserError, match="unknown parameter 'newton_stepz'"):
        plan_batch([str(tables_world)], [], [0], steps=4, variants=bad)


def test_a_bad_value_in_a_tracker_table_names_that_table(tmp_path: Path):
    path = tmp_path / "bad_value.toml"
    path.write_text(WORLD.replace("ground_clearance = 6.0", "ground_clearance = -1.0"))
    proc = subprocess.run(
        [sys.executable, "-m", "aerial_vantage", "run", str(path), "--tracker", "vantage"],
        capture_output=True,
        text=True,
        timeout=120,
        env=dict(os.environ),
    )
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr
    assert f"{path}: tracker.params.vantage.ground_clearance: " in lines[0]
