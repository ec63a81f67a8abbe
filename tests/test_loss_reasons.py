"""Why the target was lost (``loss_reason`` per step, ``lost_*_steps`` per episode), the
times to reacquire it, and near misses / separation."""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np
import pytest

from aerial_vantage.config import (
    BuildingConfig,
    LaserConfig,
    TargetConfig,
    TrackerConfig,
    WorldConfig,
)
from aerial_vantage.experiment import run_episode
from aerial_vantage.experiment.metrics import StepRecord, episode_metrics
from aerial_vantage.tracking import TrackerOutput


def record(step: int, visible: bool, reason: str = "", sep: float = 5.0, near: bool = False):
    zero = (0.0, 0.0, 0.0)
    return StepRecord(
        step, 0.1 * step, zero, zero, zero, zero, zero, visible, visible, visible, False,
        visible, math.nan, False, "track", math.nan, math.nan, 0, 0.0, 0.0, 0.0,
        separation=sep, near_miss=near, loss_reason="" if visible else reason,
    )  # fmt: skip


def test_reacquire_times_censoring_and_the_longest_loss():
    # visible: T F F T F T T F F F (10 steps of 0.1 s): losses at 1 (2 steps, recovered),
    # 4 (1 step, recovered) and 7 (3 steps to the end: censored)
    vis = [True, False, False, True, False, True, True, False, False, False]
    reasons = ["", "fov", "range", "", "blocked", "", "", "blocked", "blocked", "fov"]
    m = episode_metrics(
        [record(k, v, r) for k, (v, r) in enumerate(zip(vis, reasons, strict=True))], dt=0.1
    )
    np.testing.assert_allclose(m["reacquire_s"], [0.2, 0.1])
    assert m["unrecovered_losses"] == 1
    assert m["longest_loss_s"] == pytest.approx(0.3)  # the censored run, to the end of step 9
    assert (m["lost_blocked_steps"], m["lost_range_steps"], m["lost_fov_steps"]) == (3, 1, 2)
    assert m["times_lost"] == 3  # the old metrics are still there


def test_never_lost_and_lost_from_the_start():
    m = episode_metrics([record(k, True) for k in range(5)])
    assert (m["reacquire_s"], m["unrecovered_losses"], m["longest_loss_s"]) == ([], 0, 0.0)
    # not visible from step 0: no visible -> not-visible transition, so no loss to time
    m = episode_metrics([record(0, False, "range"), record(1, False, "range"), record(2, True)])
    assert (m["reacquire_s"], m["unrecovered_losses"], m["longest_loss_s"]) == ([], 0, 0.0)
    assert m["lost_range_steps"] == 2


def test_near_miss_onsets_and_separation():
    seps = [0.9, 2.0, 1.5, 1.2, 1.4, 3.0, 1.0]
    near = [s < 1.6 for s in seps]  # T F T T T F T: onsets at 0, 2 and 6
    m = episode_metrics(
        [record(k, True, sep=s, near=n) for k, (s, n) in enumerate(zip(seps, near, strict=True))]
    )
    assert m["near_misses"] == 3
    assert m["min_separation"] == 0.9
    assert m["mean_separation"] == pytest.approx(np.mean(seps))


class Hover:
    """Holds its place and heading (a tracker that never follows)."""

    name: ClassVar[str] = "hover"
    planar: ClassVar[bool] = False

    def reset(self) -> None:
        pass

    def act(self, scene, dt: float) -> TrackerOutput:
        return TrackerOutput(np.zeros(3))


def loss_world() -> WorldConfig:
    """A tracker at the origin looking along +x with a 90-degree, 12 m laser; a tower at
    x = 8 in front of it; the target flies out of the FoV (north), behind the tower
    (blocked), beyond the range (east) and back."""
    return WorldConfig(
        name="loss_reasons",
        tracker=TrackerConfig(start=(0.0, 0.0, 5.0), max_speed=3.0),
        target=TargetConfig(
            start=(4.0, 2.0, 5.0),
            max_speed=3.0,
            waypoints=(
                (4.0, 8.0, 5.0),  # az 63 deg: outside the +-45 deg FoV
                (6.0, 2.0, 5.0),
                (11.0, 3.0, 5.0),
                (11.0, 0.0, 5.0),  # behind the tower
                (16.0, 0.0, 5.0),  # beyond 12 m
                (11.0, 3.0, 5.0),
                (5.0, 3.0, 5.0),
                (5.0, -2.0, 5.0),
            ),
        ),
        buildings=(BuildingConfig(center=(8.0, 0.0), size=(2.0, 2.0, 20.0)),),
        sensor=LaserConfig(fov_deg=90.0, max_range=12.0, azimuth_resolution_deg=2.0),
    )


@pytest.mark.parametrize(
    ("tracker", "dynamics", "steps"),
    [(Hover(), "point", 160), ("servo", "dynamic", 80), ("servo", "point", 80)],
)
def test_loss_reasons_sum_to_the_not_visible_steps(tracker, dynamics, steps):
    r = run_episode(loss_world(), tracker, steps=steps, dynamics=dynamics, seed=1)
    m = r.metrics
    lost = m["lost_blocked_steps"] + m["lost_range_steps"] + m["lost_fov_steps"]
    assert lost == m["steps"] - m["visible_steps"]
    reasons = r.array("loss_reason")
    np.testing.assert_array_equal(reasons == "", r.array("visible"))
    assert set(reasons) <= {"", "range", "fov", "blocked"}
    assert len(m["reacquire_s"]) + m["unrecovered_losses"] == m["times_lost"]
    if isinstance(tracker, Hover):  # the route meets every reason
        assert min(m["lost_blocked_steps"], m["lost_range_steps"], m["lost_fov_steps"]) > 0
        assert m["unrecovered_losses"] == 0 and len(m["reacquire_s"]) == m["times_lost"] >= 2
        assert m["longest_loss_s"] == pytest.approx(max(m["reacquire_s"]))
        assert m["longest_loss_s"] == pytest.approx(0.1 * max(m["loss_lengths"]))


def test_separation_and_near_miss_per_step():
    # The target flies past the hovering tracker 1.5 m to its side: one near miss with the
    # default margin (0.6 + 0.5 + 0.5 = 1.6 m), none with a margin of 0.3 m.
    world = WorldConfig(
        name="fly_by",
        tracker=TrackerConfig(start=(0.0, 0.0, 5.0), max_speed=3.0),
        target=TargetConfig(start=(-6.0, 1.5, 5.0), max_speed=2.0, waypoints=((6.0, 1.5, 5.0),)),
    )
    r = run_episode(world, Hover(), steps=70, dynamics="point")
    sep = np.linalg.norm(r.array("target_pos") - r.array("tracker_pos"), axis=1)
    np.testing.assert_allclose(r.array("separation"), sep)
    safety = world.tracker.radius + 0.5 + world.safety_margin  # the hull sphere is 0.5 m
    np.testing.assert_array_equal(r.array("near_miss"), sep < safety)
    assert r.metrics["near_misses"] == 1
    assert r.metrics["min_separation"] == pytest.approx(1.5, abs=0.01)
    assert r.metrics["mean_separation"] == pytest.approx(sep.mean())
    relaxed = WorldConfig(**{**world.__dict__, "safety_margin": 0.3})
    assert run_episode(relaxed, Hover(), steps=70, dynamics="point").metrics["near_misses"] == 0
