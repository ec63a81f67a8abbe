"""The command line end to end, in subprocesses, as a user runs it."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys

import pytest

from aerial_vantage.world.world_file import bundled_worlds


def cli(*args: str, cwd=None) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONHASHSEED": "0"}
    return subprocess.run(
        [sys.executable, "-m", "aerial_vantage", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        env=env,
        timeout=300,
    )


@pytest.mark.parametrize("world", sorted(bundled_worlds()))
def test_run_each_bundled_world_for_50_steps(world, tmp_path):
    m = tmp_path / "m.json"
    t = tmp_path / "t.csv"
    proc = cli("run", world, "--steps", "50", "--metrics", str(m), "--trajectory", str(t))
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.count("\n") == 1 and world in proc.stdout
    metrics = json.loads(m.read_text())
    assert metrics["world"] == world and metrics["tracker"] == "servo" and metrics["seed"] == 0
    assert metrics["steps"] == 50
    for key in (
        "visible_steps",
        "visible_fraction",
        "times_lost",
        "loss_lengths",
        "first_loss_step",
        "collisions",
        "max_tracker_altitude",
        "step_ms_median",
    ):
        assert key in metrics
    rows = list(csv.DictReader(t.open()))
    assert len(rows) == 50
    assert {"step", "tracker_pos_x", "target_pos_z", "visible", "command_x"} <= set(rows[0])
    assert sum(int(r["visible"]) for r in rows) == metrics["visible_steps"]


def test_worlds_lists_descriptions():
    proc = cli("worlds")
    assert proc.returncode == 0
    lines = proc.stdout.strip().splitlines()
    assert len(lines) == len(bundled_worlds())
    assert any(line.startswith("two_buildings") and len(line.split()) > 2 for line in lines)


@pytest.mark.parametrize("sub", ["run", "worlds", "inspect", "batch", "generate", "bench", "view"])
def test_help_on_every_subcommand(sub):
    proc = cli(sub, "--help")
    assert proc.returncode == 0 and "usage" in proc.stdout


def test_bad_world_file_is_one_line_exit_2_no_traceback(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(
        'name = "x"\n[tracker]\nstart = [0, 0, 5]\nmax_speed = "fast"\n'
        "[target]\nstart = [0, 5, 5]\nmax_speed = 1.0\nwaypoints = [[0, 6, 5]]\n"
    )
    proc = cli("run", str(bad), "--steps", "2")
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    err = proc.stderr.strip().splitlines()
    assert len(err) == 1 and "bad.toml" in err[0] and "max_speed" in err[0]


def test_unknown_world_name_lists_bundled_worlds():
    proc = cli("run", "no_such_world")
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert "two_buildings" in proc.stderr


def test_bad_arguments_exit_2(tmp_path):
    assert cli("run", "single_wall", "--steps", "0").returncode == 2
    assert cli("run", "single_wall", "--tracker", "nope").returncode == 2
    proc = cli(
        "run", "single_wall", "--steps", "2", "--metrics", str(tmp_path / "missing" / "m.json")
    )
    assert proc.returncode == 2 and "does not exist" in proc.stderr
    proc = cli("run", "single_wall", "--steps", "2", "--param", "no_such_param=1")
    assert (
        proc.returncode == 2 and "no_such_param" in proc.stderr and "Traceback" not in proc.stderr
    )


def test_module_and_console_script_agree():
    import shutil

    exe = shutil.which("aerial-vantage")
    assert exe is not None, "console script not installed"
    proc = subprocess.run([exe, "--version"], capture_output=True, text=True)
    assert proc.returncode == 0 and "aerial-vantage" in proc.stdout


def test_inspect_hands_perception_the_worlds_detector_labels(tmp_path, monkeypatch, capsys):
    """With the default detector the sweep's target rays are the range-only detector's, cued
    where ``--target`` places the target; with ``detector = "oracle"`` the simulator's."""
    import aerial_vantage.perception.detector as detector_module
    from aerial_vantage.cli import main
    from aerial_vantage.world.world_file import resolve_world

    calls = []
    real = detector_module.ClusterDetector.__call__

    def spy(self, scan, estimate, time):
        found = real(self, scan, estimate, time)
        calls.append((tuple(self.cue), bool(found.mask.any())))
        return found

    monkeypatch.setattr(detector_module.ClusterDetector, "__call__", spy)
    oracle = tmp_path / "oracle.toml"
    text = resolve_world("single_wall").read_text()
    assert "[sensor]" not in text
    oracle.write_text(text + '\n[sensor]\ndetector = "oracle"\n')
    pose = ["--pose", "0", "0", "4", "--target", "0", "6", "5"]
    assert main(["inspect", "single_wall", *pose]) == 0
    assert calls == [((0.0, 6.0, 5.0), True)] and "target detected" in capsys.readouterr().out
    assert main(["inspect", str(oracle), *pose]) == 0
    assert len(calls) == 1 and "target detected" in capsys.readouterr().out


def test_inspect_prints_planes_and_writes_json_and_recording(tmp_path):
    j = tmp_path / "scene.json"
    rec = tmp_path / "scene.rrd"
    proc = cli(
        "inspect",
        "single_wall",
        "--pose",
        "0",
        "0",
        "4",
        "--target",
        "0",
        "6",
        "5",
        "--json",
        str(j),
        "--record",
        str(rec),
    )
    assert proc.returncode == 0, proc.stderr
    assert "occlusion planes" in proc.stdout and "horizontal" in proc.stdout
    scene = json.loads(j.read_text())
    assert scene["target"]["detected"] is True
    top = [p for p in scene["planes"] if p["kind"] == "horizontal"]
    assert top and abs(top[0]["edge_start"][2] - 8.0) < 0.3  # the wall's top edge
    assert {
        "edge_start",
        "edge_end",
        "occlusion_vertices",
        "n_hat",
        "r_hat",
        "p_hat",
        "kind",
    } <= set(top[0])
    assert rec.stat().st_size > 0


def test_inspect_rejects_a_pose_inside_a_building():
    proc = cli("inspect", "two_buildings", "--pose", "0", "0", "5")
    assert proc.returncode == 2 and "--pose" in proc.stderr and "Traceback" not in proc.stderr


def test_lookout_option_is_for_the_stealth_tracker(tmp_path):
    m = tmp_path / "m.json"
    proc = cli(
        "run",
        "corridor",
        "--tracker",
        "stealth2d",
        "--lookout",
        "1.0",
        "--steps",
        "20",
        "--metrics",
        str(m),
    )
    assert proc.returncode == 0, proc.stderr
    assert json.loads(m.read_text())["tracker"] == "stealth2d"
    proc = cli("run", "corridor", "--tracker", "vantage2d", "--lookout", "1.0", "--steps", "2")
    assert proc.returncode == 2 and "--lookout" in proc.stderr and "Traceback" not in proc.stderr
    proc = cli("run", "corridor", "--tracker", "stealth2d", "--lookout", "-1", "--steps", "2")
    assert proc.returncode == 2 and "--lookout" in proc.stderr


def test_a_reader_that_stops_early_ends_the_command_quietly():
    # `aerial-vantage trackers | head -1`: the pipe is closed before the listing is written.
    proc = subprocess.Popen(
        [sys.executable, "-m", "aerial_vantage", "trackers"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert proc.stdout is not None and proc.stderr is not None
    proc.stdout.close()
    err = proc.stderr.read()
    assert proc.wait(timeout=120) == 141
    assert "Traceback" not in err and "BrokenPipeError" not in err, err
