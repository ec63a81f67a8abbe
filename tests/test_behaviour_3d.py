"""Behaviour regression tests of the 3-D trackers through the whole pipeline:
MuJoCo -> sweeping laser -> perception -> tracker -> dynamics (thesis chapter 5)."""

from __future__ import annotations

import tomllib
from dataclasses import replace

import numpy as np
import pytest

from aerial_vantage.experiment import run_episode
from aerial_vantage.perception.scene import PLANE_HORIZONTAL
from aerial_vantage.world.world_file import parse_world, resolve_world


class Grab:
    """Keeps every step's record, scene and tracker output."""

    def __init__(self):
        self.steps = []

    def start(self, world, info):
        pass

    def finish(self, result):
        pass

    def step(self, record, scan, scene, output):
        self.steps.append((record, scene, output))


def wall_top_only(scene):
    """The test option of fig. 5.12: every occlusion plane off but the wall's top edge."""
    return replace(scene, planes=scene.planes.subset(scene.planes.kind == PLANE_HORIZONTAL))


def single_wall_steps(start, waypoint, steps=12, params=None):
    """Per step of the last 4: frame components (v_r, v_n, v_p) / |v| of the vantage action,
    and those of the wall plane's own eq. 5.3 action (NaN when that action is zero)."""
    raw = tomllib.loads(resolve_world("single_wall").read_text())
    raw["tracker"] = {**raw["tracker"], "start": [0.0, -4.0, 5.0]}
    raw["target"] = {**raw["target"], "start": list(start), "waypoints": [list(waypoint)]}
    grab = Grab()
    run_episode(
        parse_world(raw, "fig5_12"),
        "vantage",
        steps=steps,
        seed=0,
        dynamics="point",
        tracker_params=params,
        scene_filter=wall_top_only,
        observers=[grab],
    )
    total, plane = [], []
    for _record, scene, output in grab.steps[-4:]:
        assert len(scene.planes) == 1, "the wall's top edge is one plane"
        pl = scene.planes
        frame = np.array([pl.r_hat[0], pl.n_hat[0], pl.p_hat[0]])
        v = output.velocity
        speed = np.linalg.norm(v)
        assert speed > 0.1
        total.append(np.abs(frame @ v) / speed)
        a = np.asarray(output.terms.planes.action)[0]
        size = np.linalg.norm(a)
        plane.append(np.abs(frame @ a) / size if size > 0 else np.full(3, np.nan))
    return np.array(total), np.array(plane)


def single_wall_case(start, waypoint, steps=12):
    """Median frame components (v_r, v_n, v_p) / |v| of the vantage action over the last 4
    steps."""
    return np.median(single_wall_steps(start, waypoint, steps)[0], axis=0)


def test_fig5_12_case_i_target_in_front_of_the_wall_gives_pure_v_r():
    # "v_r is the only component produced by Equation 5.3": the plane's own action is pure
    # v_r at every step it acts.
    total, plane = single_wall_steps((2.0, 6.0, 4.0), (2.0, 9.0, 6.5))
    acting = plane[np.isfinite(plane[:, 0])]
    assert len(acting) >= 3
    assert np.all(acting[:, 0] > 0.99)
    assert np.all(acting[:, 1:] < 0.05)
    # The whole action also carries the range and field-of-view actions, which follow the
    # target's three-point velocity estimate (about 5 m/s of noise here, from a 15-ray
    # centroid): with the FoV surface's action combined as eq. 3.20 combines it, v_r still
    # leads and nothing goes sideways.
    total, plane = single_wall_steps(
        (2.0, 6.0, 4.0), (2.0, 9.0, 6.5), params={"fov_constraint": False}
    )
    v_r, v_n, v_p = np.median(total, axis=0)
    assert v_r > 0.8 and v_r > 2 * v_n
    assert v_p < 0.2
    # The default keeps v* within the FoV surface's interval along ê (this project's
    # constraint, VantageParams.fov_constraint), which on that noisy velocity adds motion
    # along ê -- in the (r̂, n̂) plane of the wall, never sideways -- and the plane's own
    # action stays pure v_r.
    total, plane = single_wall_steps((2.0, 6.0, 4.0), (2.0, 9.0, 6.5))
    acting = plane[np.isfinite(plane[:, 0])]
    assert np.all(acting[:, 0] > 0.99)
    assert np.median(total, axis=0)[2] < 0.2


def test_fig5_12_case_ii_target_over_the_middle_gives_v_n_and_v_r():
    v_r, v_n, v_p = single_wall_case((0.0, 12.0, 10.0), (0.0, 16.0, 9.0))
    assert v_r > 0.2 and v_n > 0.2
    assert v_p < 0.2


def test_fig5_12_case_iii_target_over_one_end_adds_a_lateral_v_p():
    _v_r, _v_n, v_p = single_wall_case((18.0, 12.0, 10.0), (18.0, 16.0, 9.0))
    assert v_p > 0.2


@pytest.fixture(scope="module")
def urban():
    return {t: run_episode("urban_blocks", t, seed=0) for t in ("vantage", "servo")}


def test_fig5_14_servo_loses_the_target_in_the_city(urban):
    m = urban["servo"].metrics
    assert m["times_lost"] >= 1
    assert m["visible_fraction"] < 0.95


def test_fig5_14_vantage_keeps_the_target_to_the_end_without_collisions(urban):
    m = urban["vantage"].metrics
    assert m["steps"] == 300
    assert m["visible_fraction"] >= 0.9
    assert bool(urban["vantage"].records[-1].visible)
    assert m["collisions"] == 0
    assert m["visible_fraction"] > urban["servo"].metrics["visible_fraction"]


COURTYARD = {
    "name": "courtyard",
    "buildings": [
        {"center": [0.0, 16.0], "size": [40.0, 8.0, 35.0]},
        {"center": [0.0, -16.0], "size": [40.0, 8.0, 35.0]},
        {"center": [16.0, 0.0], "size": [8.0, 24.0, 35.0]},
        {"center": [-16.0, 0.0], "size": [8.0, 24.0, 35.0]},
    ],
    "tracker": {"start": [-6.0, -6.0, 6.0], "max_speed": 3.0},
    "target": {"start": [6.0, 6.0, 6.0], "max_speed": 2.0, "waypoints": [[6.0, 6.0, 6.0]]},
}


def test_closed_courtyard_vantage_stays_put_while_servo_moves():
    """Fig. 3.11 b-c in 3-D: nothing in view lets the target escape, so there is no risk to
    reduce; servo closes in on the target regardless."""
    world = parse_world(COURTYARD, "courtyard")
    vantage = run_episode(world, "vantage", steps=30, seed=0)
    servo = run_episode(world, "servo", steps=30, seed=0)
    assert vantage.metrics["visible_fraction"] == 1.0
    assert np.linalg.norm(vantage.array("command"), axis=1).max() < 0.05
    travel = lambda r: np.linalg.norm(r.array("tracker_pos")[-1] - r.array("tracker_pos")[0])  # noqa: E731
    assert travel(vantage) < 0.05
    assert travel(servo) > 3.0


def test_open_space_vantage_pursues_like_servo_near_the_range_limit():
    """Section 5.3.2: with only the range surface, the vantage action is visual servo."""
    world = parse_world(
        {
            "name": "open",
            "tracker": {"start": [0.0, 0.0, 10.0], "max_speed": 3.0},
            "target": {
                "start": [0.0, 50.0, 10.0],
                "max_speed": 2.0,
                "waypoints": [[0.0, 150.0, 10.0]],
            },
        },
        "open",
    )
    result = run_episode(world, "vantage", steps=40, seed=0)
    to_target = result.array("target_pos") - result.array("tracker_pos")
    cmd = result.array("command")
    cos = np.einsum("ij,ij->i", cmd, to_target) / (
        np.linalg.norm(cmd, axis=1) * np.linalg.norm(to_target, axis=1)
    )
    assert np.all(cos[1:] > 0.95)
    assert result.metrics["visible_fraction"] == 1.0
    assert np.linalg.norm(to_target[-1]) < np.linalg.norm(to_target[0])  # it closes in


@pytest.fixture(scope="module")
def climbing():
    return {t: run_episode("two_buildings", t, seed=0) for t in ("vantage", "servo")}


def _lower_roof():
    from aerial_vantage.world.world_file import load_world

    return min(b.size[2] for b in load_world("two_buildings").buildings)


def test_fig5_15_vantage_climbs_over_the_lower_roof_and_keeps_the_target(climbing):
    """Figs. 5.15/5.16: as the target turns the shorter building's corner just below its roof,
    the vantage tracker rises above that roof and keeps the target in view."""
    result = climbing["vantage"]
    roof = _lower_roof()
    z = result.array("tracker_pos")[:, 2]
    assert result.metrics["max_tracker_altitude"] > roof + 1.0
    assert result.metrics["visible_fraction"] >= 0.9
    assert result.metrics["collisions"] == 0
    # the climb happens while the target goes round the lower building (its first two legs)
    target = result.array("target_pos")
    near_low = np.flatnonzero(np.abs(target[:, 0]) < 12.0)
    assert z[near_low].max() > roof + 1.0


def test_fig5_15_servo_stays_below_the_roof_and_loses_the_target(climbing):
    result = climbing["servo"]
    assert result.metrics["max_tracker_altitude"] < _lower_roof()
    assert result.metrics["times_lost"] >= 1


def test_fig5_15_with_the_thesis_rules_the_climb_comes_only_from_the_lateral_shift():
    """The same scene under the thesis' own rules (``preset = "thesis"``): the tracker stays
    under the lower roof; the lateral shift (this project's addition) added back to those rules
    is what lifts it over (README, "What is the thesis and what is ours")."""
    roof = _lower_roof()
    thesis = run_episode("two_buildings", "vantage", seed=0, tracker_params={"preset": "thesis"})
    shifted = run_episode(
        "two_buildings",
        "vantage",
        seed=0,
        tracker_params={"preset": "thesis", "lateral_zone": 2.0},
    )
    assert thesis.metrics["max_tracker_altitude"] < roof
    assert shifted.metrics["max_tracker_altitude"] > roof + 0.5
    assert thesis.metrics["collisions"] == shifted.metrics["collisions"] == 0
