"""What a scan of one row tells of an object's width (perception/slices.py): a wall's end face
seen end-on from a doorway is too slim to be the target, the helicopter never is."""

from __future__ import annotations

import dataclasses
import tomllib

import numpy as np
import pytest

from aerial_vantage.perception.candidates import clipped, detect_clusters
from aerial_vantage.perception.connected import DetectorConfig
from aerial_vantage.perception.slices import too_slim
from aerial_vantage.sim.simulation import Simulation
from aerial_vantage.world.world_file import parse_world

FAR_WALL = ((7.5, -8.0, -1.0), (7.8, 8.0, 3.0))
JAMB = ((3.0, -0.1, -1.0), (7.5, 0.1, 3.0))
"""A 0.2 m thick wall running away from the laser along its line of sight, up to the far
wall: the laser stands in the doorway on the wall's line and sees its end face alone."""


def _found(scan):
    found = detect_clusters(scan, DetectorConfig())
    return found, too_slim(scan, found, DetectorConfig())


def _of(found, scan, box_ids):
    """The index of the candidate holding the rays of the geoms ``box_ids``."""
    rays = np.isin(scan.geom_ids, box_ids)
    (k,) = {int(i) for i in found.labels[rays] if i >= 0}
    return k


def test_a_wall_end_face_seen_end_on_is_too_slim_and_a_target_is_not(raycast, ring_laser):
    """From the doorway the end face is a 0.2 m candidate seen whole (nothing nearer beside
    it, not clipped): too slim. A target of 0.5 m radius beside it, seen whole, is not."""
    scan = raycast((0.0, 0.0, 1.0), [FAR_WALL, JAMB], target=((2.0, 2.0, 1.0), 0.5), **ring_laser)
    found, slim = _found(scan)
    face = _of(found, scan, [1])
    target = int(found.labels[scan.target_mask][0])
    assert len(found) == 2 and np.linalg.norm(found.extent[face]) == pytest.approx(0.2, abs=0.05)
    assert not clipped(scan, found, DetectorConfig()).any()
    assert slim[face] and not slim[target]
    # the width is the test: a target no wider than the face would be too slim as well
    assert too_slim(scan, found, DetectorConfig(min_slice_width=0.1)).sum() == 0


def test_a_slice_seen_in_part_is_never_too_slim(raycast, ring_laser):
    """The end face with a dropout beside it (the ray may have hit more of it), or at the
    edge of a 180 deg view (clipped): its width tells nothing, so it is not too slim; nor is a
    thin object in a scan of more than one row, where an object falls into pieces seen whole
    (a skid, the tail boom). (A target partly hidden behind a nearer object is no candidate
    in a ring at all: one of its two border rays is nearer.)"""
    scan = raycast((0.0, 0.0, 1.0), [FAR_WALL, JAMB], **ring_laser)
    found, slim = _found(scan)
    face = _of(found, scan, [1])
    assert slim[face]
    ranges = np.array(scan.ranges)
    ranges[0, np.flatnonzero(found.mask(face)[0]).max() + 1] = np.nan  # the ray past its end
    lost = dataclasses.replace(scan, ranges=ranges)
    found, slim = _found(lost)
    assert not slim[_of(found, lost, [1])]
    at_edge = raycast((0.0, 0.0, 1.0), [FAR_WALL, JAMB], **{**ring_laser, "heading": 1.55})
    found, slim = _found(at_edge)
    assert clipped(at_edge, found, DetectorConfig())[_of(found, at_edge, [1])] and not slim.any()
    rows = {**ring_laser, "elevation_min_deg": -10.0, "elevation_max_deg": 10.0}
    scan = raycast((0.0, 0.0, 1.0), [FAR_WALL, ((3.0, -0.1, 0.5), (7.5, 0.1, 1.5))], **rows)
    assert not _found(scan)[1].any()


@pytest.mark.parametrize(("altitude", "nose_on"), [(1.0, 0.40), (1.09, 0.29)])
def test_the_helicopter_is_never_too_slim_in_a_ring(altitude, nose_on):
    """The helicopter model as a 0.5 deg ring sees it from eight directions, 1.5 and 7.5 m
    away, the ring (0.05 m below the tracker's centre) 0.05 or 0.14 m below the target's
    centre: nose-on its returns span 0.40 m or 0.29 m, and with the ray spacing at either
    side it is never narrower than ``min_slice_width``."""
    widths = []
    for angle in np.radians(np.arange(0, 360, 45)):
        for distance in (1.5, 7.5):
            x, y = 10.0 + distance * np.cos(angle), distance * np.sin(angle)
            raw = tomllib.loads(
                f"""
name = "ring"
[tracker]
start = [{x:.3f}, {y:.3f}, 1.0]
max_speed = 2.0
[target]
start = [10.0, 0.0, {altitude}]
max_speed = 2.0
motion = "waypoints"
waypoints = [[10.0, 0.0, {altitude}]]
[sensor]
elevation_min_deg = 0.0
elevation_max_deg = 0.0
azimuth_resolution_deg = 0.5
max_range = 8.0
[planar]
altitude = 1.0
"""
            )
            scan = Simulation(parse_world(raw, "ring"), seed=0).sweep()
            found, slim = _found(scan)
            k = int(found.labels[scan.target_mask][0])
            assert scan.shape[0] == 1 and not slim[k], (angle, distance)
            widths.append(float(np.linalg.norm(found.extent[k])))
    assert min(widths) == pytest.approx(nose_on, abs=0.02)
