"""Suite files (``suites/*.toml``): families of scenarios, and the drawing of their episodes.

A suite is a set of **families**; each episode of a family is drawn by its own seed, derived
from the suite's base seed, the family's name and the episode's index (numpy SeedSequence), so
that adding episodes or families never changes the ones already drawn. Everything that makes
two episodes differ comes from that seed: the city, the target's route, the starts, the
speeds, the sensor noise, and (as the simulation seed) the laser's noise and the target's own
randomness. Keys::

    name, description, steps, episodes, seed, reference, dt, safety_margin
    [[family]]
    name, description, episodes, steps, exposure_slack, safety_margin
    worlds  = ["urban_blocks", "path/to/file.toml"]       # or:
    city    = { kind = "grid" | "jittered", blocks, block_size, street_width, height_range, fill }
            | { kind = "rooms", rooms, room_size, door_width, openness, loops }
    target  = { motion = "route" | "random" | "evasive" | "waypoints", corner_clearance, legs,
                speed_ratio, altitude }
    tracker = { max_speed, start_distance, odometry_sigma, odometry_drift }
    sensor  = { <any [sensor] field of a world file>, e.g. detector = "cluster" }
    planar  = { altitude, mobility = "point" | "diffdrive" }
    movers  = { count, size, speed, motion = "random" | "crossing" | [both],
                shape = "box" | "sphere" | [both], target_sized, altitude }

A value written ``[lo, hi]`` is drawn uniformly per episode (an integer key draws an integer
in lo..hi); a plain number is used as it is. ``height_range`` is the city's own [lo, hi]
range of building heights, not drawn. ``speed_ratio`` = V' / V, at most 1 (the thesis'
assumption is V' <= V). ``motion = "waypoints"`` keeps a world file's own waypoints (worlds
families only).

``tracker.odometry_sigma`` / ``odometry_drift`` are the drawn world's ``[tracker]`` own-pose
noise (m, white; m/s, random walk). ``movers`` draws a crowd of moving obstacles per episode
(:func:`aerial_vantage.world.scenarios.crowd_movers`): ``count`` movers (an integer range),
each with its own ``motion`` and ``shape`` (one of those listed, uniformly), ``size`` (a box's
three extents or a sphere's diameter, each drawn from the range, m) and ``speed`` (m/s); the
first ``round(target_sized * count)`` are boxes of the target helicopter's extents
(:data:`~aerial_vantage.world.scenarios.TARGET_SIZED`), look-alikes for the detector.
``altitude`` (default: the target's) is the altitude band of the random movers (on a planar
slice, the slice's). A speed above what the physics step resolves for the smallest mover
(:func:`aerial_vantage.world.movers.max_mover_speed`) is refused, as in a world file, not
clipped: a clipped draw would no longer be the family the file declares.

Draws that a family without a key would not make come from children of the episode's seed of
their own (the movers the third, the odometry the fourth), so adding ``movers`` or the
odometry keys to a family leaves its city, route, starts, speeds and sensor as they were.

Functions: :func:`bundled_suites`, :func:`resolve_suite`, :func:`load_suite` (file ->
validated :class:`SuiteConfig`, or a WorldFileError naming the file and the dotted key),
:func:`episode_seed` and :func:`draw_world` (a family's k-th episode as a world).
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from aerial_vantage import bounds
from aerial_vantage.config import (
    DETECTORS,
    MAX_ODOMETRY_SIGMA,
    MOVER_SHAPES,
    LaserConfig,
    MoverConfig,
    PlanarConfig,
    WorldConfig,
)
from aerial_vantage.errors import UserError, WorldFileError
from aerial_vantage.world.table_reader import _REQUIRED, _is_number, _show, _Table
from aerial_vantage.world.world_file import load_world, parse_world
from aerial_vantage.world.world_writer import world_to_toml

_SUITES_DIR = Path(__file__).resolve().parent.parent / "data" / "suites"
"""Bundled suite files (a symlink to the repository's ``suites/`` in a source checkout,
package data in an installed wheel)."""

FAMILY_NAME_MAX = 40
"""Longest family name: an episode's world is named ``FAMILY-kkk`` (``FAMILY-WORLD-kkk`` in a
worlds family), within the world-name bound."""
MAX_FAMILY_EPISODES = 10_000
"""Most episodes of one family (every one is drawn and written as a world file)."""
_EPISODES = f"an integer in [1, {MAX_FAMILY_EPISODES}]"
_STEPS = f"an integer in [1, {bounds.MAX_STEPS}]"
MAX_FAMILY_MOVERS = 50
"""Most movers of one drawn episode (each is a body of the model and a ray-geom test per
line-of-sight check)."""
MAX_MOVER_SIZE = 5.0
"""Largest drawn mover extent (m): a mover much wider than a street could not cross one."""
SUITE_MOVER_MOTIONS = ("random", "crossing")
"""Motions of drawn movers (``"waypoints"`` needs a hand-placed path)."""
CITY_KINDS = ("grid", "jittered", "rooms")
SUITE_MOTIONS = ("route", "random", "evasive", "waypoints")
MOBILITIES = ("point", "diffdrive")

_TOP_KEYS = (
    "name",
    "description",
    "steps",
    "episodes",
    "seed",
    "reference",
    "dt",
    "safety_margin",
    "family",
)
_FAMILY_KEYS = (
    "name",
    "description",
    "episodes",
    "steps",
    "worlds",
    "city",
    "target",
    "tracker",
    "sensor",
    "planar",
    "movers",
    "exposure_slack",
    "safety_margin",
)
_STREET_KEYS = ("kind", "blocks", "block_size", "street_width", "height_range", "fill")
_ROOMS_KEYS = ("kind", "rooms", "room_size", "door_width", "openness", "loops")
_TARGET_KEYS = ("motion", "corner_clearance", "legs", "speed_ratio", "altitude")
_TRACKER_KEYS = ("max_speed", "start_distance", "odometry_sigma", "odometry_drift")
_MOVERS_KEYS = ("count", "size", "speed", "motion", "shape", "target_sized", "altitude")
_PLANAR_KEYS = ("altitude", "mobility")

Range = tuple[float, float]
"""A value drawn uniformly per episode from [lo, hi] (lo == hi: a fixed value)."""


@dataclass(frozen=True)
class MoversFamily:
    """A family's ``movers``: how each episode's crowd is drawn. Ranges are (lo, hi) pairs."""

    count: tuple[int, int]
    """Movers per episode."""
    size: Range = (0.5, 2.0)
    """Each extent of a box, or a sphere's diameter (m), drawn per mover."""
    speed: Range = (0.5, 2.0)
    """m/s, drawn per mover."""
    motions: tuple[str, ...] = SUITE_MOVER_MOTIONS
    """Each mover's motion, drawn among these."""
    shapes: tuple[str, ...] = MOVER_SHAPES
    """Each mover's shape (but the target-sized ones'), drawn among these."""
    target_sized: float = 0.0
    """Fraction of the movers that are boxes of the target's extents."""
    altitude: Range | None = None
    """Altitudes (m) of the random movers (None: the family's target altitudes)."""


@dataclass(frozen=True)
class FamilyConfig:
    """One family of a suite: how its episodes are drawn. Ranges are (lo, hi) pairs."""

    name: str
    episodes: int
    steps: int
    description: str = ""
    worlds: tuple[str, ...] = ()
    """World files / bundled names, each run at every episode seed (or a drawn city)."""
    city: dict[str, Any] = field(default_factory=dict)
    """The drawn city: ``kind`` and its ranges (empty with ``worlds``)."""
    motion: str | None = None
    """Target motion (None: a worlds family keeps each world's own)."""
    corner_clearance: Range = (2.0, 2.0)
    legs: tuple[int, int] = (5, 5)
    speed_ratio: Range | None = None
    """V' / V (None: a worlds family keeps each world's own speeds)."""
    altitude: Range = (3.0, 12.0)
    max_speed: Range = (3.0, 3.0)
    """Tracker speed bound V (m/s)."""
    start_distance: Range = (6.0, 6.0)
    odometry_sigma: Range | None = None
    """Own-pose white noise (m) of the drawn ``[tracker]`` (None: none drawn)."""
    odometry_drift: Range | None = None
    """Own-pose random-walk drift (m/s) of the drawn ``[tracker]`` (None: none drawn)."""
    movers: MoversFamily | None = None
    """The drawn crowd of moving obstacles (None: none)."""
    sensor: dict[str, Any] = field(default_factory=dict)
    """[sensor] overrides: field -> value or range."""
    planar_altitude: float | None = None
    mobility: str = "point"
    exposure_slack: float | None = None
    """The common slack L (m) of the stealth metric for every tracker (a stealth family)."""
    safety_margin: float | None = None

    @property
    def planar(self) -> bool:
        """The family runs on the planar slice (the planar trackers)."""
        return self.planar_altitude is not None or self.city.get("kind") == "rooms"


@dataclass(frozen=True)
class SuiteConfig:
    """A validated suite file."""

    name: str
    families: tuple[FamilyConfig, ...]
    description: str = ""
    seed: int = 0
    reference: str = "servo"
    """The tracker every other one is compared with, episode by episode (its planar
    counterpart in planar families)."""
    dt: float = 0.1
    safety_margin: float | None = None
    source: str = "<memory>"

    def family(self, name: str) -> FamilyConfig:
        for f in self.families:
            if f.name == name:
                return f
        raise UserError(
            f"--families: no family {name!r} in suite {self.name!r}; expected one of "
            f"{', '.join(f.name for f in self.families)}"
        )


# --------------------------------------------------------------------------------------
# Finding and reading suite files
# --------------------------------------------------------------------------------------


def bundled_suites() -> dict[str, Path]:
    """The suite files shipped with the package, by name (file stem)."""
    return {p.stem: p for p in sorted(_SUITES_DIR.glob("*.toml"))}


def resolve_suite(name_or_path: str | Path) -> Path:
    """An existing file, else a bundled suite's name; a UserError lists the bundled ones."""
    path = Path(name_or_path)
    if path.is_file():
        return path
    suites = bundled_suites()
    if str(name_or_path) in suites:
        return suites[str(name_or_path)]
    raise UserError(
        f"suite {str(name_or_path)!r}: no such file or bundled suite; expected a path to a "
        f".toml file or one of {', '.join(suites) or '(none bundled)'}"
    )


def _range(t: _Table, key: str, default: Any, *, what: str, check=None) -> Range:
    """A number or a [lo, hi] pair (lo <= hi) whose values all satisfy ``check``."""
    value = t.get(key, default, what)
    expected = f"{what}, or a range [lo, hi] of them with lo <= hi"
    if _is_number(value):
        lo = hi = float(value)
    elif isinstance(value, list | tuple) and len(value) == 2 and all(_is_number(v) for v in value):
        lo, hi = float(value[0]), float(value[1])
        if lo > hi:
            raise t.error(key, f"expected lo <= hi in [lo, hi], got {_show(value)}")
    else:
        raise t.error(key, f"expected {expected}, got {_show(value)}")
    if check is not None and not (check(lo) and check(hi)):
        raise t.error(key, f"expected {expected}, got {_show(value)}")
    return lo, hi


def _int_range(t: _Table, key: str, default: Any, *, what: str, check=None) -> tuple[int, int]:
    value = t.get(key, default, what)
    expected = f"{what}, or a range [lo, hi] of them with lo <= hi"

    def is_int(v: Any) -> bool:
        return isinstance(v, int) and not isinstance(v, bool)

    if is_int(value):
        lo = hi = int(value)
    elif isinstance(value, list | tuple) and len(value) == 2 and all(is_int(v) for v in value):
        lo, hi = int(value[0]), int(value[1])
        if lo > hi:
            raise t.error(key, f"expected lo <= hi in [lo, hi], got {_show(value)}")
    else:
        raise t.error(key, f"expected {expected}, got {_show(value)}")
    if check is not None and not (check(lo) and check(hi)):
        raise t.error(key, f"expected {expected}, got {_show(value)}")
    return lo, hi


def _positive(v: float) -> bool:
    return v > 0


def _parse_city(raw: Any, source: str, prefix: str) -> dict[str, Any]:
    if not isinstance(raw, dict):
        raise WorldFileError(source, prefix, f"expected a table, got {_show(raw)}")
    kind = raw.get("kind", "grid")
    if kind not in CITY_KINDS:
        raise WorldFileError(
            source, f"{prefix}.kind", f"expected one of {', '.join(CITY_KINDS)}, got {_show(kind)}"
        )
    if kind == "rooms":
        t = _Table(raw, source, prefix, _ROOMS_KEYS)
        return {
            "kind": kind,
            "rooms": _int_range(t, "rooms", [3, 4], what="an integer >= 1", check=lambda v: v >= 1),
            "room_size": _range(
                t, "room_size", [6.0, 10.0], what="a size > 0 (m)", check=_positive
            ),
            "door_width": _range(
                t, "door_width", [1.5, 3.0], what="a width > 0 (m)", check=_positive
            ),
            "openness": _range(
                t, "openness", 0.2, what="a probability in [0, 1]", check=lambda v: 0 <= v <= 1
            ),
            "loops": _range(
                t, "loops", 0.2, what="a probability in [0, 1]", check=lambda v: 0 <= v <= 1
            ),
        }
    t = _Table(raw, source, prefix, _STREET_KEYS)
    height = t.vector("height_range", 2, [6.0, 30.0], what="a list [lo, hi] (m) with 0 < lo <= hi")
    if not 0 < height[0] <= height[1]:
        raise t.error(
            "height_range", f"expected a list [lo, hi] (m) with 0 < lo <= hi, got {list(height)}"
        )
    return {
        "kind": kind,
        "blocks": _int_range(
            t, "blocks", [4, 5], what="an integer >= 3 (blocks per axis)", check=lambda v: v >= 3
        ),
        "block_size": _range(t, "block_size", 20.0, what="a size > 0 (m)", check=_positive),
        "street_width": _range(t, "street_width", 10.0, what="a width > 0 (m)", check=_positive),
        "height_range": height,
        "fill": _range(t, "fill", 0.8, what="a probability in [0, 1]", check=lambda v: 0 <= v <= 1),
    }


def _choices(t: _Table, key: str, default: tuple[str, ...], choices: tuple[str, ...]):
    """One of ``choices``, or a non-empty list of distinct ones, as a tuple."""
    value = t.get(key, list(default), "")
    names = [value] if isinstance(value, str) else value
    if (
        not isinstance(names, list)
        or not names
        or not all(isinstance(v, str) and v in choices for v in names)
        or len(set(names)) != len(names)
    ):
        listed = ", ".join(map(repr, choices))
        raise t.error(
            key, f"expected one of {listed}, or a list of distinct ones, got {_show(value)}"
        )
    return tuple(names)


def _parse_movers(raw: Any, source: str, prefix: str) -> MoversFamily:
    """A family's ``movers`` table (see the module docstring)."""
    from aerial_vantage.world.movers import MAX_STEP_FRACTION, max_mover_speed
    from aerial_vantage.world.scenarios import TARGET_SIZED

    t = _Table(raw, source, prefix, _MOVERS_KEYS)
    size_what = f"a size (m) in (0, {MAX_MOVER_SIZE:g}]"
    movers = MoversFamily(
        count=_int_range(
            t,
            "count",
            _REQUIRED,
            what=f"an integer in [1, {MAX_FAMILY_MOVERS}]",
            check=lambda v: 1 <= v <= MAX_FAMILY_MOVERS,
        ),
        size=_range(
            t,
            "size",
            list(MoversFamily.size),
            what=size_what,
            check=lambda v: 0 < v <= MAX_MOVER_SIZE,
        ),
        speed=_range(
            t, "speed", list(MoversFamily.speed), what="a speed > 0 (m/s)", check=_positive
        ),
        motions=_choices(t, "motion", SUITE_MOVER_MOTIONS, SUITE_MOVER_MOTIONS),
        shapes=_choices(t, "shape", MOVER_SHAPES, MOVER_SHAPES),
        target_sized=t.number(
            "target_sized", 0.0, what="a fraction in [0, 1]", check=lambda v: 0 <= v <= 1
        ),
        altitude=_range(t, "altitude", None, what="an altitude > 0 (m)", check=_positive)
        if "altitude" in t.data
        else None,
    )
    # The speed bound of a world file's movers, for the smallest mover the family can draw.
    smallest = movers.size[0] if movers.target_sized < 1 else math.inf
    if movers.target_sized > 0:
        smallest = min(smallest, *TARGET_SIZED)
    bound = max_mover_speed(MoverConfig(size=(smallest,) * 3))
    if movers.speed[1] > bound:
        raise t.error(
            "speed",
            f"expected at most {bound:g} (m/s) for movers as small as {smallest:g} m (a "
            f"physics step may move a mover by at most {MAX_STEP_FRACTION:g} of its smallest "
            f"half extent), got {_show(t.data.get('speed', list(movers.speed)))}",
        )
    return movers


def _parse_family(raw: Any, source: str, i: int, top: SuiteConfig, steps: int, episodes: int):
    prefix = f"family[{i}]"
    t = _Table(raw, source, prefix, _FAMILY_KEYS)
    name = t.string("name")
    problem = bounds.name_problem(name)
    if problem is not None or len(name) > FAMILY_NAME_MAX:
        raise t.error("name", problem or f"expected at most {FAMILY_NAME_MAX} characters")
    has_worlds, has_city = "worlds" in t.data, "city" in t.data
    if has_worlds == has_city:
        raise WorldFileError(
            source, prefix, "expected exactly one of worlds = [...] or city = {...}"
        )
    worlds: tuple[str, ...] = ()
    city: dict[str, Any] = {}
    if has_worlds:
        value = t.data["worlds"]
        if (
            not isinstance(value, list)
            or not value
            or not all(isinstance(v, str) and v.strip() for v in value)
        ):
            raise t.error(
                "worlds", f"expected a non-empty list of world names or paths, got {_show(value)}"
            )
        worlds = tuple(value)
    else:
        city = _parse_city(t.data["city"], source, f"{prefix}.city")

    tt = _Table(t.get("target", {}, "a table"), source, f"{prefix}.target", _TARGET_KEYS)
    default_motion = None if has_worlds else "route"
    motion = tt.get("motion", default_motion, "a motion")
    if motion is not None and motion not in SUITE_MOTIONS:
        raise tt.error(
            "motion", f"expected one of {', '.join(map(repr, SUITE_MOTIONS))}, got {_show(motion)}"
        )
    if motion == "waypoints" and has_city:
        raise tt.error(
            "motion",
            'expected "route", "random" or "evasive" for a drawn city ("waypoints" keeps a '
            "world file's own waypoints)",
        )
    if motion == "route" and has_worlds:
        raise tt.error(
            "motion",
            'expected "waypoints", "random" or "evasive" for worlds (a route needs a city)',
        )
    speed_ratio = None
    if "speed_ratio" in tt.data or has_city:
        speed_ratio = _range(
            tt,
            "speed_ratio",
            [0.6, 0.7],
            what="a ratio V'/V in (0, 1]",
            check=lambda v: 0 < v <= 1,
        )
    trk = _Table(t.get("tracker", {}, "a table"), source, f"{prefix}.tracker", _TRACKER_KEYS)
    sensor_raw = t.get("sensor", {}, "a table")
    st = _Table(
        sensor_raw,
        source,
        f"{prefix}.sensor",
        tuple(f.name for f in dataclasses.fields(LaserConfig)),
    )
    sensor: dict[str, Any] = {}
    for key, value in st.data.items():
        if key == "detector":
            sensor[key] = st.string(key, choices=DETECTORS)
        elif isinstance(value, bool):
            sensor[key] = value
        else:
            sensor[key] = _range(st, key, None, what="a number")
    pl = _Table(t.get("planar", {}, "a table"), source, f"{prefix}.planar", _PLANAR_KEYS)
    planar_altitude = pl.positive("altitude", None, " (m)") if "altitude" in pl.data else None
    if city.get("kind") == "rooms" and planar_altitude is None:
        planar_altitude = 1.0
    family = FamilyConfig(
        name=name,
        description=t.string("description", ""),
        episodes=t.integer(
            "episodes", episodes, what=_EPISODES, check=lambda v: 0 < v <= MAX_FAMILY_EPISODES
        ),
        steps=t.integer("steps", steps, what=_STEPS, check=lambda v: 0 < v <= bounds.MAX_STEPS),
        worlds=worlds,
        city=city,
        motion=motion,
        corner_clearance=_range(
            tt, "corner_clearance", 2.0, what="a clearance > 0 (m)", check=_positive
        ),
        legs=_int_range(tt, "legs", 5, what="an integer >= 1", check=lambda v: v >= 1),
        speed_ratio=speed_ratio,
        altitude=_range(tt, "altitude", [3.0, 12.0], what="an altitude > 0 (m)", check=_positive),
        max_speed=_range(trk, "max_speed", 3.0, what="a speed > 0 (m/s)", check=_positive),
        start_distance=_range(
            trk, "start_distance", 6.0, what="a distance > 0 (m)", check=_positive
        ),
        odometry_sigma=_range(
            trk,
            "odometry_sigma",
            None,
            what=f"a noise (m) in [0, {MAX_ODOMETRY_SIGMA:g}]",
            check=lambda v: 0 <= v <= MAX_ODOMETRY_SIGMA,
        )
        if "odometry_sigma" in trk.data
        else None,
        odometry_drift=_range(
            trk, "odometry_drift", None, what="a drift >= 0 (m/s)", check=lambda v: v >= 0
        )
        if "odometry_drift" in trk.data
        else None,
        movers=_parse_movers(t.data["movers"], source, f"{prefix}.movers")
        if "movers" in t.data
        else None,
        sensor=sensor,
        planar_altitude=planar_altitude,
        mobility=pl.string("mobility", "point", choices=MOBILITIES),
        exposure_slack=t.number("exposure_slack", None, what="a distance > 0 (m)", check=_positive)
        if "exposure_slack" in t.data
        else None,
        safety_margin=t.number(
            "safety_margin", None, what="a distance >= 0 (m)", check=lambda v: v >= 0
        )
        if "safety_margin" in t.data
        else top.safety_margin,
    )
    if has_city and city["kind"] != "rooms":
        lo_w = city["street_width"][0]
        if family.corner_clearance[1] > lo_w / 2:
            raise tt.error(
                "corner_clearance",
                f"expected at most half the narrowest street ({lo_w / 2} m), "
                f"got {list(family.corner_clearance)}",
            )
    # A world file's odometry_drift is at most its tracker's max_speed: so is every draw.
    drift = family.odometry_drift
    if has_city and drift is not None and drift[1] > family.max_speed[0]:
        raise trk.error(
            "odometry_drift",
            f"expected at most the tracker's slowest max_speed ({family.max_speed[0]:g} m/s), "
            f"got {_show(trk.data['odometry_drift'])}",
        )
    if family.exposure_slack is not None and not family.planar:
        raise t.error("exposure_slack", "expected only in a planar family (a [planar] slice)")
    for world in worlds:
        try:
            loaded = load_world(world)  # an unknown world or a bad file: named now
        except WorldFileError:
            raise  # names the world file and its key
        except UserError as err:
            raise t.error("worlds", str(err)) from None
        if drift is not None and drift[1] > loaded.tracker.max_speed:
            raise trk.error(
                "odometry_drift",
                f"expected at most the tracker's max_speed of world {loaded.name!r} "
                f"({loaded.tracker.max_speed:g} m/s), got {_show(trk.data['odometry_drift'])}",
            )
        if len(f"{name}-{loaded.name}-{family.episodes - 1:03d}") > bounds.NAME_MAX:
            raise t.error(
                "name",
                f"expected the episodes' names {name}-{loaded.name}-kkk to fit in "
                f"{bounds.NAME_MAX} characters; use a shorter family name",
            )
    return family


def parse_suite(data: dict[str, Any], source: str = "<memory>") -> SuiteConfig:
    """Validate a suite file's table (as read by tomllib).

    Raises
    ------
    WorldFileError
        The first problem, naming ``source`` and the dotted key (``family[2].city.fill``):
        unknown keys, wrong types, ``lo > hi``, a range where a number is required, no
        family or a family without episodes, an unknown world, two families of one name.
    """
    t = _Table(data, source, "", _TOP_KEYS)
    name = t.string("name")
    problem = bounds.name_problem(name)
    if problem is not None:
        raise t.error("name", problem)
    steps = t.integer("steps", 400, what=_STEPS, check=lambda v: 0 < v <= bounds.MAX_STEPS)
    episodes = t.integer(
        "episodes", 20, what=_EPISODES, check=lambda v: 0 < v <= MAX_FAMILY_EPISODES
    )
    top = SuiteConfig(
        name=name,
        families=(),
        description=t.string("description", ""),
        seed=t.integer("seed", 0, what="an integer >= 0", check=lambda v: v >= 0),
        reference=t.string("reference", "servo"),
        dt=t.positive("dt", 0.1, " (s)"),
        safety_margin=t.number(
            "safety_margin", None, what="a distance >= 0 (m)", check=lambda v: v >= 0
        )
        if "safety_margin" in data
        else None,
        source=source,
    )
    raw = t.tables("family")
    if not raw:
        raise t.error("family", "expected at least one [[family]] table")
    families = tuple(_parse_family(r, source, i, top, steps, episodes) for i, r in enumerate(raw))
    names = [f.name for f in families]
    for i, n in enumerate(names):
        if names.index(n) != i:
            raise WorldFileError(source, f"family[{i}].name", f"expected a unique name, got {n!r}")
    return dataclasses.replace(top, families=families)


def load_suite(name_or_path: str | Path) -> SuiteConfig:
    """Read and validate a suite file (see :func:`parse_suite`)."""
    path = resolve_suite(name_or_path)
    source = str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise WorldFileError(source, None, f"cannot read the file ({error})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise WorldFileError(source, None, f"invalid TOML: {error}") from None
    return parse_suite(data, source)


# --------------------------------------------------------------------------------------
# Drawing episodes
# --------------------------------------------------------------------------------------


def episode_seed(suite: SuiteConfig, family: FamilyConfig, k: int) -> np.random.SeedSequence:
    """The seed sequence of episode ``k`` of ``family``: (suite seed, CRC-32 of the family's
    name, k), so that families and episodes draw independent streams."""
    tag = zlib.crc32(family.name.encode("utf-8"))
    return np.random.SeedSequence([int(suite.seed), int(tag), int(k)])


def _draw(rng: np.random.Generator, r: Range) -> float:
    lo, hi = r
    return float(lo) if lo == hi else float(rng.uniform(lo, hi))


def _draw_int(rng: np.random.Generator, r: tuple[int, int]) -> int:
    return int(rng.integers(r[0], r[1] + 1))


def _sensor(base: LaserConfig, rng: np.random.Generator, draws: dict[str, Any]) -> LaserConfig:
    values: dict[str, Any] = {}
    for key, r in draws.items():
        if isinstance(r, bool | str):
            values[key] = r
        else:
            value = _draw(rng, r)
            values[key] = round(value, 4) if key in ("noise_sigma", "dropout") else value
    return dataclasses.replace(base, **values)


def _draw_rounded(rng: np.random.Generator, r: Range, digits: int) -> float:
    """A draw from ``r`` rounded to ``digits`` decimals, kept within ``r``."""
    return float(min(max(round(_draw(rng, r), digits), r[0]), r[1]))


def _family_index(suite: SuiteConfig, family: FamilyConfig) -> int | str:
    """The family's index in the suite file, for messages (its name if it is not there)."""
    return suite.families.index(family) if family in suite.families else repr(family.name)


def _pick(rng: np.random.Generator, options: tuple[str, ...]) -> str:
    """One of ``options``, uniformly (no draw when there is only one)."""
    return options[0] if len(options) == 1 else options[int(rng.integers(len(options)))]


def _with_odometry(
    world: WorldConfig, family: FamilyConfig, rng: np.random.Generator
) -> WorldConfig:
    """``world`` with the family's own-pose noise drawn into its ``[tracker]``."""
    tracker = world.tracker
    if family.odometry_sigma is not None:
        tracker = dataclasses.replace(
            tracker, odometry_sigma=_draw_rounded(rng, family.odometry_sigma, 4)
        )
    if family.odometry_drift is not None:
        tracker = dataclasses.replace(
            tracker, odometry_drift=_draw_rounded(rng, family.odometry_drift, 4)
        )
    return dataclasses.replace(world, tracker=tracker)


def _with_movers(
    world: WorldConfig,
    family: FamilyConfig,
    spec: MoversFamily,
    rng: np.random.Generator,
    source: str,
    key: str,
) -> WorldConfig:
    """``world`` with a crowd drawn by ``spec`` after its own movers: per mover its motion,
    shape, size, speed and (a random one) its placement seed, then the crossings' paths. A
    crowd that cannot be placed is a WorldFileError naming ``source`` and ``key``."""
    from aerial_vantage.world.movers import place_movers
    from aerial_vantage.world.scenarios import TARGET_SIZED, MoverDraw, crowd_movers

    count = _draw_int(rng, spec.count)
    look_alikes = round(spec.target_sized * count)
    drawn = []
    for j in range(count):
        motion = _pick(rng, spec.motions)
        if j < look_alikes:
            shape, size = "box", TARGET_SIZED
        else:
            shape = _pick(rng, spec.shapes)
            if shape == "sphere":
                size = (_draw_rounded(rng, spec.size, 2),) * 3
            else:
                x, y, z = (_draw_rounded(rng, spec.size, 2) for _ in range(3))
                size = (x, y, z)
        speed = _draw_rounded(rng, spec.speed, 2)
        seed = int(rng.integers(2**31)) if motion == "random" else 0
        drawn.append(MoverDraw(shape, size, speed, motion, seed))
    if world.planar is not None:
        altitudes = (world.planar.altitude, world.planar.altitude)
    else:
        altitudes = spec.altitude or family.altitude
    try:
        crowded = dataclasses.replace(
            world, movers=world.movers + crowd_movers(rng, world, drawn, altitudes)
        )
        place_movers(crowded)  # the random ones, by their seeds
    except WorldFileError as err:
        where = world.name if err.key in (None, "movers") else f"{world.name} {err.key}"
        raise WorldFileError(source, key, f"episode {where}: {err.expected}") from None
    return crowded


def draw_world(
    suite: SuiteConfig, family: FamilyConfig, k: int, world_index: int = 0
) -> tuple[WorldConfig, int]:
    """Episode ``k`` of ``family``: its world (named ``FAMILY-kkk``, or
    ``FAMILY-WORLD-kkk`` in a worlds family) and its simulation seed, both from
    :func:`episode_seed`. The world is validated as a world file would be (it is written to
    the suite's output and reruns alone)."""
    from aerial_vantage.world.scenarios import Agents, Rooms, StreetCity, rooms_world, street_world

    # The first two children as ever; the third and fourth only for the keys that use them.
    draw_ss, sim_ss, movers_ss, odometry_ss = episode_seed(suite, family, k).spawn(4)
    rng = np.random.default_rng(draw_ss)
    sim_seed = int(sim_ss.generate_state(1)[0])
    description = f"Episode {k} of family {family.name!r} of suite {suite.name!r}."
    if family.description:
        description = f"{family.description} {description}"
    margin: dict[str, Any] = (
        {} if family.safety_margin is None else {"safety_margin": family.safety_margin}
    )
    planar = PlanarConfig(family.planar_altitude) if family.planar_altitude is not None else None
    if family.worlds:
        base = load_world(family.worlds[world_index])
        target = base.target
        if family.motion is not None:
            target = dataclasses.replace(target, motion=family.motion)
        tracker = base.tracker
        if family.speed_ratio is not None:
            target = dataclasses.replace(
                target, max_speed=round(_draw(rng, family.speed_ratio) * tracker.max_speed, 4)
            )
        world = dataclasses.replace(
            base,
            name=f"{family.name}-{base.name}-{k:03d}",
            description=description,
            steps=family.steps,
            target=target,
            sensor=_sensor(base.sensor, rng, family.sensor),
            planar=base.planar if planar is None else planar,
            **margin,
        )
    else:
        V = round(_draw(rng, family.max_speed), 3)
        agents = Agents(
            tracker_speed=V,
            target_speed=round(_draw(rng, family.speed_ratio or (0.65, 0.65)) * V, 4),
            motion=family.motion or "route",
            start_distance=_draw(rng, family.start_distance),
            corner_clearance=_draw(rng, family.corner_clearance),
            legs=_draw_int(rng, family.legs),
            altitudes=family.altitude,
        )
        c = family.city
        sensor = _sensor(LaserConfig(), rng, family.sensor)
        name = f"{family.name}-{k:03d}"
        if c["kind"] == "rooms":
            rooms = Rooms(
                rooms=(_draw_int(rng, c["rooms"]), _draw_int(rng, c["rooms"])),
                room_size=round(_draw(rng, c["room_size"]), 2),
                door_width=round(_draw(rng, c["door_width"]), 2),
                openness=_draw(rng, c["openness"]),
                loops=_draw(rng, c["loops"]),
            )
            world = rooms_world(
                name,
                rng,
                rooms,
                agents,
                dt=suite.dt,
                steps=family.steps,
                sensor=sensor,
                planar=planar or PlanarConfig(1.0),
                description=description,
            )
        else:
            city = StreetCity(
                kind=c["kind"],
                blocks=(_draw_int(rng, c["blocks"]), _draw_int(rng, c["blocks"])),
                block_size=round(_draw(rng, c["block_size"]), 2),
                street_width=round(_draw(rng, c["street_width"]), 2),
                height_range=c["height_range"],
                fill=_draw(rng, c["fill"]),
                seed=int(rng.integers(2**31)),
            )
            world = street_world(
                name,
                rng,
                city,
                agents,
                dt=suite.dt,
                steps=family.steps,
                sensor=sensor,
                planar=planar,
                description=description,
            )
        world = dataclasses.replace(world, **margin)
    if family.odometry_sigma is not None or family.odometry_drift is not None:
        world = _with_odometry(world, family, np.random.default_rng(odometry_ss))
    if family.movers is not None:
        world = _with_movers(
            world,
            family,
            family.movers,
            np.random.default_rng(movers_ss),
            suite.source,
            f"family[{_family_index(suite, family)}].movers",
        )
    # Validated as its world file will be read back (placement, speeds, sensor bounds).
    checked = parse_world(tomllib.loads(world_to_toml(world)), f"{suite.source}: {world.name}")
    return dataclasses.replace(checked, source=suite.source), sim_seed
