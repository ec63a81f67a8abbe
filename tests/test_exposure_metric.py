"""The stealth metric of chapter 4 from ground truth: ``los``, ``exposure_depth`` and
``exposed`` per step, ``los_steps`` / ``exposed_steps`` / ``exposure_slack`` per episode."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from aerial_vantage.experiment import run_episode
from aerial_vantage.experiment.episode import tracker_context, tracker_exposure_slack
from aerial_vantage.experiment.metrics import StepRecord, episode_metrics, is_exposed
from aerial_vantage.sim import Simulation, state
from aerial_vantage.sim.exposure import LocalOccluders, Occluders, exposure_depth
from aerial_vantage.tracking import make_tracker
from aerial_vantage.tracking.planar.stealth import DEFAULT_LOOKOUT_TIME
from aerial_vantage.world.world_file import load_world


def test_exposed_is_line_of_sight_deeper_than_the_slack():
    assert is_exposed(True, 0.3, 0.2)
    assert not is_exposed(True, 0.2, 0.2)  # at the slack: it can still leave within Δt
    assert not is_exposed(True, 0.0, 0.2)
    assert not is_exposed(False, 0.3, 0.2)
    assert is_exposed(True, math.nan, 0.2)  # no planar slice: every line of sight counts
    assert not is_exposed(False, math.nan, 0.2)
    assert is_exposed(True, math.inf, 0.2)  # a closed room: no way out of sight


def record(step: int, los: bool, depth: float, exposed: bool) -> StepRecord:
    zero = (0.0, 0.0, 0.0)
    return StepRecord(
        step, 0.1 * step, zero, zero, zero, zero, zero, los, los, los, False,
        los, depth, exposed, "track", math.nan, math.nan, 0, 0.0, 0.0, 0.0,
    )  # fmt: skip


def test_episode_metrics_count_both_exposures():
    recs = [record(0, True, 0.5, True), record(1, True, 0.1, False), record(2, False, 0.0, False)]
    m = episode_metrics(recs, exposure_slack=0.2)
    assert (m["los_steps"], m["exposed_steps"], m["exposure_slack"]) == (2, 1, 0.2)
    assert episode_metrics([])["exposure_slack"] is None


def test_the_slack_is_the_lookout_distance_or_v_dt():
    world = load_world("corridor")
    ctx = tracker_context(world, world.sensor)
    v, dt = world.tracker.max_speed, world.dt
    lookout_dt = DEFAULT_LOOKOUT_TIME  # Δt of L = V Δt, not the control period dt
    assert tracker_exposure_slack(make_tracker("stealth2d", ctx, {"lookout": 1.5}), v, dt) == 1.5
    assert tracker_exposure_slack(make_tracker("stealth2d", ctx), v, dt) == pytest.approx(
        v * lookout_dt
    )
    assert tracker_exposure_slack(make_tracker("vantage2d", ctx), v, dt) == pytest.approx(
        v * lookout_dt
    )


@pytest.fixture(scope="module")
def corridor_sim():
    return Simulation(load_world("corridor"), seed=0, dynamics="point")


@pytest.mark.parametrize(
    ("tracker", "target", "depth"),
    [
        # beside the block's south-east corner (10, -2.5), which the target at (13.5, 0) sees
        # past: the way out of sight starts at the corner itself
        ((10.8, -3.5), (13.5, 0.0), math.sqrt(0.8**2 + 1.0**2)),
        # 0.5 m to the seen side (5, -7) of the line of sight (-7, -5) past the corner
        ((10.0 - 7 * 0.2 + 5 * 0.5 / math.sqrt(74), -2.5 - 5 * 0.2 - 7 * 0.5 / math.sqrt(74)),
         (13.5, 0.0), 0.5),
        # behind the block
        ((0.0, -4.0), (0.0, 4.0), 0.0),
    ],
)  # fmt: skip
def test_simulation_exposure_depth_on_the_true_footprints(corridor_sim, tracker, target, depth):
    sim = corridor_sim
    sim.place(tracker=(*tracker, 1.5), target=(*target, 1.5))
    assert sim.tracker_exposure_depth() == pytest.approx(depth, abs=1e-9)
    assert sim.tracker_los() == (depth > 0.0)


def test_simulation_exposure_depth_is_nan_without_a_planar_slice():
    sim = Simulation(load_world("two_buildings"), seed=0, dynamics="point")
    assert math.isnan(sim.tracker_exposure_depth())


@pytest.mark.parametrize("tracker", ["vantage2d", "stealth2d"])
def test_episode_records_carry_the_metric(tracker):
    r = run_episode("corridor", tracker, steps=30, seed=0, dynamics="point")
    los, depth, exposed = r.array("los"), r.array("exposure_depth"), r.array("exposed")
    slack = r.metrics["exposure_slack"]
    assert slack == pytest.approx(2.0 * DEFAULT_LOOKOUT_TIME)  # V Δt: the stealth default L
    assert np.all(exposed == (los & (depth > slack)))
    assert np.all((depth > 0) <= los)  # deep only where the target sees the tracker
    assert r.metrics["los_steps"] == int(los.sum())
    assert r.metrics["exposed_steps"] == int(exposed.sum()) <= r.metrics["los_steps"]


@pytest.mark.parametrize("tracker", ["vantage2d", "stealth2d"])
def test_a_common_exposure_slack_judges_every_tracker(tracker):
    own = run_episode("corridor", tracker, steps=30, seed=0, dynamics="point")
    r = run_episode("corridor", tracker, steps=30, seed=0, dynamics="point", exposure_slack=0.05)
    assert r.metrics["exposure_slack"] == 0.05
    los, depth = r.array("los"), r.array("exposure_depth")
    np.testing.assert_array_equal(r.array("exposed"), los & (depth > 0.05))
    # only the metric changes: the tracker (the stealth tracker's own L included) flies the
    # same trajectory
    np.testing.assert_array_equal(r.array("tracker_pos"), own.array("tracker_pos"))
    assert r.metrics["exposed_steps"] >= own.metrics["exposed_steps"]


def test_episode_on_a_3d_world_counts_every_line_of_sight():
    world = load_world("two_buildings")
    r = run_episode(replace(world, steps=10), "servo", seed=0, dynamics="point")
    assert np.all(np.isnan(r.array("exposure_depth")))
    np.testing.assert_array_equal(r.array("exposed"), r.array("los"))


def _scattered_footprints(n: int, side: float, seed: int) -> np.ndarray:
    """Boxes scattered over a square: overlapping, rotated, some sharing an edge."""
    import shapely.affinity
    from shapely.geometry import box

    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        (x, y), (a, b) = rng.uniform(0, side, 2), rng.uniform(2, 12, 2)
        p = box(x - a / 2, y - b / 2, x + a / 2, y + b / 2)
        if i % 3 == 0:
            p = shapely.affinity.rotate(p, rng.uniform(0, 90), origin="centroid")
        if i % 7 == 0:
            out.append(box(x + a / 2, y - b / 2, x + a, y + b / 2))
        out.append(p)
    return np.array(out, dtype=object)


def test_local_occluders_give_the_whole_citys_depths():
    footprints = _scattered_footprints(300, 300.0, seed=2)
    whole = Occluders.from_geometry(footprints)
    local = LocalOccluders(footprints, reach=25.0, margin=5.0)
    rng = np.random.default_rng(3)
    x_t, exposed_steps = rng.uniform(0, 300, 2), 0
    for k in range(150):
        x_t = x_t + rng.normal(0.0, 1.5, 2)  # a walk: the local set is kept, then renewed
        if k % 30 == 0:
            x_t = rng.uniform(0, 300, 2)
        q = x_t + rng.normal(0.0, 10.0, 2)
        depth = exposure_depth(q, x_t, whole, 25.0)
        assert exposure_depth(q, x_t, local.around(x_t, 25.0), 25.0) == depth
        exposed_steps += depth > 0.0
    assert exposed_steps > 30 and 10 < local.gathered < 150
    assert len(local.around(x_t, 20.0)) < len(whole) / 5  # only the neighbourhood
    with pytest.raises(ValueError, match="reach"):
        local.around(x_t, 30.0)
    with pytest.raises(ValueError, match="reach"):
        LocalOccluders(footprints, reach=0.0)


def test_a_large_planar_city_serves_the_metric_near_the_target(monkeypatch):
    world = load_world("city_blocks_2d")
    whole = Simulation(world, seed=0, dynamics="point")
    assert isinstance(whole._occluders, Occluders)  # a few footprints: all of them at once
    monkeypatch.setattr(state, "LOCAL_OCCLUDERS_MIN", 1)
    local = Simulation(world, seed=0, dynamics="point")
    assert isinstance(local._occluders, LocalOccluders)
    target, seen = np.array(world.target.start), 0
    for k in range(24):
        offset = (k % 3 + 1) * 6.0 * np.array([np.cos(k), np.sin(k), 0.0])
        for sim in (whole, local):
            sim.place(tracker=target + offset, target=target)
        depth = whole.tracker_exposure_depth()
        assert local.tracker_exposure_depth() == depth
        seen += depth > 0.0
    assert 0 < seen < 24
