"""The sweeping 3-D laser (thesis section 5.5.2: a 3-D sweeping laser range finder on the
tracker helicopter).

The laser owns the ray pattern, the sweep schedule and the noise model; the geometry
queries go to an injected :class:`~aerial_vantage.sensing.casters.RayCaster` (MuJoCo's
``mj_multiRay`` in :mod:`aerial_vantage.sim.raycast`, or any other backend), so this module
never touches MuJoCo state. The ray grid and its directions are :mod:`sweep`'s, the backend
protocols :mod:`casters`', the analytic ground plane :mod:`ground`'s.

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
from collections.abc import Callable
from time import perf_counter
from typing import Any

import numpy as np
from numpy.typing import NDArray

from aerial_vantage.config import LaserConfig
from aerial_vantage.sensing.casters import GroundPlane, RayCaster, SweepGrid, merge_moving
from aerial_vantage.sensing.ground import GroundCast
from aerial_vantage.sensing.scan import RangeScan
from aerial_vantage.sensing.sweep import DirectionGrid, GroupLayout, ray_grid, sector_band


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
        self._layout = layout = GroupLayout(h, self.groups)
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
        self._directions = DirectionGrid(self.azimuths, self.elevations)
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
        plane: GroundPlane | None = getattr(caster, "ground", None) if self._into else None
        self._ground = (
            None
            if plane is None
            else GroundCast(
                plane, self._directions.row_sin, self._directions.row_cos, layout.widths
            )
        )
        """The caster's ground plane, intersected by the laser (None: the caster casts it)."""
        # Per group, its columns' azimuth span (sensor frame), for the moving-body bound.
        self._group_azimuths = [
            (float(self.azimuths[c[0]]), float(self.azimuths[c[-1]])) for c in self.groups
        ]
        self._elevation_range = (float(self.elevations[0]), float(self.elevations[-1]))
        self._row_elevations = self.elevations.tolist()
        self._widths = self._layout.widths.tolist()
        # A deferring caster that can cast the groups as azimuth sectors: each group's
        # middle azimuth (sensor frame) and the widest group's half span.
        self._sectors_cast: Callable[..., Any] | None = getattr(caster, "cast_static_sectors", None)
        self._sectors: tuple[NDArray[np.float64], float] | None = None
        if self._defer and callable(self._sectors_cast):
            spans = np.array(self._group_azimuths)
            self._sectors = (spans.mean(axis=1), float(0.5 * (spans[:, 1] - spans[:, 0]).max()))
        # A deferring caster that can cast the whole grid at once: the grid's fixed parts.
        self._grid_cast: Callable[..., Any] | None = getattr(caster, "cast_static_grid", None)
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
                # noise can bring a hit beyond the range back in: then every ground hit counts
                self._ground.merge(
                    r, geom, self._group_origins, self._dirs, cfg.max_range, cfg.noise_sigma > 0
                )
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
        fields: dict[str, Any] = dict(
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
        the caster leaves it to :class:`~aerial_vantage.sensing.ground.GroundCast`; as
        azimuth sectors, when it is a :class:`SectorCaster`) and merge in the moving bodies'
        hits of the groups cast against them: per ray, as ``mj_multiRay`` decides, a hit
        replaces a farther one or a miss, and of two hits at the same distance the lower
        geom id stays."""
        ground = self._ground is None
        directions = self._all_group_directions()
        if self._sectors is not None and self._sectors_cast is not None:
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
            merge_moving(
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
        if self._grid_cast is None:
            return False
        grid = self._sweep_grid()
        if not self._grid_cast(
            self._group_origins, grid, r.reshape(-1), geom.reshape(-1), ground=self._ground is None
        ):
            return False
        self.rays_cast += r.size
        for k, i0, i1 in self._moving_groups:
            c0, c1 = self._layout.columns[k]
            band = slice(i0 * (c1 - c0), i1 * (c1 - c0))
            merge_moving(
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
