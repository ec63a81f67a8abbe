"""Suite files: parsing and its errors, the drawing of episodes (every episode its own, from
its own seed), and the worlds it draws (corner-hugging routes that keep their clearance, floors
of rooms whose every room is reachable)."""

from __future__ import annotations

import dataclasses
import tomllib

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from aerial_vantage.errors import UserError, WorldFileError
from aerial_vantage.experiment.suite import (
    family_reference,
    family_trackers,
    identical_rows,
    plan_suite,
)
from aerial_vantage.experiment.suite_draw import draw_world
from aerial_vantage.experiment.suite_file import bundled_suites
from aerial_vantage.experiment.suite_parse import load_suite, parse_suite
from aerial_vantage.world.crowds import TARGET_SIZED
from aerial_vantage.world.geometry import footprint_polygons, segments_hit_boxes, world_boxes
from aerial_vantage.world.movers import START_CLEARANCE, place_movers
from aerial_vantage.world.scenarios import hugging_route, street_walk
from aerial_vantage.world.world_file import parse_world
from aerial_vantage.world.world_writer import world_to_toml

CITY = (
    'city = { kind = "grid", blocks = [4, 5], block_size = [14.0, 24.0], '
    "street_width = [6.0, 10.0], height_range = [6.0, 30.0], fill = [0.7, 1.0] }"
)


def suite_text(family_lines: str = "", top: str = "") -> str:
    return f'name = "t"\nsteps = 30\nepisodes = 3\n{top}\n[[family]]\nname = "f"\n{family_lines}\n'


def parse(text: str):
    return parse_suite(tomllib.loads(text), "s.toml")


def test_bundled_suites_load_and_standard_has_the_families_the_benchmark_promises():
    assert {"standard", "quick", "sensing"} <= set(bundled_suites())
    standard = load_suite("standard")
    three_d = [f for f in standard.families if not f.planar]
    planar = [f for f in standard.families if f.planar]
    assert len(three_d) >= 6 and len(planar) >= 3
    assert all(f.episodes >= 20 for f in standard.families)
    assert {f.motion for f in three_d} >= {"route", "random", "evasive"}
    assert any(f.mobility == "diffdrive" for f in planar)
    assert sum(f.exposure_slack is not None for f in planar) == 1
    assert standard.reference == "servo"


@pytest.mark.parametrize(
    ("lines", "key"),
    [
        ("", "family[0]"),  # neither worlds nor city
        (f'worlds = ["single_wall"]\n{CITY}', "family[0]"),  # both
        ('city = { kind = "grid", fill = [0.9, 0.2] }', "family[0].city.fill"),  # lo > hi
        ('city = { kind = "grid", fill = [0.2, 1.5] }', "family[0].city.fill"),
        ('city = { kind = "hex" }', "family[0].city.kind"),
        ('city = { kind = "grid", colour = 3 }', "family[0].city.colour"),  # unknown key
        ('city = { kind = "grid", blocks = [2, 5] }', "family[0].city.blocks"),
        ('city = { kind = "grid", blocks = [4.5, 5] }', "family[0].city.blocks"),
        ('city = { kind = "grid", height_range = [9.0, 3.0] }', "family[0].city.height_range"),
        (f'{CITY}\ntarget = {{ motion = "orbit" }}', "family[0].target.motion"),
        (f'{CITY}\ntarget = {{ motion = "waypoints" }}', "family[0].target.motion"),
        (f"{CITY}\ntarget = {{ speed_ratio = [0.8, 1.2] }}", "family[0].target.speed_ratio"),
        (f"{CITY}\ntarget = {{ corner_clearance = 4.0 }}", "family[0].target.corner_clearance"),
        (f'{CITY}\ntarget = {{ legs = "many" }}', "family[0].target.legs"),
        (f"{CITY}\ntracker = {{ max_speed = -3 }}", "family[0].tracker.max_speed"),
        (f"{CITY}\ntracker = {{ radius = 1 }}", "family[0].tracker.radius"),
        (f"{CITY}\nsensor = {{ noise = 0.1 }}", "family[0].sensor.noise"),
        (f"{CITY}\nsensor = {{ noise_sigma = [0.1, 0.0] }}", "family[0].sensor.noise_sigma"),
        (f'{CITY}\nplanar = {{ mobility = "legs" }}', "family[0].planar.mobility"),
        (f"{CITY}\nexposure_slack = 1.5", "family[0].exposure_slack"),  # not planar
        (f"{CITY}\nepisodes = [2, 4]", "family[0].episodes"),  # a range where a number is
        (f"{CITY}\nepisodes = 0", "family[0].episodes"),
        (f"{CITY}\nweather = 1", "family[0].weather"),
        ('worlds = ["no_such_world"]', "no_such_world"),
        ("worlds = []", "family[0].worlds"),
        ('worlds = ["single_wall"]\ntarget = { motion = "route" }', "family[0].target.motion"),
        (f"{CITY}\nmovers = 5", "family[0].movers"),
        (f"{CITY}\nmovers = {{ size = 1.0 }}", "family[0].movers.count"),  # count required
        (f"{CITY}\nmovers = {{ count = [8, 5] }}", "family[0].movers.count"),  # lo > hi
        (f"{CITY}\nmovers = {{ count = 0 }}", "family[0].movers.count"),
        (f"{CITY}\nmovers = {{ count = 2.5 }}", "family[0].movers.count"),
        (f"{CITY}\nmovers = {{ count = 5, size = [-1.0, 2.0] }}", "family[0].movers.size"),
        (f"{CITY}\nmovers = {{ count = 5, size = 8.0 }}", "family[0].movers.size"),
        (f"{CITY}\nmovers = {{ count = 5, speed = [1.0, 500.0] }}", "family[0].movers.speed"),
        (f'{CITY}\nmovers = {{ count = 5, motion = "waypoints" }}', "family[0].movers.motion"),
        (f"{CITY}\nmovers = {{ count = 5, motion = [] }}", "family[0].movers.motion"),
        (f'{CITY}\nmovers = {{ count = 5, shape = ["box", "box"] }}', "family[0].movers.shape"),
        (f"{CITY}\nmovers = {{ count = 5, target_sized = 1.5 }}", "family[0].movers.target_sized"),
        (f"{CITY}\nmovers = {{ count = 5, altitude = [0.0, 4.0] }}", "family[0].movers.altitude"),
        (f"{CITY}\nmovers = {{ count = 5, colour = 1 }}", "family[0].movers.colour"),
        (
            f"{CITY}\ntracker = {{ odometry_sigma = [0.1, 0.0] }}",
            "family[0].tracker.odometry_sigma",
        ),
        (f"{CITY}\ntracker = {{ odometry_sigma = 11.0 }}", "family[0].tracker.odometry_sigma"),
        (f"{CITY}\ntracker = {{ odometry_drift = -0.1 }}", "family[0].tracker.odometry_drift"),
        (
            f"{CITY}\ntracker = {{ max_speed = [2.0, 3.0], odometry_drift = 2.5 }}",
            "family[0].tracker.odometry_drift",
        ),
        (
            'worlds = ["single_wall"]\ntracker = { odometry_drift = 50.0 }',
            "family[0].tracker.odometry_drift",
        ),
        (f"{CITY}\ndetector = {{ review = 1 }}", "family[0].detector.review"),
        (f"{CITY}\ndetector = {{ wait_time = -1 }}", "family[0].detector"),
        (f"{CITY}\ndetector = {{ tracks = {{ part_ratio = true }} }}", "detector.tracks.part"),
        (f"{CITY}\ndetector = 3", "family[0].detector"),
    ],
)
def test_bad_family_is_one_error_naming_the_key(lines, key):
    with pytest.raises(UserError) as err:
        parse(suite_text(lines))
    assert key in str(err.value)
    assert "\n" not in str(err.value)


@pytest.mark.parametrize(
    ("text", "key"),
    [
        ('name = "t"\n', "family"),  # no family
        ('name = "t"\nsteps = 0\n[[family]]\nname = "f"\n' + CITY, "steps"),
        ('name = "t"\nwhatever = 1\n[[family]]\nname = "f"\n' + CITY, "whatever"),
        ('name = "t"\nseed = -1\n[[family]]\nname = "f"\n' + CITY, "seed"),
        (
            'name = "t"\n[[family]]\nname = "f"\n' + CITY + '\n[[family]]\nname = "f"\n' + CITY,
            "family[1].name",
        ),
    ],
)
def test_bad_suite_top_level_is_one_error_naming_the_key(text, key):
    with pytest.raises(WorldFileError) as err:
        parse(text)
    assert key in str(err.value)


def test_episodes_differ_within_a_family_and_are_reproducible():
    suite = parse(suite_text(CITY + '\ntarget = { motion = "route", speed_ratio = [0.7, 1.0] }'))
    family = suite.families[0]
    drawn = [draw_world(suite, family, k) for k in range(3)]
    texts = [world_to_toml(w) for w, _ in drawn]
    assert len(set(texts)) == 3, "every episode is a different world"
    assert len({seed for _, seed in drawn}) == 3, "every episode has its own simulation seed"
    again = draw_world(suite, family, 1)
    assert world_to_toml(again[0]) == texts[1] and again[1] == drawn[1][1]
    # An episode does not depend on how many there are, nor on the other families.
    bigger = parse(
        suite_text(CITY + '\ntarget = { motion = "route", speed_ratio = [0.7, 1.0] }')
        + '\n[[family]]\nname = "g"\n'
        + CITY
    )
    assert world_to_toml(draw_world(bigger, bigger.families[0], 2)[0]) == texts[2]
    # ... but on the base seed.
    other = dataclasses.replace(suite, seed=1)
    assert world_to_toml(draw_world(other, family, 1)[0]) != texts[1]


@pytest.mark.parametrize(
    ("tracker_extra", "family_extra"),
    [
        ("", ""),
        (
            ", odometry_sigma = [0.02, 0.05], odometry_drift = 0.02",
            '\nmovers = { count = [5, 8], motion = ["random", "crossing"], target_sized = 0.34 }',
        ),
    ],
    ids=["plain", "movers_and_odometry"],
)
def test_drawn_world_reads_back_exactly_and_keeps_the_drawn_ranges(tracker_extra, family_extra):
    suite = parse(
        suite_text(
            CITY + "\ntarget = { speed_ratio = [0.8, 0.9], altitude = [4.0, 9.0] }\n"
            f"tracker = {{ max_speed = 3.0, start_distance = [5.0, 10.0]{tracker_extra} }}\n"
            "sensor = { noise_sigma = [0.01, 0.03], dropout = 0.02 }" + family_extra
        )
    )
    for k in range(3):
        world, _ = draw_world(suite, suite.families[0], k)
        back = parse_world(tomllib.loads(world_to_toml(world)), world.source)
        assert back == world
        assert 0.8 * 3.0 - 1e-3 <= world.target.max_speed <= 0.9 * 3.0 + 1e-3
        assert 0.01 <= world.sensor.noise_sigma <= 0.03 and world.sensor.dropout == 0.02
        z = [p[2] for p in (world.target.start, *world.target.waypoints)]
        assert min(z) >= 4.0 - 0.01 and max(z) <= 9.0 + 0.01
        gap = np.linalg.norm(np.subtract(world.tracker.start, world.target.start))
        assert 5.0 - 0.02 <= gap <= 10.0 + 0.02


def test_a_family_chooses_the_detector_and_draws_the_same_worlds_otherwise():
    """``sensor = { detector = "oracle" }`` sets the key in every drawn world, reads back,
    and consumes no draw: the worlds are those of the family without it (the default
    detector, ``"cluster"``), but for the key."""
    plain = parse(suite_text(CITY + "\nsensor = { noise_sigma = [0.01, 0.03] }"))
    oracle = parse(
        suite_text(CITY + '\nsensor = { detector = "oracle", noise_sigma = [0.01, 0.03] }')
    )
    for k in range(3):
        world, seed = draw_world(oracle, oracle.families[0], k)
        assert world.sensor.detector == "oracle"
        assert parse_world(tomllib.loads(world_to_toml(world)), world.source) == world
        other, other_seed = draw_world(plain, plain.families[0], k)
        assert seed == other_seed and other.sensor.detector == "cluster"
        assert dataclasses.replace(world, sensor=other.sensor) == other


def test_a_family_s_detector_table_lands_in_every_drawn_world_and_draws_nothing():
    """``detector = {...}`` is the drawn worlds' ``[detector]`` (a worlds family's own table
    merged under it, sub-table by sub-table) and consumes no draw."""
    plain = parse(suite_text(CITY))
    table = "\ndetector = { follow_in_part = true, tracks = { part_ratio = 3 } }"
    tuned = parse(suite_text(CITY + table))
    want = {"follow_in_part": True, "tracks": {"part_ratio": 3.0}}
    for k in range(2):
        world, seed = draw_world(tuned, tuned.families[0], k)
        assert world.detector == want
        assert parse_world(tomllib.loads(world_to_toml(world)), world.source) == world
        other, other_seed = draw_world(plain, plain.families[0], k)
        assert seed == other_seed and other.detector == {}
        assert dataclasses.replace(world, detector={}) == other
    from aerial_vantage.experiment.suite_draw import _merged

    own = {"review_time": 2.0, "tracks": {"coast_scans": 3}}
    assert _merged(own, want) == {
        "review_time": 2.0, "follow_in_part": True, "tracks": {"coast_scans": 3, "part_ratio": 3.0},
    }  # fmt: skip


MOVERS = (
    "movers = { count = [5, 8], size = [0.5, 2.0], speed = [0.5, 2.0], "
    'motion = ["random", "crossing"], target_sized = 0.34 }'
)
ROUTE = 'target = { motion = "route", corner_clearance = [1.2, 3.0], legs = [4, 8] }'


def test_a_family_with_movers_draws_a_crowd_per_episode_and_nothing_else_changes():
    """Every episode its own crowd, the same one for the same seed; the movers come from a
    child seed of their own, so the city, route, starts and sensor are those of the family
    without them."""
    with_movers = parse(suite_text(f"{CITY}\n{ROUTE}\n{MOVERS}"))
    plain = parse(suite_text(f"{CITY}\n{ROUTE}"))
    crowds = []
    for k in range(3):
        world, seed = draw_world(with_movers, with_movers.families[0], k)
        again, again_seed = draw_world(with_movers, with_movers.families[0], k)
        assert again == world and again_seed == seed
        other, other_seed = draw_world(plain, plain.families[0], k)
        assert other_seed == seed and dataclasses.replace(world, movers=()) == other
        assert 5 <= len(world.movers) <= 8
        assert sum(m.size == TARGET_SIZED for m in world.movers) == round(0.34 * len(world.movers))
        assert {m.motion for m in world.movers} <= {"random", "crossing"}
        assert all(0.5 <= m.speed <= 2.0 for m in world.movers)
        crowds.append(world.movers)
    assert len(set(crowds)) == 3, "every episode draws its own crowd"
    # A random mover's placement seed comes from the episode's seed.
    seeds = [m.seed for c in crowds for m in c if m.motion == "random"]
    assert len(set(seeds)) == len(seeds) > 0


def test_drawn_movers_start_clear_of_the_city_and_the_helicopters():
    suite = parse(suite_text(f"{CITY}\n{ROUTE}\n{MOVERS}"))
    for k in range(6):
        world, _ = draw_world(suite, suite.families[0], k)
        boxes = world_boxes(world)
        starts = np.array([world.tracker.start, world.target.start])
        placed = place_movers(world)
        assert len(placed) == len(world.movers)
        for m in placed:
            hit = segments_hit_boxes(boxes, m.path[:1], m.path[:1], m.radius)
            assert not hit.any(), f"{world.name}: {m.key} starts in a building"
            assert m.path[0, 2] > m.radius
            gaps = np.linalg.norm(starts - m.path[0], axis=1)
            assert gaps.min() >= m.radius + START_CLEARANCE - 1e-9, f"{world.name}: {m.key}"
            if m.config.motion == "crossing":
                # Its whole stretch keeps the clearance (it moves from step 0) ...
                a, b = m.path
                for h in starts:
                    f = np.clip(np.dot(h - a, b - a) / np.dot(b - a, b - a), 0.0, 1.0)
                    assert np.linalg.norm(h - (a + f * (b - a))) >= m.radius + START_CLEARANCE
                # ... and stays clear of the city.
                assert not segments_hit_boxes(boxes, a[None], b[None], m.radius).any()


def test_odometry_keys_land_in_the_drawn_tracker_and_change_nothing_else():
    noisy = parse(
        suite_text(
            f"{CITY}\ntracker = {{ max_speed = 3.0, odometry_sigma = [0.02, 0.05], "
            "odometry_drift = 0.02 }"
        )
    )
    plain = parse(suite_text(f"{CITY}\ntracker = {{ max_speed = 3.0 }}"))
    sigmas = set()
    for k in range(3):
        world, seed = draw_world(noisy, noisy.families[0], k)
        assert 0.02 <= world.tracker.odometry_sigma <= 0.05
        assert world.tracker.odometry_drift == 0.02
        assert "odometry_sigma" in world_to_toml(world).split("[target]")[0]
        sigmas.add(world.tracker.odometry_sigma)
        other, other_seed = draw_world(plain, plain.families[0], k)
        assert seed == other_seed and other.tracker.odometry_sigma == 0.0
        assert dataclasses.replace(world, tracker=other.tracker) == other
    assert len(sigmas) == 3


def test_the_sensing_suite_is_standard_s_corner_hug_with_movers_a_detector_and_odometry():
    sensing, standard = load_suite("sensing"), load_suite("standard")
    base = standard.family("corner_hug")
    by_name = {f.name: f for f in sensing.families}
    assert set(by_name) == {"movers", "movers_cluster", "odometry"}
    same = ("city", "motion", "corner_clearance", "legs", "speed_ratio", "altitude")
    same += ("max_speed", "start_distance", "episodes", "steps")
    for f in sensing.families:
        assert all(getattr(f, key) == getattr(base, key) for key in same), f.name
        assert f.episodes >= 20 and f.steps == 400
    for name in ("movers", "movers_cluster"):
        m = by_name[name].movers
        assert m is not None and m.count[0] >= 5 and m.target_sized >= 1 / 3
        assert set(m.motions) == {"random", "crossing"}
    assert by_name["movers"].sensor.get("detector", "oracle") == "oracle"
    assert by_name["movers_cluster"].sensor["detector"] == "cluster"
    odometry = by_name["odometry"]
    assert odometry.odometry_sigma == (0.05, 0.05) and odometry.odometry_drift == (0.02, 0.02)
    assert odometry.movers is None


def test_a_worlds_family_with_random_movers_or_odometry_is_not_flagged_as_seed_free():
    """Random movers' goals and own-pose noise come from the simulation's seed."""
    odometry = parse(suite_text('worlds = ["single_wall"]\ntracker = { odometry_sigma = 0.05 }'))
    assert plan_suite(odometry, ["servo"]).warnings == ()
    crowd = parse(suite_text('worlds = ["single_wall"]\nmovers = { count = 3, motion = "random" }'))
    assert plan_suite(crowd, ["servo"]).warnings == ()


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    block=st.floats(14.0, 30.0),
    width=st.floats(6.0, 12.0),
    c=st.floats(0.5, 3.0),
)
def test_hugging_route_keeps_its_clearance_and_turns_at_the_inside_corners(seed, block, width, c):
    from aerial_vantage.world.generator import generate_city, street_lines

    rng = np.random.default_rng(seed)
    blocks = (5, 5)
    X, Y = street_lines(blocks, block, width)
    nodes = street_walk(rng, blocks, 6)
    C = np.array([(X[i], Y[j]) for i, j in nodes])
    P = hugging_route(C, width, c)
    buildings = generate_city(seed, blocks=blocks, block_size=block, street_width=width, fill=1.0)
    from aerial_vantage.world.geometry import obstacle_boxes

    polys = footprint_polygons(obstacle_boxes(buildings))
    line = shapely.LineString(P)
    clearance = float(shapely.distance(line, polys).min())
    assert clearance >= c - 0.02
    # The corners come as close as c to the buildings (full blocks: both faces of the inside
    # corner at c, the corner point itself at c * sqrt(2)).
    for k in range(1, len(P) - 1):
        d = float(shapely.distance(shapely.Point(P[k]), polys).min())
        assert d == pytest.approx(c * np.sqrt(2), abs=0.02)


def test_rooms_floor_connects_every_room_and_puts_both_helicopters_in_one():
    suite = parse(
        suite_text(
            'city = { kind = "rooms", rooms = [3, 4], room_size = [6.0, 9.0] }\n'
            'target = { motion = "route", legs = 6, speed_ratio = 1.0 }\n'
            "tracker = { max_speed = 2.0, start_distance = 2.0 }"
        )
    )
    family = suite.families[0]
    assert family.planar
    for k in range(3):
        world, _ = draw_world(suite, family, k)
        assert world.planar is not None and world.walls and not world.buildings
        assert world.target.max_speed == world.tracker.max_speed  # speed_ratio = 1
        # The route goes through doors: no leg meets a wall.
        boxes = world_boxes(world)
        polys = footprint_polygons(boxes)
        pts = [world.target.start, *world.target.waypoints]
        for a, b in zip(pts[:-1], pts[1:], strict=True):
            seg = shapely.LineString([a[:2], b[:2]])
            assert float(shapely.distance(seg, polys).min()) > 0.0
        assert {p[2] for p in pts} == {world.planar.altitude}


def test_planar_families_run_the_planar_counterparts_and_stealth_adds_the_stealth_tracker():
    suite = load_suite("standard")
    by_name = {f.name: f for f in suite.families}
    assert family_trackers(by_name["corner_hug"], ["vantage", "sde", "servo", "vantage2d"]) == [
        "vantage",
        "sde",
        "servo",
    ]
    assert family_trackers(by_name["planar_rooms"], ["vantage", "servo"]) == [
        "vantage2d",
        "servo2d",
    ]
    assert family_trackers(by_name["stealth"], ["vantage", "servo"]) == [
        "vantage2d",
        "servo2d",
        "stealth2d",
    ]
    assert family_reference(by_name["planar_rooms"], "servo") == "servo2d"
    plan = plan_suite(suite, ["vantage", "servo"], families=["stealth"], episodes=2)
    stealth = [ep for ep in plan.batch.episodes if ep.tracker == "stealth2d"]
    assert stealth and all(dict(ep.tracker_params) == {"lookout": 1.5} for ep in stealth)
    assert all(ep.exposure_slack == 1.5 for ep in plan.batch.episodes)
    # Episode-major order: both families' episode 0 before any episode 1.
    plan = plan_suite(suite, ["servo"], families=["corner_hug", "canyon"], episodes=2)
    assert [ep.world.name for ep in plan.batch.episodes] == [
        "corner_hug-000",
        "canyon-000",
        "corner_hug-001",
        "canyon-001",
    ]


def test_a_family_of_fixed_worlds_without_randomness_is_flagged_before_it_runs():
    suite = parse(suite_text('worlds = ["single_wall"]'))
    plan = plan_suite(suite, ["servo"])
    assert plan.warnings and "same world" in plan.warnings[0]
    noisy = parse(suite_text('worlds = ["single_wall"]\nsensor = { noise_sigma = [0.01, 0.03] }'))
    assert plan_suite(noisy, ["servo"]).warnings == ()


def test_identical_trajectories_are_reported():
    rows = [
        {"family": "f", "tracker": "servo", "world": w, "status": "ok", "trajectory_digest": d}
        for w, d in (("f-000", "aa"), ("f-001", "aa"), ("f-002", "bb"))
    ]
    (line,) = identical_rows(rows)
    assert "f-000" in line and "f-001" in line and "f-002" not in line
