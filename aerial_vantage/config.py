"""Configuration dataclasses: the schema of a world file.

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

This module holds the schema only: the frozen dataclasses, the key lists and the allowed
values. A scalar key's facts -- its type, bound or choices, the expected value its error
message names, its default, whether the writer leaves it out at its default -- are declared
once, on its dataclass field (``field(metadata=...)``, a :class:`Key`), and read by the
world file's parser and writer; the TOML key is the field's name. It imports nothing of the
package but :mod:`~aerial_vantage.bounds` (the limits, which import only the errors), so
every layer may read it. Finding, reading, validating and writing world files is the
``world`` package's:
:mod:`aerial_vantage.world.world_file` (:func:`~aerial_vantage.world.world_file.load_world`,
:func:`~aerial_vantage.world.world_file.parse_world`, bundled worlds),
:mod:`aerial_vantage.world.world_tables` (one parser per table),
:mod:`aerial_vantage.world.table_reader` (typed values and error messages naming file and
key) and :mod:`aerial_vantage.world.world_writer`
(:func:`~aerial_vantage.world.world_writer.world_to_toml`).

Angles are in degrees in files meant for people (``*_deg`` fields) and radians in code.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from aerial_vantage.bounds import MAX_SPEED, Bound

# --------------------------------------------------------------------------------------
# Declared keys
# --------------------------------------------------------------------------------------

KEY = "world_key"
"""The metadata entry of a dataclass field that holds its :class:`Key`."""


@dataclass(frozen=True)
class Key:
    """How a world file's key is read and written, declared on its dataclass field: the
    :class:`~aerial_vantage.world.table_reader._Table` reads it by ``kind``, the error names
    what is expected, and :func:`~aerial_vantage.world.world_writer.world_to_toml` writes it
    (left out at its default if ``omit_default``). The key is the field's name; the field's
    default, if any, is the key's (a field without one is a required key). Rules between
    keys (``min_range < max_range``) are the table parser's."""

    kind: str
    """``"bounded"`` (a number within ``bound``), ``"number"`` (a number for which ``check``
    holds), ``"flag"`` (true or false), ``"choice"`` (one of ``choices``), ``"vector"``
    (``n`` finite numbers) or ``"table"`` (read and written by its table's own code)."""
    what: str = ""
    """The expected value as the error message names it (``"number"`` and ``"vector"``)."""
    bound: Bound | None = None
    check: Callable[[float], bool] | None = None
    choices: tuple[str, ...] = ()
    n: int = 0
    omit_default: bool = False


def bounded(bound: Bound, *, omit_default: bool = False) -> Mapping[str, Key]:
    """A number within ``bound`` (an int for an integer bound)."""
    return {KEY: Key("bounded", bound=bound, omit_default=omit_default)}


def number(
    what: str, check: Callable[[float], bool], *, omit_default: bool = False
) -> Mapping[str, Key]:
    """A number (as a float) for which ``check`` holds, else ``expected {what}``."""
    return {KEY: Key("number", what=what, check=check, omit_default=omit_default)}


def flag(*, omit_default: bool = False) -> Mapping[str, Key]:
    """True or false."""
    return {KEY: Key("flag", omit_default=omit_default)}


def choice(choices: tuple[str, ...], *, omit_default: bool = False) -> Mapping[str, Key]:
    """One of the strings ``choices``."""
    return {KEY: Key("choice", choices=choices, omit_default=omit_default)}


def vector(n: int, what: str) -> Mapping[str, Key]:
    """A list of ``n`` finite numbers, as a tuple of floats."""
    return {KEY: Key("vector", what=what, n=n)}


def table_key() -> Mapping[str, Key]:
    """A key its table's own code reads and writes (a list of points)."""
    return {KEY: Key("table")}


def world_keys(cls: type) -> tuple[str, ...]:
    """The declared keys of the dataclass ``cls``'s table, in field order."""
    return tuple(f.name for f in dataclasses.fields(cls) if KEY in f.metadata)


def world_key(cls: type, name: str) -> Key:
    """The :class:`Key` declared on the field ``name`` of the dataclass ``cls``."""
    (key,) = (f.metadata[KEY] for f in dataclasses.fields(cls) if f.name == name)
    return key


_POINT = "a list of 3 numbers [x, y, z] (m)"
_SPEED = Bound(0, MAX_SPEED, "m/s", "a helicopter", lo_open=True)
_ACCEL = Bound(0, 100.0, "m/s^2", "about 10 g", lo_open=True)
_ELEVATION = "a number (deg) in [-90, 90]"

# --------------------------------------------------------------------------------------
# Sensor
# --------------------------------------------------------------------------------------


DETECTORS = ("oracle", "cluster")
"""The values of ``[sensor] detector``."""


@dataclass(frozen=True)
class LaserConfig:
    """The sweeping 3-D laser on the tracker (world key ``[sensor]``).

    The range image has rows = elevations (low to high) and columns = azimuths relative to
    the sensor heading, increasing counter-clockwise seen from above. The default grid is
    360 x 91 = 32,760 rays and contains the horizontal ring (elevation 0) used by the planar
    trackers.
    """

    azimuth_resolution_deg: float = field(
        default=1.0, metadata=bounded(Bound(0, 360.0, "deg", lo_open=True), omit_default=True)
    )
    """Angular step between columns (deg)."""
    fov_deg: float = field(
        default=360.0,
        metadata=bounded(
            Bound(1.0, 360.0, "deg", "a narrower field of view holds one column"),
            omit_default=True,
        ),
    )
    """Horizontal field of view (deg), centred on the sensor heading; 360 = omnidirectional."""
    elevation_min_deg: float = field(
        default=-60.0, metadata=number(_ELEVATION, lambda v: abs(v) <= 90, omit_default=True)
    )
    """Lowest elevation row (deg, 0 = horizontal, positive up)."""
    elevation_max_deg: float = field(
        default=30.0, metadata=number(_ELEVATION, lambda v: abs(v) <= 90, omit_default=True)
    )
    """Highest elevation row (deg)."""
    elevation_resolution_deg: float = field(
        default=1.0, metadata=bounded(Bound(0, 180.0, "deg", lo_open=True), omit_default=True)
    )
    """Angular step between rows (deg)."""
    max_range: float = field(
        default=60.0,
        metadata=bounded(
            Bound(0, 1000.0, "m", "a city-scale laser", lo_open=True), omit_default=True
        ),
    )
    """Maximum range (m): farther hits are reported as no return (inf)."""
    min_range: float = field(
        default=0.3, metadata=number("a positive number (m)", lambda v: v > 0, omit_default=True)
    )
    """Minimum range (m): nearer hits are reported as dropouts (NaN)."""
    noise_sigma: float = field(
        default=0.0, metadata=bounded(Bound(0, 10.0, "m"), omit_default=True)
    )
    """Standard deviation of additive Gaussian range noise (m)."""
    dropout: float = field(
        default=0.0,
        metadata=number("a probability in [0, 1)", lambda v: 0 <= v < 1, omit_default=True),
    )
    """Probability that a ray returns nothing usable (NaN), in [0, 1)."""
    sweep: bool = field(default=True, metadata=flag(omit_default=True))
    """Cast columns in groups from the tracker's pose at each physics sub-step over the sweep
    period (one full sweep per control step); False casts the whole image at once."""
    detector: str = field(default="cluster", metadata=choice(DETECTORS, omit_default=True))
    """Who labels the target's rays for perception (one of :data:`DETECTORS`): ``"cluster"``
    (the default), the range-only detector of :mod:`aerial_vantage.perception.detector`,
    which never reads the geom labels; ``"oracle"``, the geoms each ray hit (ground truth),
    for ablation."""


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


MAX_ODOMETRY_SIGMA = 10.0
"""Largest ``tracker.odometry_sigma`` (m): a sixth of the laser's default range; beyond it the
told position says nothing about the scene seen."""


@dataclass(frozen=True)
class TrackerConfig:
    """The tracker helicopter and its planner's parameters (``[tracker]``)."""

    start: tuple[float, float, float] = field(metadata=vector(3, _POINT))
    """Start position (m)."""
    max_speed: float = field(metadata=bounded(_SPEED))
    """Speed bound V (m/s)."""
    max_accel: float = field(default=8.0, metadata=bounded(_ACCEL))
    """Acceleration bound (m/s^2) of the dynamic mode."""
    radius: float = field(
        default=0.6, metadata=bounded(Bound(0, 10.0, "m", "a helicopter", lo_open=True))
    )
    """Collision radius used by the planner's clearance constraint (m)."""
    forward_guard: bool = field(default=True, metadata=flag(omit_default=True))
    """With ``mobility = "diffdrive"``: the base's forward speed is bounded so that it can come
    to rest with every return of its laser's horizontal ring outside ``guard_radius``
    (:func:`~aerial_vantage.tracking.mobility.guarded_speed`; this project's, not the
    thesis'). False drives at |v*| cos α whatever lies ahead, as section 3.8's controller."""
    guard_radius: float = field(
        default=0.55,
        metadata=bounded(Bound(0, 10.0, "m", "a helicopter", lo_open=True), omit_default=True),
    )
    """The disc (m) the forward guard keeps clear: between the hull's 0.5 m and the planner's
    ``radius``, so that the guard holds the base only once the planner's own clearance is
    lost. At ``radius`` itself it held a base the planner had let slide 1 cm inside its
    clearance along a wall, facing the way it was to go, for seconds."""
    odometry_sigma: float = field(
        default=0.0,
        metadata=number(
            f"a number (m) in [0, {MAX_ODOMETRY_SIGMA:g}]",
            lambda v: 0 <= v <= MAX_ODOMETRY_SIGMA,
            omit_default=True,
        ),
    )
    """White noise (m, standard deviation per axis and control step) on the position the
    tracker is told; at most :data:`MAX_ODOMETRY_SIGMA`
    (:class:`~aerial_vantage.sim.odometry.OdometryNoise`)."""
    odometry_drift: float = field(
        default=0.0,
        metadata=number("a number (m/s) in [0, max_speed]", lambda v: v >= 0, omit_default=True),
    )
    """Random-walk drift of the told position (m/s): its standard deviation per axis after t
    seconds is ``odometry_drift * sqrt(t)``; at most ``max_speed`` (an odometry that drifts
    faster than the vehicle flies measures nothing)."""
    params: dict = field(default_factory=dict)
    """Planner parameters (sigma, delta, newton_steps, clearances, ...), passed to the
    tracker's own config; unknown names are rejected by the tracker registry."""
    tracker_params: dict[str, dict[str, Any]] = field(default_factory=dict)
    """Planner parameters of one tracker each (``[tracker.params.NAME]``): tracker name ->
    its parameters, over ``params``."""


TARGET_MOTIONS = ("waypoints", "random", "evasive")
"""Allowed values of ``target.motion``."""


@dataclass(frozen=True)
class TargetConfig:
    """The target helicopter (``[target]``)."""

    start: tuple[float, float, float] = field(metadata=vector(3, _POINT))
    """Start position (m)."""
    max_speed: float = field(metadata=bounded(_SPEED))
    """Speed bound V' (m/s); must not exceed the tracker's."""
    motion: str = field(default="waypoints", metadata=choice(TARGET_MOTIONS))
    """``"waypoints"`` (flown in order at max_speed), ``"random"`` (seeded random walk) or
    ``"evasive"`` (hides from the tracker, and keeps moving while hidden); on a world
    with ``[planar]`` every motion stays at the planar altitude."""
    waypoints: tuple[tuple[float, float, float], ...] = field(default=(), metadata=table_key())
    """Waypoints (m) for ``motion = "waypoints"``."""
    max_accel: float = field(default=8.0, metadata=bounded(_ACCEL))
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

    altitude: float = field(metadata=bounded(Bound(0, 1000.0, "m", lo_open=True)))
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
    detector: dict[str, Any] = field(default_factory=dict)
    """The range-only detector's settings (``[detector]`` and its sub-tables
    ``segmentation``, ``tracks``, ``confirmation`` as nested dicts; keys and checks in
    :mod:`aerial_vantage.perception.detector_settings`); empty for the defaults. Read only
    with ``[sensor] detector = "cluster"``."""
    source: str = "<memory>"
    """The file this world came from (for error messages)."""


# --------------------------------------------------------------------------------------
# World-file keys and allowed values
# --------------------------------------------------------------------------------------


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
    "detector",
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
    "target_imm_quiet_time",
    "target_imm_maneuver_time",
)
"""Keys of a world file's ``[perception]`` table: the target estimator's
:class:`~aerial_vantage.perception.config.PerceptionConfig` fields (the target's radius and the
laser's noise come from the model and ``[sensor]``)."""
_PERCEPTION_WHAT = {
    "target_filter": "one of 'centroid', 'kalman', 'imm'",
    "target_accel_sigma": "a number > 0 (m/s^2)",
    "target_maneuver_accel_sigma": "a number >= 0 (m/s^2; 0 for none)",
    "target_maneuver_nis": "a number >= 0",
    "target_predict_horizon": "a number >= 0 (s)",
    "target_depth_fraction": "a number >= 0",
    "target_depth_sigma": "a number >= 0 (m)",
    "target_initial_speed_sigma": "a number > 0 (m/s)",
    "target_hold_steps": "an integer >= 0 (steps)",
    "target_position_sigma": "a number > 0 (m)",
    "target_imm_quiet_time": "a number > 0 (s)",
    "target_imm_maneuver_time": "a number > 0 (s)",
}
_TRACKER_KEYS = world_keys(TrackerConfig)
_TARGET_KEYS = world_keys(TargetConfig)

_MOVER_KEYS = tuple(f.name for f in dataclasses.fields(MoverConfig))
