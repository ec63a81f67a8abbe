"""World files: loading, validation errors (file + dotted key + expectation), round trip to
TOML, and the geometric sense of every bundled world."""

from __future__ import annotations

import copy
import math
import tomllib

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from aerial_vantage.config import (
    BuildingConfig,
    LaserConfig,
    PlanarConfig,
    TargetConfig,
    TrackerConfig,
    WallConfig,
    WorldConfig,
    world_key,
    world_keys,
)
from aerial_vantage.errors import UserError, WorldFileError
from aerial_vantage.world.geometry import segment_clearance, segments_hit_boxes, world_boxes
from aerial_vantage.world.world_file import bundled_worlds, load_world, parse_world, resolve_world
from aerial_vantage.world.world_writer import world_to_toml

SOURCE = "test.toml"
BUNDLED = ("city_grid", "room_with_exit", "single_wall", "two_buildings", "urban_blocks")


def base() -> dict:
    """A small valid world: one building at the origin, one wall, start points south."""
    return {
        "name": "t",
        "buildings": [
            {"center": [0, 0], "size": [10, 10, 12]},
            {"center": [30, 0], "size": [4, 4, 4], "yaw_deg": 45},
        ],
        "walls": [{"start": [-20, 20], "end": [20, 20]}],
        "tracker": {"start": [0, -20, 5], "max_speed": 3, "sigma": 0.5},
        "target": {"start": [0, -10, 5], "max_speed": 2, "waypoints": [[8, -10, 5], [8, 10, 5]]},
    }


def test_base_world_parses_with_floats_and_params() -> None:
    w = parse_world(base(), SOURCE)
    assert w.buildings[0] == BuildingConfig(center=(0.0, 0.0), size=(10.0, 10.0, 12.0))
    assert isinstance(w.tracker.max_speed, float) and w.tracker.max_speed == 3.0
    assert w.tracker.params == {"sigma": 0.5}
    assert w.walls[0] == WallConfig(
        start=(-20.0, 20.0), end=(20.0, 20.0), thickness=0.3, height=3.0
    )
    assert (w.dt, w.steps, w.sensor, w.planar, w.source) == (0.1, 200, LaserConfig(), None, SOURCE)
    assert w.safety_margin == 0.5
    assert parse_world({**base(), "safety_margin": 0}, SOURCE).safety_margin == 0.0


def _set(path: str, value):
    """A mutation of base() that sets the dotted ``path`` ("a.b", "a[1].b") to ``value``
    (``DELETE`` removes the key)."""

    def mutate(d: dict) -> None:
        *parents, last = path.replace("[", ".").replace("]", "").split(".")
        node = d
        for p in parents:
            node = node[int(p)] if p.isdigit() else node[p]
        if value is DELETE:
            del node[last]
        elif last.isdigit():
            node[int(last)] = value
        else:
            node[last] = value

    return mutate


DELETE = object()

# (id, mutation, expected dotted key, a fragment of the expectation)
INVALID = [
    ("unknown-top", _set("colour", "red"), "colour", "unknown key"),
    ("unknown-building", _set("buildings[1].colour", 1), "buildings[1].colour", "unknown key"),
    ("unknown-wall", _set("walls[0].width", 1), "walls[0].width", "unknown key"),
    ("unknown-target", _set("target.speed", 1), "target.speed", "unknown key"),
    ("unknown-sensor", _set("sensor", {"range": 5}), "sensor.range", "unknown key"),
    ("unknown-generator", _set("generator", {"size": 5}), "generator.size", "unknown key"),
    ("unknown-planar", _set("planar", {"altitude": 1, "z": 2}), "planar.z", "unknown key"),
    ("missing-name", _set("name", DELETE), "name", "missing"),
    ("missing-tracker", _set("tracker", DELETE), "tracker", "missing"),
    ("missing-target", _set("target", DELETE), "target", "missing"),
    ("missing-tracker-start", _set("tracker.start", DELETE), "tracker.start", "missing"),
    ("missing-target-speed", _set("target.max_speed", DELETE), "target.max_speed", "missing"),
    ("missing-building-size", _set("buildings[0].size", DELETE), "buildings[0].size", "missing"),
    ("missing-wall-end", _set("walls[0].end", DELETE), "walls[0].end", "missing"),
    ("missing-altitude", _set("planar", {}), "planar.altitude", "missing"),
    ("name-not-string", _set("name", 3), "name", "a string"),
    ("name-empty", _set("name", " "), "name", "a string of 1 to 64 characters"),
    ("description-number", _set("description", 5), "description", "a string"),
    ("dt-string", _set("dt", "0.1"), "dt", "control period in [0.005, 1] s"),
    ("dt-zero", _set("dt", 0), "dt", "control period in [0.005, 1] s"),
    ("dt-bool", _set("dt", True), "dt", "control period in [0.005, 1] s"),
    ("dt-inf", _set("dt", float("inf")), "dt", "control period in [0.005, 1] s"),
    ("dt-huge-int", _set("dt", 10**400), "dt", "control period in [0.005, 1] s"),
    ("steps-zero", _set("steps", 0), "steps", "positive integer"),
    ("steps-float", _set("steps", 2.5), "steps", "positive integer"),
    ("margin-negative", _set("safety_margin", -0.1), "safety_margin", "a number >= 0"),
    ("margin-string", _set("safety_margin", "1"), "safety_margin", "a number >= 0"),
    ("margin-bool", _set("safety_margin", False), "safety_margin", "a number >= 0"),
    ("buildings-table", _set("buildings", {"center": [0, 0]}), "buildings", "array of tables"),
    ("building-not-table", _set("buildings[0]", 5), "buildings[0]", "a table"),
    ("size-length", _set("buildings[1].size", [4, 4]), "buildings[1].size", "3 numbers"),
    ("size-string", _set("buildings[1].size", [4, "4", 4]), "buildings[1].size", "3 numbers"),
    ("size-zero", _set("buildings[1].size", [4, 0, 4]), "buildings[1].size", "positive"),
    ("center-bool", _set("buildings[0].center", [True, 0]), "buildings[0].center", "2 numbers"),
    ("yaw-string", _set("buildings[0].yaw_deg", "north"), "buildings[0].yaw_deg", "a number"),
    ("wall-thickness", _set("walls[0].thickness", 0), "walls[0].thickness", "positive"),
    ("wall-height", _set("walls[0].height", -3), "walls[0].height", "positive"),
    ("wall-degenerate", _set("walls[0].end", [-20, 20]), "walls[0].end", "different from start"),
    ("tracker-speed-negative", _set("tracker.max_speed", -1), "tracker.max_speed", "positive"),
    ("tracker-speed-bool", _set("tracker.max_speed", True), "tracker.max_speed", "positive"),
    ("tracker-accel-zero", _set("tracker.max_accel", 0), "tracker.max_accel", "positive"),
    ("tracker-radius-string", _set("tracker.radius", "big"), "tracker.radius", "positive"),
    ("tracker-start-length", _set("tracker.start", [0, -20]), "tracker.start", "3 numbers"),
    ("param-table", _set("tracker.gains", {"kp": 1}), "tracker.gains", "planner parameter"),
    ("param-array", _set("tracker.gains", [1, 2]), "tracker.gains", "planner parameter"),
    (
        "param-datetime",
        _set("tracker.when", tomllib.loads("t = 1979-05-27")["t"]),
        "tracker.when",
        "planner parameter",
    ),
    ("target-faster", _set("target.max_speed", 3.5), "target.max_speed", "at most the tracker's"),
    ("motion-unknown", _set("target.motion", "teleport"), "target.motion", "'waypoints'"),
    ("no-waypoints", _set("target.waypoints", []), "target.waypoints", "at least one"),
    ("waypoints-not-list", _set("target.waypoints", 3), "target.waypoints", "a list"),
    ("waypoint-length", _set("target.waypoints[1]", [8, 10]), "target.waypoints[1]", "3 numbers"),
    ("target-in-building", _set("target.start", [1, 2, 11]), "target.start", "inside buildings[0]"),
    ("target-on-roof", _set("target.start", [5, 5, 12]), "target.start", "inside buildings[0]"),
    ("tracker-in-wall", _set("tracker.start", [3, 20.1, 2]), "tracker.start", "inside walls[0]"),
    ("tracker-underground", _set("tracker.start", [0, -20, -1]), "tracker.start", "z > 0"),
    (
        "waypoint-on-ground",
        _set("target.waypoints[0]", [8, -10, 0]),
        "target.waypoints[0]",
        "z > 0",
    ),
    (
        "waypoint-in-building",
        _set("target.waypoints[1]", [4, 0, 3]),
        "target.waypoints[1]",
        "inside buildings[0]",
    ),
    # (32.5, 0) is outside the unrotated 4 x 4 box at (30, 0) but inside it turned by 45 deg.
    (
        "waypoint-in-rotated",
        _set("target.waypoints[1]", [32.6, 0, 3]),
        "target.waypoints[1]",
        "inside buildings[1]",
    ),
    (
        "sensor-range-order",
        _set("sensor", {"min_range": 70}),
        "sensor.min_range",
        "less than max_range",
    ),
    ("sensor-range-zero", _set("sensor", {"max_range": 0}), "sensor.max_range", "positive"),
    ("sensor-min-range-zero", _set("sensor", {"min_range": 0}), "sensor.min_range", "positive"),
    ("sensor-dropout-one", _set("sensor", {"dropout": 1.0}), "sensor.dropout", "[0, 1)"),
    ("sensor-dropout-negative", _set("sensor", {"dropout": -0.1}), "sensor.dropout", "[0, 1)"),
    ("sensor-noise", _set("sensor", {"noise_sigma": -1}), "sensor.noise_sigma", ">= 0"),
    ("sensor-fov", _set("sensor", {"fov_deg": 400}), "sensor.fov_deg", "[1, 360]"),
    (
        "sensor-elevation",
        _set("sensor", {"elevation_min_deg": -100}),
        "sensor.elevation_min_deg",
        "[-90, 90]",
    ),
    (
        "sensor-elevation-order",
        _set("sensor", {"elevation_min_deg": 40}),
        "sensor.elevation_min_deg",
        "at most elevation_max_deg",
    ),
    (
        "sensor-resolution",
        _set("sensor", {"azimuth_resolution_deg": 0}),
        "sensor.azimuth_resolution_deg",
        "positive",
    ),
    ("sensor-sweep-int", _set("sensor", {"sweep": 1}), "sensor.sweep", "true or false"),
    ("sensor-not-table", _set("sensor", 5), "sensor", "a table"),
    ("planar-altitude", _set("planar", {"altitude": 0}), "planar.altitude", "positive"),
    ("generator-kind", _set("generator", {"kind": "radial"}), "generator.kind", "'grid'"),
    (
        "generator-blocks-zero",
        _set("generator", {"blocks": [0, 3]}),
        "generator.blocks",
        "2 integers",
    ),
    (
        "generator-blocks-float",
        _set("generator", {"blocks": [2.0, 3]}),
        "generator.blocks",
        "2 integers",
    ),
    ("generator-fill", _set("generator", {"fill": 1.5}), "generator.fill", "[0, 1]"),
    ("generator-seed", _set("generator", {"seed": -1}), "generator.seed", "[0, "),
    (
        "generator-heights",
        _set("generator", {"height_range": [5, 2]}),
        "generator.height_range",
        "lo <= hi",
    ),
    (
        "generator-street",
        _set("generator", {"street_width": 0}),
        "generator.street_width",
        "positive",
    ),
    # The default 4 x 4 grid of 20 m blocks and 10 m streets has streets at x = 0 and a block
    # centred at (15, 15).
    (
        "start-in-generated",
        lambda d: (
            _set("generator", {"fill": 1.0})(d),
            _set("target.waypoints", [[0, -12, 5], [15, 15, 3]])(d),
        ),
        "target.waypoints[1]",
        "inside buildings[",
    ),
]


@pytest.mark.parametrize(
    ("mutate", "key", "fragment"), [c[1:] for c in INVALID], ids=[c[0] for c in INVALID]
)
def test_invalid_world_is_rejected_naming_file_and_key(mutate, key, fragment) -> None:
    data = copy.deepcopy(base())
    mutate(data)
    with pytest.raises(WorldFileError) as info:
        parse_world(data, SOURCE)
    error = info.value
    assert (error.path, error.key) == (SOURCE, key)
    assert fragment in error.expected
    assert str(error).startswith(f"{SOURCE}: {key}: ")
    assert "\n" not in str(error)
    assert isinstance(error, UserError) and error.exit_code == 2


DECLARED = [
    (table, cls, name)
    for table, cls in (
        ("sensor", LaserConfig),
        ("tracker", TrackerConfig),
        ("target", TargetConfig),
        ("planar", PlanarConfig),
    )
    for name in world_keys(cls)
    if world_key(cls, name).kind != "table"
]


@pytest.mark.parametrize(
    ("table", "cls", "name"), DECLARED, ids=[f"{t}.{n}" for t, _, n in DECLARED]
)
def test_declared_key_is_refused_as_its_field_declares(table, cls, name) -> None:
    """A wrong value of a key declared on its field (config.Key) is refused with the
    expectation that field declares: the parser reads the declaration, not a copy of it."""
    key = world_key(cls, name)
    expected = {
        "bounded": lambda: key.bound.describe(),
        "number": lambda: key.what,
        "vector": lambda: key.what,
        "flag": lambda: "true or false",
        "choice": lambda: "one of " + ", ".join(map(repr, key.choices)),
    }[key.kind]()
    data = copy.deepcopy(base())
    data["planar"] = {"altitude": 5.0}
    data.setdefault(table, {})[name] = "x"
    with pytest.raises(WorldFileError) as info:
        parse_world(data, SOURCE)
    assert str(info.value) == f"{SOURCE}: {table}.{name}: expected {expected}, got 'x'"


def test_integers_accepted_where_floats_expected() -> None:
    data = base()
    data.update(dt=1, sensor={"max_range": 50, "min_range": 1}, planar={"altitude": 5})
    w = parse_world(data, SOURCE)
    assert w.dt == 1.0 and isinstance(w.dt, float)
    assert w.sensor.max_range == 50.0 and isinstance(w.sensor.min_range, float)
    assert w.planar.altitude == 5.0


def test_scalar_params_keep_their_types() -> None:
    data = base()
    data["tracker"].update(newton_steps=3, prediction=True, mode="fast")
    assert parse_world(data, SOURCE).tracker.params == {
        "sigma": 0.5,
        "newton_steps": 3,
        "prediction": True,
        "mode": "fast",
    }


def test_random_motion_needs_no_waypoints() -> None:
    data = base()
    data["target"].update(motion="random", waypoints=[])
    assert parse_world(data, SOURCE).target.motion == "random"


def test_generator_is_expanded_after_explicit_buildings() -> None:
    from aerial_vantage.world.generator import city_from_config

    data = base()
    # Keep the base's points in the streets of a 2 x 2 city of 10 m blocks centred on 7.5 m.
    data["generator"] = {
        "blocks": [2, 2],
        "block_size": 10,
        "street_width": 5,
        "fill": 1.0,
        "seed": 3,
    }
    data["buildings"] = []
    data["target"]["waypoints"] = [[0, -10, 5]]
    data["target"]["start"] = [0, 20, 5]
    data["walls"] = []
    w = parse_world(data, SOURCE)
    assert w.buildings == tuple(city_from_config(w.generator))
    assert len(w.buildings) == 4


@pytest.mark.parametrize(
    ("text", "line"),
    [
        ('name = "x"\n\ndt = = 1\n', 3),
        ('name = "x"\n[tracker]\nstart = [1, 2\n', 4),
        ('name = "x"\ndt =', 2),
    ],
)
def test_invalid_toml_names_file_and_line(tmp_path, text: str, line: int) -> None:
    path = tmp_path / "broken.toml"
    path.write_text(text)
    with pytest.raises(WorldFileError) as info:
        load_world(path)
    assert info.value.path == str(path)
    assert str(info.value).startswith(f"{path}: invalid TOML")
    assert f"line {line}" in str(info.value)


def test_non_utf8_file_is_a_world_file_error(tmp_path) -> None:
    path = tmp_path / "latin1.toml"
    path.write_bytes('name = "caf\xe9"\n'.encode("latin-1"))
    with pytest.raises(WorldFileError, match="cannot read"):
        load_world(path)


def test_resolve_world_by_name_path_or_error(tmp_path) -> None:
    assert resolve_world("single_wall") == bundled_worlds()["single_wall"]
    path = tmp_path / "mine.toml"
    path.write_text(world_to_toml(load_world("single_wall")))
    assert resolve_world(str(path)) == path
    assert load_world(path).source == str(path)
    with pytest.raises(UserError) as info:
        resolve_world("atlantis")
    message = str(info.value)
    assert "atlantis" in message and all(name in message for name in BUNDLED)
    assert not isinstance(info.value, WorldFileError)


# --------------------------------------------------------------------------------------
# Bundled worlds
# --------------------------------------------------------------------------------------


def test_bundled_worlds_include_ours() -> None:
    assert set(BUNDLED) <= set(bundled_worlds())
    assert all(path.suffix == ".toml" and path.is_file() for path in bundled_worlds().values())


@pytest.mark.parametrize("name", sorted(bundled_worlds()))
def test_every_bundled_world_loads_and_round_trips(name: str) -> None:
    w = load_world(name)
    assert w.name == name and w.description
    assert w.source == str(bundled_worlds()[name])
    assert parse_world(tomllib.loads(world_to_toml(w)), w.source) == w


@pytest.mark.parametrize("name", BUNDLED)
def test_bundled_world_makes_sense(name: str) -> None:
    w = load_world(name)
    boxes = world_boxes(w)
    assert len(boxes) > 0
    # The thesis assumes the target starts visible (section 5.1.2): clear line of sight
    # within range, and a tracker about 1.5 x faster than the target.
    tracker, target = np.array(w.tracker.start), np.array(w.target.start)
    assert not segments_hit_boxes(boxes, tracker[None], target[None]).any()
    assert np.linalg.norm(target - tracker) < w.sensor.max_range
    assert w.tracker.max_speed == pytest.approx(1.5 * w.target.max_speed)
    # The target's straight legs keep 1 m from every obstacle.
    path = np.array([w.target.start, *w.target.waypoints])
    assert not segments_hit_boxes(boxes, path[:-1], path[1:], margin=1.0).any()


def _corners(path: np.ndarray, min_turn_deg: float) -> int:
    d = np.diff(path[:, :2], axis=0)
    d = d / np.linalg.norm(d, axis=1, keepdims=True)
    turn = np.degrees(np.arccos(np.clip(np.sum(d[:-1] * d[1:], axis=1), -1, 1)))
    return int(np.sum(turn >= min_turn_deg))


def test_single_wall_target_climbs_over_the_top_edge() -> None:
    w = load_world("single_wall")
    (wall,) = w.walls
    y_wall, top = wall.start[1], wall.height
    tracker, path = np.array(w.tracker.start), np.array([w.target.start, *w.target.waypoints])
    assert tracker[1] < path[0, 1] < y_wall - wall.thickness / 2
    # The target crosses the wall's plane above its top edge and ends behind it, lower.
    crossing = [
        (p, q)
        for p, q in zip(path[:-1], path[1:], strict=True)
        if (p[1] - y_wall) * (q[1] - y_wall) < 0
    ]
    assert len(crossing) == 1 and min(crossing[0][0][2], crossing[0][1][2]) > top
    assert path[-1, 1] > y_wall and path[-1, 2] < top


def test_two_buildings_target_just_below_the_lower_roof() -> None:
    w = load_world("two_buildings")
    low, tall = sorted(w.buildings, key=lambda b: b.size[2])
    assert 10 <= low.size[2] <= 14 and 30 <= tall.size[2] <= 40
    path = np.array([w.target.start, *w.target.waypoints])
    assert np.all((path[:, 2] < low.size[2]) & (path[:, 2] > low.size[2] - 2.5))
    boxes = world_boxes(w)
    lo = boxes.names.index(f"buildings[{w.buildings.index(low)}]")
    # 2-3 m off the lower building's walls along its legs (close enough that a pursuer behind
    # it loses it at the corner), and it turns around its corner.
    gap = segment_clearance(_only(boxes, lo), np.stack([path[:2, :2]]))
    assert 2.0 <= gap[0] <= 3.0
    assert _corners(path, 80) >= 3
    assert abs(w.tracker.start[2] - w.target.start[2]) < 1e-9
    assert 8 <= np.linalg.norm(np.subtract(w.target.start, w.tracker.start)) <= 12


def _only(boxes, i):
    from aerial_vantage.world.geometry import ObstacleBoxes

    return ObstacleBoxes(
        boxes.center[i : i + 1],
        boxes.half[i : i + 1],
        boxes.height[i : i + 1],
        boxes.yaw[i : i + 1],
    )


def test_urban_blocks_layout_and_path() -> None:
    w = load_world("urban_blocks")
    assert 12 <= len(w.buildings) <= 16
    sizes = np.array([b.size for b in w.buildings])
    assert sizes[:, :2].min() >= 6 and sizes[:, :2].max() <= 20
    assert sizes[:, 2].min() >= 8 and sizes[:, 2].max() <= 40
    path = np.array([w.target.start, *w.target.waypoints])
    assert np.all((path[:, 2] >= 6) & (path[:, 2] <= 8))
    # Four sharp corners within the default episode at the target's speed.
    reach = w.steps * w.dt * w.target.max_speed
    run = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    within = int(np.sum(run <= reach))  # waypoints reached; one more shows the last turn
    assert _corners(path[: within + 1], 80) >= 4
    # The path runs in the alleys and takes its corners close to the buildings (1.5-3 m, as a
    # target that cuts corners does): every leg keeps 1.5 m from the walls, none strays more
    # than 6 m from them.
    clearance = segment_clearance(world_boxes(w), np.stack([path[:-1, :2], path[1:, :2]], axis=1))
    assert np.all((clearance >= 1.5) & (clearance <= 6.0))
    gap = np.linalg.norm(np.subtract(w.target.start, w.tracker.start))
    assert 6 <= gap <= 10


def test_city_grid_path_follows_the_streets() -> None:
    w = load_world("city_grid")
    assert w.generator is not None and len(w.buildings) > 10
    path = np.array([w.target.start, *w.target.waypoints])
    low = min(b.size[2] for b in w.buildings)
    assert path[:, 2].max() < low
    assert (
        segment_clearance(world_boxes(w), np.stack([path[:-1, :2], path[1:, :2]], axis=1)).min()
        >= 2.0
    )
    assert _corners(path, 80) >= 4


def test_room_with_exit_is_planar_and_target_leaves() -> None:
    w = load_world("room_with_exit")
    assert w.planar is not None and w.planar.altitude == 1.5
    path = np.array([w.target.start, *w.target.waypoints])
    assert np.all(path[:, 2] == 1.5) and w.tracker.start[2] == 1.5
    assert all(wall.height > 1.5 for wall in w.walls)
    xs = [x for wall in w.walls for x in (wall.start[0], wall.end[0])]
    ys = [y for wall in w.walls for y in (wall.start[1], wall.end[1])]
    inside = lambda p: min(xs) < p[0] < max(xs) and min(ys) < p[1] < max(ys)  # noqa: E731
    assert inside(w.tracker.start) and inside(w.target.start) and not inside(path[-1])


# --------------------------------------------------------------------------------------
# Round trip
# --------------------------------------------------------------------------------------

finite = st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False)
positive = st.floats(1e-3, 1e4, allow_nan=False, allow_infinity=False)
scalar = st.one_of(st.booleans(), st.integers(-(2**63), 2**63 - 1), finite, st.text(max_size=12))
param_key = st.text(min_size=1, max_size=12).filter(
    lambda k: k not in ("start", "max_speed", "max_accel", "radius")
)


@st.composite
def worlds(draw) -> WorldConfig:
    # Obstacles stay in x >= 10, the robots fly at x <= -1: placement is valid by construction
    # (a footprint of at most 120 m a side reaches 60 * sqrt(2) < 90 m from its centre at any
    # yaw).
    buildings = draw(
        st.lists(
            st.builds(
                BuildingConfig,
                center=st.tuples(st.floats(100, 200), st.floats(-100, 100)),
                size=st.tuples(positive, positive, positive).map(
                    lambda s: (min(s[0], 120), min(s[1], 120), s[2])
                ),
                yaw_deg=finite,
            ),
            max_size=4,
        )
    )
    walls = draw(
        st.lists(
            st.builds(
                WallConfig,
                start=st.tuples(st.floats(20, 50), st.floats(-50, 50)),
                end=st.tuples(st.floats(60, 90), st.floats(-50, 50)),
                thickness=st.floats(0.01, 5),
                height=positive,
            ),
            max_size=3,
        )
    )
    point = st.tuples(st.floats(-1e3, -1), st.floats(-1e3, 1e3), st.floats(0.01, 1e3))
    V = draw(st.floats(1, 50))
    lo = draw(st.floats(0.01, 10))
    # Within the bounds of aerial_vantage.bounds (at most 720 x 361 rays, ranges <= 1 km).
    el = sorted(draw(st.tuples(st.floats(-90, 90), st.floats(-90, 90))))
    sensor = LaserConfig(
        azimuth_resolution_deg=draw(st.floats(0.5, 360)),
        fov_deg=draw(st.floats(1, 360)),
        elevation_min_deg=el[0],
        elevation_max_deg=el[1],
        elevation_resolution_deg=draw(st.floats(0.5, 180)),
        max_range=lo + draw(st.floats(1e-3, 900)),
        min_range=lo,
        noise_sigma=draw(st.floats(0, 1)),
        dropout=draw(st.floats(0, 0.99)),
        sweep=draw(st.booleans()),
    )
    return WorldConfig(
        name=draw(st.from_regex(r"[A-Za-z0-9_][A-Za-z0-9_.-]{0,63}", fullmatch=True)),
        description=draw(st.text()),
        dt=0.005 * draw(st.integers(1, 200)),
        steps=draw(st.integers(1, 10**6)),
        buildings=tuple(buildings),
        walls=tuple(walls),
        tracker=TrackerConfig(
            start=draw(point),
            max_speed=V,
            max_accel=draw(st.floats(1e-3, 100)),
            radius=draw(st.floats(1e-3, 10)),
            params=draw(st.dictionaries(param_key, scalar, max_size=4)),
        ),
        target=TargetConfig(
            start=draw(point),
            max_speed=draw(st.floats(0.01, 1)) * V,
            motion=draw(st.sampled_from(["waypoints", "random", "evasive"])),
            waypoints=tuple(draw(st.lists(point, min_size=1, max_size=5))),
            max_accel=draw(st.floats(1e-3, 100)),
        ),
        sensor=sensor,
        planar=draw(st.none() | st.builds(PlanarConfig, st.floats(1e-3, 1000))),
        safety_margin=draw(st.floats(0, 10)),
        source="gen.toml",
    )


@settings(max_examples=60, deadline=None)
@given(worlds())
def test_world_to_toml_round_trips(w: WorldConfig) -> None:
    back = parse_world(tomllib.loads(world_to_toml(w)), w.source)
    assert back == w
    assert all(type(back.tracker.params[k]) is type(v) for k, v in w.tracker.params.items())


def test_world_to_toml_keeps_the_generator_block() -> None:
    w = load_world("city_grid")
    text = world_to_toml(w)
    assert "[generator]" in text and "[[buildings]]" not in text
    assert parse_world(tomllib.loads(text), w.source) == w


def test_world_to_toml_rejects_buildings_that_contradict_the_generator() -> None:
    w = load_world("city_grid")
    broken = WorldConfig(**{**w.__dict__, "buildings": w.buildings[:-1]})
    with pytest.raises(ValueError, match="generator"):
        world_to_toml(broken)


def test_written_floats_are_exact() -> None:
    w = parse_world(base(), SOURCE)
    odd = WorldConfig(**{**w.__dict__, "dt": 0.1 + 0.2, "steps": 7})
    back = parse_world(tomllib.loads(world_to_toml(odd)), SOURCE)
    assert back.dt == 0.1 + 0.2 and not math.isclose(back.dt, 0.3, rel_tol=0, abs_tol=0)
