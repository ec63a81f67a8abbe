"""The bad-input corpus: every bad world file and command line is one line on stderr naming
the key, exit status 2, no traceback, and refused before anything heavy is built or run (an
oversized sensor or city, a trillion seeds: refused by validation, not by a MuJoCo model
compiled or an episode flown first).

The cases run in-process through the CLI's ``main(argv)``, with the heavy work guarded
(:func:`heavy_work`: reaching it fails the case); a handful run again as real subprocesses,
for the console's view (stderr, exit status). Files of other kinds (suite files) join
:data:`BAD_FILES` as more :class:`BadFile` entries with their own command.
"""

from __future__ import annotations

import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from aerial_vantage.cli import main

WORLD = """\
name = "corpus"
description = "A small valid world that the cases below break one key at a time."
dt = 0.1
steps = 5

[tracker]
start = [-10.0, 0.0, 5.0]
max_speed = 3.0

[target]
start = [-5.0, 0.0, 5.0]
max_speed = 2.0
waypoints = [[0.0, 0.0, 5.0]]

[[buildings]]
center = [20.0, 0.0]
size = [4.0, 4.0, 10.0]
"""


def top(line: str) -> str:
    """WORLD with a top-level ``line`` (after ``steps``), replacing the key if present."""
    key = line.split("=")[0].strip()
    lines = [x for x in WORLD.splitlines() if x.split("=")[0].strip() != key or "[" in x]
    at = lines.index("steps = 5") + 1 if key != "steps" else lines.index("dt = 0.1") + 1
    return "\n".join(lines[:at] + [line] + lines[at:]) + "\n"


def table(header: str, line: str) -> str:
    """WORLD with ``line`` in table ``[header]`` (the table is added if missing); a key that
    is already there is replaced."""
    lines = WORLD.splitlines()
    if f"[{header}]" not in lines:
        return WORLD + f"\n[{header}]\n{line}\n"
    start = lines.index(f"[{header}]") + 1
    key = line.split("=")[0].strip()
    end = start
    while end < len(lines) and lines[end] and not lines[end].startswith("["):
        end += 1
    body = [x for x in lines[start:end] if x.split("=")[0].strip() != key]
    return "\n".join(lines[:start] + body + [line] + lines[end:]) + "\n"


def without(line: str) -> str:
    return WORLD.replace(line + "\n", "")


@dataclass(frozen=True)
class BadFile:
    """A bad input file: its name, its text (str, or bytes for encoding errors), a fragment
    the one-line error must contain (the key, or what names the place), and the command
    that reads it (``{path}`` is the file)."""

    case: str
    filename: str
    text: str | bytes
    key: str
    command: tuple[str, ...] = ("run", "{path}", "--steps", "1")


def world(case: str, text: str | bytes, key: str) -> BadFile:
    return BadFile(case, f"{case}.toml", text, key)


WORLD_CASES = [
    # names: they become parts of file names
    world("name-parent", top('name = "../../x"'), "name"),
    world("name-absolute", top('name = "/abs/x"'), "name"),
    world("name-slash", top('name = "a/b"'), "name"),
    world("name-nul", top('name = "x\\u0000y"'), "name"),
    world("name-newline", top('name = "x\\ny"'), "name"),
    world("name-empty", top('name = ""'), "name"),
    world("name-dot", top('name = ".hidden"'), "name"),
    world("name-dash", top('name = "-rf"'), "name"),
    world("name-long", top(f'name = "{"n" * 65}"'), "name"),
    world("name-unicode", top('name = "café"'), "name"),
    world("name-space", top('name = "a b"'), "name"),
    world("name-number", top("name = 3"), "name"),
    world("name-missing", without('name = "corpus"'), "name"),
    # the control period
    world("dt-huge", top("dt = 1e308"), "dt"),
    world("dt-100", top("dt = 100"), "dt"),
    world("dt-tiny", top("dt = 1e-6"), "dt"),
    world("dt-not-multiple", top("dt = 0.0075"), "dt"),
    world("dt-negative", top("dt = -0.1"), "dt"),
    world("dt-nan", top("dt = nan"), "dt"),
    world("dt-inf", top("dt = inf"), "dt"),
    world("dt-string", top('dt = "0.1"'), "dt"),
    world("dt-zero", top("dt = 0"), "dt"),
    # episode length
    world("steps-int64", top("steps = 9223372036854775807"), "steps"),
    world("steps-zero", top("steps = 0"), "steps"),
    world("steps-negative", top("steps = -5"), "steps"),
    world("steps-float", top("steps = 1.5"), "steps"),
    world("steps-huge", top("steps = 2000000"), "steps"),
    # the laser: refused before its rays are allocated
    world("rays-elevation", table("sensor", "elevation_resolution_deg = 1e-6"), "elevation_res"),
    world("rays-azimuth", table("sensor", "azimuth_resolution_deg = 1e-6"), "azimuth_res"),
    world("rays-denormal", table("sensor", "azimuth_resolution_deg = 1e-320"), "azimuth_res"),
    world("azimuth-zero", table("sensor", "azimuth_resolution_deg = 0"), "azimuth_res"),
    world("azimuth-negative", table("sensor", "azimuth_resolution_deg = -1"), "azimuth_res"),
    world("fov-tiny", table("sensor", "fov_deg = 1e-9"), "sensor.fov_deg"),
    world("fov-400", table("sensor", "fov_deg = 400"), "sensor.fov_deg"),
    world("fov-nan", table("sensor", "fov_deg = nan"), "sensor.fov_deg"),
    world("range-huge", table("sensor", "max_range = 1e12"), "sensor.max_range"),
    world("range-zero", table("sensor", "max_range = 0"), "sensor.max_range"),
    world("range-inf", table("sensor", "max_range = inf"), "sensor.max_range"),
    world("min-range-over-max", table("sensor", "min_range = 100"), "sensor.min_range"),
    world("dropout-one", table("sensor", "dropout = 1.0"), "sensor.dropout"),
    world("noise-negative", table("sensor", "noise_sigma = -1"), "sensor.noise_sigma"),
    world("noise-huge", table("sensor", "noise_sigma = 1e9"), "sensor.noise_sigma"),
    world("elevation-100", table("sensor", "elevation_min_deg = -100"), "elevation_min_deg"),
    world("elevation-order", table("sensor", "elevation_min_deg = 40"), "elevation_min_deg"),
    world("sweep-int", table("sensor", "sweep = 1"), "sensor.sweep"),
    world("sensor-unknown", table("sensor", "resolution = 1"), "sensor.resolution"),
    world("detector-unknown", table("sensor", 'detector = "yolo"'), "sensor.detector"),
    world("detector-not-a-string", table("sensor", "detector = 1"), "sensor.detector"),
    # generated cities: refused before they are built
    world("blocks-2000", table("generator", "blocks = [2000, 2000]"), "generator.blocks"),
    world("blocks-zero", table("generator", "blocks = [0, 3]"), "generator.blocks"),
    world("blocks-one-number", table("generator", "blocks = [3]"), "generator.blocks"),
    world("blocks-float", table("generator", "blocks = [2.5, 3]"), "generator.blocks"),
    world("block-size-huge", table("generator", "block_size = 1e9"), "generator.block_size"),
    world("street-zero", table("generator", "street_width = 0"), "generator.street_width"),
    world("fill-two", table("generator", "fill = 2"), "generator.fill"),
    world("gen-seed-negative", table("generator", "seed = -1"), "generator.seed"),
    world("gen-seed-2-64", table("generator", "seed = 18446744073709551616"), "generator.seed"),
    world("heights-order", table("generator", "height_range = [5, 2]"), "height_range"),
    world("gen-kind", table("generator", 'kind = "radial"'), "generator.kind"),
    # the tracker and its planner parameters
    world("speed-huge", table("tracker", "max_speed = 1e308"), "tracker.max_speed"),
    world("speed-zero", table("tracker", "max_speed = 0"), "tracker.max_speed"),
    world("accel-negative", table("tracker", "max_accel = -1"), "tracker.max_accel"),
    world("radius-huge", table("tracker", "radius = 1e6"), "tracker.radius"),
    world("start-nan", table("tracker", "start = [nan, 0.0, 5.0]"), "tracker.start"),
    world("start-far", table("tracker", "start = [1e300, 0.0, 5.0]"), "tracker.start"),
    world("start-2d", table("tracker", "start = [0.0, 0.0]"), "tracker.start"),
    world("start-in-building", table("tracker", "start = [20.0, 0.0, 5.0]"), "tracker.start"),
    world("start-underground", table("tracker", "start = [-10.0, 0.0, -1.0]"), "tracker.start"),
    world("ground-clearance", table("tracker", "ground_clearance = -5"), "tracker.ground_cl"),
    world("clearance-nan", table("tracker", "clearance = nan"), "tracker.clearance"),
    world("standoff-inf", table("tracker", "standoff = inf"), "tracker.standoff"),
    world("param-unknown", table("tracker", "no_such = 1"), "tracker.no_such"),
    world("param-table", table("tracker", "gains = {kp = 1}"), "tracker.gains"),
    # the target estimator
    world("filter-unknown", table("perception", 'target_filter = "particle"'), "perception.tar"),
    world("filter-number", table("perception", "target_filter = 1"), "perception.target_filter"),
    world("accel-zero", table("perception", "target_accel_sigma = 0"), "perception.target_acc"),
    world("accel-nan", table("perception", "target_accel_sigma = nan"), "perception.target_acc"),
    world("horizon-inf", table("perception", "target_predict_horizon = inf"), "target_predict"),
    world("hold-float", table("perception", "target_hold_steps = 1.5"), "target_hold_steps"),
    world("perception-unknown", table("perception", "radius = 1"), "perception.radius"),
    world("detector-unknown", table("detector", "radius = 1"), "detector.radius"),
    world("detector-flag-int", table("detector", "follow_in_part = 1"), "detector.follow_in"),
    world("detector-int-float", table("detector", "reacquire_scans = 1.5"), "reacquire_scans"),
    world("detector-refused", table("detector", "review_time = -1"), "review_time >= 0"),
    world("detector-not-table", table("detector", "tracks = 3"), "detector.tracks"),
    world("detector-sub-unknown", table("detector.tracks", "gate = 1"), "detector.tracks.gate"),
    world("detector-sub-refused", table("detector.tracks", "part_ratio = 0.5"), "part_ratio"),
    world(
        "detector-sub-cross",
        table("detector.segmentation", "min_extent = 4"),
        "min_extent must not exceed max_extent",
    ),
    # the target
    world("target-faster", table("target", "max_speed = 5.0"), "target.max_speed"),
    world("target-motion", table("target", 'motion = "teleport"'), "target.motion"),
    world("waypoints-empty", table("target", "waypoints = []"), "target.waypoints"),
    world("waypoint-2d", table("target", "waypoints = [[0.0, 0.0]]"), "target.waypoints[0]"),
    world("waypoint-inside", table("target", "waypoints = [[20.0, 0.0, 5.0]]"), "waypoints[0]"),
    world("target-accel", table("target", "max_accel = 0"), "target.max_accel"),
    # obstacles
    world("size-zero", WORLD.replace("[4.0, 4.0, 10.0]", "[0.0, 4.0, 10.0]"), "buildings[0].size"),
    world("size-huge", WORLD.replace("[4.0, 4.0, 10.0]", "[4.0, 4.0, 1e9]"), "buildings[0].size"),
    world("center-far", WORLD.replace("[20.0, 0.0]", "[1e300, 0.0]"), "buildings[0].center"),
    world("center-string", WORLD.replace("[20.0, 0.0]", '"x"'), "buildings[0].center"),
    world("wall-zero", WORLD + "[[walls]]\nstart = [1.0, 1.0]\nend = [1.0, 1.0]\n", "walls[0].end"),
    world(
        "wall-thickness",
        WORLD + "[[walls]]\nstart = [1.0, 9.0]\nend = [5.0, 9.0]\nthickness = -1\n",
        "walls[0].thickness",
    ),
    world("altitude-zero", table("planar", "altitude = 0"), "planar.altitude"),
    world("altitude-huge", table("planar", "altitude = 1e9"), "planar.altitude"),
    # the file itself
    world("not-toml", WORLD + "speed = \n", "line"),
    world("duplicate-key", WORLD + "[tracker]\nmax_speed = 3.0\n", "invalid TOML"),
    world("not-utf8", WORLD.encode() + b"# caf\xe9\n", "cannot read"),
    world("top-unknown", top("speed = 3"), "speed"),
    world(
        "tracker-not-table",
        'name = "corpus"\ntracker = 5\n' + WORLD.split("\n[tracker]")[1].split("\n", 3)[3],
        "tracker",
    ),
    world("target-missing", WORLD.split("[target]")[0], "target"),
]

_CITY = (
    'city = { kind = "grid", blocks = [4, 5], block_size = [14.0, 24.0], '
    "street_width = [6.0, 10.0], height_range = [6.0, 30.0], fill = [0.7, 1.0] }"
)


def suite(case: str, family: str, key: str, head: str = 'name = "s"\nsteps = 20\n') -> BadFile:
    text = f'{head}\n[[family]]\nname = "f"\n{family}\n'
    return BadFile(case, f"{case}.toml", text, key, ("suite", "{path}", "--out", "{path}.out"))


SUITE_CASES: list[BadFile] = [
    suite("suite-name-parent", _CITY, "name", head='name = "../x"\n'),
    suite("suite-name-slash", _CITY, "name", head='name = "a/b"\n'),
    suite("suite-unknown-top", _CITY, "colour", head='name = "s"\ncolour = 1\n'),
    suite("suite-steps-zero", _CITY, "steps", head='name = "s"\nsteps = 0\n'),
    suite("suite-steps-huge", _CITY, "steps", head='name = "s"\nsteps = 10000000\n'),
    suite("suite-episodes-range", _CITY, "episodes", head='name = "s"\nepisodes = [2, 4]\n'),
    suite("suite-seed-negative", _CITY, "seed", head='name = "s"\nseed = -1\n'),
    suite("suite-no-family", "", "family[0]"),
    suite("suite-family-unknown-key", f"{_CITY}\nweather = 1", "family[0].weather"),
    suite("suite-city-and-worlds", f'worlds = ["single_wall"]\n{_CITY}', "family[0]"),
    suite("suite-city-kind", 'city = { kind = "hex" }', "family[0].city.kind"),
    suite("suite-fill-lo-hi", "city = { fill = [0.9, 0.1] }", "family[0].city.fill"),
    suite("suite-fill-over-one", "city = { fill = [0.5, 1.5] }", "family[0].city.fill"),
    suite("suite-blocks-float", "city = { blocks = [4.5, 5] }", "family[0].city.blocks"),
    suite("suite-blocks-too-few", "city = { blocks = [2, 5] }", "family[0].city.blocks"),
    suite("suite-motion-unknown", f'{_CITY}\ntarget = {{ motion = "orbit" }}', "target.motion"),
    suite(
        "suite-speed-ratio-over-one",
        f"{_CITY}\ntarget = {{ speed_ratio = [0.8, 1.2] }}",
        "family[0].target.speed_ratio",
    ),
    suite(
        "suite-clearance-wider-than-street",
        f"{_CITY}\ntarget = {{ corner_clearance = 4.0 }}",
        "family[0].target.corner_clearance",
    ),
    suite("suite-tracker-key", f"{_CITY}\ntracker = {{ radius = 1 }}", "family[0].tracker.radius"),
    suite(
        "suite-sensor-range-reversed",
        f"{_CITY}\nsensor = {{ noise_sigma = [0.1, 0.0] }}",
        "family[0].sensor.noise_sigma",
    ),
    suite(
        "suite-detector-unknown",
        f'{_CITY}\nsensor = {{ detector = "yolo" }}',
        "family[0].sensor.detector",
    ),
    suite(
        "suite-detector-range",
        f"{_CITY}\nsensor = {{ detector = [0, 1] }}",
        "family[0].sensor.detector",
    ),
    suite("suite-mobility", f'{_CITY}\nplanar = {{ mobility = "legs" }}', "planar.mobility"),
    suite("suite-slack-not-planar", f"{_CITY}\nexposure_slack = 1.5", "exposure_slack"),
    suite("suite-unknown-world", 'worlds = ["no_such_world"]', "no_such_world"),
    suite("suite-empty-worlds", "worlds = []", "family[0].worlds"),
    suite("suite-movers-not-table", f"{_CITY}\nmovers = 5", "family[0].movers"),
    suite("suite-movers-no-count", f"{_CITY}\nmovers = {{ size = 1.0 }}", "movers.count"),
    suite("suite-movers-count-lo-hi", f"{_CITY}\nmovers = {{ count = [8, 5] }}", "movers.count"),
    suite("suite-movers-count-huge", f"{_CITY}\nmovers = {{ count = 5000 }}", "movers.count"),
    suite(
        "suite-movers-size-negative",
        f"{_CITY}\nmovers = {{ count = 5, size = [-1.0, 2.0] }}",
        "family[0].movers.size",
    ),
    suite(
        "suite-movers-too-fast",
        f"{_CITY}\nmovers = {{ count = 5, speed = [1.0, 500.0] }}",
        "family[0].movers.speed",
    ),
    suite(
        "suite-movers-motion-unknown",
        f'{_CITY}\nmovers = {{ count = 5, motion = "waypoints" }}',
        "family[0].movers.motion",
    ),
    suite(
        "suite-movers-target-sized-over-one",
        f"{_CITY}\nmovers = {{ count = 5, target_sized = 1.5 }}",
        "family[0].movers.target_sized",
    ),
    suite(
        "suite-movers-unknown-key",
        f"{_CITY}\nmovers = {{ count = 5, colour = 1 }}",
        "family[0].movers.colour",
    ),
    suite(
        "suite-movers-cannot-cross",
        f'{_CITY}\nmovers = {{ count = 3, size = 5.0, motion = "crossing" }}',
        "family[0].movers",
    ),
    suite(
        "suite-odometry-lo-hi",
        f"{_CITY}\ntracker = {{ odometry_sigma = [0.1, 0.0] }}",
        "family[0].tracker.odometry_sigma",
    ),
    suite(
        "suite-odometry-drift-negative",
        f"{_CITY}\ntracker = {{ odometry_drift = -0.1 }}",
        "family[0].tracker.odometry_drift",
    ),
    suite(
        "suite-odometry-drift-over-speed",
        f"{_CITY}\ntracker = {{ max_speed = 3.0, odometry_drift = 5.0 }}",
        "family[0].tracker.odometry_drift",
    ),
]
"""Bad suite files (``aerial-vantage suite``), with ``command=("suite", "{path}")``."""

BAD_FILES = WORLD_CASES + SUITE_CASES


HEAVY_WORK = {
    "mujoco.MjSpec.compile": "a MuJoCo model compiled",
    "mujoco.MjModel.from_xml_path": "a MuJoCo model loaded",
    "mujoco.MjModel.from_xml_string": "a MuJoCo model loaded",
    "aerial_vantage.sim.simulation.Simulation.__init__": "a simulation built",
    "aerial_vantage.experiment.episode.run_episode": "an episode run",
    "aerial_vantage.experiment.executors.LocalExecutor.__init__": "batch workers started",
    "aerial_vantage.experiment.executors.DaskExecutor.__init__": "batch workers started",
}
"""Where the heavy work of the CLI begins, by the dotted name :func:`heavy_work` replaces:
compiling or loading a world's MuJoCo model (``build_world`` compiles through
``MjSpec.compile``; ``export`` loads its MJCF back), building a :class:`Simulation` (its
laser's rays and ``MjData``; guarded apart because a world compiled earlier in this process
comes from the simulation's cache without a compile), flying an episode (``run``), and
starting the worker processes in which every episode of ``batch`` and ``suite`` runs (out
of a monkeypatch's reach, so their start is the last point this process sees)."""


@pytest.fixture
def heavy_work(monkeypatch: pytest.MonkeyPatch) -> list[str]:
    """Make every point of :data:`HEAVY_WORK` fail if it is reached; the list of those
    reached, which must stay empty.

    A bad input is to be refused by validation, before anything heavy is built or run
    (the mechanism, not a time limit: a refusal that came only after a compile or an
    episode could still be fast on a small world). The guard raises an AssertionError, and
    also records where it was reached, since the code between may catch the error (a check
    that builds each tracker once passes on whatever it raises) or report it as something
    else. No case needs an exception: the checks that need the world's geometry (a start
    or a waypoint inside a building, a ``--pose`` below the ground) test points against the
    world's boxes, with no MuJoCo model compiled.
    """
    reached: list[str] = []

    def refuse(what: str):
        def guard(*args: object, **kwargs: object) -> None:
            reached.append(what)
            raise AssertionError(f"{what} before the bad input was refused")

        return guard

    for name, what in HEAVY_WORK.items():
        monkeypatch.setattr(name, refuse(f"{what} ({name})"))
    return reached


def run_main(argv: list[str], capsys, heavy_work: list[str]) -> tuple[int, str]:
    code = main(argv)
    err = capsys.readouterr().err
    assert heavy_work == [], f"{heavy_work[0]}; stderr: {err}"
    return code, err


def assert_clean(code: int, err: str, fragment: str) -> None:
    lines = err.strip().splitlines()
    assert code == 2, err
    assert "Traceback" not in err
    assert len(lines) == 1, err
    assert fragment in lines[0], lines[0]


@pytest.mark.parametrize("bad", BAD_FILES, ids=[b.case for b in BAD_FILES])
def test_bad_file_is_one_line_exit_2(
    bad: BadFile, tmp_path: Path, capsys, heavy_work: list[str]
) -> None:
    path = tmp_path / bad.filename
    if isinstance(bad.text, bytes):
        path.write_bytes(bad.text)
    else:
        path.write_text(bad.text, encoding="utf-8")
    code, err = run_main([a.format(path=path) for a in bad.command], capsys, heavy_work)
    assert_clean(code, err, bad.key)
    assert bad.filename in err  # the message names the file
    assert sorted(p.name for p in tmp_path.iterdir()) == [bad.filename]  # nothing written


def test_the_corpus_world_itself_is_valid() -> None:
    """The cases break a world that loads: each error is the case's, not the base's."""
    import tomllib

    from aerial_vantage.world.world_file import parse_world

    assert parse_world(tomllib.loads(WORLD), "corpus.toml").name == "corpus"


UNWRITABLE = "/proc/self"
"""A directory nobody can create files in, root included."""


def bad_commands(tmp: Path) -> list[tuple[str, list[str], str]]:
    """(case, argv, fragment of the one-line error) of bad command lines; ``tmp`` holds a
    file ``a_file`` and a directory ``dir.json`` (:func:`prepare`)."""
    w = "single_wall"
    d = str(tmp / "out")
    return [
        ("steps-zero", ["run", w, "--steps", "0"], "--steps"),
        ("steps-huge", ["run", w, "--steps", "99999999999"], "--steps"),
        ("steps-text", ["run", w, "--steps", "abc"], "--steps"),
        ("seed-negative", ["run", w, "--seed", "-1"], "--seed"),
        ("seed-huge", ["run", w, "--seed", "99999999999999999999999"], "--seed"),
        ("tracker-unknown", ["run", w, "--tracker", "nope"], "--tracker"),
        ("dynamics", ["run", w, "--dynamics", "fly"], "--dynamics"),
        ("metrics-missing-dir", ["run", w, "--metrics", "/nonexistent/m.json"], "--metrics"),
        ("metrics-suffix", ["run", w, "--metrics", str(tmp / "m.txt")], "--metrics"),
        ("metrics-directory", ["run", w, "--metrics", str(tmp / "dir.json")], "--metrics"),
        ("metrics-unwritable", ["run", w, "--metrics", f"{UNWRITABLE}/m.json"], "--metrics"),
        ("trajectory-unwritable", ["run", w, "--trajectory", f"{UNWRITABLE}/t.csv"], "--traj"),
        ("record-unwritable", ["run", w, "--record", f"{UNWRITABLE}/r.rrd"], "--record"),
        ("record-suffix", ["run", w, "--record", str(tmp / "r.txt")], "--record"),
        ("metrics-nul", ["run", w, "--metrics", str(tmp / "a\0b.json")], "--metrics"),
        ("param-no-equals", ["run", w, "--param", "nokey"], "--param"),
        ("param-no-key", ["run", w, "--param", "=3"], "--param"),
        ("param-negative", ["run", w, "--param", "ground_clearance=-5"], "ground_clearance"),
        ("param-nan", ["run", w, "--param", "clearance=nan"], "clearance"),
        ("param-unknown", ["run", w, "--param", "no_such=1"], "no_such"),
        ("perception-no-equals", ["run", w, "--perception", "kalman"], "--perception"),
        ("perception-unknown", ["run", w, "--perception", "no_such=1"], "--perception no_such"),
        ("perception-filter", ["run", w, "--perception", "target_filter=ukf"], "target_filter"),
        ("perception-nan", ["run", w, "--perception", "target_accel_sigma=nan"], "target_accel"),
        (
            "batch-perception",
            ["batch", w, "--perception", "target_predict_horizon=-1", "--out", d],
            "--perception target_predict_horizon",
        ),
        (
            "suite-perception",
            ["suite", "quick", "--perception", "target_hold_steps=x", "--out", d],
            "--perception target_hold_steps",
        ),
        ("run-set-refused", ["run", w, "--set", "detector.review_time=-1"], "detector"),
        ("run-set-table", ["run", w, "--set", "weather.rain=1"], "--set"),
        (
            "batch-set-refused",
            ["batch", w, "--set", "detector.tracks.coast_scans=0", "--out", d],
            "detector.tracks",
        ),
        (
            "suite-set-detector",
            ["suite", "quick", "--set", "detector.tracks.part_ratio=0.5", "--out", d],
            "detector.tracks",
        ),
        (
            "suite-set-deep",
            ["suite", "quick", "--set", "detector.tracks.a.b=1", "--out", d],
            "TABLE.KEY=VALUE",
        ),
        (
            "suite-set-sensor-deep",
            ["suite", "quick", "--set", "sensor.noise.sigma=1", "--out", d],
            "TABLE.KEY=VALUE",
        ),
        ("lookout-not-stealth", ["run", w, "--lookout", "1"], "--lookout"),
        ("lookout-inf", ["run", w, "--tracker", "stealth2d", "--lookout", "inf"], "--lookout"),
        ("lookout-negative", ["run", w, "--tracker", "stealth2d", "--lookout", "-1"], "lookout"),
        ("world-unknown", ["run", "no_such_world"], "no_such_world"),
        ("pose-nan", ["inspect", w, "--pose", "nan", "nan", "nan"], "--pose"),
        ("pose-inf", ["inspect", w, "--pose", "0", "0", "inf"], "--pose"),
        ("pose-underground", ["inspect", w, "--pose", "0", "0", "-5"], "--pose"),
        ("pose-far", ["inspect", w, "--pose", "1e300", "0", "5"], "--pose"),
        ("pose-short", ["inspect", w, "--pose", "0", "0"], "--pose"),
        (
            "target-nan",
            ["inspect", w, "--pose", "0", "-8", "5", "--target", "0", "nan", "1"],
            "--target",
        ),
        (
            "json-unwritable",
            ["inspect", w, "--pose", "0", "-8", "5", "--json", f"{UNWRITABLE}/x.json"],
            "--json",
        ),
        ("seeds-trillion", ["batch", w, "--seeds", "0:1000000000000", "--out", d], "--seeds"),
        ("seeds-empty-range", ["batch", w, "--seeds", "5:2", "--out", d], "--seeds"),
        ("seeds-text", ["batch", w, "--seeds", "a,b", "--out", d], "--seeds"),
        ("seeds-twice", ["batch", w, "--seeds", "1,1", "--out", d], "--seeds"),
        (
            "seeds-beyond-int64",
            ["batch", w, "--seeds", "9223372036854775808", "--out", d],
            "--seeds",
        ),
        ("out-unwritable", ["batch", w, "--out", f"{UNWRITABLE}/x"], "--out"),
        ("out-file", ["batch", w, "--out", str(tmp / "a_file")], "--out"),
        ("out-under-a-file", ["batch", w, "--out", str(tmp / "a_file" / "x" / "y")], "--out"),
        ("out-deep-unwritable", ["batch", w, "--out", f"{UNWRITABLE}/x/y"], "--out"),
        ("out-nul", ["batch", w, "--out", str(tmp / "a\0b")], "--out"),
        ("jobs-zero", ["batch", w, "--jobs", "0", "--out", d], "--jobs"),
        ("jobs-huge", ["batch", w, "--jobs", "100000", "--out", d], "--jobs"),
        ("trackers-unknown", ["batch", w, "--trackers", "nope", "--out", d], "--trackers"),
        ("trackers-twice", ["batch", w, "--trackers", "servo,servo", "--out", d], "--trackers"),
        (
            "tracker-class-import",
            ["batch", w, "--tracker-class", "x=no_such_module:X", "--trackers", "x", "--out", d],
            "--tracker-class",
        ),
        (
            "tracker-class-form",
            ["batch", w, "--tracker-class", "bad", "--out", d],
            "--tracker-class",
        ),
        ("timeout-zero", ["batch", w, "--episode-timeout", "0", "--out", d], "--episode-timeout"),
        ("timeout-nan", ["batch", w, "--episode-timeout", "nan", "--out", d], "--episode-timeout"),
        (
            "record-detail-alone",
            ["batch", w, "--record-detail", "full", "--out", d],
            "--record-detail",
        ),
        ("generate-many", ["batch", w, "--generate", "100000", "--out", d], "--generate"),
        ("no-world", ["batch", "--out", d], "WORLD"),
        ("world-twice", ["batch", w, w, "--out", d], "single_wall"),
        ("batch-steps-zero", ["batch", w, "--steps", "0", "--out", d], "--steps"),
        ("blocks-2000", ["generate", "--seed", "1", "--blocks", "2000", "2000"], "--blocks"),
        ("blocks-2", ["generate", "--seed", "1", "--blocks", "2", "5"], "--blocks"),
        ("legs-huge", ["generate", "--seed", "1", "--legs", "100000"], "--legs"),
        ("generate-name", ["generate", "--seed", "1", "--name", "../x"], "--name"),
        ("generate-suffix", ["generate", "--seed", "1", "--out", str(tmp / "x.txt")], "--out"),
        ("generate-seed", ["generate", "--seed", "-1"], "--seed"),
        (
            "generate-unwritable",
            ["generate", "--seed", "1", "--out", f"{UNWRITABLE}/x.toml"],
            "--out",
        ),
        ("unknown-command", ["fly"], "fly"),
    ]


def prepare(tmp: Path) -> None:
    (tmp / "a_file").write_text("x")
    (tmp / "dir.json").mkdir()


COMMAND_CASES = [c[0] for c in bad_commands(Path("/nonexistent"))]


@pytest.mark.parametrize("case", COMMAND_CASES)
def test_bad_command_line_is_one_line_exit_2(
    case: str, tmp_path: Path, capsys, heavy_work: list[str]
) -> None:
    prepare(tmp_path)
    argv, fragment = {c: (a, f) for c, a, f in bad_commands(tmp_path)}[case]
    before = sorted(p.name for p in tmp_path.iterdir())
    code, err = run_main(argv, capsys, heavy_work)
    assert_clean(code, err, fragment)
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # nothing written


def test_the_corpus_is_as_large_as_promised() -> None:
    assert len(BAD_FILES) >= 60 and len(COMMAND_CASES) >= 30


# --------------------------------------------------------------------------------------
# A handful as real subprocesses (the console's view: stderr, exit status)
# --------------------------------------------------------------------------------------


def subprocess_env(*extra: str) -> dict[str, str]:
    """The environment with ``extra`` directories in front of PYTHONPATH."""
    paths = [*extra, os.environ.get("PYTHONPATH", "")]
    return {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in paths if p)}


SUBPROCESS_FILES = ["name-parent", "rays-elevation", "dt-huge", "blocks-2000", "not-utf8"]
SUBPROCESS_COMMANDS = ["pose-nan", "seeds-trillion", "metrics-unwritable", "blocks-2000"]
"""Cases run again as subprocesses; each also runs in-process, where the heavy work is
guarded (:func:`test_every_subprocess_case_also_runs_guarded`)."""


def test_every_subprocess_case_also_runs_guarded() -> None:
    assert set(SUBPROCESS_FILES) <= {b.case for b in BAD_FILES}
    assert set(SUBPROCESS_COMMANDS) <= set(COMMAND_CASES)


@pytest.mark.parametrize("case", SUBPROCESS_FILES)
def test_bad_file_in_a_subprocess(case: str, tmp_path: Path) -> None:
    bad = next(b for b in BAD_FILES if b.case == case)
    path = tmp_path / bad.filename
    path.write_bytes(bad.text if isinstance(bad.text, bytes) else bad.text.encode())
    argv = [a.format(path=path) for a in bad.command]
    proc = subprocess.run(
        [sys.executable, "-m", "aerial_vantage", *argv],
        capture_output=True,
        text=True,
        env=subprocess_env(),
        timeout=60,  # a hang guard, not a speed bound
    )
    assert_clean(proc.returncode, proc.stderr, bad.key)


@pytest.mark.parametrize("case", SUBPROCESS_COMMANDS)
def test_bad_command_in_a_subprocess(case: str, tmp_path: Path) -> None:
    prepare(tmp_path)
    argv, fragment = {c: (a, f) for c, a, f in bad_commands(tmp_path)}[case]
    proc = subprocess.run(
        [sys.executable, "-m", "aerial_vantage", *argv],
        capture_output=True,
        text=True,
        env=subprocess_env(),
        timeout=60,  # a hang guard, not a speed bound
    )
    assert_clean(proc.returncode, proc.stderr, fragment)
