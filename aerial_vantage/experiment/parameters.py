"""Tracker parameters at the edges: ``--param TRACKER.KEY=VALUE``, ``--sweep``, the world
file's ``[tracker]`` and ``[tracker.params.NAME]`` tables.

A tracker's parameters in an episode are, each over the one before: the world's ``[tracker]``
keys (every tracker gets them), its ``[tracker.params.NAME]`` table, and the command line's
``--param`` / ``--sweep`` values. A tracker run with command-line values is a *variant*,
named in the results by its values: ``vantage[newton_steps=1]``.

Main names: :class:`TrackerVariant`, :func:`parse_param_args`, :func:`parse_sweeps`,
:func:`tracker_variants`, :func:`episode_params`, :func:`check_world_params`; and the
perception settings of the same commands, ``--perception KEY=VALUE`` over the world's
``[perception]`` table (:func:`parse_perception_args`, :func:`with_perception`). The
``trackers`` sub-command that lists the parameters is :mod:`aerial_vantage.cli.trackers`.
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from aerial_vantage.config import WorldConfig
from aerial_vantage.errors import UserError, WorldFileError


def parse_value(text: str) -> Any:
    """``"true"`` -> True, ``"3"`` -> 3, ``"0.5"`` -> 0.5, anything else the string."""
    low = text.lower()
    if low in ("true", "false"):
        return low == "true"
    for cast in (int, float):
        try:
            return cast(text)
        except ValueError:
            pass
    return text


def show_value(value: Any) -> str:
    """A parameter value as written in a variant's name and on the command line."""
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value)


@dataclass(frozen=True)
class TrackerVariant:
    """A tracker with command-line parameter values."""

    tracker: str
    """The registered tracker name."""
    params: tuple[tuple[str, Any], ...] = ()
    """(key, value) pairs, sorted by key."""

    @property
    def label(self) -> str:
        """``vantage`` without values, ``vantage[newton_steps=1,sigma=0.5]`` with."""
        if not self.params:
            return self.tracker
        inner = ",".join(f"{k}={show_value(v)}" for k, v in self.params)
        return f"{self.tracker}[{inner}]"

    def params_dict(self) -> dict[str, Any]:
        return dict(self.params)


def _split(item: str, option: str) -> tuple[str | None, str, str]:
    """``"vantage.newton_steps=3"`` -> ("vantage", "newton_steps", "3"); a bare key -> None."""
    lhs, sep, value = item.partition("=")
    lhs = lhs.strip()
    if not sep or not lhs:
        raise UserError(f"{option}: expected TRACKER.KEY=VALUE, got {item!r}")
    tracker, dot, key = lhs.rpartition(".")
    if dot and (not tracker or not key):
        raise UserError(f"{option}: expected TRACKER.KEY=VALUE, got {item!r}")
    return (tracker if dot else None), key, value.strip()


def parse_param_args(
    items: Sequence[str] | None, trackers: Sequence[str], bare_to: str | None = None
) -> dict[str, dict[str, Any]]:
    """``--param`` values -> tracker -> {key: value}.

    ``TRACKER.KEY=VALUE`` goes to TRACKER, which must be one of ``trackers``; a bare
    ``KEY=VALUE`` goes to ``bare_to`` (``run``'s one tracker) and is an error without it.
    """
    out: dict[str, dict[str, Any]] = {}
    for item in items or []:
        tracker, key, value = _split(item, "--param")
        if tracker is None:
            if bare_to is None:
                raise UserError(
                    f"--param: expected TRACKER.KEY=VALUE (with several trackers), got {item!r}"
                )
            tracker = bare_to
        if tracker not in trackers:
            raise UserError(
                f"--param {item}: tracker {tracker!r} is not run; expected one of "
                f"{', '.join(trackers)}"
            )
        out.setdefault(tracker, {})[key] = parse_value(value)
    return out


def parse_sweeps(
    items: Sequence[str] | None, trackers: Sequence[str]
) -> dict[str, list[tuple[str, list[Any]]]]:
    """``--sweep vantage.newton_steps=0,1,3`` values -> tracker -> [(key, values)]."""
    out: dict[str, list[tuple[str, list[Any]]]] = {}
    for item in items or []:
        tracker, key, text = _split(item, "--sweep")
        values = [parse_value(v.strip()) for v in text.split(",") if v.strip()]
        if tracker is None or not values:
            raise UserError(f"--sweep: expected TRACKER.KEY=V1,V2,..., got {item!r}")
        if tracker not in trackers:
            raise UserError(
                f"--sweep {item}: tracker {tracker!r} is not run; expected one of "
                f"{', '.join(trackers)}"
            )
        if len({show_value(v) for v in values}) != len(values):
            raise UserError(f"--sweep {item}: a value is listed twice")
        if any(k == key for k, _ in out.get(tracker, [])):
            raise UserError(f"--sweep {item}: {tracker}.{key} is swept twice")
        out.setdefault(tracker, []).append((key, values))
    return out


def tracker_variants(
    trackers: Sequence[str],
    params: dict[str, dict[str, Any]] | None = None,
    sweeps: dict[str, list[tuple[str, list[Any]]]] | None = None,
) -> list[TrackerVariant]:
    """Each tracker with its ``--param`` values, once per combination of its swept values
    (the cross product of its sweeps, in the order given)."""
    out = []
    for name in trackers:
        fixed = dict((params or {}).get(name, {}))
        swept = (sweeps or {}).get(name, [])
        for key, _ in swept:
            if key in fixed:
                raise UserError(f"--sweep {name}.{key}: also set by --param; give one of them")
        keys = [k for k, _ in swept]
        for combo in itertools.product(*(values for _, values in swept)):
            values = {**fixed, **dict(zip(keys, combo, strict=True))}
            out.append(TrackerVariant(name, tuple(sorted(values.items()))))
    return out


def parse_perception_args(items: Sequence[str] | None) -> dict[str, Any]:
    """``--perception KEY=VALUE`` values -> {key: value}: the world's ``[perception]`` keys
    (:data:`~aerial_vantage.config.PERCEPTION_KEYS`), over every world's own table."""
    from aerial_vantage.world.world_tables import perception_value

    out: dict[str, Any] = {}
    for item in items or []:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise UserError(f"--perception: expected KEY=VALUE, got {item!r}")
        try:
            out[key] = perception_value(key, parse_value(text.strip()))
        except ValueError as err:
            raise UserError(f"--perception {key}: {err}") from None
    return out


def with_perception(world: WorldConfig, perception: dict[str, Any] | None) -> WorldConfig:
    """``world`` with the ``--perception`` values over its ``[perception]`` table."""
    if not perception:
        return world
    return dataclasses.replace(world, perception={**world.perception, **perception})


SETTABLE_TABLES = ("sensor", "tracker", "perception", "detector")
"""The world-file tables whose keys ``--set TABLE.KEY=VALUE`` changes in every drawn world
(``detector`` also its sub-tables: ``--set detector.tracks.part_ratio=3``)."""


def parse_world_sets(items: Sequence[str] | None) -> list[tuple[str, str, Any]]:
    """``--set sensor.detector=cluster`` values -> [(table, key, value)], in order (checked
    against the world file's own rules when applied, :func:`with_world_sets`); ``table`` is
    dotted for a sub-table (``detector.tracks``)."""
    out = []
    for item in items or []:
        name, sep, text = item.partition("=")
        parts = name.strip().split(".")
        depth = 3 if parts[0] == "detector" else 2
        if not sep or not 2 <= len(parts) <= depth or not all(parts):
            raise UserError(f"--set: expected TABLE.KEY=VALUE, got {item!r}")
        if parts[0] not in SETTABLE_TABLES:
            raise UserError(
                f"--set {item}: expected a key of one of the tables {', '.join(SETTABLE_TABLES)}, "
                f"got {parts[0]!r}"
            )
        out.append((".".join(parts[:-1]), parts[-1], parse_value(text.strip())))
    return out


def with_world_sets(world: WorldConfig, sets: Sequence[tuple[str, str, Any]]) -> WorldConfig:
    """``world`` with the ``--set`` values written into its world file and read back, so that
    each value meets the same rules (and errors) as in a world file; ``world.source`` kept.

    Raises
    ------
    UserError
        A value the world file would refuse, naming ``--set`` and the key.
    """
    if not sets:
        return world
    import tomllib

    from aerial_vantage.world.world_file import parse_world
    from aerial_vantage.world.world_writer import world_to_toml

    data = tomllib.loads(world_to_toml(world))
    for table, key, value in sets:
        where = data
        for name in table.split("."):
            where = where.setdefault(name, {})
            if not isinstance(where, dict):
                raise UserError(f"--set {table}.{key}: {name!r} is a key, not a table")
        where[key] = value
    try:
        changed = parse_world(data, "--set")
    except WorldFileError as err:
        raise UserError(str(err)) from None
    return dataclasses.replace(changed, source=world.source)


def episode_params(
    world: WorldConfig, tracker: str, overrides: dict[str, Any] | None = None
) -> dict[str, Any]:
    """The parameters ``tracker`` gets in ``world``: ``[tracker]``, then
    ``[tracker.params.TRACKER]``, then ``overrides``."""
    return {
        **world.tracker.params,
        **world.tracker.tracker_params.get(tracker, {}),
        **(overrides or {}),
    }


def check_world_params(world: WorldConfig, trackers: Sequence[str]) -> None:
    """Check the world's tracker tables against the trackers' parameters.

    Raises
    ------
    WorldFileError
        A ``[tracker.params.NAME]`` of an unknown tracker, a key that tracker does not have,
        or a ``[tracker]`` key one of ``trackers`` does not have (naming the file and the
        dotted key, its table included: ``tracker.params.vantage.newton_step``).
    """
    from aerial_vantage.tracking.params import parameter_names
    from aerial_vantage.tracking.registry import available_trackers, tracker_class

    known = available_trackers()
    for name, table in world.tracker.tracker_params.items():
        if name not in known:
            raise WorldFileError(
                world.source,
                f"tracker.params.{name}",
                f"unknown tracker {name!r}; expected one of {', '.join(sorted(known))}",
            )
        names = parameter_names(tracker_class(name))
        for key in table:
            if names is not None and key not in names:
                raise WorldFileError(
                    world.source,
                    f"tracker.params.{name}.{key}",
                    f"unknown parameter of tracker {name!r}; expected one of "
                    f"{', '.join(sorted(names))}",
                )
    for name in trackers:
        if name not in known:
            continue
        names = parameter_names(tracker_class(name))
        for key in world.tracker.params:
            if names is not None and key not in names:
                raise WorldFileError(
                    world.source,
                    f"tracker.{key}",
                    f"unknown parameter of tracker {name!r} ([tracker] keys go to every "
                    f"tracker; put it in [tracker.params.TRACKER]); expected one of "
                    f"{', '.join(sorted(names))}",
                )
