"""Reading a suite file (the keys of :mod:`~aerial_vantage.experiment.suite_file`): each
table checked key by key into a :class:`~aerial_vantage.experiment.suite_file.SuiteConfig`,
or a WorldFileError naming the file and the dotted key (``family[2].target.speed_ratio``).

Functions: :func:`load_suite` (a bundled name or a path), :func:`parse_suite` (parsed TOML).
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from pathlib import Path
from typing import Any

from aerial_vantage import bounds
from aerial_vantage.config import (
    DETECTORS,
    MAX_ODOMETRY_SIGMA,
    MOVER_SHAPES,
    LaserConfig,
    MoverConfig,
)
from aerial_vantage.errors import UserError, WorldFileError
from aerial_vantage.experiment.suite_file import (
    _EPISODES,
    _FAMILY_KEYS,
    _MOVERS_KEYS,
    _PLANAR_KEYS,
    _ROOMS_KEYS,
    _STEPS,
    _STREET_KEYS,
    _TARGET_KEYS,
    _TOP_KEYS,
    _TRACKER_KEYS,
    CITY_KINDS,
    FAMILY_NAME_MAX,
    MAX_FAMILY_EPISODES,
    MAX_FAMILY_MOVERS,
    MAX_MOVER_SIZE,
    MOBILITIES,
    SUITE_MOTIONS,
    SUITE_MOVER_MOTIONS,
    FamilyConfig,
    MoversFamily,
    Range,
    SuiteConfig,
    resolve_suite,
)
from aerial_vantage.world.table_reader import _REQUIRED, _is_number, _show, _Table
from aerial_vantage.world.world_file import load_world
from aerial_vantage.world.world_tables import _parse_detector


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
    from aerial_vantage.world.crowds import TARGET_SIZED
    from aerial_vantage.world.movers import MAX_STEP_FRACTION, max_mover_speed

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
        detector=_parse_detector(t.data["detector"], source, f"{prefix}.detector")
        if "detector" in t.data
        else {},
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
