"""The sweeping 3-D laser (thesis section 5.5.2: a 3-D sweeping laser range finder on the
tracker helicopter).

The laser owns the ray pattern, the sweep schedule and the noise model; the geometry
queries go to an injected :class:`RayCaster` (MuJoCo's ``mj_multiRay`` in
:mod:`aerial_vantage.sim.raycast`, or any other backend), so this module never touches
MuJoCo state.

Sweeping: the image's columns are split into ``n_groups`` contiguous groups; group ``k`` is
cast from the pose the tracker has at the ``k``-th physics sub-step of the sweep period, so
a fast tracker sees a slightly skewed scan, as a real sweeping laser does. The sensor is
gimballed: only its heading (yaw) follows the body; rows stay at fixed world elevations.

Layout: the casts work on group-major buffers (group ``k``'s rays, row by row, contiguous),
so that each sub-step hands its rays to the backend and gets the hits back without a copy;
the sweep's end gathers them into the (h, w) image once.
"""

from __future__ import annotations

import bisect
import math
from time import perf_counter
from typing import NamedTuple, Protocol

import numpy as np
from numpy.typing import NDArray

from aerial_vantage.config import LaserConfig
from aerial_vantage.sensing.scan import RangeScan


class RayCaster(Protocol):
    """A ray-casting backend."""

    def cast(
        self, origin: NDArray[np.float64], directions: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.int32]]:
        """Cast unit ``directions`` (n, 3) from ``origin`` (3,).

        Returns
        -------
        dist : (n,) float64
            Distance (m) to the first hit, ``inf`` for a miss.
        geom : (n,) int32
            Id of the hit geom, -1 for a miss.
        """


_MIN_DOWN = 1e-15
"""A ray meets a :class:`GroundPlane` only if its z is at most minus this (MuJoCo's
mjMINVAL, as in its ray-plane test)."""


class GroundPlane(NamedTuple):
    """A horizontal plane facing up, z = ``z``, within ``half_x`` and ``half_y`` of
    (``x``, ``y``) (a half extent <= 0: unbounded): the ground, as a caster that leaves it
    to the laser describes it; ``geom`` is its geom id, below every other one cast."""

    x: float
    y: float
    z: float
    half_x: float
    half_y: float
    geom: int


class IntoCaster(RayCaster, Protocol):
    """A backend that can also write a cast into buffers it is given (optional): the laser
    then casts each group straight into its own arrays.

    The laser casts the moving bodies only for the column groups that can see them (if the
    caster bounds them, with ``moving_spheres`` as a :class:`BoundedCaster`). If the
    caster's ``static_fixed`` is true (the rest does not move), it casts them at each
    sub-step and the static city for every group at the end of the sweep, from each
    group's own origin: one burst of casts on warm caches. The ground it intersects
    analytically once per sweep, if the caster has a ``ground`` :class:`GroundPlane` (None
    otherwise)."""

    ground: GroundPlane | None

    def cast_into(
        self,
        origin: NDArray[np.float64],
        directions: NDArray[np.float64],
        dist: NDArray[np.float64],
        geom: NDArray[np.int32],
        *,
        static: bool = True,
        moving: bool = True,
        ground: bool = True,
    ) -> None:
        """Like :meth:`RayCaster.cast`, into the contiguous ``dist`` (n,) float64 and ``geom``
        (n,) int32, except that a miss's distance is negative (``geom`` -1 marks it too; a
        hit's distance is never NaN); ``origin`` (3,) and ``directions`` (n, 3) are
        contiguous float64. ``static=False`` leaves the static city out (the ground too),
        ``moving=False`` the moving bodies, ``ground=False`` the ground plane."""


class SectorCaster(IntoCaster, Protocol):
    """An :class:`IntoCaster` whose ``static_fixed`` city can also be cast for all the
    column groups of a sweep at once, given each group's azimuth sector (optional): the
    laser then calls it at the end of the sweep instead of ``cast_into`` per group, so
    that the backend can leave out of each group what lies outside its sector."""

    def cast_static_sectors(
        self,
        origins: NDArray[np.float64],
        directions: list[NDArray[np.float64]],
        dist: list[NDArray[np.float64]],
        geom: list[NDArray[np.int32]],
        azimuths: NDArray[np.float64],
        half_width: float,
        *,
        ground: bool = True,
    ) -> None:
        """``cast_into(origins[k], directions[k], dist[k], geom[k], moving=False,
        ground=ground)`` for each group k, whose rays all have a world azimuth within
        ``half_width`` (rad) of ``azimuths[k]``."""


class SweepGrid(NamedTuple):
    """The ray grid of one sweep, for a :class:`GridCaster`: the ray of row i and column j
    has the direction (row_cos[i] col_cos[j], row_cos[i] col_sin[j], row_sin[i]) and is cast
    from the origin of the column's group."""

    row_cos: NDArray[np.float64]
    """(h,) cos of each row's elevation, rows by increasing elevation."""
    row_sin: NDArray[np.float64]
    """(h,) sin of each row's elevation."""
    row_slope: NDArray[np.float64]
    """(h,) row_sin / row_cos (increasing)."""
    row_tables: NDArray[np.float64]
    """(2 h,) 1 / row_sin (inf at elevation 0), then 1 / row_cos."""
    col_cos: NDArray[np.float64]
    """(w,) cos of each column's world azimuth, this sweep."""
    col_sin: NDArray[np.float64]
    """(w,) sin of each column's world azimuth."""
    col_group: NDArray[np.intp]
    """(w,) the group of each column."""
    col_key: NDArray[np.float64]
    """(w,) 8 k + the column's azimuth relative to its group's middle, for group k (rad):
    increasing."""
    group_mid: NDArray[np.float64]
    """(groups,) world azimuth of each group's middle, this sweep (rad)."""
    half_width: float
    """Largest angle (rad) between a column's azimuth and its group's middle."""
    starts: NDArray[np.intp]
    """(groups,) first column of each group."""
    widths: NDArray[np.intp]
    """(groups,) columns of each group."""


class GridCaster(IntoCaster, Protocol):
    """An :class:`IntoCaster` whose ``static_fixed`` city can also be cast for a whole
    sweep's ray grid at once (optional): the laser then calls it at the end of the sweep,
    in place of :class:`SectorCaster` or per-group casts."""

    def cast_static_grid(
        self,
        origins: NDArray[np.float64],
        grid: SweepGrid,
        dist: NDArray[np.float64],
        geom: NDArray[np.int32],
        *,
        ground: bool = True,
    ) -> bool:
        """``cast_into(origins[k], directions of group k, ..., moving=False, ground=ground)``
        for every group k of ``grid``, into the flat (h*w,) images ``dist`` and ``geom``
        (row by row: ray (i, j) at i * w + j); a miss has geom -1 and a negative or
        infinite distance. Returns False, having cast nothing, to decline a sweep (the
        laser then casts it group by group)."""


class SplitCaster(RayCaster, Protocol):
    """A backend whose static part does not move: the laser casts the moving bodies at each
    sub-step and the whole static image once, at the end of the sweep, from each column's
    own origin (same result as casting everything per group; one call instead of many)."""

    def cast_static(
        self, origins: NDArray[np.float64], directions: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.int32]]:
        """Like :meth:`cast`, against the static geometry, with origins (3,) or (n, 3)."""

    def cast_dynamic(
        self, origin: NDArray[np.float64], directions: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.int32]]:
        """Like :meth:`cast`, against the moving bodies only."""


class BoundedCaster(Protocol):
    """A split or into backend that can also bound its moving bodies, so that the laser
    leaves them out of the sub-step casts of column groups none of them can be seen in
    (optional)."""

    def moving_spheres(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Centres (k, 3) (m, world frame) and radii (k,) of spheres that contain everything
        :meth:`SplitCaster.cast_dynamic` can hit (or, for an :class:`IntoCaster`, every
        moving body), now."""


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
    if dist <= radius * (1.0 + 1e-9) + 1e-12:
        return elevation_range
    rho = math.asin(radius / dist) + 1e-9  # the cone's half-angle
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


def merge_nearer(
    dist: NDArray[np.float64],
    geom: NDArray[np.int32],
    other_dist: NDArray[np.float64],
    other_geom: NDArray[np.int32],
) -> tuple[NDArray[np.float64], NDArray[np.int32]]:
    """Per ray, the nearer of two casts (in place in ``dist``, ``geom``, which are returned)."""
    nearer = other_dist < dist
    dist[nearer] = other_dist[nearer]
    geom[nearer] = other_geom[nearer]
    return dist, geom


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
        w = int(math.floor(config.fov_deg / res + 1e-9)) + 1
        az = -config.fov_deg / 2 + np.arange(w) * res
    span = config.elevation_max_deg - config.elevation_min_deg
    h = int(math.floor(span / config.elevation_resolution_deg + 1e-9)) + 1
    el = config.elevation_min_deg + np.arange(h) * config.elevation_resolution_deg
    return np.radians(az), np.radians(el)


def sensor_directions(
    azimuths: NDArray[np.float64], elevations: NDArray[np.float64], heading: float = 0.0
) -> NDArray[np.float64]:
    """(h, w, 3) float64 unit directions in the world frame for a sensor with ``heading``
    (frozen)."""
    return _DirectionGrid(azimuths, elevations)(heading)


class _DirectionGrid:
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


class _GroupLayout:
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


def _merge_moving(
    d: NDArray[np.float64],
    g: NDArray[np.int32],
    d_m: NDArray[np.float64],
    g_m: NDArray[np.int32],
) -> None:
    """Merge the moving bodies' hits ``d_m``, ``g_m`` (a miss's distance negative) into the
    static city's ``d``, ``g`` (a miss's distance negative or inf), in place, per ray as
    ``mj_multiRay`` decides: a hit replaces a farther one or a miss, and of two hits at the
    same distance the lower geom id stays."""
    use = d_m < d
    use |= d < 0  # a miss
    use |= (d_m == d) & (g_m < g)
    use &= d_m >= 0  # the moving bodies' hits only
    np.copyto(d, d_m, where=use)
    np.copyto(g, g_m, where=use)


class Laser:
    """Sweeping range sensor producing :class:`RangeScan`.

    Parameters
    ----------
    config : LaserConfig
        Pattern, limits and noise.
    caster : RayCaster
        Geometry backend.
    target_geoms : (k,) int
        Geom ids that belong to the target (the detector's segmentation).
    rng : numpy.random.Generator
        Source of range noise and dropouts.
    n_groups : int
        Number of column groups per sweep (one per physics sub-step).
    """

    def __init__(
        self,
        config: LaserConfig,
        caster: RayCaster,
        target_geoms: NDArray[np.int32],
        rng: np.random.Generator,
        n_groups: int = 1,
    ) -> None:
        self.config = config
        self.caster = caster
        self.target_geoms = np.asarray(target_geoms, dtype=np.int32)
        self.rng = rng
        self.azimuths, self.elevations = ray_grid(config)
        self.azimuths.flags.writeable = self.elevations.flags.writeable = False  # every scan's
        h, w = self.elevations.size, self.azimuths.size
        self._shape = (h, w)
        self.n_groups = max(1, min(int(n_groups), w)) if config.sweep else 1
        self.groups = np.array_split(np.arange(w), self.n_groups)
        self._layout = layout = _GroupLayout(h, self.groups)
        # The group-major buffers: directions of the current heading, and the latest hits.
        self._ray_dirs = np.empty((h * w, 3))
        self._ray_dist = np.full(h * w, np.inf)
        self._ray_geom = np.full(h * w, -1, dtype=np.int32)
        self._group_dirs = [self._ray_dirs[r0:r1] for r0, r1 in layout.rays]
        for d in self._group_dirs:
            d.flags.writeable = False  # a backend only reads them
        self._group_dist = [self._ray_dist[r0:r1] for r0, r1 in layout.rays]
        self._group_geom = [self._ray_geom[r0:r1] for r0, r1 in layout.rays]
        self._dirs_records = layout.records(self._ray_dirs)
        self._dist_records = layout.records(self._ray_dist)
        self._geom_records = layout.records(self._ray_geom)
        self._group_origins = np.zeros((self.n_groups, 3))
        self._group_times = np.zeros(self.n_groups)
        self._directions = _DirectionGrid(self.azimuths, self.elevations)
        self._heading = 0.0
        self._dirs = self._directions(0.0)
        layout.to_groups(self._dirs, self._dirs_records)
        self._dirs_fresh = np.ones(self.n_groups, dtype=bool)
        """Per group, whether its buffer holds the directions of the current heading."""
        # The target's geoms as a range lo..lo+span, and which ids inside it belong to it.
        ids = np.unique(self.target_geoms)
        ids = ids[ids >= 0]
        self._target_lo = np.int32(ids[0] if ids.size else 0)
        self._target_span = np.uint32(ids[-1] - ids[0] if ids.size else 0)
        self._target_table = np.zeros(int(self._target_span) + 1, dtype=bool)
        self._target_table[ids - self._target_lo] = True
        self._target_any = bool(ids.size)
        self._target_dense = bool(self._target_table.all())
        self._split = callable(getattr(caster, "cast_static", None)) and callable(
            getattr(caster, "cast_dynamic", None)
        )
        self._into = not self._split and callable(getattr(caster, "cast_into", None))
        self._defer = self._into and bool(getattr(caster, "static_fixed", False))
        if self._defer:  # the moving bodies' hits of the groups that can see them
            moving_dist, moving_geom = np.empty(h * w), np.empty(h * w, dtype=np.int32)
            self._moving_dist = [moving_dist[r0:r1] for r0, r1 in layout.rays]
            self._moving_geom = [moving_geom[r0:r1] for r0, r1 in layout.rays]
        self._spheres = getattr(caster, "moving_spheres", None)
        if not callable(self._spheres):
            self._spheres = None
        self._ground: GroundPlane | None = getattr(caster, "ground", None) if self._into else None
        if self._ground is not None:
            # Every ray of a row has the same z, sin(elevation), and a horizontal part no
            # longer than cos(elevation), whatever the heading; the rows that can meet the
            # ground from above come first.
            self._row_dz = self._directions.row_sin
            self._row_cos = np.abs(self._directions.row_cos)
            self._ground_rows = int(np.count_nonzero(self._row_dz <= -_MIN_DOWN))
        # Per group, its columns' azimuth span (sensor frame), for the moving-body bound.
        self._group_azimuths = [
            (float(self.azimuths[c[0]]), float(self.azimuths[c[-1]])) for c in self.groups
        ]
        self._elevation_range = (float(self.elevations[0]), float(self.elevations[-1]))
        self._row_elevations = self.elevations.tolist()
        self._widths = self._layout.widths.tolist()
        # A deferring caster that can cast the groups as azimuth sectors: each group's
        # middle azimuth (sensor frame) and the widest group's half span.
        self._sectors_cast = getattr(caster, "cast_static_sectors", None)
        self._sectors: tuple[NDArray[np.float64], float] | None = None
        if self._defer and callable(self._sectors_cast):
            spans = np.array(self._group_azimuths)
            self._sectors = (spans.mean(axis=1), float(0.5 * (spans[:, 1] - spans[:, 0]).max()))
        # A deferring caster that can cast the whole grid at once: the grid's fixed parts.
        self._grid_cast = getattr(caster, "cast_static_grid", None)
        self._grid: SweepGrid | None = None
        if not (self._defer and callable(self._grid_cast)):
            self._grid_cast = None
        else:
            self._grid_fixed, self._grid_mid = self._grid_parts()
        self.groups_skipped = 0
        """Column groups cast without the moving bodies, as none can be seen in them."""
        self._moving_groups: list[tuple[int, int, int]] = []
        """(group, first row, end row) of each group cast against the moving bodies."""
        self.rays_cast = 0
        self.sense_seconds = 0.0
        """Time (s) spent in the laser: the ray directions of each new heading, the casts
        and the sensor model (not the physics between sub-steps)."""

    @property
    def shape(self) -> tuple[int, int]:
        """(h, w) of the range image."""
        return self._shape

    def begin(self, heading: float) -> None:
        """Start a sweep with the sensor at ``heading`` (rad)."""
        t0 = perf_counter()
        if heading != self._heading:
            self._dirs = self._directions(heading)
            self._heading = heading
            self._dirs_fresh[:] = False  # copied into the group buffers when a cast needs them
            self._grid = None
        self.sense_seconds += perf_counter() - t0

    def cast_group(self, k: int, origin: NDArray[np.float64], time: float) -> None:
        """Cast the columns of group ``k`` from ``origin`` at ``time``."""
        t0 = perf_counter()
        origin = np.asarray(origin, dtype=np.float64)
        if self._defer:
            rows = self._group_moving_rows(k, origin)
            if rows is None:
                self.groups_skipped += 1
            else:  # the static city is cast in finish(), from this origin
                i0, i1 = rows
                wk = self._widths[k]
                r0, r1 = i0 * wk, i1 * wk
                self.caster.cast_into(  # type: ignore[attr-defined]
                    origin,
                    self._group_directions(k)[r0:r1],
                    self._moving_dist[k][r0:r1],
                    self._moving_geom[k][r0:r1],
                    static=False,
                    ground=False,
                )
                self._moving_groups.append((k, i0, i1))
        elif self._into:
            moving = self._group_may_see_moving(k, origin)
            self.groups_skipped += not moving
            dist, geom = self._group_dist[k], self._group_geom[k]
            self.caster.cast_into(  # type: ignore[attr-defined]
                origin,
                self._group_directions(k),
                dist,
                geom,
                moving=moving,
                ground=self._ground is None,
            )
            self.rays_cast += dist.size
        elif self._split and not self._group_may_see_moving(k, origin):
            self.groups_skipped += 1  # the static image alone will hold these columns
        else:
            if self._split:  # the static image is cast in finish(), from these origins
                dist, geom = self.caster.cast_dynamic(origin, self._group_directions(k))  # type: ignore[attr-defined]
                self._moving_groups.append((k, 0, self._shape[0]))
            else:
                dist, geom = self.caster.cast(origin, self._group_directions(k))
                self.rays_cast += dist.size
            self._group_dist[k][:] = dist
            self._group_geom[k][:] = geom
        self._group_origins[k] = origin
        self._group_times[k] = time
        self.sense_seconds += perf_counter() - t0

    def _group_directions(self, k: int) -> NDArray[np.float64]:
        """Group ``k``'s directions of the current heading, in its group-major buffer."""
        if not self._dirs_fresh[k]:
            (r0, r1), (c0, c1) = self._layout.rays[k], self._layout.columns[k]
            block = self._ray_dirs[r0:r1].reshape(self._shape[0], c1 - c0, 3)
            np.copyto(block, self._dirs[:, c0:c1])
            self._dirs_fresh[k] = True
        return self._group_dirs[k]

    def _all_group_directions(self) -> list[NDArray[np.float64]]:
        """Every group's directions of the current heading, in the group-major buffers."""
        if not self._dirs_fresh.all():
            self._layout.to_groups(self._dirs, self._dirs_records)
            self._dirs_fresh[:] = True
        return self._group_dirs

    def _group_moving_rows(self, k: int, origin: NDArray[np.float64]) -> tuple[int, int] | None:
        """The rows i0:i1 of group ``k`` whose rays may meet a moving body's bounding
        sphere (:func:`sector_band`), or None if none can (a caster without bounds: every
        row)."""
        if self._spheres is None:
            return 0, self._shape[0]
        centres, radii = self._spheres()
        lo, hi = self._group_azimuths[k]
        sector = (lo + self._heading, hi + self._heading)
        ox, oy, oz = origin.tolist()
        band = None
        spheres = zip(np.asarray(centres).tolist(), np.asarray(radii).tolist(), strict=True)
        for (cx, cy, cz), r in spheres:
            b = sector_band((cx - ox, cy - oy, cz - oz), r, sector, self._elevation_range)
            if b is not None:
                band = b if band is None else (min(band[0], b[0]), max(band[1], b[1]))
        if band is None:
            return None
        rows = self._row_elevations
        return bisect.bisect_left(rows, band[0]), bisect.bisect_right(rows, band[1])

    def _group_may_see_moving(self, k: int, origin: NDArray[np.float64]) -> bool:
        """False only if no ray of group ``k`` can meet a moving body's bounding sphere (a
        caster without bounds: always True)."""
        return self._group_moving_rows(k, origin) is not None

    def finish(self) -> RangeScan:
        """Apply the sensor model (limits, noise, dropouts) and return the scan."""
        t0 = perf_counter()
        cfg = self.config
        origins = self._group_origins.repeat(self._layout.widths, axis=0)
        if self._split:
            r, geom = self._static_image(origins)
        else:
            r = np.empty(self._shape)
            geom = np.empty(self._shape, dtype=np.int32)
            if not (self._grid_cast is not None and self._cast_grid(r, geom)):
                if self._defer:
                    self._cast_static()
                self._layout.to_image(self._dist_records, r)
                self._layout.to_image(self._geom_records, geom)
            if self._ground is not None:
                self._add_ground(r, geom)
        # Raw hits of an IntoCaster, without noise: a range ends non-finite exactly where
        # ``lost`` is set (no return, too near or dropped), as a hit's distance is a number.
        raw = self._into and cfg.noise_sigma <= 0
        if raw:
            # A miss (geom -1) and a hit beyond the range both end as no return (inf).
            lost = r > cfg.max_range
            lost |= geom < 0
            np.copyto(r, np.inf, where=lost)
        else:
            if self._into:
                np.copyto(r, np.inf, where=geom < 0)
            if cfg.noise_sigma > 0:
                # One draw per ray, used only on hits: the random stream does not depend on
                # how many far hits a backend happens to report beyond the range.
                noise = self.rng.normal(0.0, cfg.noise_sigma, size=r.shape)
                np.add(r, noise, out=r, where=np.isfinite(r))
            # A miss (inf) stays one and NaN compares False: only hits change.
            np.copyto(r, np.inf, where=r > cfg.max_range)
        near = r < cfg.min_range
        if near.any():
            np.copyto(r, np.nan, where=near)
        if cfg.dropout > 0:
            drop = self.rng.random(r.shape) < cfg.dropout
            np.copyto(r, np.nan, where=drop)
            if raw:
                lost |= drop
        if raw:
            lost |= near
        else:
            lost = np.isfinite(r)
            np.logical_not(lost, out=lost)
        np.copyto(geom, np.int32(-1), where=lost)
        fields = dict(
            origins=origins,
            directions=self._dirs,
            ranges=r,
            geom_ids=geom,
            target_mask=self._target_mask(geom),
            azimuths=self.azimuths,
            elevations=self.elevations,
            times=self._group_times.repeat(self._layout.widths),
            heading=self._heading,
            min_range=cfg.min_range,
            max_range=cfg.max_range,
            fov=min(math.radians(cfg.fov_deg), 2 * math.pi),
        )
        # Valid by construction (shapes, unit directions cos^2 + sin^2, ranges >= 0 or inf
        # or NaN, the grid's angles) once the poses it was cast from are finite.
        if math.isfinite(self._heading) and np.isfinite(self._group_origins).all():
            scan = RangeScan.trusted(**fields)
        else:
            scan = RangeScan(**fields)
            for a in (scan.origins, scan.ranges, scan.geom_ids, scan.target_mask, scan.times):
                a.flags.writeable = False
        self.sense_seconds += perf_counter() - t0
        return scan

    def _cast_static(self) -> None:
        """Cast the static city for every group from its origin (without the ground, when
        the caster leaves it to :meth:`_add_ground`; as azimuth sectors, when it is a
        :class:`SectorCaster`) and merge in the moving bodies' hits of the groups cast
        against them: per ray, as ``mj_multiRay`` decides, a hit replaces a farther one or
        a miss, and of two hits at the same distance the lower geom id stays."""
        ground = self._ground is None
        directions = self._all_group_directions()
        if self._sectors is not None:
            mid, half = self._sectors
            self._sectors_cast(
                self._group_origins,
                directions,
                self._group_dist,
                self._group_geom,
                mid + self._heading,
                half,
                ground=ground,
            )
        else:
            cast = self.caster.cast_into  # type: ignore[attr-defined]
            for k in range(self.n_groups):
                cast(
                    self._group_origins[k],
                    directions[k],
                    self._group_dist[k],
                    self._group_geom[k],
                    moving=False,
                    ground=ground,
                )
        self.rays_cast += self._ray_dist.size
        for k, i0, i1 in self._moving_groups:
            wk = self._widths[k]
            band = slice(i0 * wk, i1 * wk)
            _merge_moving(
                self._group_dist[k][band],
                self._group_geom[k][band],
                self._moving_dist[k][band],
                self._moving_geom[k][band],
            )
        self._moving_groups.clear()

    def _cast_grid(self, r: NDArray[np.float64], geom: NDArray[np.int32]) -> bool:
        """Cast the static city of the sweep into the images ``r``, ``geom`` (h, w) through
        the :class:`GridCaster` and merge in the moving bodies' hits, as
        :meth:`_cast_static` does; False (nothing cast) if the caster declines the sweep."""
        grid = self._sweep_grid()
        if not self._grid_cast(
            self._group_origins, grid, r.reshape(-1), geom.reshape(-1), ground=self._ground is None
        ):
            return False
        self.rays_cast += r.size
        for k, i0, i1 in self._moving_groups:
            c0, c1 = self._layout.columns[k]
            band = slice(i0 * (c1 - c0), i1 * (c1 - c0))
            _merge_moving(
                r[i0:i1, c0:c1],
                geom[i0:i1, c0:c1],
                self._moving_dist[k][band].reshape(i1 - i0, c1 - c0),
                self._moving_geom[k][band].reshape(i1 - i0, c1 - c0),
            )
        self._moving_groups.clear()
        return True

    def _grid_parts(self) -> tuple[dict, NDArray[np.float64]]:
        """The :class:`SweepGrid` fields that no heading changes, and each group's middle
        azimuth (sensor frame)."""
        d = self._directions
        row_cos, row_sin = d.row_cos.copy(), d.row_sin.copy()
        with np.errstate(divide="ignore"):
            tables = np.concatenate([1.0 / row_sin, 1.0 / row_cos])
        widths = self._layout.widths.astype(np.intp)
        starts = np.array([c0 for c0, _ in self._layout.columns], dtype=np.intp)
        col_group = np.repeat(np.arange(widths.size), widths)
        mid = np.array(self._group_azimuths).mean(axis=1)
        rel = self.azimuths - mid[col_group]
        fixed = dict(
            row_cos=row_cos,
            row_sin=row_sin,
            row_slope=row_sin / row_cos,
            row_tables=tables,
            col_group=col_group,
            col_key=8.0 * col_group + rel,
            half_width=float(np.abs(rel).max()),
            starts=starts,
            widths=widths,
        )
        return fixed, mid

    def _sweep_grid(self) -> SweepGrid:
        """The :class:`SweepGrid` of the current heading (kept until the heading changes)."""
        if self._grid is None:
            d = self._directions
            self._grid = SweepGrid(
                col_cos=d.column_cos.copy(),
                col_sin=d.column_sin.copy(),
                group_mid=self._grid_mid + self._heading,
                **self._grid_fixed,
            )
        return self._grid

    def _add_ground(self, r: NDArray[np.float64], geom: NDArray[np.int32]) -> None:
        """Merge the caster's ground plane into the raw image ``r``, ``geom`` (h, w) of a
        sweep cast without it (a miss's distance negative): the nearer hit wins, the ground
        on a tie (its id is the lowest, as in ``mj_multiRay``); distances exactly as
        MuJoCo's ray-plane test gives them, -(o_z - z) / d_z for d_z <= -1e-15 and a result
        >= 0, within the extent.

        A row's rays share d_z and a group's rays their origin, so the distances are a
        (rows, groups) table; only rows whose hits may leave the plane's extent within the
        range that matters are checked ray by ray. Without noise, a hit beyond the range
        ends as no return whatever it is, so rows whose ground lies beyond it are skipped.
        """
        g, n = self._ground, self._ground_rows
        if g is None or n == 0:
            return
        cfg = self.config
        exact = cfg.noise_sigma > 0  # noise can bring a hit beyond the range back in
        o = self._group_origins
        # d_z <= -1e-15 on these rows
        t = np.negative(o[:, 2] - g.z) / self._row_dz[:n, None]  # (n, groups)
        np.copyto(t, np.inf, where=t < 0)  # the plane is behind the sensor
        if not exact:
            # t grows row by row towards the horizon: keep the rows that reach the ground
            n = int(np.count_nonzero(t.min(axis=1) <= cfg.max_range))
            if n == 0:
                return
            t = t[:n]
        tg = t.repeat(self._layout.widths, axis=1)  # (n, w)
        if (g.half_x > 0 or g.half_y > 0) and (exact or not self._within(g, cfg.max_range)):
            # |hit - plane centre| per axis is at most |o - c| + t cos(e): inside for sure?
            reach = t * self._row_cos[:n, None]
            reach *= 1.0 + 1e-12
            sure = np.ones(t.shape, dtype=bool)
            for c, half, axis in ((g.x, g.half_x, 0), (g.y, g.half_y, 1)):
                if half > 0:
                    sure &= np.abs(o[:, axis] - c) + reach <= half
            unsure = ~sure & (np.isfinite(t) if exact else t <= cfg.max_range)
            if unsure.any():
                self._ground_extent(tg, np.flatnonzero(unsure.any(axis=1)))
        # The ground wins a tie (it has the lowest id) and where the cast found nothing.
        head = r[:n]
        use = tg <= head
        use |= head < 0
        np.copyto(head, tg, where=use)
        np.copyto(geom[:n], np.int32(g.geom), where=use)

    def _within(self, g: GroundPlane, reach: float) -> bool:
        """Whether every ray of this sweep meets the plane ``g`` inside its extent when it
        meets it within ``reach`` (m): every group's origin lies ``reach`` inside it."""
        lo, hi = self._group_origins.min(axis=0).tolist(), self._group_origins.max(axis=0).tolist()
        reach *= 1.0 + 1e-12
        for c, half, axis in ((g.x, g.half_x, 0), (g.y, g.half_y, 1)):
            if half > 0 and not (c - half <= lo[axis] - reach and hi[axis] + reach <= c + half):
                return False
        return True

    def _ground_extent(self, tg: NDArray[np.float64], rows: NDArray[np.intp]) -> None:
        """Set ``tg`` (ground distances of the first rows, (n, w)) to inf on ``rows`` where
        the hit falls outside the plane's extent (MuJoCo's test, ray by ray)."""
        g = self._ground
        origins = self._group_origins.repeat(self._layout.widths, axis=0)  # (w, 3)
        t = tg[rows]
        d = self._dirs[rows]
        out = np.zeros(t.shape, dtype=bool)
        with np.errstate(invalid="ignore"):
            for c, half, axis in ((g.x, g.half_x, 0), (g.y, g.half_y, 1)):
                if half > 0:
                    out |= np.abs((origins[:, axis] - c) + t * d[..., axis]) > half
        t[out] = np.inf
        tg[rows] = t

    def _target_mask(self, geom: NDArray[np.int32]) -> NDArray[np.bool_]:
        """(h, w) bool: where ``geom`` is one of the target's geoms. Ids below the range's
        start (-1 included) wrap to huge unsigned offsets, so one comparison bounds both
        ends; a target whose ids leave gaps looks its few in-range rays up."""
        if not self._target_any:
            return np.zeros(geom.shape, dtype=bool)
        offset = (geom - self._target_lo).view(np.uint32)
        mask = offset <= self._target_span
        if not self._target_dense:
            idx = np.flatnonzero(mask)
            mask.flat[idx] = self._target_table[offset.flat[idx]]
        return mask

    def _static_image(
        self, origins: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.int32]]:
        """The static image (h, w) cast in one call, each ray from its column's origin,
        merged with the moving bodies cast during the sweep (the nearer hit wins)."""
        h, w = self._shape
        rays = np.broadcast_to(origins[None], (h, w, 3)).reshape(-1, 3)
        s_dist, s_geom = self.caster.cast_static(rays, self._dirs.reshape(-1, 3))  # type: ignore[attr-defined]
        dist = np.empty((h, w))
        geom = np.empty((h, w), dtype=np.int32)
        np.copyto(dist, s_dist.reshape(h, w))
        np.copyto(geom, s_geom.reshape(h, w))
        # Only the groups cast against the moving bodies can hold a nearer moving hit.
        for k, _, _ in self._moving_groups:
            c0, c1 = self._layout.columns[k]
            moving = self._group_dist[k].reshape(h, c1 - c0)
            nearer = moving < dist[:, c0:c1]
            np.copyto(dist[:, c0:c1], moving, where=nearer)
            np.copyto(geom[:, c0:c1], self._group_geom[k].reshape(h, c1 - c0), where=nearer)
        self._moving_groups.clear()
        self.rays_cast += h * w
        return dist, geom

    def sweep(self, origin: NDArray[np.float64], heading: float, time: float) -> RangeScan:
        """A whole sweep from one pose (all groups at once)."""
        self.begin(heading)
        for k in range(self.n_groups):
            self.cast_group(k, origin, time)
        return self.finish()
