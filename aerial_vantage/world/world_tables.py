"""The tables of a world file, one parser each: ``[[buildings]]``, ``[[walls]]``,
``[generator]``, ``[tracker]`` (with ``[tracker.params.NAME]``), ``[target]``, ``[sensor]``,
``[perception]``, ``[detector]``, ``[planar]`` and ``[[movers]]``.

Each parser reads its raw table (as read by tomllib) with a
:class:`~aerial_vantage.world.table_reader._Table` and returns its frozen dataclass of
:mod:`aerial_vantage.config`, or raises a :class:`~aerial_vantage.errors.WorldFileError`
naming the file, the dotted key and what was expected. Checks that need the whole world
(placements, the movers' paths) are :mod:`aerial_vantage.world.world_file`'s.

:func:`perception_value` checks a ``[perception]`` value with perception's own
:class:`~aerial_vantage.perception.config.PerceptionConfig` (imported only when the table is
present), and :func:`_parse_detector` a ``[detector]`` table with the detector's own classes
(:mod:`~aerial_vantage.perception.detector_settings`): the two imports above the world
layer, listed as such in the import contract (``pyproject.toml``), so that perception's rules
are not copied here.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from aerial_vantage import bounds
from aerial_vantage.config import (
    _MOVER_KEYS,
    _PERCEPTION_WHAT,
    _TARGET_KEYS,
    _TRACKER_KEYS,
    MOVER_MOTIONS,
    MOVER_SHAPES,
    PERCEPTION_KEYS,
    BuildingConfig,
    GeneratorConfig,
    LaserConfig,
    MoverConfig,
    PlanarConfig,
    TargetConfig,
    TrackerConfig,
    WallConfig,
    world_key,
    world_keys,
)
from aerial_vantage.errors import WorldFileError
from aerial_vantage.world.table_reader import _REQUIRED, _is_number, _show, _Table, _vector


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
    values = t.fields(TrackerConfig)
    if values["odometry_drift"] > values["max_speed"]:
        what = world_key(TrackerConfig, "odometry_drift").what
        raise t.error("odometry_drift", f"expected {what}, got {_show(t.data['odometry_drift'])}")
    return TrackerConfig(**values, params=params, tracker_params=tracker_params)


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
    motion = t.declared(TargetConfig, "motion")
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
        **t.fields(TargetConfig, skip=("motion",)), motion=motion, waypoints=waypoints
    )


def _parse_sensor(raw: Any, source: str) -> LaserConfig:
    t = _Table(raw, source, "sensor", world_keys(LaserConfig))
    sensor = LaserConfig(**t.fields(LaserConfig))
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


def _parse_detector(raw: Any, source: str, where: str = "detector") -> dict[str, Any]:
    """The ``[detector]`` table and its sub-tables, each checked by
    :func:`~aerial_vantage.perception.detector_settings.check_detector_table` (the classes
    that take the values; imported only when the table is present). ``where``: the table's
    dotted key in errors (a suite family's ``family[0].detector``)."""
    from aerial_vantage.perception.detector_settings import (
        DETECTOR_KEYS,
        DetectorSettingError,
        check_detector_table,
    )

    subtables = tuple(name for name in DETECTOR_KEYS if name)
    t = _Table(raw, source, where, (*DETECTOR_KEYS[""], *subtables))
    tables = {"": {k: v for k, v in t.data.items() if k not in subtables}}
    for name in subtables:
        if name in t.data:
            known = tuple(DETECTOR_KEYS[name])
            tables[name] = _Table(t.data[name], source, f"{where}.{name}", known).data
    out: dict[str, Any] = {}
    for name, table in tables.items():
        prefix = f"{where}.{name}" if name else where
        try:
            checked = check_detector_table(name, table)
        except DetectorSettingError as err:
            key = prefix if err.key is None else f"{prefix}.{err.key}"
            raise WorldFileError(source, key, str(err)) from None
        if name:
            out[name] = checked
        else:
            out.update(checked)
    return out


def _parse_planar(raw: Any, source: str) -> PlanarConfig:
    t = _Table(raw, source, "planar", world_keys(PlanarConfig))
    return PlanarConfig(**t.fields(PlanarConfig))


def _parse_movers(raws: list[Any], source: str) -> tuple[MoverConfig, ...]:
    """The ``[[movers]]`` entries (placement and speed are checked by
    :func:`~aerial_vantage.world.world_file._check_movers`)."""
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
