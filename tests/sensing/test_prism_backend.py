"""The prism laser backend: the static city cast analytically a column at a time gives the
scans of MuJoCo's ray casts, on every bundled world, in flight, with noise, in a generated
city of yawed buildings, and against the reference 3-D slab test
(aerial_vantage.sensing.reference) on random boxes."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from aerial_vantage.config import LaserConfig
from aerial_vantage.experiment.bench import scaling_world
from aerial_vantage.sensing.casters import GroundPlane
from aerial_vantage.sensing.laser import Laser
from aerial_vantage.sensing.prism_caster import (
    TREE_MIN_BOXES,
    PrismBoxes,
    PrismCaster,
    prism_city,
)
from aerial_vantage.sensing.reference import slab_distances
from aerial_vantage.sim import Simulation
from aerial_vantage.world.world_file import bundled_worlds, load_world

# Off the worlds' round-number coordinates: a ray exactly through a box edge is a
# measure-zero tie the two backends may break differently.
OFFSET = np.array([0.0123, 0.0271, 0.0037])
ATOL = 1e-9
"""Distances agree to rounding (1e-13 m measured); the backends must agree within 1 mm."""


def _assert_same_scans(a, b) -> None:
    np.testing.assert_array_equal(np.isnan(a.ranges), np.isnan(b.ranges))
    np.testing.assert_array_equal(np.isfinite(a.ranges), np.isfinite(b.ranges))
    both = np.isfinite(a.ranges)
    np.testing.assert_allclose(a.ranges[both], b.ranges[both], atol=ATOL, rtol=0)
    np.testing.assert_array_equal(a.geom_ids, b.geom_ids)
    np.testing.assert_array_equal(a.target_mask, b.target_mask)


def _pair(world, seed=0, **kw):
    sims = [Simulation(world, seed=seed, backend=b, **kw) for b in ("mujoco", "prism")]
    assert sims[1].backend == "prism" and isinstance(sims[1].caster, PrismCaster)
    return sims


@pytest.mark.parametrize("name", sorted(bundled_worlds()))
def test_prism_matches_mujoco_on_bundled_worlds(name):
    world = load_world(name)
    sims = _pair(world)
    for sim in sims:
        sim.place(tracker=np.asarray(world.tracker.start) + OFFSET)
    a, b = (s.sweep() for s in sims)
    _assert_same_scans(a, b)
    assert sims[1].caster.fallbacks == 0  # cast analytically, not by MuJoCo


def test_prism_matches_mujoco_while_flying_turning_with_noise_and_dropout():
    """Same hits, so the seeded noise and dropouts fall alike; every heading's grid."""
    world = load_world("urban_blocks")
    world = dataclasses.replace(
        world, sensor=dataclasses.replace(world.sensor, noise_sigma=0.02, dropout=0.05)
    )
    sims = _pair(world, seed=3, dynamics="point")
    for sim in sims:
        sim.place(tracker=np.asarray(world.tracker.start) + OFFSET)
    for k in range(6):
        a, b = (s.step(np.array([1.5, 0.6 * k - 1.0, 0.3 * (-1) ** k]), 0.8) for s in sims)
        _assert_same_scans(a, b)
        assert np.isnan(a.ranges).any() and a.target_mask.any()
    assert sims[1].caster.fallbacks == 0


def test_prism_matches_mujoco_in_a_large_city_of_yawed_buildings():
    """A generated city past TREE_MIN_BOXES: the boxes near the sweep come from the STRtree."""
    world = scaling_world(17)
    assert len(world.buildings) >= TREE_MIN_BOXES
    assert any(b.yaw_deg % 90 for b in world.buildings)
    sims = _pair(world, dynamics="point")
    for k in range(4):
        a, b = (s.step(np.array([2.0, 1.0 - k, 0.2]), 0.5) for s in sims)
        _assert_same_scans(a, b)
    caster = sims[1].caster
    assert caster._tree is not None and caster.fallbacks == 0
    assert len(caster._near(sims[1].laser._group_origins)) < len(caster.boxes)


def test_one_column_group_and_lasers_looking_straight_up_and_down():
    """A laser that does not sweep (one group spanning 360 deg: no azimuth culling) and
    elevations of -90 and +90 deg give MuJoCo's scans."""
    world = load_world("urban_blocks")
    for sensor in (
        dataclasses.replace(world.sensor, sweep=False),
        LaserConfig(elevation_min_deg=-90.0, elevation_max_deg=90.0, azimuth_resolution_deg=3.0),
    ):
        w = dataclasses.replace(world, sensor=sensor)
        sims = _pair(w, dynamics="point")
        for sim in sims:
            sim.place(tracker=np.asarray(world.tracker.start) + OFFSET)
        _assert_same_scans(*(s.step(np.array([1.0, 0.5, 0.0]), 0.3) for s in sims))


def test_a_sweep_from_inside_a_building_is_left_to_mujoco():
    """Inside a box mj_multiRay reports its far side; the prism caster hands such a sweep
    to MuJoCo's casts."""
    world = load_world("urban_blocks")
    b = world.buildings[0]
    inside = np.array([b.center[0], b.center[1], 0.5 * b.size[2]]) + OFFSET
    sims = _pair(world)
    for sim in sims:
        sim.place(tracker=inside)
    a, c = (s.sweep() for s in sims)
    _assert_same_scans(a, c)
    assert sims[1].caster.fallbacks == 1


# ----------------------------------------------------------------- against a brute force


class _GroundOnly:
    """An inner caster with nothing but a ground plane (geom 0) the laser intersects itself,
    and no moving bodies."""

    static_fixed = True
    ground = GroundPlane(0.0, 0.0, 0.0, 0.0, 0.0, 0)

    def cast(self, origin, directions):  # pragma: no cover - the laser never asks here
        raise AssertionError("not used")

    def cast_into(self, origin, directions, dist, geom, **kw):
        dist.fill(-1.0)
        geom.fill(-1)

    def moving_spheres(self):
        return np.zeros((0, 3)), np.zeros(0)


def _random_boxes(rng: np.random.Generator, n: int) -> PrismBoxes:
    centre = np.column_stack([rng.uniform(-30, 30, (n, 2)), np.zeros(n)])
    half = rng.uniform(0.3, 6.0, (n, 3))
    centre[:, 2] = half[:, 2] + rng.choice([0.0, 2.0], n)  # on the ground, or floating
    yaw = rng.uniform(-np.pi, np.pi, n)
    yaw[: n // 3] = rng.choice([0.0, 0.5 * np.pi], n // 3)  # axis-aligned columns exist
    c, s = np.cos(yaw), np.sin(yaw)
    return PrismBoxes(
        centre=centre,
        axes=np.column_stack([c, s, -s, c]),
        half=half,
        rbound=np.linalg.norm(half, axis=1),
        geom=np.arange(1, n + 1, dtype=np.int32),
    )


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), groups=st.sampled_from([1, 7, 20]))
def test_cast_prisms_matches_a_brute_force_slab_test(seed, groups):
    rng = np.random.default_rng(seed)
    boxes = _random_boxes(rng, int(rng.integers(1, 25)))
    cutoff = float(rng.choice([25.0, 1e3]))
    caster = PrismCaster(_GroundOnly(), lambda: prism_city(boxes), cutoff=cutoff)
    config = LaserConfig(
        azimuth_resolution_deg=float(rng.choice([2.0, 3.7])),
        elevation_resolution_deg=float(rng.choice([2.0, 3.0])),
        min_range=0.0,
        max_range=500.0,
    )
    laser = Laser(config, caster, np.zeros(0, np.int32), rng, n_groups=groups)
    laser.begin(float(rng.uniform(-7, 7)))
    start = rng.uniform([-40, -40, 0.5], [40, 40, 25])
    step = rng.normal(0.0, 0.05, 3)
    step[2] = abs(step[2])  # the sweep stays above the ground
    for k in range(laser.n_groups):
        laser.cast_group(k, start + k * step, 0.0)
    scan = laser.finish()
    # Sweeps from inside a box are another backend's; the rest are this one's.
    if caster.fallbacks:
        return
    dirs = scan.directions.reshape(-1, 3)
    origins = np.broadcast_to(scan.origins[None], (*scan.shape, 3)).reshape(-1, 3)
    each = slab_distances(boxes, origins, dirs, cutoff)
    t = each.min(axis=1)
    t[t > config.max_range] = np.inf
    r, gid = scan.ranges.ravel(), scan.geom_ids.ravel()
    np.testing.assert_array_equal(np.isfinite(r), np.isfinite(t))
    hit = np.isfinite(r)
    np.testing.assert_allclose(r[hit], t[hit], atol=1e-9, rtol=0)
    # The geom reported is one the ray meets at that distance (of coplanar faces of
    # overlapping boxes, either), and the lowest-numbered one where the distance is unique.
    np.testing.assert_array_equal(gid[~hit], -1)
    np.testing.assert_allclose(each[hit, gid[hit]], t[hit], atol=1e-9, rtol=0)
    unique = np.count_nonzero(each[hit] <= t[hit, None] + 1e-9, axis=1) == 1
    np.testing.assert_array_equal(gid[hit][unique], each[hit][unique].argmin(axis=1))


# ------------------------------------------------------------------ the ground-truth segment


def test_segment_blocked_agrees_with_mj_ray_on_bundled_worlds():
    """Random segments above the ground (some starting inside a building): blocked exactly
    where MuJoCo's ray from a towards b hits a static geom before b."""
    from aerial_vantage.sensing.prism_caster import segment_blocked
    from aerial_vantage.sim.raycast import segment_clear
    from aerial_vantage.sim.state import STATIC_GROUPS

    rng = np.random.default_rng(5)
    for name in ("urban_blocks", "maze", "city_grid", "office"):
        sim = Simulation(load_world(name), backend="prism")
        city = sim.caster.city
        blocked = 0
        for _ in range(150):
            a = np.asarray(sim.sensor_position()) + rng.normal(0.0, [15.0, 15.0, 4.0])
            b = a + rng.normal(0.0, [20.0, 20.0, 6.0])
            a[2], b[2] = max(a[2], 0.2), max(b[2], 0.2)
            truth = not segment_clear(sim.model, sim.data, a, b, STATIC_GROUPS)
            assert segment_blocked(city, a, b) == truth, (name, a, b)
            blocked += truth
        assert 0 < blocked < 150, name


def test_a_large_citys_line_of_sight_goes_to_the_prism_boxes(monkeypatch):
    """From SEGMENT_PRISM_MIN boxes on, Simulation.segment_clear asks the prism city for a
    segment above the ground (mj_ray is not called) and agrees with mj_ray; a segment
    reaching the ground still goes to mj_ray."""
    from aerial_vantage.sim import raycast, state

    world = scaling_world(71)
    assert len(world.buildings) >= state.SEGMENT_PRISM_MIN
    sim = Simulation(world)
    calls = []
    real = raycast.segment_clear

    def counting(*args):
        calls.append(1)
        return real(*args)

    monkeypatch.setattr(state, "segment_clear", counting)
    rng = np.random.default_rng(2)
    a0 = np.asarray(sim.sensor_position())
    for _ in range(100):
        a = a0 + rng.normal(0.0, [10.0, 10.0, 3.0])
        b = a + rng.normal(0.0, [30.0, 30.0, 5.0])
        a[2], b[2] = max(a[2], 0.3), max(b[2], 0.3)
        assert sim.segment_clear(a, b) == real(sim.model, sim.data, a, b, state.STATIC_GROUPS)
    assert not calls
    sim.segment_clear(a0, np.array([a0[0], a0[1], -1.0]))
    assert calls == [1]
