"""The RangeScan: one sweep of the tracker's laser, the only thing perception reads.

Layout: a range image of ``h`` elevation rows (low to high) by ``w`` azimuth columns
(counter-clockwise from the sensor heading, seen from above). Directions are unit vectors in
the world frame. Ranges are metres along the direction from that ray's origin; a ray with no
return within ``max_range`` has range ``inf``; a dropout (no usable measurement, or a hit
nearer than ``min_range``) has range ``NaN``. Because the laser sweeps, each column carries
its own origin (the sensor position at the moment it was cast).
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace

import numpy as np
from numpy.typing import NDArray

from aerial_vantage.numerics import TOL

_ONES3 = np.ones(3)

_ARRAYS = (
    "origins",
    "directions",
    "ranges",
    "geom_ids",
    "target_mask",
    "azimuths",
    "elevations",
    "times",
)
"""The array fields of a :class:`RangeScan`."""


def _check_directions(d: NDArray[np.float64]) -> None:
    """``ValueError`` unless every row of ``d`` (..., 3) is a finite unit vector."""
    f = np.asarray(d).reshape(-1, 3)
    sq = (f * f) @ _ONES3  # |d|^2, a BLAS reduction (faster than an einsum here)
    sq -= 1.0
    worst = max(float(sq.max()), -float(sq.min()))  # max/min propagate NaN
    if not np.isfinite(worst):
        raise ValueError("RangeScan.directions must be finite unit vectors (found NaN/inf)")
    if worst > TOL.unit_direction:
        raise ValueError("RangeScan.directions must be unit vectors")


@dataclass(frozen=True, eq=False)
class RangeScan:
    """One laser sweep.

    Attributes
    ----------
    origins : (w, 3) float64
        Sensor position (m, world frame) when each column was cast.
    directions : (h, w, 3) float64
        Unit ray directions in the world frame.
    ranges : (h, w) float64
        Range (m); ``inf`` = no return within ``max_range``; ``NaN`` = dropout.
    geom_ids : (h, w) int32
        MuJoCo geom id of the hit, -1 where there is none (kept for debugging and
        recording; perception does not interpret it).
    target_mask : (h, w) bool
        True where the ray hit one of the target's geoms (the detector's segmentation).
    azimuths : (w,) float64
        Column azimuths (rad) relative to ``heading``.
    elevations : (h,) float64
        Row elevations (rad), increasing.
    times : (w,) float64
        Time (s) at which each column was cast.
    heading : float
        Sensor heading (rad, world yaw) at the start of the sweep.
    min_range, max_range : float
        Sensor limits (m).
    fov : float
        Horizontal field of view (rad), centred on ``heading``; ``2*pi`` = omnidirectional.
    validated : bool
        Set only by :meth:`trusted`, for a scan valid by construction (the laser's): its
        arrays are read-only, so it stays as it was made, and perception does not check it
        again. Not an argument: a scan made any other way, one derived from a trusted scan
        by ``dataclasses.replace`` included, is checked.
    """

    origins: NDArray[np.float64]
    directions: NDArray[np.float64]
    ranges: NDArray[np.float64]
    geom_ids: NDArray[np.int32]
    target_mask: NDArray[np.bool_]
    azimuths: NDArray[np.float64]
    elevations: NDArray[np.float64]
    times: NDArray[np.float64]
    heading: float = 0.0
    min_range: float = 0.3
    max_range: float = 60.0
    fov: float = 2.0 * np.pi
    validated: bool = field(default=False, init=False, repr=False, compare=False)

    @classmethod
    def trusted(cls, **fields: object) -> RangeScan:
        """A scan its maker guarantees valid (shapes, unit directions, ranges non-negative,
        inf or NaN, increasing angles, finite origins): its arrays are made read-only and it
        is marked ``validated``, so that perception skips its checks."""
        scan = cls(**fields)  # type: ignore[arg-type]
        for name in _ARRAYS:
            np.asarray(getattr(scan, name)).flags.writeable = False
        object.__setattr__(scan, "validated", True)
        return scan

    def __getstate__(self) -> dict[str, object]:
        # A copy or an unpickled scan owns new (writeable) arrays: it is checked again.
        return {**self.__dict__, "validated": False}

    def relabelled(self, target_mask: NDArray[np.bool_]) -> RangeScan:
        """This sweep with the target's rays as a detector labelled them, ``target_mask``
        (h, w) bool, and without the geom labels (``geom_ids`` all -1: they are ground truth,
        which the scan handed to perception then no longer carries). A trusted scan stays
        trusted (only its labels changed); ``ValueError`` for a mask of another shape or
        dtype."""
        mask = np.asarray(target_mask)
        if mask.shape != self.ranges.shape or mask.dtype != np.bool_:
            raise ValueError(
                f"RangeScan.relabelled: target_mask must be a bool array of shape "
                f"{self.ranges.shape}, got {mask.dtype} {mask.shape}"
            )
        target: NDArray[np.bool_] = mask.copy()
        geom_ids: NDArray[np.int32] = np.full(self.shape, -1, dtype=np.int32)
        if not self.validated:
            return replace(self, target_mask=target, geom_ids=geom_ids)
        values = {f.name: getattr(self, f.name) for f in fields(self) if f.init}
        return RangeScan.trusted(**{**values, "target_mask": target, "geom_ids": geom_ids})

    @property
    def shape(self) -> tuple[int, int]:
        """(h, w): elevation rows by azimuth columns."""
        return self.ranges.shape

    @property
    def origin(self) -> NDArray[np.float64]:
        """(3,) float64: the sensor position at the end of the sweep (the latest origin)."""
        return self.origins[-1]

    def hit_points(self) -> NDArray[np.float64]:
        """(h, w, 3) float64: hit points in the world frame, NaN where there is no return."""
        r = np.where(np.isfinite(self.ranges), self.ranges, np.nan)
        return self.origins[None, :, :] + r[..., None] * self.directions

    def points_at(self, mask: NDArray[np.bool_]) -> NDArray[np.float64]:
        """(k, 3) float64: the hit points of the rays where ``mask`` (h, w) is True, in
        row-major order -- ``hit_points()[mask]`` without the points of the other rays (NaN
        for a ray without a finite range)."""
        flat = np.asarray(mask, dtype=bool).ravel().nonzero()[0]
        w = self.ranges.shape[1]
        p = np.asarray(self.ranges, dtype=np.float64).ravel().take(flat)
        np.putmask(p, ~np.isfinite(p), np.nan)
        p = p[:, None] * np.asarray(self.directions, dtype=np.float64).reshape(-1, 3).take(
            flat, axis=0
        )
        return np.asarray(self.origins, dtype=np.float64).take(flat % w, axis=0) + p

    def validate(self) -> RangeScan:
        """Check shapes, dtypes and values; raise ``ValueError`` naming the bad field."""
        h, w = np.shape(self.ranges) if np.ndim(self.ranges) == 2 else (-1, -1)
        if h < 0:
            raise ValueError(
                f"RangeScan.ranges must be 2-D (h, w), got shape {np.shape(self.ranges)}"
            )
        expected = {
            "origins": (w, 3),
            "directions": (h, w, 3),
            "geom_ids": (h, w),
            "target_mask": (h, w),
            "azimuths": (w,),
            "elevations": (h,),
            "times": (w,),
        }
        for name, shp in expected.items():
            got = np.shape(getattr(self, name))
            if got != shp:
                raise ValueError(f"RangeScan.{name} must have shape {shp}, got {got}")
        if h * w:
            # |d|^2 - 1 is NaN for non-finite directions, so one reduction checks both.
            _check_directions(self.directions)
        if not np.all(np.isfinite(self.origins)):
            raise ValueError("RangeScan.origins must be finite")
        if np.any(self.ranges < 0):  # NaN and inf compare False: only real negatives fail
            raise ValueError(
                "RangeScan.ranges must be non-negative (inf = no return, NaN = dropout)"
            )
        if not (0 <= self.min_range < self.max_range):
            raise ValueError(
                "RangeScan needs 0 <= min_range < max_range, "
                f"got {self.min_range}, {self.max_range}"
            )
        return self
