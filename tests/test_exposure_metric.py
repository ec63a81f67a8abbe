"""The stealth metric of chapter 4 from ground truth: ``los``, ``exposure_depth`` and
``exposed`` per step, ``los_steps`` / ``exposed_steps`` / ``exposure_slack`` per episode."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from aerial_vantage.config import load_world
from aerial_vantage.experiment import run_episode
from aerial_vantage.experiment.episode import exposure_slack, tracker_context
from aerial_vantage.experiment.metrics import StepRecord, episode_metrics, is_exposed
from aerial_vantage.sim import Simulation
from aerial_vantage.tracking import make_tracker
from aerial_vantage.tracking.stealth import DEFAULT_LOOKOUT_TIME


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
    assert exposure_slack(make_tracker("stealth2d", ctx, {"lookout": 1.5}), v, dt) == 1.5
    assert exposure_slack(make_tracker("stealth2d", ctx), v, dt) == pytest.approx(v * lookout_dt)
    assert exposure_slack(make_tracker("vantage2d", ctx), v, dt) == pytest.approx(v * lookout_dt)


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


def test_episode_on_a_3d_world_counts_every_line_of_sight():
    world = load_world("two_buildings")
    r = run_episode(replace(world, steps=10), "servo", seed=0, dynamics="point")
    assert np.all(np.isnan(r.array("exposure_depth")))
    np.testing.assert_array_equal(r.array("exposed"), r.array("los"))
