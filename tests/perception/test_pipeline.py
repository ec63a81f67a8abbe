"""The perception front door: validation, degenerate scans, determinism, describe_scene."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from aerial_vantage.perception import Perception, TrackerState, describe_scene
from aerial_vantage.perception.scene import PLANE_HORIZONTAL
from aerial_vantage.sensing.scan import RangeScan


def state(scan, time=0.0):
    return TrackerState(np.asarray(scan.origins[-1]), np.zeros(3), time=time)


def replace(scan, **fields):
    return dataclasses.replace(scan, **fields)


def test_bad_scans_raise_value_error(raycast):
    scan = raycast((0.0, 0.0, 2.0))
    perceive = Perception()
    h, w = scan.shape
    bad = {
        "origins shape": replace(scan, origins=np.zeros((w - 1, 3))),
        "directions shape": replace(scan, directions=scan.directions[:, :, :2]),
        "NaN directions": replace(
            scan,
            directions=np.where(np.arange(h * w).reshape(h, w, 1) == 7, np.nan, scan.directions),
        ),
        "non-unit directions": replace(scan, directions=2.0 * scan.directions),
        "ranges 1-D": replace(scan, ranges=scan.ranges.ravel()),
        "negative range": replace(
            scan, ranges=np.where(np.arange(h * w).reshape(h, w) == 3, -1.0, scan.ranges)
        ),
        "-inf range": replace(
            scan, ranges=np.where(np.arange(h * w).reshape(h, w) == 3, -np.inf, scan.ranges)
        ),
        "integer ranges": replace(scan, ranges=np.zeros((h, w), dtype=np.int64)),
        "target mask dtype": replace(scan, target_mask=np.zeros((h, w), dtype=np.int8)),
        "elevations order": replace(scan, elevations=scan.elevations[::-1].copy()),
        "fov": replace(scan, fov=0.0),
        "max range": replace(scan, max_range=np.inf),
        "NaN origin": replace(scan, origins=np.full((w, 3), np.nan)),
    }
    for name, s in bad.items():
        with pytest.raises(ValueError):
            perceive(s, state(scan))
            pytest.fail(name)
    with pytest.raises(ValueError, match="RangeScan"):
        perceive("not a scan", state(scan))
    with pytest.raises(ValueError, match="TrackerState"):
        perceive(scan, TrackerState(np.array([np.nan, 0, 0]), np.zeros(3)))


def empty_scan() -> RangeScan:
    return RangeScan(
        origins=np.zeros((0, 3)),
        directions=np.zeros((0, 0, 3)),
        ranges=np.zeros((0, 0)),
        geom_ids=np.zeros((0, 0), np.int32),
        target_mask=np.zeros((0, 0), bool),
        azimuths=np.zeros(0),
        elevations=np.zeros(0),
        times=np.zeros(0),
    )


def test_empty_scan_gives_an_empty_scene():
    me = TrackerState(np.array([1.0, 2.0, 3.0]), np.zeros(3))
    scene = Perception()(empty_scan(), me, planar=True)
    assert len(scene.planes) == 0 and np.allclose(scene.planes.origin, [1, 2, 3])
    assert scene.range_surface.coverage == 0.0
    assert scene.obstacle_points.shape == (0, 3)
    assert not scene.target.detected and not scene.target.tracked
    assert scene.planar is not None and len(scene.planar.polygon) == 0
    json.dumps(describe_scene(scene), allow_nan=False)


def test_all_dropouts_and_all_no_return(raycast):
    scan = raycast((0.0, 0.0, 2.0), [((7.85, -5.0, 0.0), (8.15, 5.0, 3.0))])
    perceive = Perception()
    dropouts = perceive(replace(scan, ranges=np.full(scan.shape, np.nan)), state(scan))
    assert len(dropouts.planes) == 0 and dropouts.range_surface.coverage == 0.0
    assert dropouts.obstacle_points.shape == (0, 3)
    nothing = perceive(replace(scan, ranges=np.full(scan.shape, np.inf)), state(scan, 0.1))
    assert len(nothing.planes) == 0 and nothing.range_surface.coverage == 1.0
    # Half the columns dropped: the planes of the other half remain, nothing new appears.
    half = scan.ranges.copy()
    half[:, 90:270] = np.nan
    scene = perceive(replace(scan, ranges=half), state(scan, 0.2))
    assert np.sum(scene.planes.kind == PLANE_HORIZONTAL) == 1


def test_sweeping_origins(raycast, make_wall):
    """Each column is cast from its own origin (the tracker moves 0.5 m during the sweep):
    the wall's top edge is still one horizontal plane, seen from the latest origin."""
    wall = make_wall((8.0, -5.0), (8.0, 5.0), 3.0)
    a = raycast((0.0, 0.0, 2.0), [wall])
    b = raycast((0.5, 0.0, 2.0), [wall])
    origins = np.linspace([0.0, 0.0, 2.0], [0.5, 0.0, 2.0], a.shape[1])
    ranges = np.where(np.arange(a.shape[1]) < 180, a.ranges, b.ranges)
    mixed = replace(a, origins=origins, ranges=ranges)
    scene = Perception()(mixed, state(mixed))
    assert np.sum(scene.planes.kind == PLANE_HORIZONTAL) == 1
    assert np.allclose(scene.planes.origin, [0.5, 0.0, 2.0])


def test_same_scan_same_scene(raycast, city_boxes):
    scan = raycast(
        (2.0, 1.0, 8.0), city_boxes, noise_sigma=0.02, dropout=0.05, rng=np.random.default_rng(7)
    )
    s1 = Perception()(scan, state(scan), planar=True)
    s2 = Perception()(scan, state(scan), planar=True)
    for name in ("edge_start", "edge_end", "n_hat", "r_hat", "p_hat", "support", "kind"):
        assert np.array_equal(getattr(s1.planes, name), getattr(s2.planes, name))
    assert np.array_equal(s1.obstacle_points, s2.obstacle_points)
    assert np.array_equal(s1.planar.polygon, s2.planar.polygon)


def test_describe_scene_is_json_ready(raycast, make_wall):
    scan = raycast(
        (0.0, 0.0, 2.0), [make_wall((8.0, -5.0), (8.0, 5.0), 3.0)], target=((4.0, 2.0, 2.0), 0.4)
    )
    scene = Perception()(scan, state(scan), planar=True)
    d = json.loads(json.dumps(describe_scene(scene), allow_nan=False))
    assert set(d) >= {
        "tracker",
        "planes",
        "plane_counts",
        "range_surface",
        "target",
        "planar",
        "origin",
    }
    assert len(d["planes"]) == len(scene.planes) == 3
    assert d["plane_counts"] == {"vertical": 2, "horizontal": 1, "oblique": 0}
    top = next(p for p in d["planes"] if p["kind"] == "horizontal")
    assert set(top) >= {
        "edge_start",
        "edge_end",
        "occlusion_vertices",
        "n_hat",
        "r_hat",
        "p_hat",
        "support",
    }
    assert top["occlusion_vertices"] == [top["edge_start"], top["edge_end"]]
    assert top["distance"] == pytest.approx(np.hypot(7.85, 1.0), abs=0.1)
    assert d["range_surface"]["fov_bounds"] is None
    assert 0.0 < d["range_surface"]["coverage"] < 1.0
    assert d["target"]["detected"] and d["target"]["velocity"] is None
    assert d["planar"]["n_vertices"] > 0 and isinstance(d["planar"]["gaps"], list)
    # Never seen: positions are null, not NaN.
    empty = Perception()(raycast((0.0, 0.0, 2.0), ground=False), state(scan))
    t = describe_scene(empty)["target"]
    assert t["position"] is None and t["steps_since_seen"] is None and t["velocity_sigma"] is None


def test_directions_are_checked_whatever_array_holds_them(raycast):
    """No array is trusted for being read-only or having passed before: a bad direction
    array fails the scan check behind a good one, frozen or not."""
    from aerial_vantage.sensing.sweep import sensor_directions

    scan = raycast((0.0, 0.0, 2.0))
    frozen = sensor_directions(scan.azimuths, scan.elevations, scan.heading)
    assert not frozen.flags.writeable
    good = replace(scan, directions=frozen)
    good.validate()
    bad = frozen.copy()
    bad[3, 4] = np.nan
    bad.flags.writeable = False
    with pytest.raises(ValueError, match="directions"):
        replace(scan, directions=bad).validate()
    with pytest.raises(ValueError, match="directions"):
        replace(scan, directions=2.0 * frozen).validate()
    good.validate()
    with pytest.raises(ValueError, match="directions"):
        replace(
            scan, directions=sensor_directions(scan.azimuths, scan.elevations, np.nan)
        ).validate()


def test_the_lasers_scans_are_read_only_and_skip_the_checks_only_as_made():
    """A scan from the laser (finite poses) is frozen and carries ``validated``, so
    perception does not check it again; any other scan -- one derived from it by
    ``replace``, a copy or an unpickled one included -- is checked."""
    import copy
    import pickle

    from aerial_vantage.perception.pipeline import check_scan
    from aerial_vantage.sim import Simulation
    from aerial_vantage.world.world_file import load_world

    scan = Simulation(load_world("single_wall"), seed=0).sweep()
    assert scan.validated and check_scan(scan) is scan
    for name in ("origins", "directions", "ranges", "geom_ids", "target_mask", "times"):
        assert not getattr(scan, name).flags.writeable, name
        with pytest.raises(ValueError, match="read-only"):
            getattr(scan, name).flat[0] = 0
    bad = dataclasses.replace(scan, ranges=np.full(scan.shape, -1.0))
    assert not bad.validated
    with pytest.raises(ValueError, match="non-negative"):
        check_scan(bad)
    assert not copy.copy(scan).validated
    assert not pickle.loads(pickle.dumps(scan)).validated
    with pytest.raises(TypeError):
        RangeScan(**{**_fields(scan), "validated": True})
    assert not RangeScan(**_fields(scan)).validated


def _fields(scan):
    return {f.name: getattr(scan, f.name) for f in dataclasses.fields(scan) if f.init}


def _same_volumetric(a, b):
    for name in ("edge_start", "edge_end", "n_hat", "r_hat", "p_hat", "support", "kind"):
        assert np.array_equal(getattr(a.planes, name), getattr(b.planes, name))
    assert np.array_equal(a.obstacle_points, b.obstacle_points)
    for name in ("directions", "fov"):
        assert np.array_equal(getattr(a.range_surface, name), getattr(b.range_surface, name))


def test_planar_scene_computes_the_3d_parts_when_first_read(raycast, city_boxes, monkeypatch):
    scan = raycast((2.0, 1.0, 8.0), city_boxes)
    eager = Perception()(scan, state(scan))
    assert eager.volumetric_ready and len(eager.planes) > 0

    from aerial_vantage.perception import pipeline

    calls = []
    real = pipeline.occlusion_planes
    monkeypatch.setattr(pipeline, "occlusion_planes", lambda *a: calls.append(1) or real(*a))
    lazy = Perception()(scan, state(scan), planar=True)
    assert not lazy.volumetric_ready and calls == []
    assert lazy.planar is not None and lazy.target.detected == eager.target.detected
    assert len(lazy.range_surface.directions) == len(eager.range_surface.directions)
    assert lazy.volumetric_ready and calls == [1]
    _same_volumetric(lazy, eager)
    lazy.planes, lazy.obstacle_points  # noqa: B018 - read again: computed once
    assert calls == [1]


def test_deferred_scene_copies_and_pickles_with_its_3d_parts(raycast, city_boxes):
    import copy
    import pickle

    scan = raycast((2.0, 1.0, 8.0), city_boxes)
    eager = Perception()(scan, state(scan))
    for make in (
        lambda s: pickle.loads(pickle.dumps(s)),
        copy.copy,
        lambda s: dataclasses.replace(s, max_range=50.0),
    ):
        lazy = Perception()(scan, state(scan), planar=True)
        other = make(lazy)
        assert other.volumetric_ready
        _same_volumetric(other, eager)
    with pytest.raises(AttributeError, match="no attribute 'nonsense'"):
        Perception()(scan, state(scan), planar=True).nonsense  # noqa: B018


@pytest.mark.parametrize("world", ["urban_blocks", "maze", "city_grid", "two_buildings"])
def test_perceptions_planes_pass_the_trackers_check_they_skip(world):
    """Perception's planes are frozen and marked valid by construction, so the trackers skip
    their check: the check itself, run on an unmarked copy, accepts every one of them
    (noisy scans with dropouts, the tracker climbing and turning)."""
    from aerial_vantage.sim import Simulation
    from aerial_vantage.tracking.vantage3d import valid_planes
    from aerial_vantage.world.world_file import load_world

    base = Simulation(load_world(world), seed=1).laser_config
    laser = dataclasses.replace(base, noise_sigma=0.02, dropout=0.01)
    sim = Simulation(load_world(world), seed=1, laser=laser)
    perception = Perception()
    n_planes = 0
    for k in range(6):
        scan = sim.step(np.array([1.0, -0.5, 0.4]), 0.3)
        scene = perception(scan, TrackerState(sim.body_position("tracker"), np.zeros(3), time=k))
        planes = scene.planes
        assert planes.validated
        assert not dataclasses.replace(planes).validated and not planes.subset([0]).validated
        assert not planes.n_hat.flags.writeable
        assert valid_planes(dataclasses.replace(planes)).all()
        n_planes += len(planes)
    assert n_planes > 0


def test_one_pass_classifies_the_rays_once_and_hands_them_on(raycast, city_boxes, monkeypatch):
    """Every stage reads the one Rays of the scan: it is classified once per call, with the
    planar slice and the 3-D parts (read later) both, and the ring of the planar slice is a
    row of that classification, not a scan classified again."""
    from aerial_vantage.perception import discontinuities, pipeline, planar, rays

    scan = raycast((2.0, 1.0, 8.0), city_boxes, target=((6.0, 2.0, 8.0), 0.5))
    classified, found = [], []
    monkeypatch.setattr(
        pipeline, "classify", lambda s: classified.append(rays.classify(s)) or classified[-1]
    )
    real_find = discontinuities.find_discontinuities

    def find(r, config):
        found.append(r)
        return real_find(r, config)

    monkeypatch.setattr(pipeline, "find_discontinuities", find)
    monkeypatch.setattr(planar, "find_discontinuities", find)
    scene = Perception()(scan, state(scan), planar=True)
    assert len(scene.planes) > 0 and scene.planar is not None
    assert len(classified) == 1
    whole = classified[0]
    ring, volume = found  # the planar slice first, then the 3-D parts when read
    assert volume is whole
    row = planar.ring_row(scan.elevations)
    assert ring.scan.shape == (1, scan.shape[1])
    for name in ("hit", "no_return", "unknown", "target"):
        assert np.shares_memory(getattr(ring, name), getattr(whole, name)), name
        assert np.array_equal(getattr(ring, name)[0], getattr(whole, name)[row]), name
