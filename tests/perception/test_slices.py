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


def _helicopter_in_a_ring(angle: float, distance: float, altitude: float):
    """The scan of a 0.5 deg, 8 m ring at 1 m (the planar tracker's laser) of the hovering
    helicopter model at (10, 0, ``altitude``), seen from ``distance`` m at ``angle`` (rad)."""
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
    return Simulation(parse_world(raw, "ring"), seed=0).sweep()


@pytest.mark.parametrize(("altitude", "nose_on"), [(1.0, 0.40), (1.09, 0.29)])
def test_the_helicopter_is_never_too_slim_in_a_ring(altitude, nose_on):
    """The helicopter model as a 0.5 deg ring sees it from eight directions, 1.5 and 7.5 m
    away, the ring (0.05 m below the tracker's centre) 0.05 or 0.14 m below the target's
    centre: nose-on its returns span 0.40 m or 0.29 m, and with the ray spacing at either
    side it is never narrower than ``min_slice_width``."""
    widths = []
    for angle in np.radians(np.arange(0, 360, 45)):
        for distance in (1.5, 7.5):
            scan = _helicopter_in_a_ring(angle, distance, altitude)
            found, slim = _found(scan)
            k = int(found.labels[scan.target_mask][0])
            assert scan.shape[0] == 1 and not slim[k], (angle, distance)
            widths.append(float(np.linalg.norm(found.extent[k])))
    assert min(widths) == pytest.approx(nose_on, abs=0.02)


PIECE = ((5.0, -1.4, -1.0), (5.2, 1.4, 3.0))
"""A free-standing wall's piece 2.8 m wide, 5 m in front of the laser, before the far wall."""


def test_a_piece_wider_than_any_cut_of_the_target_is_no_candidate_in_a_ring(raycast, ring_laser):
    """A ring cuts the target along a chord no longer than ``max_slice_width``: a 2.8 m piece
    seen in front of the far wall is no candidate there, while the target beside it is. The
    bound is the test: at ``max_slice_width = 3`` the piece is a candidate, and so it is in
    a scan of three rows, where ``max_extent`` (3 m) alone bounds a candidate."""
    target = ((3.0, 2.5, 1.0), 0.5)
    scan = raycast((0.0, 0.0, 1.0), [FAR_WALL, PIECE], target=target, **ring_laser)
    piece = np.isin(scan.geom_ids, [1])
    found = detect_clusters(scan, DetectorConfig())
    assert len(found) == 1 and (found.labels[scan.target_mask] == 0).all()
    assert (found.labels[piece] < 0).all()
    wider = detect_clusters(scan, DetectorConfig(max_slice_width=3.0))
    (k,) = {int(i) for i in wider.labels[piece]}
    assert len(wider) == 2 and np.linalg.norm(wider.extent[k]) == pytest.approx(2.8, abs=0.1)
    rows = {**ring_laser, "elevation_min_deg": -1.0, "elevation_max_deg": 1.0}
    scan = raycast((0.0, 0.0, 1.0), [FAR_WALL, PIECE], target=target, **rows)
    assert scan.shape[0] == 3
    found = detect_clusters(scan, DetectorConfig())
    assert len(found) == 2 and (found.labels[np.isin(scan.geom_ids, [1])] >= 0).all()


@pytest.mark.parametrize(("altitude", "widest"), [(0.64, 1.9), (1.0, 0.84)])
def test_no_cut_of_the_helicopter_by_a_ring_is_wider_than_max_slice_width(altitude, widest):
    """The helicopter model seen by a 0.5 deg ring from 16 directions, 1.5 and 4 m away: with
    the ring 0.05 m below the tracker's centre at 1 m, at 0.31 m above the target's centre
    (its rotor's plane, with the tail fin) the returns span up to 1.9 m, through its centre
    0.84 m; no cut is wider than ``max_slice_width``, and every one is a candidate."""
    spans = []
    for angle in np.radians(np.arange(0, 360, 22.5)):
        for distance in (1.5, 4.0):
            scan = _helicopter_in_a_ring(angle, distance, altitude)
            found = detect_clusters(scan, DetectorConfig())
            (k,) = {int(i) for i in found.labels[scan.target_mask & np.isfinite(scan.ranges)]}
            assert k >= 0, (angle, distance)
            spans.append(float(np.linalg.norm(found.extent[k])))
    assert max(spans) == pytest.approx(widest, abs=0.05)
    assert max(spans) < DetectorConfig().max_slice_width
