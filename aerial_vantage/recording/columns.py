"""Temporal rows of a recording, gathered per entity and sent to rerun as columns.

``RecordingStream.log`` costs about 0.2 ms a call in rerun 0.41 (the archetype's converters
and one Arrow message per call), and a control step logs a few dozen entities: logged one
by one, a recording costs more than the episode it records. :class:`ColumnBuffer` keeps each
row's fields as arrays and sends every entity's rows since the last flush in one
``send_columns`` call per field set -- the same rows, at the same ``step`` and ``sim_time``,
for a few per cent of the cost.

What a viewer shows is the same as with one ``log`` per row: each row lands at its own
times, and at one time on one entity the clears are sent before the data, as the sink logs
them (it clears an entity before drawing it anew, never after). Rows sent as columns carry
no ``log_time``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pyarrow as pa
import rerun as rr

_COLOR = "color"
_STRIPS = "strips"
_TEXT = "text"
FIELDS: dict[str, tuple[str | type, int]] = {
    "positions": (np.float32, 3),
    "origins": (np.float32, 3),
    "vectors": (np.float32, 3),
    "vertex_positions": (np.float32, 3),
    "triangle_indices": (np.uint32, 3),
    "radii": (np.float32, 1),
    "scalars": (np.float64, 1),
    "colors": (_COLOR, 4),
    "vertex_colors": (_COLOR, 4),
    "albedo_factor": (_COLOR, 4),
    "labels": (_TEXT, 1),
    "strips": (_STRIPS, 1),
}
"""Archetype field -> (dtype or kind, values per instance). Colours are stored as RGBA
uint8 (an RGB colour gets alpha 255, as rerun's own conversion gives it)."""


def instances(name: str, value: Any) -> Any:
    """``value`` of the archetype field ``name`` as a batch of instances: an (n, k) or (n,)
    array, or a list (labels; strips, each a (m, 3) float32 array)."""
    try:
        kind, width = FIELDS[name]
    except KeyError:
        raise ValueError(f"ColumnBuffer: no column layout for the field {name!r}") from None
    if kind == _TEXT:
        return [value] if isinstance(value, str) else [str(v) for v in value]
    if kind == _STRIPS:
        return [np.asarray(s, dtype=np.float32).reshape(-1, 3) for s in value]
    if kind == _COLOR:
        c = np.asarray(value)
        if c.dtype.kind == "f":
            raise ValueError(f"ColumnBuffer: {name} must be 0-255 integers, got floats")
        c = c.astype(np.uint8).reshape(-1, c.shape[-1] if c.ndim else 1)
        if c.shape[1] == 3:
            c = np.concatenate([c, np.full((c.shape[0], 1), 255, np.uint8)], axis=1)
        if c.shape[1] != 4:
            raise ValueError(f"ColumnBuffer: {name} must be RGB or RGBA, got {c.shape[1]} values")
        return c
    a = np.asarray(value, dtype=kind)
    return a.reshape(-1) if width == 1 else a.reshape(-1, width)


@dataclass
class _Rows:
    """The rows of one entity with one archetype and one set of fields."""

    steps: list[int] = field(default_factory=list)
    times: list[float] = field(default_factory=list)
    values: dict[str, list[Any]] = field(default_factory=dict)


class ColumnBuffer:
    """Rows of temporal data on the ``step`` (sequence) and ``sim_time`` (duration)
    timelines, sent by :meth:`flush`.

    Parameters
    ----------
    rec : rerun.RecordingStream
        Where the columns go.
    """

    def __init__(self, rec: rr.RecordingStream) -> None:
        self.rec = rec
        self.step = 0
        self.time = 0.0
        self._clears: dict[str, _Rows] = {}
        # Keyed by the archetype class (rerun's classes have a ``columns`` classmethod).
        self._rows: dict[tuple[str, Any, tuple[str, ...]], _Rows] = {}

    def __len__(self) -> int:
        """Rows waiting to be sent."""
        groups = [*self._clears.values(), *self._rows.values()]
        return sum(len(g.steps) for g in groups)

    def set_time(self, step: int, time: float) -> None:
        """The times of the rows that follow."""
        self.step, self.time = int(step), float(time)

    def log(self, path: str, archetype: type, **fields: Any) -> None:
        """One row of ``archetype`` (e.g. ``rr.Points3D``) at ``path``, at the current
        times; ``fields`` as its constructor takes them (a single colour, radius or label
        is one instance)."""
        names = tuple(sorted(fields))
        rows = self._rows.setdefault((path, archetype, names), _Rows())
        rows.steps.append(self.step)
        rows.times.append(self.time)
        for name in names:
            rows.values.setdefault(name, []).append(instances(name, fields[name]))

    def clear(self, path: str) -> None:
        """A recursive ``rr.Clear`` of ``path`` at the current times."""
        rows = self._clears.setdefault(path, _Rows())
        rows.steps.append(self.step)
        rows.times.append(self.time)

    def flush(self) -> None:
        """Send every row gathered so far (clears first) and forget them."""
        for path, rows in self._clears.items():
            self.rec.send_columns(
                path,
                indexes=_indexes(rows),
                columns=rr.Clear.columns(is_recursive=[True] * len(rows.steps)),
            )
        for (path, archetype, _), rows in self._rows.items():
            columns = []
            for name, batches in rows.values.items():
                if FIELDS[name][0] == _STRIPS:
                    flat = _strips([x for b in batches for x in b])
                elif FIELDS[name][0] == _TEXT:
                    flat = [x for b in batches for x in b]
                else:
                    flat = np.concatenate(batches)
                columns += archetype.columns(**{name: flat}).partition([len(b) for b in batches])
            self.rec.send_columns(path, indexes=_indexes(rows), columns=columns)
        self._clears.clear()
        self._rows.clear()


def _strips(strips: list[np.ndarray]) -> pa.Array:
    """Line strips ((m, 3) float32 arrays) as one Arrow array of rerun's ``LineStrip3D``
    type, built from their points and offsets: rerun's converter takes them one by one
    (about 20 us a strip)."""
    dtype = rr.components.LineStrip3DBatch._ARROW_DATATYPE
    lengths = [len(x) for x in strips]
    offsets = np.zeros(len(strips) + 1, dtype=np.int32)
    np.cumsum(lengths, out=offsets[1:])
    points = np.concatenate(strips) if strips else np.zeros((0, 3), np.float32)
    inner = pa.FixedSizeListArray.from_arrays(pa.array(points.ravel()), type=dtype.value_type)
    return pa.ListArray.from_arrays(pa.array(offsets), inner, type=dtype)


def _indexes(rows: _Rows) -> list[rr.TimeColumn]:
    return [
        rr.TimeColumn("step", sequence=np.asarray(rows.steps, dtype=np.int64)),
        # Whole nanoseconds rounded as ``set_time(duration=seconds)`` rounds them (a float
        # array would be truncated: 1.1 s as 1,099,999,999 ns).
        rr.TimeColumn(
            "sim_time",
            duration=np.round(1e9 * np.asarray(rows.times, dtype=np.float64))
            .astype(np.int64)
            .astype("timedelta64[ns]"),
        ),
    ]
