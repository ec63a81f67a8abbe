"""The sweeping laser against hand-made MuJoCo scenes with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from aerial_vantage.config import (
    BuildingConfig,
    LaserConfig,
    TargetConfig,
    TrackerConfig,
    WorldConfig,
)
from aerial_vantage.sensing.sweep import ray_grid
from aerial_vantage.sim import Simulation


def box_world(**sensor) -> WorldConfig:
    """A tall box whose front face is the plane x = 9, tracker at the origin, target at +y."""
    return WorldConfig(
        name="box",
        tracker=TrackerConfig(start=(0.0, 0.0, 5.0), max_speed=3.0),
        target=TargetConfig(start=(0.0, 6.0, 5.0), max_speed=2.0, waypoints=((0.0, 6.0, 5.0),)),
        buildings=(BuildingConfig(center=(10.0, 0.0), size=(2.0, 20.0, 20.0)),),
        sensor=LaserConfig(**sensor),
    )


def col(scan, az_deg: float) -> int:
    return int(np.argmin(np.abs(np.degrees(scan.azimuths) - az_deg)))


def row(scan, el_deg: float) -> int:
    return int(np.argmin(np.abs(np.degrees(scan.elevations) - el_deg)))


def test_default_grid_is_32760_rays_with_a_horizontal_ring():
    az, el = ray_grid(LaserConfig())
    assert az.size * el.size == 32760
    assert np.isclose(el, 0.0).sum() == 1
    assert math.isclose(np.degrees(az[1] - az[0]), 1.0)


def test_box_at_known_distance_gives_that_range_within_1mm():
    sim = Simulation(box_world(), seed=0)
    scan = sim.sweep().validate()
    origin = sim.sensor_position()
    r, c = row(scan, 0.0), col(scan, 0.0)
    assert scan.ranges[r, c] == pytest.approx(9.0 - origin[0], abs=1e-3)
    # Every ray that reaches the face x = 9 reports |9 - x0| / dir_x within 1 mm.
    d = scan.directions
    expected = (9.0 - origin[0]) / d[..., 0]
    hit_face = (
        (d[..., 0] > 0.3)
        & np.isfinite(scan.ranges)
        & (scan.geom_ids == sim.model.geom("building0").id)
    )
    assert hit_face.sum() > 100
    np.testing.assert_allclose(scan.ranges[hit_face], expected[hit_face], atol=1e-3)


def test_misses_report_no_return_not_max_range():
    sim = Simulation(box_world(), seed=0)
    scan = sim.sweep()
    up_back = scan.ranges[row(scan, 20.0), col(scan, 180.0)]
    assert np.isinf(up_back)
    assert scan.geom_ids[row(scan, 20.0), col(scan, 180.0)] == -1
    assert not np.any(scan.ranges[np.isfinite(scan.ranges)] > scan.max_range)


def test_max_range_clips_far_hits_to_no_return():
    sim = Simulation(box_world(max_range=8.0), seed=0)
    scan = sim.sweep()
    assert np.isinf(scan.ranges[row(scan, 0.0), col(scan, 0.0)])


def test_target_geoms_are_reported_as_target():
    sim = Simulation(box_world(), seed=0)
    scan = sim.sweep()
    r, c = row(scan, 0.0), col(scan, 90.0)
    assert scan.target_mask[r, c]
    assert scan.geom_ids[r, c] in set(sim.built.geom_ids("target").tolist())
    assert scan.ranges[r, c] == pytest.approx(6.0, abs=0.8)
    # Only target geoms are flagged, and the tracker never sees itself.
    assert set(np.unique(scan.geom_ids[scan.target_mask])) <= set(
        sim.built.geom_ids("target").tolist()
    )
    assert not np.isin(scan.geom_ids, sim.built.geom_ids("tracker")).any()


def test_noise_and_dropout_are_seeded():
    a = Simulation(box_world(noise_sigma=0.02, dropout=0.05), seed=3).sweep()
    b = Simulation(box_world(noise_sigma=0.02, dropout=0.05), seed=3).sweep()
    c = Simulation(box_world(noise_sigma=0.02, dropout=0.05), seed=4).sweep()
    np.testing.assert_array_equal(a.ranges, b.ranges)
    assert not np.array_equal(np.nan_to_num(a.ranges), np.nan_to_num(c.ranges))
    assert 0.03 < np.isnan(a.ranges).mean() < 0.07


def test_points_at_a_mask_are_those_hit_points():
    scan = Simulation(box_world(noise_sigma=0.02, dropout=0.05), seed=3).sweep()
    rng = np.random.default_rng(0)
    for mask in (rng.random(scan.shape) < 0.3, np.isfinite(scan.ranges), scan.target_mask):
        got = scan.points_at(mask)
        assert got.shape == (np.count_nonzero(mask), 3)
        np.testing.assert_array_equal(got, scan.hit_points()[mask])  # NaN where no range
    assert scan.points_at(np.zeros(scan.shape, dtype=bool)).shape == (0, 3)


def test_fov_limit_narrows_the_image():
    scan = Simulation(box_world(fov_deg=180.0, azimuth_resolution_deg=0.5), seed=0).sweep()
    assert scan.shape[1] == 361
    assert np.degrees(scan.azimuths[0]) == pytest.approx(-90.0)
    assert scan.fov == pytest.approx(math.pi)


def test_sweep_casts_columns_from_the_moving_pose():
    sim = Simulation(box_world(), seed=0, dynamics="point")
    scan = sim.step(np.array([2.0, 0.0, 0.0]))
    x = scan.origins[:, 0]
    assert np.all(np.diff(x) >= -1e-9)  # later columns were cast from further along the path
    assert x[-1] == pytest.approx(x[0] + 2.0 * sim.dt * (1 - 1 / sim.n_substeps))
    assert np.unique(scan.times).size == sim.n_substeps


@pytest.mark.parametrize("sensor", [{"sweep": False}, {"azimuth_resolution_deg": 30.0}])
def test_a_laser_with_fewer_groups_than_sub_steps_casts_each_at_the_end_of_its_share(sensor):
    """A laser that does not sweep casts its one group from the pose at the end of the
    control period; one with 12 columns (12 groups for 20 sub-steps) casts group j after
    sub-step (j + 1) * 20 // 12."""
    sim = Simulation(box_world(**sensor), seed=0, dynamics="point")
    groups, n = sim.laser.n_groups, sim.n_substeps
    assert groups < n
    scan = sim.step(np.array([2.0, 0.0, 0.0]))
    x = np.unique(scan.origins[:, 0])
    assert x.size == groups and x[-1] == pytest.approx(2.0 * sim.dt)
    after = (np.arange(1, groups + 1) * n) // groups  # sub-steps done when each is cast
    np.testing.assert_allclose(x, 2.0 * sim.dt * after / n)


class _CastOnly:
    """MuJoCo rays through the plain ``cast`` only: the laser cannot cast into its buffers."""

    def __init__(self, inner):
        self.inner = inner

    def cast(self, origin, directions):
        return self.inner.cast(origin, directions)


@pytest.mark.parametrize(
    "noise, dropout, min_range",
    [(0.0, 0.0, 0.3), (0.0, 0.0, 8.0), (0.0, 0.05, 0.3), (0.02, 0.05, 8.0)],
)
def test_casting_into_the_laser_buffers_gives_the_scans_of_plain_casts(noise, dropout, min_range):
    """Unequal column groups (514 columns in 20), a turning sensor, with and without noise,
    dropouts and hits nearer than the minimum range: the laser's group-major buffers give
    every field of every scan exactly as plain casts do."""
    from dataclasses import fields, replace

    from aerial_vantage.world.world_file import load_world

    sensor = LaserConfig(
        azimuth_resolution_deg=0.7, noise_sigma=noise, dropout=dropout, min_range=min_range
    )
    world = replace(load_world("urban_blocks"), sensor=sensor)
    sims = [Simulation(world, backend="mujoco", seed=2) for _ in range(2)]
    sims[1].caster = _CastOnly(sims[1].caster)
    sims[1].reset(2)
    widths = {len(g) for g in sims[0].laser.groups}
    assert len(widths) == 2
    for k in range(3):
        a, b = (s.step(np.array([1.0, 0.4 * k, 0.2]), 0.5) for s in sims)
        for f in fields(a):
            x, y = getattr(a, f.name), getattr(b, f.name)
            if isinstance(x, np.ndarray):
                assert x.dtype == y.dtype and x.shape == y.shape, f.name
                assert x.tobytes() == y.tobytes(), f.name
            else:
                assert x == y, f.name
        assert a.target_mask.any() and np.isinf(a.ranges).any()
        assert np.isnan(a.ranges).any() == (dropout > 0 or min_range > 1.0)


@pytest.mark.parametrize("deferred", [True, False])
@pytest.mark.parametrize("noise", [0.0, 0.02])
@pytest.mark.parametrize(
    "tracker, target_offset",
    [((9.8, -3.0, 7.0), (0.0, 8.0, 0.0)), ((100.0, 20.0, 7.0), (-5.0, 1.0, 1.0))],
)
def test_leaving_the_ground_and_unseen_targets_to_the_laser_changes_no_ray(
    tracker, target_offset, noise, deferred
):
    """The MuJoCo caster leaves the ground plane to the laser's analytic intersection and the
    helicopters out of the groups that cannot see them; the static city is cast at the end
    of the sweep (``deferred``, as the city does not move) or with the helicopters at each
    sub-step. The scans are those of plain casts of everything, bit for bit: at the start
    pose, and 8 m from the ground's edge, where rays leave its extent within the range
    (checked ray by ray)."""
    from dataclasses import fields, replace

    from aerial_vantage.world.world_file import load_world

    world = load_world("urban_blocks")
    world = replace(world, sensor=replace(world.sensor, noise_sigma=noise))
    sims = [Simulation(world, backend="mujoco", seed=3, dynamics="point") for _ in range(2)]
    assert sims[0].caster.static_fixed
    if not deferred:
        sims[0].caster.static_fixed = False
        sims[0].reset(3)
    sims[1].caster = _CastOnly(sims[1].caster)
    sims[1].reset(3)
    assert sims[0].caster.ground is not None and sims[0].laser._ground is not None
    for sim in sims:
        sim.place(tracker=np.array(tracker), target=np.array(tracker) + target_offset)
    for k in range(3):
        a, b = (s.step(np.array([1.0, 0.5 * k, -0.3]), 0.4) for s in sims)
        for f in fields(a):
            x, y = getattr(a, f.name), getattr(b, f.name)
            if isinstance(x, np.ndarray):
                assert x.tobytes() == y.tobytes(), f.name
        ground = a.geom_ids == sims[0].caster.ground.geom
        assert ground.any() and a.target_mask.any()
    assert 0 < sims[0].laser.groups_skipped < 3 * sims[0].laser.n_groups
    if tracker[0] > 50:  # past the edge the rays that head down and east meet no ground
        below = a.elevations < -0.2
        east = np.abs(np.angle(np.exp(1j * (a.azimuths + a.heading)))) < 0.3
        assert np.isinf(a.ranges[np.ix_(below, east)]).any()
        assert ground[np.ix_(below, ~east)].any()


def test_the_laser_matches_plain_casts_from_random_poses():
    """Random poses in and around urban_blocks (low and high, beyond the ground's edge, the
    target near the tracker) and random commands, with noise and dropouts: the laser's
    split and sector casts and analytic ground give the scans of plain casts, bit for
    bit."""
    from dataclasses import replace

    from aerial_vantage.world.geometry import points_in_boxes, world_boxes
    from aerial_vantage.world.world_file import load_world

    world = load_world("urban_blocks")
    world = replace(world, sensor=replace(world.sensor, noise_sigma=0.02, dropout=0.03))
    sims = [Simulation(world, backend="mujoco", seed=4, dynamics="point") for _ in range(2)]
    sims[1].caster = _CastOnly(sims[1].caster)
    sims[1].reset(4)
    boxes, rng = world_boxes(world), np.random.default_rng(11)
    for _ in range(12):
        while True:
            tracker = rng.uniform([-120.0, -120.0, 0.4], [120.0, 120.0, 45.0])
            target = tracker + rng.normal(0.0, 6.0, 3)
            target[2] = max(target[2], 0.5)
            if not points_in_boxes(boxes, np.array([tracker, target])).any():
                break
        yaw, command = float(rng.uniform(-3.0, 3.0)), rng.normal(0.0, 2.0, 3)
        for sim in sims:
            sim.place(tracker=tracker, target=target, tracker_yaw=yaw)
        a, b = (sim.step(command, 0.7) for sim in sims)
        for name in ("ranges", "geom_ids", "target_mask", "origins", "directions"):
            assert getattr(a, name).tobytes() == getattr(b, name).tobytes(), name
    assert sims[0].caster.sector_geoms_left_out > 0  # the city was cast sector by sector


class _Unbounded:
    """A split caster without moving-body bounds: the laser casts every group."""

    def __init__(self, inner):
        self.inner = inner

    def cast(self, origin, directions):
        return self.inner.cast(origin, directions)

    def cast_static(self, origins, directions):
        return self.inner.cast_static(origins, directions)

    def cast_dynamic(self, origin, directions):
        return self.inner.cast_dynamic(origin, directions)


@pytest.mark.parametrize(
    "target_offset, skips",
    [((6.0, 0.0, 0.0), True), ((0.5, -4.0, 1.5), True), ((0.0, 0.0, -1.2), False)],
)
def test_skipping_groups_that_cannot_see_the_target_changes_no_ray(target_offset, skips):
    """The groups the moving-body bound skips would have found nothing: the scan is the same
    as when every group is cast, target rays included. Right below the tracker the target's
    cone holds the pole, so no group is skipped."""
    from aerial_vantage.world.world_file import load_world

    world = load_world("urban_blocks")
    sims = [Simulation(world, seed=0, backend="embree", dynamics="point") for _ in range(2)]
    start = np.asarray(world.tracker.start)
    for sim in sims:
        sim.place(tracker=start, target=start + np.asarray(target_offset))
    sims[1].laser.caster = _Unbounded(sims[1].laser.caster)
    sims[1].laser._spheres = None
    for k in range(3):
        a, b = (s.step(np.array([1.0, 0.5 * k, 0.0]), 0.4) for s in sims)
        np.testing.assert_array_equal(a.ranges, b.ranges)
        np.testing.assert_array_equal(a.geom_ids, b.geom_ids)
        assert a.target_mask.any()
    assert (sims[0].laser.groups_skipped > 0) == skips
    assert sims[1].laser.groups_skipped == 0


def _sector_rays_meeting(centre, radius, lo, width, elevations):
    """Elevations (25 x 25,) of sampled rays of the sector, and which of them pass through
    the sphere."""
    az = np.linspace(lo, lo + width, 25)
    el = np.linspace(*elevations, 25)
    a, e = np.meshgrid(az, el)
    d = np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)], axis=-1).reshape(-1, 3)
    along = d @ centre
    return e.ravel(), (along > 0) & (centre @ centre - along**2 <= radius**2)


_SPHERE_AND_SECTOR = given(
    st.floats(-30.0, 30.0),
    st.floats(-30.0, 30.0),
    st.floats(-10.0, 10.0),
    st.floats(0.05, 3.0),
    st.floats(-4.0, 4.0),
    st.floats(0.01, 1.0),
)
"""A sphere's centre (x, y, z) and radius, and a sector's first azimuth and width."""


@settings(max_examples=200, deadline=None)
@_SPHERE_AND_SECTOR
def test_sector_bound_never_misses_a_ray_that_meets_the_sphere(x, y, z, radius, lo, width):
    """Sampled rays of the sector that pass through the sphere imply the bound says True."""
    from aerial_vantage.sensing.sweep import sector_may_meet

    centre = np.array([x, y, z])
    elevations = (-0.5, 0.3)
    _, meets = _sector_rays_meeting(centre, radius, lo, width, elevations)
    if np.linalg.norm(centre) <= radius or meets.any():
        assert sector_may_meet(centre, radius, (lo, lo + width), elevations)


@settings(max_examples=200, deadline=None)
@_SPHERE_AND_SECTOR
def test_sector_band_holds_every_ray_that_meets_the_sphere(x, y, z, radius, lo, width):
    """Sampled rays of the sector that pass through the sphere lie within the elevations
    the band gives (and there is a band)."""
    from aerial_vantage.sensing.sweep import sector_band

    centre = np.array([x, y, z])
    elevations = (-0.5, 0.3)
    e, meets = _sector_rays_meeting(centre, radius, lo, width, elevations)
    band = sector_band(centre, radius, (lo, lo + width), elevations)
    if np.linalg.norm(centre) <= radius:
        assert band == elevations
    if meets.any():
        assert band is not None
        hit = e[meets]
        assert band[0] <= hit.min() and hit.max() <= band[1]


def _mixed_city(rng: np.random.Generator):
    """A ground plane and 60 static geoms of every primitive kind about the origin: upright
    boxes at any yaw, tilted boxes, cylinders, capsules, spheres and ellipsoids, some of
    them straddling the -x axis from the origins the test casts from."""
    import mujoco

    spec = mujoco.MjSpec()
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[60.0, 60.0, 0.1], group=0)
    kinds = [
        mujoco.mjtGeom.mjGEOM_BOX,
        mujoco.mjtGeom.mjGEOM_CYLINDER,
        mujoco.mjtGeom.mjGEOM_CAPSULE,
        mujoco.mjtGeom.mjGEOM_SPHERE,
        mujoco.mjtGeom.mjGEOM_ELLIPSOID,
    ]
    for i in range(60):
        kind = kinds[0] if i < 36 else kinds[i % len(kinds)]
        size = rng.uniform([0.3, 0.3, 1.0], [6.0, 6.0, 12.0])
        x, y = rng.uniform(-40.0, 40.0, 2)
        yaw = rng.uniform(-math.pi, math.pi)
        quat = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
        if i % 9 == 8:  # tilted: its footprint is bounded by its bounding sphere
            quat = list(np.r_[np.cos(0.3), np.sin(0.3) * rng.normal(size=3) / np.sqrt(3)])
        spec.worldbody.add_geom(
            type=kind, size=size, pos=[x, y, size[2]], quat=quat, group=1, rgba=[1, 1, 1, 1]
        )
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data


@pytest.mark.parametrize("cutoff", [70.0, None])
def test_sector_casts_hit_what_plain_casts_hit(cutoff):
    """Casting the static city sector by sector, each without the geoms its sector cannot
    meet, gives the hits of plain casts bit for bit: from origins between the geoms, above
    their roofs (inside a footprint) and outside the city, with rays on the sectors' edges,
    in sectors of every width, with a cutoff that leaves far geoms out and without one;
    and it does leave geoms out."""
    import mujoco

    from aerial_vantage.sim.raycast import MujocoRayCaster, geomgroup

    rng = np.random.default_rng(3)
    model, data = _mixed_city(rng)
    cutoff = mujoco.mjMAXVAL if cutoff is None else cutoff
    caster = MujocoRayCaster(model, data, geomgroup(0, 1), cutoff=cutoff)
    assert caster.static_fixed
    groups_before = model.geom_group.copy()
    elevations = np.radians(np.linspace(-85.0, 85.0, 35))
    for trial in range(40):
        if trial % 4 == 0:  # above a geom's roof, inside its footprint
            g = int(rng.integers(1, model.ngeom))
            origin = data.geom_xpos[g] + [*rng.uniform(-0.2, 0.2, 2), 14.0]
        else:
            origin = np.r_[rng.uniform(-50.0, 50.0, 2), rng.uniform(0.3, 25.0)]
        n_groups = int(rng.choice([4, 12, 36]))
        half = math.pi / n_groups
        mids = rng.uniform(-math.pi, math.pi) + 2.0 * half * np.arange(n_groups)
        origins = origin + rng.normal(0.0, 0.3, (n_groups, 3))  # a moving sensor
        directions = []
        for mid in mids:
            az = mid + np.linspace(-half, half, 9)  # the sector's edges included
            a, e = np.meshgrid(az, elevations)
            d = np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)], -1)
            directions.append(np.ascontiguousarray(d.reshape(-1, 3)))
        n = directions[0].shape[0]
        got = ([np.empty(n) for _ in mids], [np.empty(n, np.int32) for _ in mids])
        want = ([np.empty(n) for _ in mids], [np.empty(n, np.int32) for _ in mids])
        caster.cast_static_sectors(origins, directions, *got, mids, half)
        for k in range(n_groups):
            caster.cast_into(origins[k], directions[k], want[0][k], want[1][k], moving=False)
            assert got[0][k].tobytes() == want[0][k].tobytes(), (trial, k)
            assert got[1][k].tobytes() == want[1][k].tobytes(), (trial, k)
        assert np.array_equal(model.geom_group, groups_before)
    # most geoms lie outside most sectors
    assert caster.sector_geoms_left_out > 0.5 * 40 * 12 * (model.ngeom - 1)
    # footprints wholly west of the origin, some across the -x axis (where mj_multiRay's
    # azimuth bounds wrap), are all left out of a sector facing east
    fp = caster._footprints
    west = fp.cx.max(axis=0) < -1.0
    assert np.any(west & (fp.cy.min(axis=0) < 0.0) & (fp.cy.max(axis=0) > 0.0))
    before = caster.sector_geoms_left_out
    origin, d = np.array([[0.0, 0.0, 2.0]]), np.array([[1.0, 0.0, 0.0]])
    caster.cast_static_sectors(origin, [d], [np.empty(1)], [np.empty(1, np.int32)], [0.0], 0.1)
    assert caster.sector_geoms_left_out - before >= np.count_nonzero(west)
