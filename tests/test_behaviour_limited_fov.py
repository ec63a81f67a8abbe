"""A lost target and a limited field of view (the planar trackers' ``sweep``, this
project's, not the thesis'): a differential-drive base with the 180 deg, 8 m laser of
section 3.8 in an empty hall. With nowhere left to fly to, the base turns its view round
until the target is found again; without the sweep it holds still, facing the last seen
position, and a target that went out of view behind it is not seen again.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from aerial_vantage.experiment import run_episode
from aerial_vantage.world.world_file import parse_world


def hall(target_start: tuple[float, float], target_end: tuple[float, float], speed: float):
    """A 30 m x 12 m hall, the tracker at (15, 6) facing +x (the start heading), the target
    walking from ``target_start`` to ``target_end`` at ``speed``; the range-only detector."""
    corners = [(0.0, 0.0), (30.0, 0.0), (30.0, 12.0), (0.0, 12.0)]
    walls = [
        {"start": list(a), "end": list(b)}
        for a, b in zip(corners, corners[1:] + corners[:1], strict=True)
    ]
    raw = {
        "name": "hall",
        "dt": 0.1,
        "steps": 150,
        "planar": {"altitude": 1.0},
        "sensor": {
            "fov_deg": 180.0,
            "azimuth_resolution_deg": 0.5,
            "max_range": 8.0,
            "elevation_min_deg": 0.0,
            "elevation_max_deg": 0.0,
            "detector": "cluster",
        },
        "walls": walls,
        "tracker": {"start": [15.0, 6.0, 1.0], "max_speed": 1.5},
        "target": {
            "start": [*target_start, 1.0],
            "max_speed": speed,
            "motion": "waypoints",
            "waypoints": [[*target_end, 1.0]],
        },
    }
    return parse_world(raw, "hall")


def fly(world, tracker: str, **params):
    return run_episode(world, tracker, seed=0, mobility="diffdrive", tracker_params=params)


@pytest.mark.parametrize("tracker", ["vantage2d", "sde2d"])
def test_a_target_lost_passing_the_base_is_found_again_by_the_sweep(tracker):
    """The target comes at the base at its own speed, passes 0.3 m from its centre and walks
    on behind it. Seen too close to be told from the base, it is lost at the view's edge,
    its last seen position P beside the base. Sweeping, the base finds it again and keeps
    it (87-91 %); holding on P it faces the side and loses it for good (29 %)."""
    world = hall((21.0, 6.3), (3.0, 6.3), 1.5)
    swept = fly(world, tracker)
    held = fly(world, tracker, sweep=False)
    assert swept.metrics["times_lost"] >= 1  # the pass does lose it
    assert swept.metrics["visible_fraction"] > 0.8
    assert held.metrics["visible_fraction"] < 0.4
    assert held.metrics["unrecovered_losses"] == 1


@pytest.mark.parametrize("tracker", ["vantage2d", "sde2d", "servo2d"])
def test_a_target_never_seen_is_found_by_sweeping_the_view_round(tracker):
    """The target starts 2 m behind the base, out of the 180 deg view, and walks away. With
    the sweep the base turns round, finds it within 2 s and keeps it (91 %); without, it never
    sees it."""
    world = hall((13.0, 6.0), (3.0, 6.0), 1.0)
    swept = fly(world, tracker)
    assert swept.metrics["visible_fraction"] > 0.85
    assert swept.records[0].loss_reason == "fov"  # out of view at the start
    waited = fly(world, tracker, sweep=False)
    assert waited.metrics["visible_fraction"] == 0.0


def test_a_full_turn_laser_does_not_sweep():
    """With a 360 deg laser the same start is in view at once: the sweep has nothing to do,
    and the flight is the same with it and without it."""
    world = hall((13.0, 6.0), (3.0, 6.0), 1.0)
    world = dataclasses.replace(world, sensor=dataclasses.replace(world.sensor, fov_deg=360.0))
    with_sweep = fly(world, "vantage2d")
    without = fly(world, "vantage2d", sweep=False)
    assert with_sweep.metrics["visible_fraction"] == 1.0
    np.testing.assert_array_equal(with_sweep.array("tracker_pos"), without.array("tracker_pos"))
