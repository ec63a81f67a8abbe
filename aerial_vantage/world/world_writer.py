"""Writing world files: :func:`world_to_toml`, the inverse of
:func:`~aerial_vantage.world.world_file.parse_world` (stdlib tomllib only reads).

Buildings of a ``[generator]`` city are not written (the block re-creates them, by
:func:`~aerial_vantage.world.generator.city_from_config`).
"""

from __future__ import annotations

import dataclasses
import json
import re
from typing import Any

from aerial_vantage.config import _TRACKER_KEYS, KEY, MoverConfig, WorldConfig
from aerial_vantage.world.generator import city_from_config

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
    them); keys declared ``omit_default`` (the sensor's, the tracker's odometry) are left out
    at their defaults.

    Raises
    ------
    ValueError
        The world has a generator but its buildings do not end with the generator's, or a
        tracker parameter is named like a tracker key or is not a scalar.
    """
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
    parts.append(_toml_table("[tracker]", _declared(tr) + sorted(tr.params.items())))
    for name, table in sorted(tr.tracker_params.items()):
        parts.append(_toml_table(f"[tracker.params.{_toml_key(name)}]", sorted(table.items())))
    # The waypoints last: they are the one multi-line value.
    parts.append(
        _toml_table("[target]", _declared(world.target) + [("waypoints", world.target.waypoints)])
    )
    sensor = _declared(world.sensor)
    if sensor:
        parts.append(_toml_table("[sensor]", sensor))
    if world.planar is not None:
        parts.append(_toml_table("[planar]", _declared(world.planar)))
    if world.perception:
        parts.append(_toml_table("[perception]", sorted(world.perception.items())))
    if world.detector:
        own = [(k, v) for k, v in sorted(world.detector.items()) if not isinstance(v, dict)]
        parts.append(_toml_table("[detector]", own))
        for name, table in sorted(world.detector.items()):
            if isinstance(table, dict):
                parts.append(_toml_table(f"[detector.{name}]", sorted(table.items())))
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


def _declared(config: Any) -> list[tuple[str, Any]]:
    """The declared keys of the dataclass ``config`` (:class:`~aerial_vantage.config.Key`) and
    their values, in field order: those of kind ``"table"`` left out, and those declared
    ``omit_default`` when they equal their default."""
    items = []
    for f in dataclasses.fields(config):
        key = f.metadata.get(KEY)
        value = getattr(config, f.name)
        if key is None or key.kind == "table" or key.omit_default and value == f.default:
            continue
        items.append((f.name, value))
    return items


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
