"""The tracker registry behind the CLI's ``--tracker`` (lazy imports, clear errors)."""

from __future__ import annotations

import dataclasses
import importlib
from dataclasses import dataclass
from typing import Any

from aerial_vantage.bounds import check_tracker_param
from aerial_vantage.errors import ParameterError, UserError
from aerial_vantage.tracking.base import Tracker


@dataclass(frozen=True)
class TrackerContext:
    """What every tracker is told about its own platform (never about the target)."""

    max_speed: float
    """Speed bound V (m/s)."""
    max_accel: float = 8.0
    """Acceleration bound (m/s^2), for braking distances."""
    radius: float = 0.6
    """Tracker radius (m) for clearance."""
    dt: float = 0.1
    """Control period (s)."""
    max_range: float = 60.0
    """Sensor D_max (m)."""
    min_range: float = 0.3
    """Sensor D_min (m): nearer returns are dropouts; the default is LaserConfig's."""
    fov: float = 6.283185307179586
    """Sensor horizontal FoV (rad)."""
    elevation_min: float = -1.0471975511965976
    """Lowest scanned elevation (rad); the default is LaserConfig's -60 deg."""
    elevation_max: float = 0.5235987755982988
    """Highest scanned elevation (rad); the default is LaserConfig's +30 deg."""


TRACKERS: dict[str, str] = {
    "servo": "aerial_vantage.tracking.servo:ServoTracker",
    "vantage": "aerial_vantage.tracking.vantage3d:VantageTracker",
    "sde": "aerial_vantage.tracking.sde3d:SDETracker",
    "stealth2d": "aerial_vantage.tracking.planar.stealth:StealthTracker",
    "vantage2d": "aerial_vantage.tracking.planar.tracker:Vantage2DTracker",
    "sde2d": "aerial_vantage.tracking.planar.baselines:SDE2DTracker",
    "servo2d": "aerial_vantage.tracking.planar.baselines:Servo2DTracker",
}
"""Tracker name -> ``module:Class``. Each class has ``from_params(context, params)``."""


ENTRY_POINT_GROUP = "aerial_vantage.trackers"
"""Entry-point group by which an installed package adds trackers by name: in its
``pyproject.toml``, ``[project.entry-points."aerial_vantage.trackers"]`` with
``mine = "my_pkg.trackers:MyTracker"``. A built-in name is never replaced."""


def plugin_trackers() -> dict[str, str]:
    """Trackers of installed packages (:data:`ENTRY_POINT_GROUP`): name -> ``module:Class``."""
    from importlib.metadata import entry_points

    return {ep.name: ep.value for ep in entry_points(group=ENTRY_POINT_GROUP)}


def available_trackers() -> dict[str, str]:
    """Every tracker a name may select: the installed packages' and :data:`TRACKERS`
    (built-in and registered in this process, which win on a clash)."""
    return {**plugin_trackers(), **TRACKERS}


def load_tracker_class(target: str, option: str = "--tracker-class") -> type:
    """The class of ``"module:Class"``, imported and checked to have
    ``from_params(context, params)``; anything else is a UserError naming ``option``."""
    module, colon, cls_name = target.partition(":")
    if not colon or not module or not cls_name:
        raise UserError(f"{option}: expected MODULE:CLASS, got {target!r}")
    try:
        cls = getattr(importlib.import_module(module), cls_name)
    except (ImportError, AttributeError) as err:
        text = " ".join(str(err).split())
        raise UserError(
            f"{option} {target}: cannot import it ({type(err).__name__}: {text})"
        ) from None
    if not isinstance(cls, type) or not hasattr(cls, "from_params"):
        raise UserError(f"{option} {target}: expected a class with from_params(context, params)")
    return cls


def tracker_class(name: str) -> type:
    """The class of the tracker called ``name`` (:func:`available_trackers`)."""
    known = available_trackers()
    if name not in known:
        raise UserError(
            f"--tracker: unknown tracker {name!r}; expected one of {', '.join(sorted(known))}"
        )
    return load_tracker_class(known[name], f"tracker {name!r}")


def make_tracker(
    name: str, context: TrackerContext, params: dict[str, Any] | None = None
) -> Tracker:
    """Build the tracker called ``name``; unknown names or parameters raise UserError."""
    cls: Any = tracker_class(name)
    tracker: Tracker = cls.from_params(context, dict(params or {}))
    return tracker


def build_params(cls: type, name: str, params: dict[str, Any]) -> Any:
    """Instantiate the frozen dataclass ``cls`` from ``params``, rejecting unknown keys and
    wrong types with a message that names the tracker and the key."""
    known = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(params) - set(known))
    if unknown:
        expected = ", ".join(sorted(known))
        raise ParameterError(
            unknown[0],
            f"tracker {name!r}: unknown parameter {unknown[0]!r}; expected one of {expected}",
        )
    values = {}
    for key, value in params.items():
        default = known[key].default  # the type a value must have; MISSING: any
        if isinstance(default, bool):
            if not isinstance(value, bool):
                raise ParameterError(
                    key, f"tracker {name!r}: parameter {key!r} must be true or false, got {value!r}"
                )
        elif isinstance(default, int | float):
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ParameterError(
                    key, f"tracker {name!r}: parameter {key!r} must be a number, got {value!r}"
                )
            if isinstance(default, int) and not (
                isinstance(value, int) or float(value).is_integer()
            ):
                raise ParameterError(
                    key, f"tracker {name!r}: parameter {key!r} must be an integer, got {value!r}"
                )
            check_tracker_param(name, key, value)  # finite, in its bound: float() is safe
            value = type(default)(value)
        elif isinstance(default, str) and not isinstance(value, str):
            raise ParameterError(
                key, f"tracker {name!r}: parameter {key!r} must be a string, got {value!r}"
            )
        values[key] = value
    return cls(**values)
