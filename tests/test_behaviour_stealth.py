"""Behaviour regression tests of the stealth tracker (chapter 4) through the whole pipeline.

``exposed_steps`` is the stealth metric of the episode (experiment/metrics.py): steps in which
the tracker lay deeper than its lookout distance L inside the target's true visibility region,
so it could not have left the target's sight within Δt (L = V Δt).
"""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from aerial_vantage.experiment import run_episode
from aerial_vantage.world.geometry import footprint_polygons, world_boxes
from aerial_vantage.world.world_file import load_world


def mean_distance(result) -> float:
    gap = result.array("target_pos")[:, :2] - result.array("tracker_pos")[:, :2]
    return float(np.linalg.norm(gap, axis=1).mean())


class LookoutLog:
    """Observer: the O_v of the lookout regions the stealth tracker stands in, per step."""

    def __init__(self) -> None:
        self.vertices: list[np.ndarray] = []

    def start(self, world, info) -> None:
        self.vertices = []

    def step(self, record, scan, scene, output) -> None:
        stealth = output.terms.stealth
        self.vertices.append(stealth.lookout_vertices if stealth else np.zeros((0, 2)))

    def finish(self, result) -> None:
        pass


def test_corridor_corner_keeps_the_target_in_view_from_the_lookout_regions():
    """Fig. 4.6 with the tracker's defaults (L = V Δt = 2 m/s x 0.5 s): the target stays
    visible for all steps, the tracker swings out at the turn and is exposed for at most 5 %
    of them."""
    result = run_episode("corridor", "stealth2d", seed=0)
    m = result.metrics
    assert m["exposure_slack"] == pytest.approx(1.0)
    assert m["visible_fraction"] == 1.0
    assert m["exposed_steps"] <= 0.05 * m["steps"]
    assert m["los_steps"] == m["steps"]  # symmetric: whenever it sees, it is seen
    assert m["collisions"] == 0
    # it ends by the north-east ("upper right") corner (10, 2.5), fig. 4.6c
    x, y, _ = result.records[-1].tracker_pos
    assert 10.0 < x < 13.0 and abs(y - 2.5) < 1.0


def test_corridor_with_one_control_period_of_slack_loses_the_target():
    """Why the default Δt is not the control period: with L = V x 0.1 s = 0.2 m the band is
    thinner than the target estimate's error where the target half hides behind the corner,
    and the tracker loses the target (the default above keeps it for all steps)."""
    result = run_episode("corridor", "stealth2d", seed=0, tracker_params={"lookout_time": 0.1})
    assert result.metrics["exposure_slack"] == pytest.approx(0.2)
    assert result.metrics["times_lost"] >= 1


@pytest.fixture(scope="module")
def zigzag():
    return {
        L: run_episode("zigzag", "stealth2d", seed=0, tracker_params={"lookout": L})
        for L in (3.0, 0.2)
    }


def test_zigzag_large_lookout_trails_the_target_more_closely(zigzag):
    """Fig. 4.7: with a large L the tracker follows closely; with a small one it falls behind."""
    assert mean_distance(zigzag[3.0]) < 0.6 * mean_distance(zigzag[0.2])
    assert zigzag[3.0].metrics["visible_fraction"] >= 0.95


def test_forest_switches_lookout_regions_and_keeps_the_target_visible():
    """Fig. 4.8: dense small obstacles along a road. The tracker trails the target from tree
    to tree: it stands in the lookout region of one trunk and, one step later, in another's
    (the regions merged), while the target stays visible >= 95 % of the steps."""
    world = load_world("forest")
    log = LookoutLog()
    result = run_episode(
        world, "stealth2d", seed=0, tracker_params={"lookout": 3.0}, observers=[log]
    )
    assert result.metrics["visible_fraction"] >= 0.95
    trunks = footprint_polygons(world_boxes(world))

    def trunk(ov: np.ndarray) -> int:
        return int(np.argmin(shapely.distance(shapely.Point(ov), trunks)))

    visible = result.array("visible")
    used = [
        {trunk(ov) for ov in log.vertices[k]} if visible[k] else set() for k in range(len(visible))
    ]
    switches = [
        k
        for k in range(1, len(used))
        if len(used[k - 1]) == 1 and len(used[k]) == 1 and used[k] != used[k - 1]
    ]
    assert switches, "never went straight from one trunk's lookout region to another's"
    assert len(set().union(*used)) >= 3  # it keeps up with the target along the road
