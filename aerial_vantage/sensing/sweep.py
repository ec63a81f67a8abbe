"""The geometry of one sweep: the ray grid, its directions for a heading, the column groups'
buffers, and which rays can meet a moving body (thesis 5.5.2).

The image has ``h`` elevation rows (fixed world elevations: the sensor is gimballed) by ``w``
azimuth columns relative to the heading. The ray of row i and column j points along
(cos e_i cos a_j, cos e_i sin a_j, sin e_i), a_j the column's world azimuth. The columns are
cast in contiguous groups, one per physics sub-step of the sweep.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from aerial_vantage.config import LaserConfig
from aerial_vantage.numerics import TOL


def ray_grid(config: LaserConfig) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Azimuths (w,) and elevations (h,) in rad of the laser's image.

    A 360° sensor has columns at 0, res, ..., 360° - res; a limited FoV has columns from
    -fov/2 to +fov/2 inclusive. Rows run from ``elevation_min_deg`` to ``elevation_max_deg``
    inclusive.
    """
    res = config.azimuth_resolution_deg
    if config.fov_deg >= 360.0:
        w = max(1, int(round(360.0 / res)))
        az = np.arange(w) * res
    else:
        w = int(math.floor(config.fov_deg / res + TOL.grid_steps)) + 1
        az = -config.fov_deg / 2 + np.arange(w) * res
    span = config.elevation_max_deg - config.elevation_min_deg
    h = int(math.floor(span / config.elevation_resolution_deg + TOL.grid_steps)) + 1
    el = config.elevation_min_deg + np.arange(h) * config.elevation_resolution_deg
    return np.radians(az), np.radians(el)


def sensor_directions(
    azimuths: NDArray[np.float64], elevations: NDArray[np.float64], heading: float = 0.0
) -> NDArray[np.float64]:
    """(h, w, 3) float64 unit directions in the world frame for a sensor with ``heading``
    (frozen)."""
    return DirectionGrid(azimuths, elevations)(heading)


class DirectionGrid:
    """The directions of one ray grid for any heading: (cos e, cos e, sin e) of the row
    times (cos a, sin a, 1) of the column and heading, one contiguous multiply (each
    component is a single product)."""

    def __init__(self, azimuths: NDArray[np.float64], elevations: NDArray[np.float64]) -> None:
        self.azimuths = np.asarray(azimuths, dtype=np.float64)
        e = np.asarray(elevations, dtype=np.float64)
        h, w = e.size, self.azimuths.size
        self.row_cos, self.row_sin = np.cos(e), np.sin(e)
        """Per row, the factor of the horizontal components and the z component (exact)."""
        rows = np.empty((h, w, 3))
        rows[..., 0] = rows[..., 1] = self.row_cos[:, None]
        rows[..., 2] = self.row_sin[:, None]
        self._rows = rows.reshape(h, 3 * w)
        self._cols = np.ones((w, 3))
        self.column_cos, self.column_sin = self._cols[:, 0], self._cols[:, 1]
        """cos and sin of each column's world azimuth at the last heading asked for."""

    def __call__(self, heading: float) -> NDArray[np.float64]:
        """(h, w, 3) float64 directions for ``heading`` (rad), frozen: shared by every scan
        of this heading."""
        a = self.azimuths + heading
        np.cos(a, out=self._cols[:, 0])
        np.sin(a, out=self._cols[:, 1])
        self.column_cos, self.column_sin = self._cols[:, 0], self._cols[:, 1]
        h = self._rows.shape[0]
        out = np.empty((h, self.azimuths.size, 3))
        np.multiply(self._rows, self._cols.reshape(1, -1), out=out.reshape(h, -1))
        out.flags.writeable = False
        return out


class GroupLayout:
    """Where each column group's rays sit in the laser's group-major buffers.

    Group ``k`` (columns ``c0:c1``) holds its ``h * (c1 - c0)`` rays row by row, at ray
    offset ``h * c0``: the order in which the image's block ``[:, c0:c1]`` flattens. Moving
    between the image and a buffer copies each (row, group) run of columns as one opaque
    record, one call per run of equally wide groups (``np.array_split`` makes at most two).
    """

    def __init__(self, h: int, groups: list[NDArray[np.int64]]) -> None:
        self.h = h
        self.w = int(groups[-1][-1]) + 1
        self.columns = [(int(c[0]), int(c[-1]) + 1) for c in groups]
        self.rays = [(h * c0, h * c1) for c0, c1 in self.columns]
        self.widths = np.array([c1 - c0 for c0, c1 in self.columns])
        self.runs: list[tuple[int, int, int, int]] = []  # (c0, c1, groups, width)
        for c0, c1 in self.columns:
            last = self.runs[-1] if self.runs else None
            if last is not None and last[3] == c1 - c0:
                self.runs[-1] = (last[0], c1, last[2] + 1, last[3])
            else:
                self.runs.append((c0, c1, 1, c1 - c0))

    def records(self, buffer: NDArray) -> list[tuple[int, int, np.dtype, NDArray]]:
        """Per run of ``buffer`` (h*w, ...) (group-major, kept by the caller): its span of
        an image row's values, the record dtype and the buffer's part as (h, groups)
        records, for :meth:`to_image` and :meth:`to_groups`."""
        h = self.h
        m = buffer.size // (h * self.w)  # values per ray: 1, or 3 for a direction
        flat = buffer.reshape(-1)
        out = []
        for c0, c1, n, width in self.runs:
            record = np.dtype((np.void, width * m * buffer.itemsize))
            grouped = flat[h * c0 * m : h * c1 * m].reshape(n, h, width * m).view(record)
            out.append((c0 * m, c1 * m, record, grouped.reshape(n, h).T))
        return out

    def to_image(self, records: list, image: NDArray) -> None:
        """Copy a buffer (its :meth:`records`) into ``image`` (h, w, ...), C-contiguous."""
        rows = image.reshape(self.h, -1)
        for lo, hi, record, grouped in records:
            np.copyto(rows[:, lo:hi].view(record), grouped)

    def to_groups(self, image: NDArray, records: list) -> None:
        """Copy ``image`` (h, w, ...), C-contiguous, into a buffer (its :meth:`records`)."""
        rows = image.reshape(self.h, -1)
        for lo, hi, record, grouped in records:
            np.copyto(grouped, rows[:, lo:hi].view(record))


def sector_may_meet(
    centre: NDArray[np.float64] | tuple[float, float, float],
    radius: float,
    azimuth_range: tuple[float, float],
    elevation_range: tuple[float, float],
) -> bool:
    """Whether a ray from the origin with a world azimuth in ``azimuth_range`` (rad, lo <= hi,
    any turn) and an elevation in ``elevation_range`` (rad) can meet the sphere of
    ``radius`` about ``centre`` (relative to the origin). Conservative: True whenever the
    sphere's cone of directions overlaps the sector (and when the origin is inside)."""
    return sector_band(centre, radius, azimuth_range, elevation_range) is not None


def sector_band(
    centre: NDArray[np.float64] | tuple[float, float, float],
    radius: float,
    azimuth_range: tuple[float, float],
    elevation_range: tuple[float, float],
) -> tuple[float, float] | None:
    """The elevations (lo, hi) (rad) within which a ray of the sector of
    :func:`sector_may_meet` can meet the sphere, or None if none can: a ray meets it only
    within the cone's half-angle of the centre's direction, and two directions are at least
    their difference in elevation apart. Conservative, as :func:`sector_may_meet`; the
    whole ``elevation_range`` when the origin is inside the sphere."""
    cx, cy, cz = float(centre[0]), float(centre[1]), float(centre[2])
    horizontal = math.hypot(cx, cy)
    dist = math.hypot(horizontal, cz)
    if dist <= radius * (1.0 + TOL.cone) + TOL.inside_sphere:
        return elevation_range
    rho = math.asin(radius / dist) + TOL.cone  # the cone's half-angle
    elev = math.atan2(cz, horizontal)
    e_lo, e_hi = elevation_range
    if elev - rho > e_hi or elev + rho < e_lo:
        return None
    band = (max(elev - rho, e_lo), min(elev + rho, e_hi))
    if abs(elev) + rho >= 0.5 * math.pi:
        return band  # the cone holds a pole: every azimuth
    spread = math.asin(min(1.0, math.sin(rho) / math.cos(elev)))
    lo, hi = azimuth_range
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    off = (math.atan2(cy, cx) - mid + math.pi) % (2.0 * math.pi) - math.pi
    return band if abs(off) <= half + spread else None
