"""The stealth tracker of chapter 4 on hand-made planar scenes (no simulation)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from shapely.geometry import Point, Polygon

from aerial_vantage.errors import UserError
from aerial_vantage.perception.scene import LocalScene, TargetEstimate
from aerial_vantage.sim.exposure import exposed
from aerial_vantage.tracking.planar.stealth import (
    DEFAULT_LOOKOUT_TIME,
    STATUS_NO_COVER,
    STATUS_RECOVER,
    STATUS_STEALTH,
    STATUS_TO_LOOKOUT,
    StealthParams,
    StealthTracker,
)
from aerial_vantage.tracking.planar.tracker import Vantage2DParams, Vantage2DTracker
from aerial_vantage.tracking.registry import TRACKERS, TrackerContext, make_tracker

V = 2.0
DT = 0.1
CTX = TrackerContext(max_speed=V, dt=DT, max_range=30.0)

# The corridor corner of fig. 4.6: a 20 m x 5 m block in a ring corridor.
BLOCK = ((-10.0, -2.5), (10.0, 2.5))
OUTER = ((-17.0, -9.5), (17.0, 9.5))
SE_CORNER = np.array([10.0, -2.5])


@pytest.fixture(scope="module")
def corridor(box_sides):
    segments = np.concatenate([box_sides(*BLOCK), box_sides(*OUTER)])
    obstacles = Polygon([(-10, -2.5), (10, -2.5), (10, 2.5), (-10, 2.5)])
    return segments, obstacles


def shadow_offset(q: np.ndarray, target: np.ndarray) -> float:
    """Signed distance of q from the target's line of sight past the south-east corner,
    positive on the side the target sees."""
    d = SE_CORNER - target
    d = d / np.linalg.norm(d)
    normal = np.array([-d[1], d[0]])  # left of the ray: away from the block's south face
    return float((q - SE_CORNER) @ normal)


def test_registered_and_built_from_params():
    assert TRACKERS["stealth2d"] == "aerial_vantage.tracking.planar.stealth:StealthTracker"
    tracker = make_tracker("stealth2d", CTX, {"lookout": 1.5, "risk": "sde", "drop_ov_cap": False})
    assert isinstance(tracker, StealthTracker)
    assert tracker.name == "stealth2d" and tracker.planar is True
    assert tracker.params == StealthParams(lookout=1.5, risk="sde", drop_ov_cap=False)
    assert tracker.lookout_distance(DT) == 1.5
    # L = V Δt, Δt the lookout time span (not the control period)
    assert make_tracker("stealth2d", CTX).lookout_distance(DT) == pytest.approx(
        V * DEFAULT_LOOKOUT_TIME
    )
    assert make_tracker("stealth2d", CTX, {"lookout_time": 0.1}).lookout_distance(
        DT
    ) == pytest.approx(V * 0.1)


@pytest.mark.parametrize(
    "params",
    [
        {"risk": "servo"},
        {"lookout": -1.0},
        {"lookout_time": 0.0},
        {"lookout_time": float("inf")},
        {"margin_fraction": -0.1},
        {"margin_fraction": 1.0},
        {"margin": 0.25},
        {"nope": 1},
        {"drop_ov_cap": 1},
    ],
)
def test_bad_parameters_are_user_errors(params):
    with pytest.raises(UserError):
        make_tracker("stealth2d", CTX, params)


def test_stealth_action_keeps_the_tracker_in_the_lookout_region(
    corridor, planar_scene_from_segments
):
    """Fig. 4.6a: the target walks north past the short east face; the tracker keeps to the
    lookout band beside the target's line of sight past the south-east corner: in view, and
    never deeper than L inside the target's visibility (the band lies inside S_g). A thin
    band, L = V x one control period, the hardest to keep to."""
    segments, obstacles = corridor
    tracker = StealthTracker(CTX, StealthParams(risk="vantage", lookout=V * DT))
    band = tracker.lookout_distance(DT)
    x, x_t, v_t = np.array([9.32, -3.55]), np.array([13.5, 0.5]), np.array([0.0, 1.0])
    statuses = []
    for _ in range(25):
        scene = planar_scene_from_segments(
            segments, x, target=x_t, target_velocity=v_t, max_range=30.0
        )
        out = tracker.act(scene, DT)
        assert np.linalg.norm(out.velocity) <= V + 1e-9 and out.velocity[2] == 0.0
        statuses.append(out.terms.stealth.status)
        x, x_t = x + out.velocity[:2] * DT, x_t + v_t * DT
        assert exposed(x, x_t, obstacles, 30.0)  # the target is still in view
        assert -1e-3 <= shadow_offset(x, x_t) <= band + 0.05  # ... from inside the band
        assert not shapely.contains_xy(obstacles, *x)
    # inside S every step: the best vertex of 𝓛, or a catch-up run when the band swept on
    assert set(statuses) <= {STATUS_STEALTH, STATUS_TO_LOOKOUT}
    assert statuses.count(STATUS_STEALTH) >= 10


def test_terms_carry_the_geometry_for_recordings(corridor, planar_scene_from_segments):
    segments, _ = corridor
    scene = planar_scene_from_segments(
        segments, (9.32, -3.55), target=(13.5, 0.5), target_velocity=(0, 1)
    )
    d = StealthTracker(CTX, StealthParams(risk="vantage")).act(scene, DT).terms
    v_prime = d.stealth.v_prime
    assert v_prime.ndim == 2 and v_prime.shape[1] == 2 and np.all(np.isfinite(v_prime))
    assert Polygon(v_prime).contains(Point(13.5, 0.5))
    edges = d.stealth.edges
    assert edges.shape[1:] == (2, 2) and len(edges) >= 1
    # one stealth edge starts at the south-east corner (to the laser's ray spacing)
    assert np.min(np.linalg.norm(edges[:, 0] - SE_CORNER, axis=1)) < 0.05
    assert all(r.ndim == 2 and r.shape[1] == 2 for r in d.stealth.lookout_regions)
    assert all(r.ndim == 2 and r.shape[1] == 2 for r in d.stealth.feasible_region)
    assert all(p.shape == (3, 2) for p in d.stealth.feasible_pieces)
    assert d.stealth.lookout == pytest.approx(V * DEFAULT_LOOKOUT_TIME)


def test_best_vertex_maximises_the_request_over_the_feasible_vertices(
    corridor, planar_scene_from_segments
):
    """Theorem 3 away from obstacles (every straight move is clear): v Δt is the vertex of 𝓛
    with the largest projection on the unconstrained action (or 0 if that is no better)."""
    segments, _ = corridor
    tracker = StealthTracker(CTX, StealthParams(risk="sde", lookout=1.0))
    x = np.array(
        [8.18, -4.98]
    )  # 3 m down the line of sight past the corner, 0.7 m to its seen side
    scene = planar_scene_from_segments(segments, x, target=(13.5, 0.5), target_velocity=(0.0, 1.0))
    out = tracker.act(scene, DT)
    d = out.terms
    assert d.stealth.status == STATUS_STEALTH
    verts = np.vstack(d.stealth.feasible_region) - x
    request = np.asarray(d.stealth.request)
    best = max(float((verts @ request).max()), 0.0)
    assert float(out.velocity[:2] * DT @ request) == pytest.approx(best, rel=1e-9, abs=1e-12)


def test_no_stealth_edge_falls_back_to_chapter_3(planar_scene_from_segments, box_sides):
    """A convex room: the target sees all of V, there is no cover, and the tracker does what
    the chapter-3 tracker of its risk does."""
    room = box_sides((-8.0, -8.0), (8.0, 8.0))
    scene = planar_scene_from_segments(
        room, (-3.0, -2.0), target=(4.0, 5.0), target_velocity=(0.5, 0.5)
    )
    out = StealthTracker(CTX, StealthParams(risk="vantage")).act(scene, DT)
    assert out.terms.stealth.status == STATUS_NO_COVER
    assert len(out.terms.stealth.edges) == 0
    ref = Vantage2DTracker(CTX, Vantage2DParams()).act(scene, DT)
    np.testing.assert_allclose(out.velocity, ref.velocity)


def test_lost_target_runs_the_recovery(corridor, planar_scene_from_segments):
    segments, _ = corridor
    tracker = StealthTracker(CTX)
    seen = planar_scene_from_segments(
        segments, (12.0, -5.0), target=(13.5, 0.5), target_velocity=(0, 1)
    )
    tracker.act(seen, DT)
    lost = planar_scene_from_segments(segments, (12.0, -5.0), target=(13.5, 0.5), tracked=False)
    out = tracker.act(lost, DT)
    assert out.terms.stealth.status == STATUS_RECOVER
    assert out.mode != "track" and np.all(np.isfinite(out.velocity))


def test_degenerate_scenes_give_finite_bounded_actions(planar_scene_from_segments, box_sides):
    tiny = box_sides((-0.5, -0.5), (0.5, 0.5))  # boxed in: clearance violated everywhere
    cases = [
        planar_scene_from_segments(tiny, (0.0, 0.0), target=(0.2, 0.1), target_velocity=(1, 0)),
        planar_scene_from_segments(tiny, (0.0, 0.0), target=(0.0, 0.0)),  # target at the tracker
        planar_scene_from_segments(
            np.zeros((0, 2, 2)), (0.0, 0.0), target=(3.0, 1.0)
        ),  # open field
        planar_scene_from_segments(tiny, (0.0, 0.0), target=(7.0, 0.0)),  # estimate outside V
    ]
    for scene in cases:
        for risk in ("sde", "vantage"):
            out = StealthTracker(CTX, StealthParams(risk=risk)).act(scene, DT)
            assert np.all(np.isfinite(out.velocity)) and np.linalg.norm(out.velocity) <= V + 1e-9
            assert np.all(np.isfinite(out.terms.stealth.v_prime))


def test_scene_without_planar_slice_is_rejected(corridor, planar_scene_from_segments):
    segments, _ = corridor
    scene = planar_scene_from_segments(segments, (12.0, -5.0), target=(13.5, 0.5))
    no_slice = LocalScene(
        scene.tracker, scene.planes, scene.range_surface, scene.obstacle_points, scene.target
    )
    with pytest.raises(ValueError, match="planar"):
        StealthTracker(CTX).act(no_slice, DT)


@settings(
    max_examples=15, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    st.floats(10.8, 16.0),
    st.floats(-9.0, 9.0),
    st.floats(-math.pi, math.pi),
    st.sampled_from(["sde", "vantage"]),
)
def test_steps_stay_in_the_seen_free_space(
    corridor, planar_scene_from_segments, tx, ty, heading, risk
):
    """Whatever the target does in the east corridor, one step stays within R ∩ V, outside
    the obstacles, with |v| <= V."""
    segments, obstacles = corridor
    x = np.array([11.5, -4.0])
    scene = planar_scene_from_segments(
        segments, x, target=(tx, ty), target_velocity=(math.cos(heading), math.sin(heading))
    )
    out = StealthTracker(CTX, StealthParams(risk=risk, lookout=1.0)).act(scene, DT)
    step = out.velocity[:2] * DT
    assert np.linalg.norm(step) <= V * DT + 1e-9
    new = x + step
    assert Polygon(scene.planar.polygon).buffer(1e-6).contains(Point(new))
    assert obstacles.distance(Point(new)) > 0.3


def test_target_estimate_unknown_is_idle_or_recovery(corridor, planar_scene_from_segments):
    segments, _ = corridor
    scene = planar_scene_from_segments(segments, (12.0, -5.0))
    assert scene.target.tracked is False
    out = StealthTracker(CTX).act(scene, DT)
    assert out.terms.stealth.status == STATUS_RECOVER
    np.testing.assert_array_equal(out.velocity, np.zeros(3))
    assert isinstance(scene.target, TargetEstimate)
