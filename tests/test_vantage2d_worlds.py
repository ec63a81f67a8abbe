"""The bundled planar worlds of chapter 3: they load, and the target's path is flyable."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import shapely

from aerial_vantage.world.geometry import footprint_polygons, world_boxes
from aerial_vantage.world.world_file import load_world

WORLDS = Path(__file__).resolve().parents[1] / "worlds"
PLANAR_WORLDS = ("room_with_exit_closed", "maze", "city_blocks_2d", "office")


def obstacles(world) -> shapely.Geometry:
    return shapely.union_all(footprint_polygons(world_boxes(world)))


@pytest.mark.parametrize("name", PLANAR_WORLDS)
def test_planar_world_loads_and_is_flyable(name):
    world = load_world(WORLDS / f"{name}.toml")
    assert world.name == name and world.description
    assert world.planar is not None and world.planar.altitude == 1.5
    z = world.planar.altitude
    assert world.tracker.start[2] == z and world.target.start[2] == z
    assert all(p[2] == z for p in world.target.waypoints)
    assert all(w.height > z for w in world.walls) and all(b.size[2] > z for b in world.buildings)
    free = obstacles(world)
    path = shapely.LineString([world.target.start[:2]] + [p[:2] for p in world.target.waypoints])
    # Both helicopters (radius 0.6 m) fit along the target's path with room to spare.
    assert free.distance(path) >= 1.2
    assert free.distance(shapely.Point(world.tracker.start[:2])) >= 1.2
    # The episode is long enough for the target to fly its whole path.
    assert world.steps * world.dt * world.target.max_speed >= 0.95 * path.length
    assert world.target.max_speed < world.tracker.max_speed


def test_target_path_has_sharp_turns():
    for name in ("maze", "city_blocks_2d", "office"):
        world = load_world(WORLDS / f"{name}.toml")
        pts = np.array([world.target.start[:2]] + [p[:2] for p in world.target.waypoints])
        d = np.diff(pts, axis=0)
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        turns = np.degrees(np.arccos(np.clip(np.sum(d[1:] * d[:-1], axis=1), -1, 1)))
        assert np.count_nonzero(turns >= 80) >= 3, name


def test_office_has_the_hardware_laser():
    sensor = load_world(WORLDS / "office.toml").sensor
    assert sensor.fov_deg == 180.0
    assert sensor.azimuth_resolution_deg == 0.5
    assert sensor.max_range == 8.0
    assert sensor.elevation_min_deg == sensor.elevation_max_deg == 0.0


def test_closed_room_mirrors_room_with_exit():
    opened = load_world(WORLDS / "room_with_exit.toml")
    closed = load_world(WORLDS / "room_with_exit_closed.toml")
    assert closed.tracker == opened.tracker
    assert closed.target.start == opened.target.start
    assert closed.target.max_speed == opened.target.max_speed
    assert closed.planar == opened.planar and closed.dt == opened.dt
    a, b = obstacles(opened), obstacles(closed)
    # Same room; closing the 2.4 m exit adds exactly the wall's footprint across it.
    assert b.contains(a)
    exit_patch = b.difference(a)
    minx, miny, maxx, maxy = exit_patch.bounds
    assert (minx, maxx) == pytest.approx((-1.2, 1.2))
    assert 5.8 <= miny and maxy <= 6.2


def test_table_3_1_worlds_have_the_half_degree_ring():
    # Section 3.8's 0.5 deg resolution, made omnidirectional: at 1 deg the maze's first wall,
    # seen edge-on, hides the opening at its end from perception. The range is the default.
    for name in ("maze", "city_blocks_2d"):
        sensor = load_world(WORLDS / f"{name}.toml").sensor
        assert sensor.azimuth_resolution_deg == 0.5
        assert sensor.fov_deg == 360.0
        assert sensor.max_range == 60.0
