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
"""

from __future__ import annotations

import math
from time import perf_counter
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from aerial_vantage.config import LaserConfig
from aerial_vantage.sensing.scan import RangeScan, mark_directions_checked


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
    """A split backend that can also bound its moving bodies, so that the laser skips the
    sub-step casts of column groups none of them can be seen in (optional)."""

    def moving_spheres(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Centres (k, 3) (m, world frame) and radii (k,) of spheres that contain everything
        :meth:`SplitCaster.cast_dynamic` can hit, now."""


def sector_may_meet(
    centre: NDArray[np.float64],
    radius: float,
    azimuth_range: tuple[float, float],
    elevation_range: tuple[float, float],
) -> bool:
    """Whether a ray from the origin with a world azimuth in ``azimuth_range`` (rad, lo <= hi,
    any turn) and an elevation in ``elevation_range`` (rad) can meet the sphere of
    ``radius`` about ``centre`` (relative to the origin). Conservative: True whenever the
    sphere's cone of directions overlaps the sector (and when the origin is inside)."""
    cx, cy, cz = float(centre[0]), float(centre[1]), float(centre[2])
    horizontal = math.hypot(cx, cy)
    dist = math.hypot(horizontal, cz)
    if dist <= radius * (1.0 + 1e-9) + 1e-12:
        return True
    rho = math.asin(radius / dist) + 1e-9  # the cone's half-angle
    elev = math.atan2(cz, horizontal)
    if elev - rho > elevation_range[1] or elev + rho < elevation_range[0]:
        return False
    if abs(elev) + rho >= 0.5 * math.pi:
        return True  # the cone holds a pole: every azimuth
    spread = math.asin(min(1.0, math.sin(rho) / math.cos(elev)))
    lo, hi = azimuth_range
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    off = (math.atan2(cy, cx) - mid + math.pi) % (2.0 * math.pi) - math.pi
    return abs(off) <= half + spread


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
    """(h, w, 3) float64 unit directions in the world frame for a sensor with ``heading``."""
    a = np.asarray(azimuths, dtype=np.float64) + heading
    e = np.asarray(elevations, dtype=np.float64)
    ce = np.cos(e)[:, None]
    out = np.empty((e.size, a.size, 3))
    np.multiply(ce, np.cos(a)[None, :], out=out[..., 0])
    np.multiply(ce, np.sin(a)[None, :], out=out[..., 1])
    out[..., 2] = np.sin(e)[:, None]
    out.flags.writeable = False  # shared by every scan of this heading
    if np.isfinite(a).all() and np.isfinite(e).all():
        mark_directions_checked(out)  # unit by construction: cos^2 + sin^2
    return out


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
        h, w = self.elevations.size, self.azimuths.size
        self.n_groups = max(1, min(int(n_groups), w)) if config.sweep else 1
        self.groups = np.array_split(np.arange(w), self.n_groups)
        self._dist = np.full((h, w), np.inf)
        self._geom = np.full((h, w), -1, dtype=np.int32)
        self._origins = np.zeros((w, 3))
        self._times = np.zeros(w)
        self._dirs = sensor_directions(self.azimuths, self.elevations)
        self._heading = 0.0
        # Geom id + 1 -> is a target geom (ids past the table clip to its last, False, entry).
        self._is_target = np.zeros(int(self.target_geoms.max(initial=-1)) + 3, dtype=bool)
        self._is_target[self.target_geoms + 1] = True
        self._split = callable(getattr(caster, "cast_static", None)) and callable(
            getattr(caster, "cast_dynamic", None)
        )
        self._spheres = getattr(caster, "moving_spheres", None) if self._split else None
        if not callable(self._spheres):
            self._spheres = None
        # Per group, its columns' azimuth span (sensor frame), for the moving-body bound.
        self._group_azimuths = [
            (float(self.azimuths[c[0]]), float(self.azimuths[c[-1]])) for c in self.groups
        ]
        self._elevation_range = (float(self.elevations[0]), float(self.elevations[-1]))
        self.groups_skipped = 0
        self._moving_columns: list[tuple[int, int]] = []
        self.rays_cast = 0
        self.sense_seconds = 0.0
        """Time (s) spent in the laser: the ray directions of each new heading, the casts
        and the sensor model (not the physics between sub-steps)."""

    @property
    def shape(self) -> tuple[int, int]:
        """(h, w) of the range image."""
        return self._dist.shape  # type: ignore[return-value]

    def begin(self, heading: float) -> None:
        """Start a sweep with the sensor at ``heading`` (rad)."""
        t0 = perf_counter()
        if heading != self._heading:
            self._dirs = sensor_directions(self.azimuths, self.elevations, heading)
            self._heading = heading
        self.sense_seconds += perf_counter() - t0

    def cast_group(self, k: int, origin: NDArray[np.float64], time: float) -> None:
        """Cast the columns of group ``k`` from ``origin`` at ``time``."""
        cols = self.groups[k]
        c0, c1 = int(cols[0]), int(cols[-1]) + 1
        t0 = perf_counter()
        origin = np.asarray(origin, dtype=np.float64)
        if self._split and not self._group_may_see_moving(k, origin):
            self._dist[:, c0:c1] = np.inf
            self._geom[:, c0:c1] = -1
            self.groups_skipped += 1
        else:
            dirs = np.ascontiguousarray(self._dirs[:, c0:c1].reshape(-1, 3))
            if self._split:  # the static image is cast in finish(), from these origins
                dist, geom = self.caster.cast_dynamic(origin, dirs)
                self._moving_columns.append((c0, c1))
            else:
                dist, geom = self.caster.cast(origin, dirs)
                self.rays_cast += dist.size
            h = self._dist.shape[0]
            self._dist[:, c0:c1] = dist.reshape(h, c1 - c0)
            self._geom[:, c0:c1] = geom.reshape(h, c1 - c0)
        self.sense_seconds += perf_counter() - t0
        self._origins[c0:c1] = origin
        self._times[c0:c1] = time

    def _group_may_see_moving(self, k: int, origin: NDArray[np.float64]) -> bool:
        """False only if no ray of group ``k`` can meet a moving body's bounding sphere (a
        caster without bounds: always True)."""
        if self._spheres is None:
            return True
        centres, radii = self._spheres()
        lo, hi = self._group_azimuths[k]
        sector = (lo + self._heading, hi + self._heading)
        return any(
            sector_may_meet(c - origin, float(r), sector, self._elevation_range)
            for c, r in zip(centres, radii, strict=True)
        )

    def finish(self) -> RangeScan:
        """Apply the sensor model (limits, noise, dropouts) and return the scan."""
        t0 = perf_counter()
        cfg = self.config
        if self._split:
            self._cast_static()
        r = self._dist.copy()
        if cfg.noise_sigma > 0:
            # One draw per ray, used only on hits: the random stream does not depend on how
            # many far hits a backend happens to report beyond the range.
            hit = np.isfinite(r)
            r[hit] += self.rng.normal(0.0, cfg.noise_sigma, size=r.shape)[hit]
        # A miss (inf) stays one and NaN compares False: only hits change.
        r[r > cfg.max_range] = np.inf
        r[r < cfg.min_range] = np.nan
        if cfg.dropout > 0:
            r[self.rng.random(r.shape) < cfg.dropout] = np.nan
        geom = np.where(np.isfinite(r), self._geom, np.int32(-1))
        target = self._is_target.take(geom + 1, mode="clip")
        self.sense_seconds += perf_counter() - t0
        return RangeScan(
            origins=self._origins.copy(),
            directions=self._dirs,
            ranges=r,
            geom_ids=geom,
            target_mask=target,
            azimuths=self.azimuths,
            elevations=self.elevations,
            times=self._times.copy(),
            heading=self._heading,
            min_range=cfg.min_range,
            max_range=cfg.max_range,
            fov=min(math.radians(cfg.fov_deg), 2 * math.pi),
        )

    def _cast_static(self) -> None:
        """The static image in one call, each ray from its column's origin, merged with the
        moving bodies cast during the sweep (the nearer hit wins)."""
        h, w = self._dist.shape
        origins = np.broadcast_to(self._origins[None], (h, w, 3)).reshape(-1, 3)
        dist, geom = self.caster.cast_static(origins, self._dirs.reshape(-1, 3))  # type: ignore[attr-defined]
        dist, geom = dist.reshape(h, w), geom.reshape(h, w)
        # Only the groups cast against the moving bodies can hold a nearer moving hit.
        for c0, c1 in self._moving_columns:
            moving = self._dist[:, c0:c1]
            nearer = moving < dist[:, c0:c1]
            np.copyto(dist[:, c0:c1], moving, where=nearer)
            np.copyto(geom[:, c0:c1], self._geom[:, c0:c1], where=nearer)
        self._moving_columns.clear()
        self.rays_cast += dist.size
        self._dist, self._geom = dist, geom

    def sweep(self, origin: NDArray[np.float64], heading: float, time: float) -> RangeScan:
        """A whole sweep from one pose (all groups at once)."""
        self.begin(heading)
        for k in range(self.n_groups):
            self.cast_group(k, origin, time)
        return self.finish()
