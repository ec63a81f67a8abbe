"""The benchmark suite: ``aerial-vantage bench --quick`` runs end to end (numbers are not
asserted, only their presence and sign), its synthetic scenes are well-formed, and the
laser's ``backend="auto"`` picks Embree only for large cities."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from aerial_vantage.config import BuildingConfig
from aerial_vantage.experiment.bench import (
    PLANE_COUNTS,
    BenchSettings,
    bench_city_scaling,
    bench_control,
    scaling_world,
)
from aerial_vantage.experiment.bench_compare import compare, format_comparison, load_baseline
from aerial_vantage.experiment.bench_scenes import moving_target_scenes, synthetic_scene
from aerial_vantage.sim.simulation import Simulation, choose_backend
from aerial_vantage.world.world_file import load_world


def test_bench_quick_runs_and_writes_json(tmp_path: Path) -> None:
    path = tmp_path / "bench.json"
    proc = subprocess.run(
        [sys.executable, "-m", "aerial_vantage", "bench", "--quick", "--save", str(path)],
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "PYTHONHASHSEED": "0"},
    )
    assert proc.returncode == 0, proc.stderr
    for fragment in (
        "Mrays/s",
        "perception",
        "servo ms per step",
        "real-time factor",
        "city size",
        "--record",
    ):
        assert fragment in proc.stdout
    r = json.loads(path.read_text())
    m = r["machine"]
    assert m["cpu"] and m["usable_cores"] >= 1 and m["mujoco"] and m["numpy"] == np.__version__
    assert m["reference_ms"]["start"] > 0 and m["reference_ms"]["end"] > 0
    assert "reference workload ms" in proc.stdout
    for backend in ("prism", "mujoco"):
        assert r["laser"][backend]["rays"] == 360 * 91 and r["laser"][backend]["mrays_per_s"] > 0
    assert r["perception"]["ms_per_scan"] > 0
    assert r["perception"]["detector_ms_per_scan"] > 0
    assert "cluster detector ms per scan" in proc.stdout
    assert set(r["trackers"]["servo"]) == {str(n) for n in PLANE_COUNTS}
    assert all(ms > 0 for ms in r["trackers"]["servo"].values())
    servo = r["control"]["servo"]
    assert servo["step_ms"] > 0 and servo["steps"] == 10 and servo["real_time_factor"] > 0
    assert servo["runs"] == 1 and r["control"]["reference_ms"] > 0
    sc = r["city_scaling"]
    assert [x["buildings"] for x in sc["mujoco"]] == [100, 1024, 3025]
    assert sc["auto"] == ["prism"] * 3 and "auto sweep" in proc.stdout
    assert sc["auto_sweep_ms"] == [x["sweep_ms"] for x in sc["prism"]]
    rec = r["recording"]
    assert rec["runs"] == 1 and rec["steps"] == 10 and rec["bytes_per_step"] > 0
    assert rec["recorded_ms_per_step"] > 0 and rec["plain_ms_per_step"] > 0
    # the saved run is a baseline: against itself every stage is 1x, as measured and normalised
    rows = compare(r, load_baseline(path))
    stages = {row.stage for row in rows}
    assert {"perception per scan", "control vantage step", "laser prism sweep"} <= stages
    assert "tracker vantage 50 planes" in stages and "recording extra per step" in stages
    assert all(row.ratio == 1.0 and row.normalised == 1.0 for row in rows)


def _run(stage_ms: float, reference: float) -> dict:
    return {
        "world": "urban_blocks",
        "settings": {"quick": False},
        "machine": {"cpu": "test", "reference_ms": {"start": reference, "end": reference}},
        "perception": {"ms_per_scan": stage_ms},
        "control": {"reference_ms": reference, "vantage": {"step_ms": 2 * stage_ms}},
    }


def test_compare_normalises_by_the_reference_workload() -> None:
    # twice as slow, on a machine that is itself twice as slow: the code did not change
    rows = {r.stage: r for r in compare(_run(6.0, 2.0), _run(3.0, 1.0))}
    assert rows["perception per scan"].ratio == 2.0
    assert rows["perception per scan"].normalised == 1.0
    assert rows["control vantage step"].normalised == 1.0
    # twice as slow on a machine as fast as before: flagged
    rows_list = compare(_run(6.0, 1.0), _run(3.0, 1.0))
    assert all(r.normalised == 2.0 for r in rows_list)
    text = format_comparison(rows_list, _run(6.0, 1.0), _run(3.0, 1.0), "base.json")
    assert "2 of 2 stages slower than 1.15x" in text and text.count("slower") == 3
    quick = {**_run(6.0, 1.0), "settings": {"quick": True}}
    assert "settings differ: quick False -> True" in format_comparison(
        rows_list, quick, _run(3.0, 1.0), "base.json"
    )
    # a saved baseline's tuples come back from JSON as lists: the same settings
    blocks_now = {**_run(6.0, 1.0), "settings": {"quick": False, "city_blocks": (10, 32)}}
    blocks_saved = {**_run(3.0, 1.0), "settings": {"quick": False, "city_blocks": [10, 32]}}
    assert "differ" not in format_comparison(rows_list, blocks_now, blocks_saved, "base.json")


@pytest.mark.parametrize(
    ("content", "fragment"),
    [(None, "is not a file"), ("{", "not valid JSON"), ("{}", "holds no bench stages")],
)
def test_bench_compare_refuses_a_bad_baseline_before_timing(
    content, fragment, tmp_path: Path, capsys
) -> None:
    from aerial_vantage.cli import main

    path = tmp_path / "base.json"
    if content is not None:
        path.write_text(content)
    assert main(["bench", "--quick", "--compare", str(path)]) == 2
    err = capsys.readouterr().err
    assert "--compare" in err and fragment in err and len(err.strip().splitlines()) == 1


def test_control_step_pools_the_steps_of_alternating_runs() -> None:
    world = load_world("single_wall")
    c = bench_control(world, BenchSettings(control_steps=4, control_runs=2, repeats=2))
    for name in ("vantage", "servo"):
        x = c[name]
        assert x["runs"] == 2 and x["steps"] == 4 and len(x["run_step_ms"]) == 2
        assert x["step_ms"] > 0 and all(ms > 0 for ms in x["run_step_ms"])
        assert x["step_ms"] >= x["sense_ms"] and x["real_time_factor"] > 0
    assert c["ratio_vantage_servo"] == c["vantage"]["step_ms"] / c["servo"]["step_ms"]


def test_city_scaling_takes_the_sizes_asked_for() -> None:
    sc = bench_city_scaling(BenchSettings(city_blocks=(2, 3), city_repeats=1))
    for backend in ("prism", "mujoco", "embree"):
        assert [x["buildings"] for x in sc[backend]] == [4, 9]
    assert sc["auto"] == ["prism", "prism"]
    assert sc["auto_sweep_ms"] == [x["sweep_ms"] for x in sc["prism"]]
    assert sc["auto_ratio_largest_smallest"] == sc["prism_ratio_largest_smallest"]


@pytest.mark.parametrize("text", ["", "10,x", "0", "10,-3", "1.5"])
def test_bench_rejects_bad_city_blocks(text: str, capsys) -> None:
    from aerial_vantage.cli import main

    assert main(["bench", "--quick", "--city-blocks", text]) == 2
    err = capsys.readouterr().err
    assert "--city-blocks" in err and "positive integers" in err and "Traceback" not in err


def test_bench_rejects_a_bad_json_path(tmp_path: Path, capsys) -> None:
    from aerial_vantage.cli import main

    assert main(["bench", "--quick", "--json", str(tmp_path / "x.txt")]) == 2
    assert ".json" in capsys.readouterr().err


def test_moving_target_scenes_step_the_target_along_its_velocity() -> None:
    scene = synthetic_scene(10, np.random.default_rng(0), max_range=60.0)
    steps = moving_target_scenes(scene, 4, 0.1)
    q = np.array([s.target.position for s in steps])
    np.testing.assert_allclose(np.diff(q, axis=0), 0.1 * np.tile(scene.target.velocity, (3, 1)))
    np.testing.assert_array_equal(q[0], scene.target.position)
    assert all(s.planes is scene.planes for s in steps)  # the city does not move


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 60), st.integers(0, 2**32 - 1))
def test_synthetic_planes_are_well_formed(n: int, seed: int) -> None:
    scene = synthetic_scene(n, np.random.default_rng(seed), max_range=60.0)
    p = scene.planes
    o = p.origin
    assert len(p) == n and p.kind.dtype == np.int8 and p.support.dtype == np.int32
    for v in (p.r_hat, p.n_hat, p.p_hat):
        np.testing.assert_allclose(np.linalg.norm(v, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(np.einsum("ij,ij->i", p.r_hat, p.p_hat), 0.0, atol=1e-12)
    np.testing.assert_allclose(np.einsum("ij,ij->i", p.n_hat, p.p_hat), 0.0, atol=1e-12)
    # The plane G contains the sensor and B_e; the target lies on the visible side (e >= 0).
    for q in (p.edge_start, p.edge_end, p.far_start, p.far_end):
        np.testing.assert_allclose(np.einsum("ij,ij->i", q - o, p.n_hat), 0.0, atol=1e-9)
    assert np.all((scene.target.position - o) @ p.n_hat.T >= 0)
    np.testing.assert_allclose(np.linalg.norm(p.far_start - o, axis=1), 60.0)
    # r_hat points from the tracker to the foot of the perpendicular on B_e's line.
    along = np.einsum("ij,ij->i", p.edge_start - o, p.r_hat)
    assert np.all(along > 0)


def _city(n: int):
    world = load_world("single_wall")
    boxes = tuple(
        BuildingConfig(center=(200.0 + 5 * k, 200.0), size=(1.0, 1.0, 2.0)) for k in range(n)
    )
    return dataclasses.replace(world, buildings=boxes, walls=())


def test_auto_backend_is_the_prism_caster_at_every_city_size() -> None:
    """Every world's static city is upright boxes: auto casts it analytically, from one
    building to a city past Embree's old crossover; an explicit name is kept."""
    for n in (1, 32_761):
        assert choose_backend(_city(n)) == "prism"
    assert choose_backend(load_world("urban_blocks")) == "prism"
    assert choose_backend(load_world("maze")) == "prism"
    assert choose_backend(_city(1), "embree") == "embree"
    assert choose_backend(_city(32_761), "mujoco") == "mujoco"
    # The Simulation's default is that choice, and gives the explicit backend's scan exactly.
    world = scaling_world(10)
    auto, explicit = Simulation(world), Simulation(world, backend="prism")
    assert auto.backend == "prism"
    np.testing.assert_array_equal(auto.sweep().ranges, explicit.sweep().ranges)
