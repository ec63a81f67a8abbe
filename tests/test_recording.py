"""Recordings read back with rerun's own readers: ``rerun rrd verify`` / ``rerun rrd print``
(the CLI) and ``rerun.chunk.RrdReader`` (via :func:`read_recording`): the blueprint, every
entity path, the events at the steps they happened, the size bound, and what the trackers
thought."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys

import numpy as np
import pytest
from rerun.chunk import RrdReader

from aerial_vantage.experiment import run_episode
from aerial_vantage.recording import RerunRecorder
from aerial_vantage.recording.events import DOMINANT_PLANE, EVENT_KINDS
from aerial_vantage.recording.readback import read_recording
from aerial_vantage.tracking import TrackerOutput
from aerial_vantage.tracking.terms import TrackerTerms

SIZE_LIMIT = 50_000_000
"""Bytes: a 500-step urban_blocks recording at the default detail stays below this."""


def rerun_cli(*args: str) -> subprocess.CompletedProcess:
    exe = shutil.which("rerun")
    assert exe is not None, "the rerun CLI ships with rerun-sdk and must be on PATH"
    env = {**os.environ, "RERUN_ANALYTICS": "0"}
    return subprocess.run([exe, *args], capture_output=True, text=True, timeout=120, env=env)


class Spy:
    """An observer that keeps each step's tracker terms."""

    def __init__(self) -> None:
        self.terms: list[TrackerTerms] = []

    def start(self, world, info) -> None:
        self.terms = []

    def step(self, record, scan, scene, output) -> None:
        self.terms.append(output.terms)

    def finish(self, result) -> None:
        pass


@pytest.fixture(scope="module")
def long_run(tmp_path_factory):
    """500 steps of urban_blocks with the servo tracker and point dynamics (about 20 s)."""
    path = tmp_path_factory.mktemp("rec") / "urban_blocks.rrd"
    recorder = RerunRecorder(path)
    result = run_episode(
        "urban_blocks", "servo", steps=500, seed=0, dynamics="point", observers=[recorder]
    )
    return path, result, recorder, read_recording(path)


@pytest.fixture(scope="module")
def vantage_run(tmp_path_factory):
    path = tmp_path_factory.mktemp("rec") / "vantage.rrd"
    spy = Spy()
    result = run_episode(
        "urban_blocks",
        "vantage",
        steps=25,
        seed=0,
        dynamics="point",
        observers=[RerunRecorder(path, detail="full"), spy],
    )
    return result, spy, read_recording(path)


def test_size_of_a_500_step_urban_blocks_recording(long_run):
    path, result, _, _ = long_run
    assert result.metrics["steps"] == 500
    size = path.stat().st_size
    print(f"500-step urban_blocks recording: {size / 1e6:.1f} MB")
    assert size < SIZE_LIMIT


def test_recording_verifies(long_run):
    proc = rerun_cli("rrd", "verify", str(long_run[0]))
    assert proc.returncode == 0
    assert "1 file verified" in proc.stdout + proc.stderr


def test_default_blueprint(long_run):
    path, _, _, contents = long_run
    views = {(v.kind, v.name): v.origin for v in contents.views}
    assert views[("3D", "city (3-D)")] in ("world", "/world")
    assert views[("3D", "plan view (top)")] in ("top", "/top")
    for name in ("visible + events", "risk Φ (s)", "SDE (m)", "altitude (m)", "speed (m/s)"):
        assert ("TimeSeries", name) in views, name
    assert ("TextLog", "events") in views
    assert ("StateTimeline", "target / tracker mode") in views
    out = rerun_cli("rrd", "print", str(path)).stdout
    assert "BlueprintActivationCommand" in out and "make_default: true" in out


def test_every_entity_path(long_run):
    _, _, _, c = long_run
    expected = {
        "/world/city": "Boxes3D:half_sizes",
        "/world/tracker": "Points3D:positions",
        "/world/target": "Points3D:positions",
        "/world/tracker/trail": "LineStrips3D:strips",
        "/world/target/trail": "LineStrips3D:strips",
        "/world/tracker/laser": "Points3D:positions",
        "/world/line_of_sight": "LineStrips3D:strips",
        "/world/perception/planes": "Mesh3D:vertex_positions",
        "/world/perception/obstacle_edges": "LineStrips3D:strips",
        "/world/target_estimate": "Points3D:positions",
        "/world/tracker/command": "Arrows3D:vectors",
        "/top/city": "LineStrips3D:strips",
        "/top/tracker": "Points3D:positions",
        "/top/target/trail": "LineStrips3D:strips",
        "/metrics/visible": "Scalars:scalars",
        "/metrics/sde": "Scalars:scalars",
        "/metrics/altitude/tracker": "Scalars:scalars",
        "/metrics/speed/tracker": "Scalars:scalars",
        "/metrics/speed/target": "Scalars:scalars",
        "/states/target": "StateChange:state",
        "/states/tracker_mode": "StateChange:state",
        "/log": "TextLog:text",
    }
    for entity, column in expected.items():
        assert column in c.components.get(entity, set()), entity
    assert {"/world/city", "/top/city"} <= c.static
    # Once per step: helicopters, laser and series; the trails every 10th step at low detail.
    assert c.steps["/world/tracker"] == list(range(500))
    assert c.steps["/world/tracker/laser"] == list(range(500))
    assert c.steps["/world/tracker/trail"] == list(range(0, 500, 10))
    for kind in EVENT_KINDS:
        assert "SeriesPoints:markers" in c.components[f"/events/{kind}"], kind


def transitions(values: list) -> list[int]:
    return [k for k in range(1, len(values)) if values[k] != values[k - 1]]


def test_events_at_the_right_steps(long_run):
    _, result, recorder, c = long_run
    visible = [r.visible for r in result.records]
    mode = [r.mode for r in result.records]
    lost = [k for k in transitions(visible) if not visible[k]]
    regained = [k for k in transitions(visible) if visible[k]]
    started = [k for k in transitions(mode) if mode[k] == "recover"]
    ended = [k for k in transitions(mode) if mode[k - 1] == "recover"]
    collisions = [r.step for r in result.records if r.collision]
    assert len(lost) == result.metrics["times_lost"] >= 1
    expected = {
        "target_lost": lost,
        "target_regained": regained,
        "recovery_started": started,
        "recovery_ended": ended,
        "collision": collisions,
    }
    logged = {kind: sorted(e.step for e in recorder.events if e.kind == kind) for kind in expected}
    assert logged == expected
    # Read back: the text log and the marker entities carry them at the same steps.
    for kind, steps in expected.items():
        assert c.steps.get(f"/events/{kind}", []) == steps, kind
        words = kind.replace("_", " ")
        assert sorted(line.step for line in c.logs if f" s): {words}" in line.text) == steps, kind
    levels = {
        line.text.split(": ", 1)[1].split(" (")[0]: line.level
        for line in c.logs
        if line.step is not None
    }
    assert levels.get("target lost") == "WARN"
    assert c.logs[0].step is None and c.logs[0].text.startswith(
        "episode: world urban_blocks, tracker servo"
    )
    # The visibility lane changes exactly at the transitions (and starts at step 0).
    assert c.steps["/states/target"] == [0, *transitions(visible)]


def test_what_the_3d_tracker_thought(vantage_run):
    result, spy, c = vantage_run
    dominant = [k for k, t in enumerate(spy.terms) if t.dominant >= 0]
    assert dominant, "the vantage tracker found no dominant plane in 25 steps"
    for part in ("D_N", "D_L", "D_R", "D_V"):
        entity = f"/world/thought/danger_zone/{part}"
        assert "Mesh3D:vertex_positions" in c.components[entity], part
        assert "LineStrips3D:strips" in c.components[f"{entity}/wire"], part
        assert set(dominant) <= set(c.steps[entity]), part
    assert set(dominant) <= set(c.steps["/world/thought/components"])
    assert "Arrows3D:labels" in c.components["/world/thought/components"]
    assert "Arrows3D:vectors" in c.components["/world/thought/v_star"]
    assert set(dominant) <= set(c.steps["/world/thought/dominant_edge"])
    assert "Arrows3D:vectors" in c.components["/world/thought/plane_actions"]  # full detail
    new = [e.step for e in c.logs if e.step is not None and "new dominant plane" in e.text]
    assert new and new[0] == dominant[0]
    assert c.steps[f"/events/{DOMINANT_PLANE}"] == new
    assert c.logs[0].text.endswith("record detail full")
    # A 3-D run logs nothing of the planar slice.
    assert not any(e.startswith(("/world/planar", "/top/planar")) for e in c.entities())
    assert result.tracker == "vantage"


@pytest.mark.parametrize(
    ("world", "tracker", "entities"),
    [
        (
            "corridor",
            "vantage2d",
            ("visibility", "gaps", "danger_zone/D_N", "danger_zone/D_R", "heading_probability"),
        ),
        (
            "room_with_exit",
            "stealth2d",
            ("visibility", "gaps", "stealth/v_prime", "stealth/lookout", "stealth/stealth_edges"),
        ),
    ],
)
def test_what_the_planar_trackers_thought(tmp_path, world, tracker, entities):
    path = tmp_path / "planar.rrd"
    run_episode(world, tracker, steps=12, seed=0, observers=[RerunRecorder(path)])
    c = read_recording(path)
    for name in entities:
        for root in ("/world/planar", "/top/planar"):
            assert "LineStrips3D:strips" in c.components.get(f"{root}/{name}", set()), (
                f"{root}/{name}"
            )
    if tracker == "stealth2d":
        assert "StateChange:state" in c.components["/states/stealth"]
    assert not any(e.startswith("/world/thought") for e in c.entities())


def test_record_detail_from_the_command_line(tmp_path):
    path = tmp_path / "full.rrd"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "aerial_vantage",
            "run",
            "two_buildings",
            "--steps",
            "6",
            "--record",
            str(path),
            "--record-detail",
            "full",
            "--quiet",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    c = read_recording(path)
    assert c.logs[0].text.endswith("record detail full")
    assert c.steps["/world/tracker/trail"] == [0, 2, 4]  # every 2nd step at full detail
    bad = subprocess.run(
        [sys.executable, "-m", "aerial_vantage", "run", "two_buildings", "--record-detail", "max"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert bad.returncode == 2 and "--record-detail" in bad.stderr
    with pytest.raises(ValueError, match="detail"):
        RerunRecorder(path, detail="max")


def test_laser_points_are_downsampled(long_run):
    path, _, _, _ = long_run
    stream = (
        RrdReader(path)
        .stream()
        .filter(content="/world/tracker/laser", components="Points3D:positions")
    )
    counts = [
        len(row)
        for chunk in stream
        for row in chunk.to_record_batch().column("Points3D:positions").to_pylist()
    ]
    assert len(counts) == 500
    # A 360 x 91 = 32,760-ray scan, voxelised to 1.5 m: a few thousand points at most.
    assert 100 < max(counts) < 32_760 / 8


class Plain:
    """A user's tracker that gives only a velocity (no terms, no diagnostics)."""

    name, planar = "plain", False

    def reset(self) -> None:
        pass

    def act(self, scene, dt):
        return TrackerOutput(np.array([0.5, 0.0, 0.0]))


def test_a_tracker_without_terms_records_nan_risk_and_no_thought(tmp_path):
    path = tmp_path / "plain.rrd"
    result = run_episode(
        "two_buildings", Plain(), steps=5, dynamics="point", observers=[RerunRecorder(path)]
    )
    assert all(np.isnan(r.risk) and np.isnan(r.sde) for r in result.records)
    assert rerun_cli("rrd", "verify", str(path)).returncode == 0
