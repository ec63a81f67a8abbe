"""Configuration dataclasses and world-file loading.

Every field has a unit and a default. World files are TOML (see ``worlds/``); the problem
they pose is that of sections 3.1 and 5.1: a world W of rigid obstacles (box ``[[buildings]]``
and ``[[walls]]`` on the ground z = 0, or a ``[generator]`` city), a tracker with speed bound
V and a target with speed bound V' <= V, and the tracker's range sensor (``[sensor]``, with
D_max = ``max_range``). Keys::

    name, description, dt, steps, safety_margin
    [[buildings]] center = [x, y], size = [sx, sy, height], yaw_deg
    [[walls]]     start = [x, y], end = [x, y], thickness, height
    [generator]   kind, blocks = [nx, ny], block_size, street_width, height_range, fill, seed
    [tracker]     start = [x, y, z], max_speed, max_accel, radius, odometry_sigma,
                  odometry_drift, <planner parameters>
    [target]      start, max_speed, motion, waypoints = [[x, y, z], ...], max_accel
    [sensor]      the LaserConfig fields
    [planar]      altitude
    [[movers]]    shape, size, speed, motion, start, waypoints, count, region, seed

Functions: :func:`bundled_worlds`, :func:`resolve_world`, :func:`load_world` (file ->
validated :class:`WorldConfig`, or :class:`~aerial_vantage.errors.WorldFileError` naming the
file, the dotted key and what was expected), :func:`parse_world` (the same for a dict) and
:func:`world_to_toml` (the inverse).

Angles are in degrees in files meant for people (``*_deg`` fields) and radians in code.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from aerial_vantage import bounds
from aerial_vantage.errors import UserError, WorldFileError

# --------------------------------------------------------------------------------------
# Sensor
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class LaserConfig:
    """The sweeping 3-D laser on the tracker (world key ``[sensor]``).

    The range image has rows = elevations (low to high) and columns = azimuths relative to
    the sensor heading, increasing counter-clockwise seen from above. The default grid is
    360 x 91 = 32,760 rays and contains the horizontal ring (elevation 0) used by the planar
    trackers.
    """

    azimuth_resolution_deg: float = 1.0
    """Angular step between columns (deg)."""
    fov_deg: float = 360.0
    """Horizontal field of view (deg), centred on the sensor heading; 360 = omnidirectional."""
    elevation_min_deg: float = -60.0
    """Lowest elevation row (deg, 0 = horizontal, positive up)."""
    elevation_max_deg: float = 30.0
    """Highest elevation row (deg)."""
    elevation_resolution_deg: float = 1.0
    """Angular step between rows (deg)."""
    max_range: float = 60.0
    """Maximum range (m): farther hits are reported as no return (inf)."""
    min_range: float = 0.3
    """Minimum range (m): nearer hits are reported as dropouts (NaN)."""
    noise_sigma: float = 0.0
    """Standard deviation of additive Gaussian range noise (m)."""
    dropout: float = 0.0
    """Probability that a ray returns nothing usable (NaN), in [0, 1)."""
    sweep: bool = True
    """Cast columns in groups from the tracker's pose at each physics sub-step over the sweep
    period (one full sweep per control step); False casts the whole image at once."""
    detector: str = "oracle"
    """Who labels the target's rays for perception (one of :data:`DETECTORS`): ``"oracle"``,
    the geoms each ray hit (ground truth); ``"cluster"``, the range-only detector of
    :mod:`aerial_vantage.perception.detector`, which never reads the geom labels."""


DETECTORS = ("oracle", "cluster")
"""The values of ``[sensor] detector``."""


# --------------------------------------------------------------------------------------
# Static geometry
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class BuildingConfig:
    """A box building (``[[buildings]]``)."""

    center: tuple[float, float]
    """Footprint centre (x, y) in m."""
    size: tuple[float, float, float]
    """Full extents (sx, sy, height) in m; the box stands on the ground z = 0."""
    yaw_deg: float = 0.0
    """Rotation about z (deg)."""


@dataclass(frozen=True)
class WallConfig:
    """A straight wall (``[[walls]]``)."""

    start: tuple[float, float]
    """One end (x, y) in m."""
    end: tuple[float, float]
    """Other end (x, y) in m."""
    thickness: float = 0.3
    """Thickness (m)."""
    height: float = 3.0
    """Height (m)."""


@dataclass(frozen=True)
class GeneratorConfig:
    """A procedural city (``[generator]``), expanded into buildings at load time."""

    kind: str = "grid"
    """Layout kind: ``"grid"`` (regular blocks) or ``"jittered"``."""
    blocks: tuple[int, int] = (4, 4)
    """Number of blocks along x and y."""
    block_size: float = 20.0
    """Side of a square block (m)."""
    street_width: float = 10.0
    """Width of the streets between blocks (m)."""
    height_range: tuple[float, float] = (6.0, 30.0)
    """Building heights are drawn uniformly from [lo, hi] (m)."""
    fill: float = 0.8
    """Probability that a lot holds a building, in [0, 1]."""
    seed: int = 0
    """Seed of the layout's random generator."""


# --------------------------------------------------------------------------------------
# Agents
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class TrackerConfig:
    """The tracker helicopter and its planner's parameters (``[tracker]``)."""

    start: tuple[float, float, float]
    """Start position (m)."""
    max_speed: float
    """Speed bound V (m/s)."""
    max_accel: float = 8.0
    """Acceleration bound (m/s^2) of the dynamic mode."""
    radius: float = 0.6
    """Collision radius used by the planner's clearance constraint (m)."""
    odometry_sigma: float = 0.0
    """White noise (m, standard deviation per axis and control step) on the position the
    tracker is told; at most :data:`MAX_ODOMETRY_SIGMA`
    (:class:`~aerial_vantage.sim.odometry.OdometryNoise`)."""
    odometry_drift: float = 0.0
    """Random-walk drift of the told position (m/s): its standard deviation per axis after t
    seconds is ``odometry_drift * sqrt(t)``; at most ``max_speed`` (an odometry that drifts
    faster than the vehicle flies measures nothing)."""
    params: dict = field(default_factory=dict)
    """Planner parameters (sigma, delta, newton_steps, clearances, ...), passed to the
    tracker's own config; unknown names are rejected by the tracker registry."""
    tracker_params: dict[str, dict[str, Any]] = field(default_factory=dict)
    """Planner parameters of one tracker each (``[tracker.params.NAME]``): tracker name ->
    its parameters, over ``params``."""


@dataclass(frozen=True)
class TargetConfig:
    """The target helicopter (``[target]``)."""

    start: tuple[float, float, float]
    """Start position (m)."""
    max_speed: float
    """Speed bound V' (m/s); must not exceed the tracker's."""
    motion: str = "waypoints"
    """``"waypoints"`` (flown in order at max_speed), ``"random"`` (seeded random walk) or
    ``"evasive"`` (hides from the tracker, and keeps moving while hidden); on a world
    with ``[planar]`` every motion stays at the planar altitude."""
    waypoints: tuple[tuple[float, float, float], ...] = ()
    """Waypoints (m) for ``motion = "waypoints"``."""
    max_accel: float = 8.0
    """Acceleration bound (m/s^2) of the dynamic mode."""


MOVER_SHAPES = ("box", "sphere")
"""Allowed values of ``movers[i].shape``."""
MOVER_MOTIONS = ("waypoints", "random", "crossing")
"""Allowed values of ``movers[i].motion``."""


@dataclass(frozen=True)
class MoverConfig:
    """Moving obstacles (``[[movers]]``): free bodies the laser sees and the tracker can hit.

    They are kinematic (moved along their paths by the simulation, pushed by nothing) and
    never touch the target, like the helicopter pair; the tracker's contacts with them are
    ``collisions`` as with buildings. A ``"random"`` entry stands for ``count`` movers placed
    in ``region`` by ``seed`` (:func:`aerial_vantage.world.movers.place_movers`).
    """

    shape: str = "box"
    """``"box"`` (axis-aligned, extents ``size``) or ``"sphere"`` (diameter ``size[0]``)."""
    size: tuple[float, float, float] = (1.0, 1.0, 1.0)
    """Full extents (m); a file gives one number (a cube, a sphere's diameter) or, for a box,
    ``[sx, sy, sz]``."""
    speed: float = 1.0
    """Speed along the path (m/s); bounded by what the physics step can resolve
    (:func:`aerial_vantage.world.movers.max_mover_speed`)."""
    motion: str = "waypoints"
    """``"waypoints"`` (start, waypoints..., back to start, in a loop), ``"crossing"`` (start
    to the last waypoint and back, to and fro) or ``"random"`` (seeded random goals in
    ``region``, each reached along a clear straight leg)."""
    start: tuple[float, float, float] | None = None
    """Start position (m); required but for ``"random"`` (placed by ``seed``)."""
    waypoints: tuple[tuple[float, float, float], ...] = ()
    """Path points (m) of ``"waypoints"`` / ``"crossing"``."""
    count: int = 1
    """How many movers a ``"random"`` entry stands for."""
    region: tuple[tuple[float, float, float], tuple[float, float, float]] | None = None
    """Box ``[[x0, y0, z0], [x1, y1, z1]]`` (m) the ``"random"`` movers start and roam in."""
    seed: int = 0
    """Seed of the ``"random"`` movers' start placement (their goals are drawn from the
    simulation's seed)."""


@dataclass(frozen=True)
class PlanarConfig:
    """The planar slice used by the 2-D trackers (``[planar]``)."""

    altitude: float
    """Both robots fly at this altitude (m) and the horizontal ring of the scan is used."""


@dataclass(frozen=True)
class WorldConfig:
    """A validated world file."""

    name: str
    tracker: TrackerConfig
    target: TargetConfig
    description: str = ""
    dt: float = 0.1
    """Control period (s)."""
    steps: int = 200
    """Default episode length (control steps)."""
    buildings: tuple[BuildingConfig, ...] = ()
    walls: tuple[WallConfig, ...] = ()
    generator: GeneratorConfig | None = None
    sensor: LaserConfig = field(default_factory=LaserConfig)
    planar: PlanarConfig | None = None
    movers: tuple[MoverConfig, ...] = ()
    """Moving obstacles, in file order."""
    safety_margin: float = 0.5
    """Margin (m) added to the tracker's radius and the target's collision radius to give the
    safety separation; coming closer counts as a near miss (the metrics' ``near_misses``)."""
    perception: dict[str, Any] = field(default_factory=dict)
    """The target estimator's settings (``[perception]``, keys :data:`PERCEPTION_KEYS`):
    :class:`~aerial_vantage.perception.config.PerceptionConfig` fields over its defaults;
    empty for the defaults (``target_filter = "centroid"``)."""
    source: str = "<memory>"
    """The file this world came from (for error messages)."""


# --------------------------------------------------------------------------------------
# World files: finding, reading, validating and writing them
# --------------------------------------------------------------------------------------

_WORLDS_DIR = Path(__file__).parent / "data" / "worlds"
"""Bundled world files (a symlink to the repository's ``worlds/`` in a source checkout, package
data in an installed wheel)."""

_REQUIRED = object()
"""Marks a key without a default."""

TARGET_MOTIONS = ("waypoints", "random", "evasive")
"""Allowed values of ``target.motion``."""

_TOP_KEYS = (
    "name",
    "description",
    "dt",
    "steps",
    "safety_margin",
    "buildings",
    "walls",
    "generator",
    "tracker",
    "target",
    "sensor",
    "planar",
    "movers",
    "perception",
)
PERCEPTION_KEYS = (
    "target_filter",
    "target_accel_sigma",
    "target_maneuver_accel_sigma",
    "target_maneuver_nis",
    "target_predict_horizon",
    "target_depth_fraction",
    "target_depth_sigma",
    "target_initial_speed_sigma",
    "target_hold_steps",
    "target_position_sigma",
)
"""Keys of a world file's ``[perception]`` table: the target estimator's
:class:`~aerial_vantage.perception.config.PerceptionConfig` fields (the target's radius and the
laser's noise come from the model and ``[sensor]``)."""
_PERCEPTION_WHAT = {
    "target_filter": "one of 'centroid', 'kalman'",
    "target_accel_sigma": "a number > 0 (m/s^2)",
    "target_maneuver_accel_sigma": "a number >= 0 (m/s^2; 0 for none)",
    "target_maneuver_nis": "a number >= 0",
    "target_predict_horizon": "a number >= 0 (s)",
    "target_depth_fraction": "a number >= 0",
    "target_depth_sigma": "a number >= 0 (m)",
    "target_initial_speed_sigma": "a number > 0 (m/s)",
    "target_hold_steps": "an integer >= 0 (steps)",
    "target_position_sigma": "a number > 0 (m)",
}
_TRACKER_KEYS = ("start", "max_speed", "max_accel", "radius", "odometry_sigma", "odometry_drift")
MAX_ODOMETRY_SIGMA = 10.0
"""Largest ``tracker.odometry_sigma`` (m): a sixth of the laser's default range; beyond it the
told position says nothing about the scene seen."""
_TARGET_KEYS = ("start", "max_speed", "motion", "waypoints", "max_accel")


def bundled_worlds() -> dict[str, Path]:
    """The world files shipped with the package, by name (file stem), sorted by name."""
    return {p.stem: p for p in sorted(_WORLDS_DIR.glob("*.toml"))}


def resolve_world(name_or_path: str | Path) -> Path:
    """The file behind a world argument: an existing file, else a bundled world's name.

    Raises
    ------
    UserError
        Neither an existing file nor a bundled name; the message lists the bundled names.
    """
    path = Path(name_or_path)
    if path.is_file():
        return path
    worlds = bundled_worlds()
    if str(name_or_path) in worlds:
        return worlds[str(name_or_path)]
    raise UserError(
        f"world {str(name_or_path)!r}: no such file or bundled world; "
        f"expected a path to a .toml file or one of {', '.join(worlds) or '(none bundled)'}"
    )


def load_world(name_or_path: str | Path) -> WorldConfig:
    """Read, validate and expand a world file (see :func:`parse_world` for the checks).

    Raises
    ------
    UserError
        The world cannot be found (:func:`resolve_world`).
    WorldFileError
        The file cannot be read, is not valid TOML (the message gives the line), or fails
        validation.
    """
    path = resolve_world(name_or_path)
    source = str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise WorldFileError(source, None, f"cannot read the file ({error})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        message = str(error).replace(
            "(at end of document)", f"(at line {text.count(chr(10)) + 1}, end of document)"
        )
        raise WorldFileError(source, None, f"invalid TOML: {message}") from None
    return parse_world(data, source)


def _show(value: Any) -> str:
    """A short repr of a user's value for an error message."""
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


class _Table:
    """One TOML table being read: hands out typed values and names their dotted keys in
    errors. Unknown keys are rejected when the table is opened (a misspelt key is the most
    useful thing to report)."""

    def __init__(self, data: Any, source: str, prefix: str, known: tuple[str, ...] | None) -> None:
        if not isinstance(data, dict):
            raise WorldFileError(source, prefix or None, f"expected a table, got {_show(data)}")
        self.data, self.source, self.prefix = data, source, prefix
        if known is not None:
            for key in data:
                if key not in known:
                    raise WorldFileError(
                        source, self.key(key), f"unknown key; expected one of {', '.join(known)}"
                    )

    def key(self, name: str) -> str:
        return f"{self.prefix}.{name}" if self.prefix else name

    def error(self, name: str, expected: str) -> WorldFileError:
        return WorldFileError(self.source, self.key(name), expected)

    def get(self, name: str, default: Any, what: str) -> Any:
        if name in self.data:
            return self.data[name]
        if default is _REQUIRED:
            raise self.error(name, f"missing required key; expected {what}")
        return default

    def number(
        self, name: str, default: Any = _REQUIRED, *, what: str = "a number", check=None
    ) -> float:
        """A float (integers accepted, bools not) for which ``check`` (a predicate) holds."""
        value = self.get(name, default, what)
        if not _is_number(value) or (check is not None and not check(value)):
            raise self.error(name, f"expected {what}, got {_show(value)}")
        return float(value)

    def bounded(self, name: str, default: Any = _REQUIRED, bound_key: str | None = None) -> Any:
        """A number within its :data:`~aerial_vantage.bounds.WORLD_BOUNDS` entry (by the
        dotted key, or ``bound_key``): an int for an integer bound, else a float."""
        bound = bounds.WORLD_BOUNDS[bound_key or self.key(name)]
        value = self.get(name, default, bound.describe())
        problem = bound.problem(value)
        if problem is None and bound.integer and not isinstance(value, int):
            problem = f"expected {bound.describe()}, got {_show(value)}"
        if problem is not None:
            raise self.error(name, problem)
        return int(value) if bound.integer else float(value)

    def positive(self, name: str, default: Any = _REQUIRED, unit: str = "") -> float:
        return self.number(name, default, what=f"a positive number{unit}", check=lambda v: v > 0)

    def integer(
        self, name: str, default: Any = _REQUIRED, *, what: str = "an integer", check=None
    ) -> int:
        value = self.get(name, default, what)
        if (
            isinstance(value, bool)
            or not isinstance(value, int)
            or (check is not None and not check(value))
        ):
            raise self.error(name, f"expected {what}, got {_show(value)}")
        return value

    def string(
        self, name: str, default: Any = _REQUIRED, *, choices: tuple[str, ...] | None = None
    ) -> str:
        what = f"one of {', '.join(repr(c) for c in choices)}" if choices else "a string"
        value = self.get(name, default, what)
        if not isinstance(value, str) or (choices is not None and value not in choices):
            raise self.error(name, f"expected {what}, got {_show(value)}")
        return value

    def boolean(self, name: str, default: Any = _REQUIRED) -> bool:
        value = self.get(name, default, "true or false")
        if not isinstance(value, bool):
            raise self.error(name, f"expected true or false, got {_show(value)}")
        return value

    def vector(self, name: str, n: int, default: Any = _REQUIRED, *, what: str) -> tuple:
        """A list of ``n`` finite numbers, as a tuple of floats."""
        return _vector(self.get(name, default, what), n, self.source, self.key(name), what)

    def tables(self, name: str) -> list[Any]:
        """The raw entries of an array of tables (``[[name]]``), or [] when absent."""
        value = self.data.get(name, [])
        if not isinstance(value, list):
            raise self.error(name, f"expected an array of tables ([[{name}]]), got {_show(value)}")
        return value


def _vector(value: Any, n: int, source: str, key: str, what: str) -> tuple[Any, ...]:
    """``value`` as a tuple of ``n`` floats (typed for any length n), or a WorldFileError
    for ``key``."""
    if not isinstance(value, list | tuple) or len(value) != n:
        raise WorldFileError(source, key, f"expected {what}, got {_show(value)}")
    if not all(_is_number(v) for v in value):
        raise WorldFileError(source, key, f"expected {what}, got {_show(value)}")
    if any(abs(v) > bounds.MAX_EXTENT for v in value):
        raise WorldFileError(
            source,
            key,
            f"expected {what}, each within +-{bounds.MAX_EXTENT:g} m (a city), got {_show(value)}",
        )
    return tuple(float(v) for v in value)


def _is_number(value: Any) -> bool:
    """A finite int or float that fits a float (TOML booleans are not numbers)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:
        return False


def _parse_building(raw: Any, source: str, i: int) -> BuildingConfig:
    t = _Table(raw, source, f"buildings[{i}]", ("center", "size", "yaw_deg"))
    center = t.vector("center", 2, what="a list of 2 numbers [x, y] (m)")
    size = t.vector("size", 3, what="a list of 3 numbers [sx, sy, height] (m), all positive")
    if min(size) <= 0:
        raise t.error(
            "size",
            f"expected a list of 3 numbers [sx, sy, height] (m), all positive, got {list(size)}",
        )
    return BuildingConfig(
        center=center, size=size, yaw_deg=t.number("yaw_deg", 0.0, what="a number (deg)")
    )


def _parse_wall(raw: Any, source: str, i: int) -> WallConfig:
    t = _Table(raw, source, f"walls[{i}]", ("start", "end", "thickness", "height"))
    start = t.vector("start", 2, what="a list of 2 numbers [x, y] (m)")
    end = t.vector("end", 2, what="a list of 2 numbers [x, y] (m) different from start")
    if start == end:
        raise t.error(
            "end", f"expected a list of 2 numbers [x, y] (m) different from start, got {list(end)}"
        )
    return WallConfig(
        start=start,
        end=end,
        thickness=t.positive("thickness", 0.3, " (m)"),
        height=t.positive("height", 3.0, " (m)"),
    )


def _parse_generator(raw: Any, source: str) -> GeneratorConfig:
    known = tuple(f.name for f in dataclasses.fields(GeneratorConfig))
    t = _Table(raw, source, "generator", known)
    d = GeneratorConfig()
    blocks_bound = bounds.WORLD_BOUNDS["generator.blocks"]
    blocks_what = f"a list of 2 integers [nx, ny], each {blocks_bound.describe()}"
    blocks = t.get("blocks", list(d.blocks), blocks_what)
    if (
        not isinstance(blocks, list | tuple)
        or len(blocks) != 2
        or not all(isinstance(v, int) and blocks_bound.contains(v) for v in blocks)
    ):
        raise t.error("blocks", f"expected {blocks_what}, got {_show(blocks)}")
    height_range = t.vector(
        "height_range", 2, list(d.height_range), what="a list [lo, hi] (m) with 0 < lo <= hi"
    )
    if not 0 < height_range[0] <= height_range[1]:
        raise t.error(
            "height_range",
            f"expected a list [lo, hi] (m) with 0 < lo <= hi, got {list(height_range)}",
        )
    return GeneratorConfig(
        kind=t.string("kind", d.kind, choices=("grid", "jittered")),
        blocks=(blocks[0], blocks[1]),
        block_size=t.bounded("block_size", d.block_size),
        street_width=t.bounded("street_width", d.street_width),
        height_range=height_range,
        fill=t.number("fill", d.fill, what="a probability in [0, 1]", check=lambda v: 0 <= v <= 1),
        seed=t.integer(
            "seed",
            d.seed,
            what=f"an integer in [0, {bounds.MAX_SEED}]",
            check=lambda v: 0 <= v <= bounds.MAX_SEED,
        ),
    )


def _parse_tracker(raw: Any, source: str) -> TrackerConfig:
    t = _Table(raw, source, "tracker", None)
    params = {}
    tracker_params = _parse_tracker_tables(t, t.data.get("params", {}))
    for key, value in t.data.items():
        if key in _TRACKER_KEYS or key == "params":
            continue
        # Planner parameters are checked by the tracker registry; here only their shape.
        if not isinstance(value, bool | int | float | str):
            raise t.error(
                key,
                f"expected a planner parameter (number, true/false or string), got {_show(value)}",
            )
        params[key] = value
    return TrackerConfig(
        start=t.vector("start", 3, what="a list of 3 numbers [x, y, z] (m)"),
        max_speed=t.bounded("max_speed"),
        max_accel=t.bounded("max_accel", TrackerConfig.max_accel),
        radius=t.bounded("radius", TrackerConfig.radius),
        odometry_sigma=t.number(
            "odometry_sigma",
            0.0,
            what=f"a number (m) in [0, {MAX_ODOMETRY_SIGMA:g}]",
            check=lambda v: 0 <= v <= MAX_ODOMETRY_SIGMA,
        ),
        odometry_drift=t.number(
            "odometry_drift",
            0.0,
            what="a number (m/s) in [0, max_speed]",
            check=lambda v: 0 <= v <= t.data.get("max_speed", math.inf),
        ),
        params=params,
        tracker_params=tracker_params,
    )


def _parse_tracker_tables(t: _Table, raw: Any) -> dict[str, dict[str, Any]]:
    """``[tracker.params.NAME]`` tables: their shape only (names and keys are checked
    against the trackers by :mod:`aerial_vantage.experiment.parameters`)."""
    if not isinstance(raw, dict):
        raise t.error("params", f"expected tables [tracker.params.NAME], got {_show(raw)}")
    out: dict[str, dict[str, Any]] = {}
    for name, table in raw.items():
        if not isinstance(table, dict):
            raise t.error(
                f"params.{name}", f"expected a table [tracker.params.{name}], got {_show(table)}"
            )
        for key, value in table.items():
            if not isinstance(value, bool | int | float | str):
                raise t.error(
                    f"params.{name}.{key}",
                    "expected a planner parameter (number, true/false or string), "
                    f"got {_show(value)}",
                )
        out[str(name)] = dict(table)
    return out


def _parse_target(raw: Any, source: str) -> TargetConfig:
    t = _Table(raw, source, "target", _TARGET_KEYS)
    motion = t.string("motion", "waypoints", choices=TARGET_MOTIONS)
    raw_waypoints = t.get("waypoints", [], "a list of [x, y, z] points (m)")
    if not isinstance(raw_waypoints, list):
        raise t.error(
            "waypoints", f"expected a list of [x, y, z] points (m), got {_show(raw_waypoints)}"
        )
    point = "a list of 3 numbers [x, y, z] (m)"
    waypoints = tuple(
        _vector(p, 3, source, t.key(f"waypoints[{k}]"), point) for k, p in enumerate(raw_waypoints)
    )
    if motion == "waypoints" and not waypoints:
        raise t.error(
            "waypoints", 'expected at least one [x, y, z] waypoint for motion = "waypoints"'
        )
    return TargetConfig(
        start=t.vector("start", 3, what="a list of 3 numbers [x, y, z] (m)"),
        max_speed=t.bounded("max_speed"),
        motion=motion,
        waypoints=waypoints,
        max_accel=t.bounded("max_accel", TargetConfig.max_accel),
    )


def _parse_sensor(raw: Any, source: str) -> LaserConfig:
    known = tuple(f.name for f in dataclasses.fields(LaserConfig))
    t = _Table(raw, source, "sensor", known)
    d = LaserConfig()
    elevation = "a number (deg) in [-90, 90]"
    sensor = LaserConfig(
        azimuth_resolution_deg=t.bounded("azimuth_resolution_deg", d.azimuth_resolution_deg),
        fov_deg=t.bounded("fov_deg", d.fov_deg),
        elevation_min_deg=t.number(
            "elevation_min_deg", d.elevation_min_deg, what=elevation, check=lambda v: abs(v) <= 90
        ),
        elevation_max_deg=t.number(
            "elevation_max_deg", d.elevation_max_deg, what=elevation, check=lambda v: abs(v) <= 90
        ),
        elevation_resolution_deg=t.bounded("elevation_resolution_deg", d.elevation_resolution_deg),
        max_range=t.bounded("max_range", d.max_range),
        min_range=t.positive("min_range", d.min_range, " (m)"),
        noise_sigma=t.bounded("noise_sigma", d.noise_sigma),
        dropout=t.number(
            "dropout", d.dropout, what="a probability in [0, 1)", check=lambda v: 0 <= v < 1
        ),
        sweep=t.boolean("sweep", d.sweep),
        detector=t.string("detector", d.detector, choices=DETECTORS),
    )
    if sensor.elevation_min_deg > sensor.elevation_max_deg:
        raise t.error(
            "elevation_min_deg",
            f"expected at most elevation_max_deg = {sensor.elevation_max_deg}, "
            f"got {sensor.elevation_min_deg}",
        )
    if sensor.min_range >= sensor.max_range:
        raise t.error(
            "min_range",
            f"expected less than max_range = {sensor.max_range} (m), got {sensor.min_range}",
        )
    rays = bounds.sensor_rays(
        sensor.azimuth_resolution_deg,
        sensor.fov_deg,
        sensor.elevation_min_deg,
        sensor.elevation_max_deg,
        sensor.elevation_resolution_deg,
    )
    if rays > bounds.MAX_SENSOR_RAYS:
        # Name the finer of the two steps (relative to its span): the one to change.
        finer_el = (
            sensor.elevation_resolution_deg
            / max(sensor.elevation_max_deg - sensor.elevation_min_deg, 1e-300)
            < sensor.azimuth_resolution_deg / sensor.fov_deg
        )
        key, other = ("elevation", "azimuth") if finer_el else ("azimuth", "elevation")
        raise t.error(
            f"{key}_resolution_deg",
            f"with {other}_resolution_deg = {getattr(sensor, f'{other}_resolution_deg')}: "
            f"expected at most {bounds.MAX_SENSOR_RAYS:,} rays per sweep (memory), "
            f"got {rays:,.0f}",
        )
    return sensor


def perception_value(key: str, value: Any) -> Any:
    """``value`` of the ``[perception]`` key ``key`` (:data:`PERCEPTION_KEYS`), as its
    PerceptionConfig field takes it (a number as a float).

    Raises
    ------
    ValueError
        An unknown key, or a value of the wrong type or refused by PerceptionConfig; the
        message says what was expected.
    """
    from aerial_vantage.perception.config import PerceptionConfig

    if key not in PERCEPTION_KEYS:
        raise ValueError(f"unknown key; expected one of {', '.join(PERCEPTION_KEYS)}")
    what = _PERCEPTION_WHAT[key]
    if key == "target_filter":
        ok = isinstance(value, str)
    elif key == "target_hold_steps":
        ok = isinstance(value, int) and not isinstance(value, bool)
    else:
        ok = _is_number(value)
    if ok:
        try:
            PerceptionConfig(**{key: value})
        except ValueError:
            ok = False
    if not ok:
        raise ValueError(f"expected {what}, got {_show(value)}")
    return float(value) if what.startswith("a number") else value


def _parse_perception(raw: Any, source: str) -> dict[str, Any]:
    """The ``[perception]`` table, each value checked by :func:`perception_value`
    (PerceptionConfig is imported only when the table is present)."""
    t = _Table(raw, source, "perception", PERCEPTION_KEYS)
    out: dict[str, Any] = {}
    for key, value in t.data.items():
        try:
            out[key] = perception_value(key, value)
        except ValueError as err:
            raise t.error(key, str(err)) from None
    return out


def _parse_planar(raw: Any, source: str) -> PlanarConfig:
    t = _Table(raw, source, "planar", ("altitude",))
    return PlanarConfig(altitude=t.bounded("altitude"))


def _check_placement(world: WorldConfig) -> None:
    """Start points and waypoints must lie above the ground (z > 0) and outside every
    building and wall (closed boxes), and V' <= V (sections 3.1.2 and 5.1.1)."""
    from aerial_vantage.world.geometry import points_in_boxes, world_boxes

    boxes = world_boxes(world)
    points = [("tracker.start", world.tracker.start), ("target.start", world.target.start)]
    points += [(f"target.waypoints[{k}]", p) for k, p in enumerate(world.target.waypoints)]
    inside = points_in_boxes(boxes, np.array([p for _, p in points], dtype=np.float64))
    for (key, p), hits in zip(points, inside, strict=True):
        if p[2] <= 0:
            raise WorldFileError(
                world.source, key, f"expected a point above the ground (z > 0), got {list(p)}"
            )
        if hits.any():
            obstacle = boxes.names[int(np.flatnonzero(hits)[0])]
            raise WorldFileError(
                world.source,
                key,
                f"expected a point outside every building and wall, got {list(p)} "
                f"inside {obstacle}",
            )
    if world.target.max_speed > world.tracker.max_speed:
        raise WorldFileError(
            world.source,
            "target.max_speed",
            f"expected at most the tracker's max_speed = {world.tracker.max_speed} (m/s), "
            f"got {world.target.max_speed}",
        )


def parse_world(data: dict[str, Any], source: str = "<memory>") -> WorldConfig:
    """Validate a world file's table (as read by tomllib) and build its WorldConfig.

    A ``[generator]`` block is expanded into buildings appended after the explicit ones (and
    kept in ``WorldConfig.generator``).

    Raises
    ------
    WorldFileError
        The first problem found, naming ``source``, the dotted key (``buildings[2].size``)
        and what was expected: unknown keys, wrong types or list lengths, missing required
        keys, a name that is not a safe file name, values outside their
        :mod:`~aerial_vantage.bounds` (dt a whole number of physics steps up to 1 s, steps,
        speeds, ranges, rays per sweep, city size, coordinates within 10 km),
        non-positive sizes, a negative ``safety_margin``, ``min_range >= max_range``,
        dropout outside [0, 1), a start point or waypoint inside an obstacle or at z <= 0, a
        target faster than the tracker, motion "waypoints" without waypoints.
    """
    from aerial_vantage.world.generator import city_from_config

    top = _Table(data, source, "", _TOP_KEYS)
    name = top.get("name", _REQUIRED, bounds.NAME_RULE)
    problem = bounds.name_problem(name)
    if problem is not None:
        raise top.error("name", problem)
    dt = top.get("dt", 0.1, "a control period (s)")
    problem = bounds.dt_problem(dt)
    if problem is not None:
        raise top.error("dt", problem)
    for key in ("buildings", "walls"):
        if len(top.tables(key)) > bounds.MAX_BUILDINGS:
            raise top.error(
                key, f"expected at most {bounds.MAX_BUILDINGS:,}, got {len(top.tables(key)):,}"
            )
    buildings = [_parse_building(raw, source, i) for i, raw in enumerate(top.tables("buildings"))]
    walls = tuple(_parse_wall(raw, source, i) for i, raw in enumerate(top.tables("walls")))
    generator = _parse_generator(data["generator"], source) if "generator" in data else None
    if generator is not None:
        buildings += city_from_config(generator)
    if len(buildings) + len(walls) > bounds.MAX_BUILDINGS:
        raise top.error(
            "generator" if generator is not None else "buildings",
            f"expected at most {bounds.MAX_BUILDINGS:,} buildings and walls in all, "
            f"got {len(buildings) + len(walls):,}",
        )
    for key in ("tracker", "target"):
        top.get(key, _REQUIRED, f"a [{key}] table")
    world = WorldConfig(
        name=name,
        description=top.string("description", ""),
        dt=float(dt),
        steps=top.bounded("steps", 200),
        buildings=tuple(buildings),
        walls=walls,
        generator=generator,
        tracker=_parse_tracker(data["tracker"], source),
        target=_parse_target(data["target"], source),
        sensor=_parse_sensor(data["sensor"], source) if "sensor" in data else LaserConfig(),
        movers=_parse_movers(top.tables("movers"), source),
        planar=_parse_planar(data["planar"], source) if "planar" in data else None,
        perception=_parse_perception(data["perception"], source) if "perception" in data else {},
        safety_margin=top.number(
            "safety_margin", 0.5, what="a number >= 0 (m)", check=lambda v: v >= 0
        ),
        source=source,
    )
    _check_placement(world)
    _check_movers(world)
    return world


# --------------------------------------------------------------------------------------
# Writing TOML (stdlib tomllib only reads)
# --------------------------------------------------------------------------------------

_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")


def _toml_value(value: Any) -> str:
    """One TOML value: bool, int, float (repr round-trips exactly), string, or list."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, str):
        # JSON string escapes are valid TOML basic-string escapes; JSON leaves DEL raw, which
        # TOML forbids in a basic string.
        return json.dumps(value, ensure_ascii=False).replace("\x7f", "\\u007f")
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise ValueError(f"cannot write {value!r} ({type(value).__name__}) as a TOML value")


def _toml_key(key: str) -> str:
    return key if _BARE_KEY.fullmatch(key) else _toml_value(key)


def _toml_table(header: str, items: list[tuple[str, Any]]) -> str:
    lines = [header] if header else []
    for key, value in items:
        if key == "waypoints" and value:
            lines.append("waypoints = [")
            lines += [f"  {_toml_value(p)}," for p in value]
            lines.append("]")
        else:
            lines.append(f"{_toml_key(key)} = {_toml_value(value)}")
    return "\n".join(lines) + "\n"


def world_to_toml(world: WorldConfig) -> str:
    """The world file text of ``world``: ``parse_world(tomllib.loads(world_to_toml(w)),
    w.source) == w``, field for field.

    Buildings produced by the ``[generator]`` block are not written (the block re-creates
    them); sensor fields equal to their defaults are left out.

    Raises
    ------
    ValueError
        The world has a generator but its buildings do not end with the generator's, or a
        tracker parameter is named like a tracker key or is not a scalar.
    """
    from aerial_vantage.world.generator import city_from_config

    buildings = list(world.buildings)
    if world.generator is not None:
        generated = city_from_config(world.generator)
        if (
            len(generated) > len(buildings)
            or buildings[len(buildings) - len(generated) :] != generated
        ):
            raise ValueError(
                "world_to_toml: the world's buildings do not end with its generator's buildings"
            )
        buildings = buildings[: len(buildings) - len(generated)]
    for key, value in world.tracker.params.items():
        if key in _TRACKER_KEYS or not isinstance(value, bool | int | float | str):
            raise ValueError(
                f"world_to_toml: tracker parameter {key!r} = {value!r} cannot be written"
            )

    parts = [
        _toml_table(
            "",
            [
                ("name", world.name),
                ("description", world.description),
                ("dt", world.dt),
                ("steps", world.steps),
                ("safety_margin", world.safety_margin),
            ],
        )
    ]
    tr = world.tracker
    parts.append(
        _toml_table(
            "[tracker]",
            [
                ("start", tr.start),
                ("max_speed", tr.max_speed),
                ("max_accel", tr.max_accel),
                ("radius", tr.radius),
                *[
                    (k, getattr(tr, k))
                    for k in ("odometry_sigma", "odometry_drift")
                    if getattr(tr, k)
                ],
                *sorted(tr.params.items()),
            ],
        )
    )
    for name, table in sorted(tr.tracker_params.items()):
        parts.append(_toml_table(f"[tracker.params.{_toml_key(name)}]", sorted(table.items())))
    ta = world.target
    parts.append(
        _toml_table(
            "[target]",
            [
                ("start", ta.start),
                ("max_speed", ta.max_speed),
                ("motion", ta.motion),
                ("max_accel", ta.max_accel),
                ("waypoints", ta.waypoints),
            ],
        )
    )
    default_sensor = LaserConfig()
    sensor = [
        (f.name, getattr(world.sensor, f.name))
        for f in dataclasses.fields(LaserConfig)
        if getattr(world.sensor, f.name) != getattr(default_sensor, f.name)
    ]
    if sensor:
        parts.append(_toml_table("[sensor]", sensor))
    if world.planar is not None:
        parts.append(_toml_table("[planar]", [("altitude", world.planar.altitude)]))
    if world.perception:
        parts.append(_toml_table("[perception]", sorted(world.perception.items())))
    if world.generator is not None:
        g = world.generator
        parts.append(
            _toml_table(
                "[generator]", [(f.name, getattr(g, f.name)) for f in dataclasses.fields(g)]
            )
        )
    for b in buildings:
        items = [("center", b.center), ("size", b.size)] + (
            [("yaw_deg", b.yaw_deg)] if b.yaw_deg else []
        )
        parts.append(_toml_table("[[buildings]]", items))
    parts += _movers_toml(world.movers)
    for w in world.walls:
        parts.append(
            _toml_table(
                "[[walls]]",
                [
                    ("start", w.start),
                    ("end", w.end),
                    ("thickness", w.thickness),
                    ("height", w.height),
                ],
            )
        )
    return "\n".join(parts)


# --------------------------------------------------------------------------------------
# Moving obstacles ([[movers]])
# --------------------------------------------------------------------------------------

_MOVER_KEYS = tuple(f.name for f in dataclasses.fields(MoverConfig))


def _parse_movers(raws: list[Any], source: str) -> tuple[MoverConfig, ...]:
    """The ``[[movers]]`` entries (placement and speed are checked by :func:`_check_movers`)."""
    return tuple(_parse_mover(raw, source, i) for i, raw in enumerate(raws))


def _parse_mover(raw: Any, source: str, i: int) -> MoverConfig:
    t = _Table(raw, source, f"movers[{i}]", _MOVER_KEYS)
    shape = t.string("shape", "box", choices=MOVER_SHAPES)
    motion = t.string("motion", "waypoints", choices=MOVER_MOTIONS)
    size_what = (
        "a positive number (m), the diameter"
        if shape == "sphere"
        else "a positive number (m) or a list of 3 positive numbers [sx, sy, sz] (m)"
    )
    raw_size = t.get("size", 1.0, size_what)
    if _is_number(raw_size) and raw_size > 0:
        size = (float(raw_size),) * 3
    elif shape == "box" and isinstance(raw_size, list):
        size = _vector(raw_size, 3, source, t.key("size"), size_what)
        if min(size) <= 0:
            raise t.error("size", f"expected {size_what}, got {_show(raw_size)}")
    else:
        raise t.error("size", f"expected {size_what}, got {_show(raw_size)}")
    point = "a list of 3 numbers [x, y, z] (m)"
    raw_waypoints = t.get("waypoints", [], "a list of [x, y, z] points (m)")
    if not isinstance(raw_waypoints, list):
        raise t.error(
            "waypoints", f"expected a list of [x, y, z] points (m), got {_show(raw_waypoints)}"
        )
    waypoints = tuple(
        _vector(p, 3, source, t.key(f"waypoints[{k}]"), point) for k, p in enumerate(raw_waypoints)
    )
    start = t.vector("start", 3, None, what=point) if "start" in t.data else None
    region = None
    if motion == "random":
        for key in ("start", "waypoints"):
            if key in t.data:
                raise t.error(key, 'expected no such key for motion = "random" (use region)')
        region_what = "a box [[x0, y0, z0], [x1, y1, z1]] (m) with x0 < x1, y0 < y1, z0 <= z1"
        raw_region = t.get("region", _REQUIRED, region_what)
        if not isinstance(raw_region, list) or len(raw_region) != 2:
            raise t.error("region", f"expected {region_what}, got {_show(raw_region)}")
        lo, hi = (_vector(p, 3, source, t.key("region"), region_what) for p in raw_region)
        if not (lo[0] < hi[0] and lo[1] < hi[1] and 0 < lo[2] <= hi[2]):
            raise t.error("region", f"expected {region_what} above the ground, got {raw_region}")
        region = (lo, hi)
    else:
        for key in ("count", "region", "seed"):
            if key in t.data:
                raise t.error(key, 'expected this key only with motion = "random"')
        if start is None:
            t.get("start", _REQUIRED, f"{point} for motion = {motion!r}")
        if not waypoints:
            raise t.error("waypoints", f"expected at least one [x, y, z] point for {motion!r}")
    return MoverConfig(
        shape=shape,
        size=size,
        speed=t.positive("speed", MoverConfig.speed, " (m/s)"),
        motion=motion,
        start=start,
        waypoints=waypoints,
        count=t.integer("count", 1, what="an integer >= 1", check=lambda v: v >= 1),
        region=region,
        seed=t.integer("seed", 0, what="an integer >= 0", check=lambda v: v >= 0),
    )


def _check_movers(world: WorldConfig) -> None:
    """Every mover placed clear of buildings, walls and the ground, along paths that stay
    clear, no faster than the physics step resolves (:mod:`aerial_vantage.world.movers`)."""
    if world.movers:
        from aerial_vantage.world.movers import place_movers

        place_movers(world)


def _movers_toml(movers: tuple[MoverConfig, ...]) -> list[str]:
    """The ``[[movers]]`` tables of ``movers`` (keys without meaning for the motion left out)."""
    parts = []
    for m in movers:
        size: Any = m.size[0] if m.shape == "sphere" or len(set(m.size)) == 1 else m.size
        items = [("shape", m.shape), ("size", size), ("speed", m.speed), ("motion", m.motion)]
        if m.motion == "random":
            items += [("count", m.count), ("region", m.region), ("seed", m.seed)]
        else:
            items += [("start", m.start), ("waypoints", m.waypoints)]
        parts.append(_toml_table("[[movers]]", items))
    return parts
