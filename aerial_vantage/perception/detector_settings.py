"""The range-only detector's settings as a world file gives them: ``[detector]``.

Every parameter of :class:`~.detector.ClusterDetector` can be set from a world file (or a
suite's ``--set detector.KEY=VALUE``) without a line of Python, so that an ablation of the
detector is a run, not a code edit::

    [detector]                      # ClusterDetector's own parameters
    follow_in_part = true
    review_time = 2.0
    [detector.segmentation]         # DetectorConfig: the segmentation and candidate tests
    max_extent = 3.5
    [detector.tracks]               # ObjectTrackConfig: every object's track
    part_ratio = 3.0
    [detector.confirmation]         # TrackConfirmation: the gate and the confirmation
    confirm_scans = 2

Each key's type is its default's (a boolean, an integer, or a number); its range is checked
by the class that takes it, so that the rules are written once, where they are used. An empty
table is the defaults, bit for bit.
"""

from __future__ import annotations

import dataclasses
import inspect
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from aerial_vantage.perception.confirmation import TrackConfirmation
from aerial_vantage.perception.connected import DetectorConfig
from aerial_vantage.perception.detector import ClusterDetector
from aerial_vantage.perception.tracks import ObjectTrackConfig

_SUBTABLES: dict[str, type] = {
    "segmentation": DetectorConfig,
    "tracks": ObjectTrackConfig,
    "confirmation": TrackConfirmation,
}
"""The sub-tables of ``[detector]``: the class each configures."""

_ARGUMENT = {"segmentation": "config", "tracks": "tracks", "confirmation": "confirmation"}
"""The ClusterDetector argument each sub-table's object is passed as."""

_NOT_SETTINGS = ("self", "cue", "speed_bound", *_ARGUMENT.values())
"""ClusterDetector's arguments that are not ``[detector]`` keys: the cue and the speed bound
come from the world's ``[target]`` and ``[tracker]``, the sub-configurations from the
sub-tables."""


def _defaults(cls: type, skip: tuple[str, ...] = ("self",)) -> dict[str, Any]:
    """The keyword arguments ``cls`` takes with their defaults (a dataclass's fields, or
    the parameters of its constructor)."""
    if dataclasses.is_dataclass(cls):
        return {f.name: f.default for f in dataclasses.fields(cls)}
    return {
        name: p.default
        for name, p in inspect.signature(cls.__init__).parameters.items()  # type: ignore[misc]
        if name not in skip
    }


DETECTOR_KEYS: dict[str, dict[str, Any]] = {
    "": _defaults(ClusterDetector, _NOT_SETTINGS),
    **{name: _defaults(cls) for name, cls in _SUBTABLES.items()},
}
"""The keys of ``[detector]`` (under ``""``) and of each of its sub-tables, with their
defaults."""


def _what(default: Any) -> str:
    if isinstance(default, bool):
        return "true or false"
    if isinstance(default, int):
        return "an integer"
    return "a number"


def _typed(default: Any, value: Any) -> Any:
    """``value`` as the type of ``default``, or None if it is not of that type."""
    if isinstance(default, bool):
        return value if isinstance(value, bool) else None
    if isinstance(value, bool):
        return None
    if isinstance(default, int):
        return value if isinstance(value, int) else None
    return float(value) if isinstance(value, int | float) else None


def _build(table: str, values: Mapping[str, Any]) -> Any:
    """The object ``table`` configures, built from ``values`` (raises what it raises)."""
    if table:
        return _SUBTABLES[table](**values)
    return ClusterDetector(np.zeros(3), 1.0, **values)


class DetectorSettingError(ValueError):
    """A ``[detector]`` value refused: ``key`` names it (None: the table's values together,
    refused by the class that takes them); the message says what was expected."""

    def __init__(self, key: str | None, message: str) -> None:
        super().__init__(message)
        self.key = key


def check_detector_table(table: str, raw: Mapping[str, Any]) -> dict[str, Any]:
    """The values of the ``[detector]`` table (``table = ""``) or of one of its sub-tables
    (``"segmentation"``, ``"tracks"``, ``"confirmation"``), each as its default's type,
    checked together by the class that takes them.

    Raises
    ------
    DetectorSettingError
        An unknown key or a value of the wrong type (naming the key), or values the class
        refuses (its own message).
    """
    defaults = DETECTOR_KEYS[table]
    out: dict[str, Any] = {}
    for key, value in raw.items():
        if key not in defaults:
            raise DetectorSettingError(key, f"unknown key; expected one of {', '.join(defaults)}")
        typed = _typed(defaults[key], value)
        if typed is None:
            raise DetectorSettingError(key, f"expected {_what(defaults[key])}, got {value!r}")
        out[key] = typed
    try:
        _build(table, out)
    except ValueError as err:
        raise DetectorSettingError(None, f"values refused: {err}") from None
    return out


def cluster_detector(
    cue: NDArray[np.float64] | tuple[float, float, float],
    speed_bound: float,
    settings: Mapping[str, Any] | None = None,
) -> ClusterDetector:
    """The range-only detector cued on ``cue`` with the world's ``[detector]`` ``settings``
    (as :func:`check_detector_table` checked them; sub-tables as nested mappings) over its
    defaults. Empty settings: ``ClusterDetector(cue, speed_bound)``."""
    settings = dict(settings or {})
    configs = {
        _ARGUMENT[name]: _build(name, settings.pop(name)) for name in _SUBTABLES if name in settings
    }
    return ClusterDetector(cue, speed_bound, **configs, **settings)
