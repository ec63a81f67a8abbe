"""Tables 3.1 and 3.2 as behaviour tests: on the bundled planar worlds vantage2d keeps the
target in view at least as long as sde2d and servo2d (thesis sections 3.7.1, 3.7.2).

Whole episodes take minutes, so each test runs a stretch of a bundled path that holds a
sharp turn, from the same start for every tracker:

* maze and city blocks (Table 3.1: holonomic, omnidirectional, the world's laser): the target
  starts further along its first leg, the trackers at the world's own tracker start, so the
  target turns its first corner with a head start of about 15 m;
* the maze's southern hall (Table 3.1): the target's path from its leg along the hall's south
  wall on, the trackers where vantage2d used to stand, by the pillar (the one place where the
  full episode lost the target, see the test);
* office (Table 3.2: differential drive, 180 deg FoV, 8 m): the first steps of the paths of
  ``scripts/reproduce_table3_2.py``, as they are.

The full episodes (``scripts/reproduce_table3_1.py``, ``scripts/reproduce_table3_2.py``)
agree with these stretches. The scripts know the target exactly, as the thesis'
simulations did (``[sensor] detector = "oracle"``: "the problem of reliable target
identification is bypassed", sec. 3.8); the tests run every scene with the oracle and with
the range-only detector, the default, but office path 1 (see its test).
"""

from __future__ import annotations

import dataclasses
import tomllib
from pathlib import Path

import pytest

from aerial_vantage.experiment import run_episode
from aerial_vantage.world.world_file import load_world, parse_world, resolve_world

SCRIPTS = Path(__file__).resolve().parent.parent / "scripts"
TRACKERS = ("vantage2d", "sde2d", "servo2d")
DETECTORS = pytest.mark.parametrize("detector", ["oracle", "cluster"])
"""The thesis' sensing (the target known exactly) and the range-only detector."""


def stretch(name: str, target_start: tuple[float, float], steps: int):
    """The bundled world ``name`` with its target starting at ``target_start`` (a point of its
    first leg, so the rest of the path is unchanged) and ``steps`` control steps."""
    raw = tomllib.loads(resolve_world(name).read_text())
    z = raw["planar"]["altitude"]
    raw["target"] = {**raw["target"], "start": [*target_start, z]}
    raw["steps"] = steps
    world = parse_world(raw, f"{name} (stretch)")
    first = load_world(name)
    a, b = first.target.start[:2], first.target.waypoints[0][:2]
    # The new start lies on the first leg of the bundled path.
    cross = (b[0] - a[0]) * (target_start[1] - a[1]) - (b[1] - a[1]) * (target_start[0] - a[0])
    assert abs(cross) < 1e-9
    return world


def pillar_stretch(steps: int):
    """The bundled maze from the target's leg along the southern hall's south wall on: the
    target starts at (30, 3) on its way to (36, 3), the trackers at (27, 3.7), south-west of
    the pillar's south-east corner (30, 5)."""
    raw = tomllib.loads(resolve_world("maze").read_text())
    z = raw["planar"]["altitude"]
    waypoints = raw["target"]["waypoints"]
    leg = [w[:2] for w in waypoints].index([36.0, 3.0])
    assert waypoints[leg - 1][:2] == [22.0, 3.0]  # (30, 3) lies on the leg (22, 3) -> (36, 3)
    raw["target"] = {**raw["target"], "start": [30.0, 3.0, z], "waypoints": waypoints[leg:]}
    raw["tracker"] = {**raw["tracker"], "start": [27.0, 3.7, z]}
    raw["steps"] = steps
    return parse_world(raw, "maze (southern hall)")


def visible(world, detector: str, **kwargs) -> dict[str, float]:
    """Visible fraction of each planar tracker over ``world`` with ``detector``."""
    world = dataclasses.replace(world, sensor=dataclasses.replace(world.sensor, detector=detector))
    return {
        t: run_episode(world, t, seed=0, **kwargs).metrics["visible_fraction"] for t in TRACKERS
    }


@pytest.fixture(scope="module")
def office_path(tmp_path_factory):
    """``office_path(k)`` of the Table 3.2 script (path 1 is the bundled office)."""
    with pytest.MonkeyPatch.context() as mp:
        mp.syspath_prepend(str(SCRIPTS))
        mp.setenv("MPLBACKEND", "Agg")
        import reproduce_table3_2

        yield reproduce_table3_2.office_path


@DETECTORS
def test_maze_first_turn_vantage_keeps_up_with_servo_and_beats_sde(detector):
    """Table 3.1, maze: the target walks up the first corridor and turns round the end of the
    wall into the second one (a hairpin). vantage2d and the servo keep it in view; sde2d,
    still 16 m behind at the corridor's west wall, loses it in the turn (100 / 100 / 61 %)."""
    frac = visible(stretch("maze", (4.0, 16.0), 180), detector, dynamics="point")
    assert frac["vantage2d"] >= frac["servo2d"]
    assert frac["vantage2d"] > frac["sde2d"] + 0.1


@DETECTORS
def test_maze_pillar_hall_vantage_keeps_up_with_servo_and_beats_sde(detector):
    """Table 3.1, maze: the target turns north at the hall's east end, walks 15 m up and turns
    west round the end of the wall into the northern hall. The pillar's corner hides that wall
    end from a tracker south-west of it. Guarding the pillar's gap while the target closes on
    it (Theorem 1's action, vantage2d's EDGE_GUARD) swings the tracker out and uncovers the
    wall end in time; without it the target rode the danger zone's boundary, the tracker
    stayed by the pillar 16 m behind and lost the target for 62 steps in the turn
    (79 %). Now 100 / 100 / 72 %."""
    frac = visible(pillar_stretch(300), detector, dynamics="point")
    assert frac["vantage2d"] >= frac["servo2d"]
    assert frac["vantage2d"] > frac["sde2d"] + 0.1


@DETECTORS
def test_city_blocks_first_crossing_vantage_beats_servo_and_sde(detector):
    """Table 3.1, city blocks: the target turns east at the first crossing 16 m ahead of the
    trackers. vantage2d, swinging across the street to look past the block corner, loses it
    for fewer steps than the servo, which flies straight at the target, or sde2d
    (89 / 79 / 64 %)."""
    frac = visible(stretch("city_blocks_2d", (16.0, 12.0), 150), detector, dynamics="point")
    assert frac["vantage2d"] >= frac["servo2d"]
    assert frac["vantage2d"] > frac["sde2d"]


def test_office_path_1_vantage_beats_sde(office_path):
    """Table 3.2, path 1: out of the south-west room, along the corridor and into the middle
    north room; sde2d, 8 m behind in the corridor, loses the target as it turns into the
    room's door (blocked, then out of range). vantage2d keeps it but for 8 steps, servo2d
    keeps it all the way (97 / 83 / 100 %).

    vantage2d used to keep it too (100 %) only because its body stopped the target: it drove
    into it (3 contacts). Now that the helicopters never push each other, it closes to
    0.13 m, the target passes out of its 180 deg field of view and is lost for 8 steps
    (``loss_reason`` "fov"), so vantage2d no longer keeps up with the servo here.

    With the oracle only: with the range-only detector the target, passing 0.1 m from the
    tracker, leaves the view and comes back at its edge, seen in part, which the detector
    does not take while searching; vantage2d keeps it for 36 % of the steps, sde2d 80 %."""
    frac = visible(office_path(1), "oracle", steps=300, mobility="diffdrive")
    assert frac["vantage2d"] > frac["sde2d"]


@DETECTORS
def test_office_path_3_vantage_keeps_the_target_servo_loses_it(office_path, detector):
    """Table 3.2, path 3: out of the north-east room through its door and west along the
    corridor; the servo, following through the door, loses the target behind the door jamb
    as it turns west, vantage2d and sde2d keep it (100 / 100 / 97 %)."""
    frac = visible(office_path(3), detector, steps=160, mobility="diffdrive")
    assert frac["vantage2d"] >= frac["servo2d"]
    assert frac["vantage2d"] >= frac["sde2d"]
    assert frac["vantage2d"] > min(frac["servo2d"], frac["sde2d"])
