"""Sections 3.1, 3.5.1 (planar.gaps): the gap edges and zones as geometry."""

from __future__ import annotations

import math

import numpy as np
import shapely

from aerial_vantage.perception.scene import (
    GAP_RANGE,
)
from aerial_vantage.tracking.planar.gaps import gap_geometries, gap_zones, range_arc

# The fig. 3.7 frame used by the hand computations: tracker at the origin, O_v = (4, 0), the
# hidden region counter-clockwise of G (side +1), so n_hat = (0, -1) points to the visible side.
X = np.zeros(2)
OV = np.array([[4.0, 0.0]])
SIDE = np.array([1])


def rotation(a: float) -> np.ndarray:
    return np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])


def test_range_arc_is_the_range_gaps_geometry(planar_scene_from_segments):
    segs = np.array([[[5.0, -3.0], [5.0, 3.0]], [[-4.0, 6.0], [2.0, 6.0]]])
    scene = planar_scene_from_segments(segs, (0.0, 0.0), max_range=15.0).planar
    ranged = np.flatnonzero(np.asarray(scene.gaps.kind) == GAP_RANGE)
    assert ranged.size >= 2
    everything = gap_geometries(scene)
    for i in ranged:
        arc = range_arc(scene, int(i))
        assert isinstance(arc, shapely.LineString) and arc.equals_exact(everything[i], 0.0)


def test_gap_zone_keeps_the_visible_side(planar_scene_from_segments, box_sides):
    # The stub's tip gap (hidden side clockwise): points beside the edge on the visible side
    # are in the zone, their mirror images on the hidden side are not.
    segs = np.concatenate([box_sides((0, 0), (40, 40)), [[[20.0, 0.0], [20.0, 15.0]]]])
    scene = planar_scene_from_segments(segs, (15.0, 10.0), max_range=60.0).planar
    (edge,) = gap_geometries(scene)
    (zone,) = gap_zones(scene, [edge], 0.2)
    a, b = np.array(edge.coords)
    u = (b - a) / np.linalg.norm(b - a)
    n_visible = np.array([-u[1], u[0]])  # counter-clockwise of the edge: the visible side
    mid = a + 3.0 * u
    assert zone.contains(shapely.Point(mid + 0.1 * n_visible))
    assert not zone.contains(shapely.Point(mid - 0.1 * n_visible))
    # The edge ends where its ray meets the far wall, (40, 35), not at D_max behind it.
    np.testing.assert_allclose(b, [40.0, 35.0], atol=0.5)
