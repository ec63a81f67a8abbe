"""The procedural city generator: layout invariants, validity of generated worlds,
collision-free paths and determinism."""

from __future__ import annotations

import tomllib

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from aerial_vantage.config import BuildingConfig
from aerial_vantage.errors import UserError
from aerial_vantage.world.generator import (
    WorldOptions,
    block_centers,
    generate_city,
    generate_world,
    street_lines,
)
from aerial_vantage.world.geometry import (
    footprint_polygons,
    obstacle_boxes,
    segment_clearance,
    segments_hit_boxes,
    world_boxes,
)
from aerial_vantage.world.world_file import parse_world
from aerial_vantage.world.world_writer import world_to_toml


def test_street_lines_and_blocks_hand_computed() -> None:
    # 3 x 2 blocks of 20 m, streets of 10 m: pitch 30 m.
    X, Y = street_lines((3, 2), 20.0, 10.0)
    np.testing.assert_allclose(X, [-45.0, -15.0, 15.0, 45.0])
    np.testing.assert_allclose(Y, [-30.0, 0.0, 30.0])
    c = block_centers((3, 2), 20.0, 10.0)
    np.testing.assert_allclose(c, [[-30, -15], [0, -15], [30, -15], [-30, 15], [0, 15], [30, 15]])


def test_full_grid_city_covers_every_block() -> None:
    city = generate_city(
        1, kind="grid", blocks=(3, 2), block_size=20.0, street_width=10.0, fill=1.0
    )
    assert [b.center for b in city] == [tuple(c) for c in block_centers((3, 2), 20.0, 10.0)]
    assert all(b.size[:2] == (20.0, 20.0) and b.yaw_deg == 0.0 for b in city)
    assert all(6.0 <= b.size[2] <= 30.0 for b in city)
    assert generate_city(1, blocks=(3, 2), fill=0.0) == []


@pytest.mark.parametrize("kind", ["grid", "jittered"])
@pytest.mark.parametrize("seed", range(6))
def test_city_buildings_stay_inside_their_blocks(kind: str, seed: int) -> None:
    blocks, b, w = (4, 3), 18.0, 8.0
    city = generate_city(
        seed, kind=kind, blocks=blocks, block_size=b, street_width=w, height_range=(5, 40)
    )
    polys = footprint_polygons(obstacle_boxes(city))
    cells = shapely.box(
        *(block_centers(blocks, b, w) - b / 2).T, *(block_centers(blocks, b, w) + b / 2).T
    )
    assert all(any(cell.covers(p) for cell in cells) for p in polys)
    # So every street keeps its full width: its centre line is w / 2 from every footprint.
    X, Y = street_lines(blocks, b, w)
    lines = [[[x, Y[0]], [x, Y[-1]]] for x in X] + [[[X[0], y], [X[-1], y]] for y in Y]
    assert segment_clearance(obstacle_boxes(city), np.array(lines)).min() >= w / 2 - 1e-9
    assert all(5 <= bc.size[2] <= 40 for bc in city)


def test_jittered_city_varies_footprints_and_yaws() -> None:
    city = generate_city(4, kind="jittered", blocks=(5, 5), fill=1.0)
    sizes = np.array([b.size for b in city])
    assert np.ptp(sizes[:, 0]) > 3 and np.ptp(sizes[:, 2]) > 5
    assert len({b.yaw_deg for b in city}) > 10


def test_generate_city_is_deterministic_and_accepts_a_generator() -> None:
    a = generate_city(9, kind="jittered", blocks=(4, 4))
    assert a == generate_city(9, kind="jittered", blocks=(4, 4))
    assert a == generate_city(np.random.default_rng(9), kind="jittered", blocks=(4, 4))
    assert a != generate_city(10, kind="jittered", blocks=(4, 4))


@pytest.mark.parametrize(
    "kwargs",
    [
        {"kind": "radial"},
        {"blocks": (0, 2)},
        {"block_size": 0},
        {"height_range": (5, 1)},
        {"fill": 2},
    ],
)
def test_generate_city_rejects_bad_arguments(kwargs: dict) -> None:
    with pytest.raises(ValueError):
        generate_city(0, **kwargs)


# --------------------------------------------------------------------------------------
# Whole worlds
# --------------------------------------------------------------------------------------


def _path(world) -> np.ndarray:
    return np.array([world.target.start, *world.target.waypoints])


DEFAULTS = WorldOptions()


def check_generated_world(seed: int) -> None:
    """Everything a generated world with the default options promises, for one seed."""
    o = DEFAULTS
    w = generate_world(seed)
    # Valid: it survives the world-file validation, through its own TOML text.
    assert parse_world(tomllib.loads(world_to_toml(w)), w.source) == w
    boxes = world_boxes(w)
    path = _path(w)
    legs = np.stack([path[:-1, :2], path[1:, :2]], axis=1)
    # Collision-free with a 2 m margin in 2-D (shapely), hence in 3-D at any altitude.
    start_leg = np.array([[w.tracker.start[:2], w.target.start[:2]]])
    assert segment_clearance(boxes, np.concatenate([start_leg, legs])).min() >= o.margin
    assert not segments_hit_boxes(boxes, path[:-1], path[1:], margin=o.margin).any()
    # The path runs along streets and turns a corner after every leg.
    d = np.diff(path[:, :2], axis=0)
    assert np.all(np.count_nonzero(np.abs(d) > 1e-9, axis=1) == 1)
    assert len(d) == o.legs and np.all(np.abs(np.sum(d[:-1] * d[1:], axis=1)) < 1e-9)
    # Below the roofs lining each leg, at several altitudes.
    polys = footprint_polygons(boxes)
    for (p, q), z in zip(legs, np.maximum(path[:-1, 2], path[1:, 2]), strict=True):
        near = shapely.distance(shapely.linestrings([p, q]), polys) < 0.5 * (
            o.block_size + o.street_width
        )
        assert z < boxes.height[near].min()
    assert len(np.unique(path[:, 2])) >= 3
    assert np.all(path[:, 2] >= o.altitude_range[0])
    # Tracker: tracker_gap behind the target along its first leg, same altitude, faster.
    back = np.subtract(w.target.start, w.tracker.start)
    np.testing.assert_allclose(np.linalg.norm(back), o.tracker_gap, atol=0.02)
    assert back[2] == 0 and np.dot(back[:2], d[0]) > 0
    assert w.tracker.max_speed == pytest.approx(o.speed_ratio * w.target.max_speed)
    # Varied buildings, at least one open square and one block split by alleys.
    sizes = np.array([b.size for b in w.buildings])
    assert np.ptp(sizes[:, 2]) > 5 and np.ptp(sizes[:, 0]) > 3
    centres = block_centers(o.blocks, o.block_size, o.street_width)
    per_block = np.array(
        [
            sum(np.all(np.abs(np.array(b.center) - c) < o.block_size / 2) for b in w.buildings)
            for c in centres
        ]
    )
    assert per_block.sum() == len(w.buildings)
    assert (per_block == 0).any() and (per_block > 1).any()
    assert (
        w.steps * w.dt * w.target.max_speed >= np.linalg.norm(np.diff(path, axis=0), axis=1).sum()
    )


@pytest.mark.parametrize("seed", range(12))
def test_generated_worlds_are_valid(seed: int) -> None:
    check_generated_world(seed)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_generated_worlds_are_valid_for_any_seed(seed: int) -> None:
    check_generated_world(seed)


def test_generate_world_is_deterministic_per_seed() -> None:
    assert generate_world(5) == generate_world(5)
    assert world_to_toml(generate_world(5)) == world_to_toml(generate_world(5))
    worlds = [generate_world(s) for s in range(10)]
    assert len({world_to_toml(w) for w in worlds}) == 10
    assert len({w.target.waypoints for w in worlds}) == 10


def test_generate_world_options() -> None:
    w = generate_world(2, blocks=(4, 6), legs=3, target_speed=1.0, speed_ratio=2.0, tracker_gap=6.0)
    assert len(w.target.waypoints) == 3
    assert (w.target.max_speed, w.tracker.max_speed) == (1.0, 2.0)
    np.testing.assert_allclose(
        np.linalg.norm(np.subtract(w.target.start, w.tracker.start)), 6.0, atol=0.02
    )
    assert all(isinstance(b, BuildingConfig) for b in w.buildings)


@pytest.mark.parametrize(
    ("opts", "fragment"),
    [
        ({"colour": "red"}, "unknown option 'colour'"),
        ({"blocks": (2, 5)}, "blocks"),
        ({"street_width": 3.0}, "street_width"),
        ({"speed_ratio": 0.5}, "speed_ratio"),
        ({"blocks": (3, 3), "legs": 12}, "no street walk"),
    ],
)
def test_generate_world_rejects_bad_options(opts: dict, fragment: str) -> None:
    with pytest.raises(UserError, match=fragment):
        generate_world(0, **opts)


@pytest.mark.parametrize("seed", [-1, 2.5, "7", True])
def test_generate_world_rejects_bad_seeds(seed) -> None:
    with pytest.raises(UserError, match="seed"):
        generate_world(seed)
