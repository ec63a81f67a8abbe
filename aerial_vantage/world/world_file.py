"""World files: finding, reading and validating them.

:func:`bundled_worlds`, :func:`resolve_world`, :func:`load_world` (file -> validated
:class:`~aerial_vantage.config.WorldConfig`, or :class:`~aerial_vantage.errors.WorldFileError`
naming the file, the dotted key and what was expected) and :func:`parse_world` (the same for
a dict). Loading a world expands its ``[generator]`` city
(:mod:`~aerial_vantage.world.generator`) and checks its start points, waypoints and movers
against the static obstacles (:mod:`~aerial_vantage.world.geometry`,
:mod:`~aerial_vantage.world.movers`). The tables are read by
:mod:`aerial_vantage.world.world_tables`; the schema is :mod:`aerial_vantage.config`, and
:func:`~aerial_vantage.world.world_writer.world_to_toml` the inverse.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from aerial_vantage import bounds
from aerial_vantage.config import _TOP_KEYS, LaserConfig, WorldConfig
from aerial_vantage.errors import UserError, WorldFileError
from aerial_vantage.world.generator import city_from_config
from aerial_vantage.world.geometry import points_in_boxes, world_boxes
from aerial_vantage.world.movers import place_movers
from aerial_vantage.world.table_reader import _REQUIRED, _Table
from aerial_vantage.world.world_tables import (
    _parse_building,
    _parse_detector,
    _parse_generator,
    _parse_movers,
    _parse_perception,
    _parse_planar,
    _parse_sensor,
    _parse_target,
    _parse_tracker,
    _parse_wall,
)

_WORLDS_DIR = Path(__file__).parent.parent / "data" / "worlds"
"""Bundled world files (a symlink to the repository's ``worlds/`` in a source checkout, package
data in an installed wheel)."""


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


def _check_placement(world: WorldConfig) -> None:
    """Start points and waypoints must lie above the ground (z > 0) and outside every
    building and wall (closed boxes), and V' <= V (sections 3.1.2 and 5.1.1)."""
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
        detector=_parse_detector(data["detector"], source) if "detector" in data else {},
        safety_margin=top.number(
            "safety_margin", 0.5, what="a number >= 0 (m)", check=lambda v: v >= 0
        ),
        source=source,
    )
    _check_placement(world)
    _check_movers(world)
    return world


def _check_movers(world: WorldConfig) -> None:
    """Every mover placed clear of buildings, walls and the ground, along paths that stay
    clear, no faster than the physics step resolves (:mod:`aerial_vantage.world.movers`)."""
    if world.movers:
        place_movers(world)
