"""What a recording is: its rerun recording properties.

A recording made by :class:`~aerial_vantage.recording.rerun_sink.RerunRecorder` is named
``WORLD / TRACKER / seed SEED`` and carries three property groups (rerun keeps them under
``/__properties/GROUP``; the viewer shows them in the recording's properties, and
``aerial-vantage view PATH.rrd --info`` prints them without a viewer):

- ``episode``: ``world``, ``world_source`` (its file or bundled name), ``tracker``, ``seed``,
  ``steps``, ``dt``, ``dynamics``, ``mobility``, ``record_detail`` and the package
  ``version``;
- ``tracker_params``: every planner parameter of the tracker, defaults included;
- ``metrics``: the episode metrics, sent when the episode ends (a recording cut off by an
  error has none).

A key without a value (None, an empty list) is left out.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr

PROPERTIES_PATH = "/__properties"
"""Where rerun keeps recording properties (``rr.RECORDING_PROPERTIES_PATH``)."""
EPISODE = "episode"
TRACKER_PARAMS = "tracker_params"
METRICS = "metrics"
GROUPS = (EPISODE, TRACKER_PARAMS, METRICS)


def recording_name(world: str, tracker: str, seed: Any) -> str:
    """``urban_blocks / vantage / seed 3``: the name the viewer lists a recording by."""
    return f"{world} / {tracker} / seed {seed}"


def any_values(values: Mapping[str, Any]) -> rr.AnyValues | None:
    """``values`` as rerun AnyValues: numbers, booleans and strings as they are, lists as
    arrays, anything else as its ``str``; None and empty lists are left out."""
    out: dict[str, Any] = {}
    for key, value in values.items():
        if value is None:
            continue
        if isinstance(value, list | tuple):
            if not value:
                continue
            out[key] = np.asarray(value)
        elif isinstance(value, bool | int | float | str | np.integer | np.floating):
            out[key] = value
        else:
            out[key] = str(value)
    return rr.AnyValues(**out) if out else None


def send_group(rec: rr.RecordingStream, group: str, values: Mapping[str, Any]) -> None:
    """Send one property group (nothing if it is empty)."""
    batch = any_values(values)
    if batch is not None:
        rec.send_property(group, batch)


def send_episode(rec: rr.RecordingStream, world: Any, info: Mapping[str, Any], detail: str) -> None:
    """Name the recording and send its ``episode`` and ``tracker_params`` groups."""
    from aerial_vantage import __version__

    name = recording_name(world.name, str(info.get("tracker")), info.get("seed"))
    rec.send_recording_name(name)
    send_group(
        rec,
        EPISODE,
        {
            "world": world.name,
            "world_source": world.source,
            "tracker": info.get("tracker"),
            "seed": info.get("seed"),
            "steps": info.get("steps"),
            "dt": info.get("dt", world.dt),
            "dynamics": info.get("dynamics"),
            "mobility": info.get("mobility"),
            "record_detail": detail,
            "version": __version__,
        },
    )
    send_group(rec, TRACKER_PARAMS, dict(info.get("params") or {}))


def send_metrics(rec: rr.RecordingStream, metrics: Mapping[str, Any]) -> None:
    """Send the ``metrics`` group."""
    send_group(rec, METRICS, metrics)


def read_properties(path: str | Path) -> dict[str, Any]:
    """The properties of the recording at ``path``: ``{"name": ..., "episode": {...},
    "tracker_params": {...}, "metrics": {...}}`` (groups that are absent are left out;
    one-element values unwrapped)."""
    from rerun.chunk import RrdReader

    out: dict[str, Any] = {}
    for chunk in RrdReader(Path(path)).stream():
        entity = chunk.entity_path
        if not entity.startswith(PROPERTIES_PATH):
            continue
        row = chunk.to_record_batch().to_pylist()[-1]
        if entity == PROPERTIES_PATH:
            if "RecordingInfo:name" in row:
                out["name"] = row["RecordingInfo:name"][0]
            continue
        group = entity[len(PROPERTIES_PATH) + 1 :]
        values = {}
        for key, cell in row.items():
            if key.startswith("rerun."):
                continue
            values[key] = cell[0] if isinstance(cell, list) and len(cell) == 1 else cell
        out.setdefault(group, {}).update(values)
    return out


def _show(value: Any) -> str:
    if isinstance(value, float) and math.isfinite(value):
        text = f"{value:.6g}"
        return text + ".0" if text.lstrip("-").isdigit() else text
    return str(value)


def describe_properties(props: Mapping[str, Any]) -> list[str]:
    """Lines for people: the name, then each group's keys."""
    lines = [f"recording: {props.get('name', '(no name)')}"]
    for group in GROUPS:
        values = props.get(group)
        if values is None:
            lines.append(f"{group}: (none)")
            continue
        lines.append(f"{group}:")
        lines += [f"  {key} = {_show(value)}" for key, value in values.items()]
    return lines
