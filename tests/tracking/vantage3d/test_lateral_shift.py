"""The lateral swing that shifts an occlusion plane from under a target near its end
(fig. 5.2b, fig. 5.12 CASE III): hand-computed direction and speed."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import planes_from_edges

from aerial_vantage.tracking.vantage3d import (
    REGION_N,
    lateral_shift,
    plane_geometry,
)

# A vertical building corner 10 m ahead (B_e from z = 0 to z = 12 at x = 10, y = 0), seen from
# the origin at z = 6: G is the vertical plane y = 0 beyond the corner, hidden side -y.
ORIGIN = np.array([0.0, 0.0, 6.0])


def corner():
    return planes_from_edges(ORIGIN, [[10.0, 0.0, 0.0]], [[10.0, 0.0, 12.0]], [[12.0, -1.0, 6.0]])


def test_target_just_below_the_top_end_is_answered_by_climbing():
    planes = corner()
    # target beyond the corner, 0.5 m below the upper lateral edge (the ray over the top end)
    x = 14.0
    edge_z = 6.0 + 6.0 * x / 10.0  # the ray from the origin through (10, 0, 12)
    target = np.array([x, 0.5, edge_z - 0.5 * np.hypot(10.0, 6.0) / 10.0])
    geom = plane_geometry(planes, target)
    assert geom.region[0] == REGION_N
    mu = -geom.lam[0]
    assert mu == pytest.approx(0.5, abs=0.05)
    shift = lateral_shift(geom, max_speed=3.0, horizon=2.0, zone=2.0, margin=1.0)[0]
    assert shift[2] > 0 and abs(shift[0]) < 1e-9 and abs(shift[1]) < 1e-9  # straight up, along p̂
    d, d_prime, beta = geom.d[0], geom.d_prime[0], geom.beta[0]
    expected = (
        (mu + 1.0) * d / (d_prime * abs(np.cos(beta)) * 2.0)
    )  # v_p = (μ + m) d / (d' cos β τ)
    assert shift[2] == pytest.approx(min(expected, 3.0))


def test_no_shift_deep_inside_the_plane_or_outside_the_danger_zone():
    planes = corner()
    deep = plane_geometry(planes, np.array([14.0, 0.5, 6.0]))  # 4 m below the edge
    assert not np.any(lateral_shift(deep, max_speed=3.0, horizon=2.0, zone=2.0, margin=1.0))
    far = plane_geometry(planes, np.array([14.0, 30.0, 14.0]))  # far on the visible side
    assert not np.any(lateral_shift(far, max_speed=3.0, horizon=2.0, zone=2.0, margin=1.0))
    near = plane_geometry(planes, np.array([14.0, 0.5, 15.0]))
    assert not np.any(
        lateral_shift(near, max_speed=3.0, horizon=2.0, zone=0.0, margin=1.0)
    )  # disabled


def test_shift_towards_the_lower_end_goes_down_and_is_bounded():
    # the same corner, target just above the lower lateral edge of a B_e from z = 4 to 12
    planes = planes_from_edges(ORIGIN, [[10.0, 0.0, 4.0]], [[10.0, 0.0, 12.0]], [[12.0, -1.0, 6.0]])
    x = 14.0
    low_z = 6.0 - 2.0 * x / 10.0
    geom = plane_geometry(planes, np.array([x, 0.3, low_z + 0.3]))
    shift = lateral_shift(geom, max_speed=0.5, horizon=0.1, zone=2.0, margin=1.0)[0]
    assert shift[2] < 0
    assert np.linalg.norm(shift) == pytest.approx(0.5)
