"""Stage 1 of perception: the scan's rays, classified once (thesis 3.8, 5.5.2).

Every later stage -- the range discontinuities, the range surface, the obstacle points and
the planar slice -- reads the classes from the one :class:`Rays` made here, never from the
scan again.

Classes
-------
hit
    A finite range on anything but the target: an obstacle return.
no return
    ``inf`` on anything but the target: nothing within D_max (the range surface).
unknown
    Everything else: ``NaN`` dropouts and the target's own rays. The target is transparent
    to the occlusion tests (section 3.8 finds occlusions of the obstacles, not of the
    target), and a dropout is no measurement.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from aerial_vantage.numerics import TOL
from aerial_vantage.sensing.scan import RangeScan


@dataclass(frozen=True, eq=False)
class Rays:
    """A scan and the class of each of its rays (the hand-off between perception's stages).

    Attributes
    ----------
    scan : RangeScan
        The validated scan.
    ranges : (h, w) float64
        Its ranges (m).
    hit, no_return, unknown : (h, w) bool
        The classes of the module docstring (one of them per ray).
    target : (h, w) bool
        The target's rays (all unknown).
    wraps : bool
        True when the azimuth columns close the full circle (column w-1 borders column 0).
    """

    scan: RangeScan
    ranges: NDArray[np.float64]
    hit: NDArray[np.bool_]
    no_return: NDArray[np.bool_]
    unknown: NDArray[np.bool_]
    target: NDArray[np.bool_]
    wraps: bool

    @property
    def shape(self) -> tuple[int, int]:
        """(h, w): elevation rows by azimuth columns."""
        return self.ranges.shape

    def row(self, i: int) -> Rays:
        """The one-row scan of elevation row ``i`` with its rays' classes (the planar slice
        of chapter 3)."""
        scan, sl = self.scan, slice(i, i + 1)
        ring = RangeScan(
            origins=scan.origins,
            directions=scan.directions[sl],
            ranges=scan.ranges[sl],
            geom_ids=scan.geom_ids[sl],
            target_mask=scan.target_mask[sl],
            azimuths=scan.azimuths,
            elevations=scan.elevations[sl],
            times=scan.times,
            heading=scan.heading,
            min_range=scan.min_range,
            max_range=scan.max_range,
            fov=scan.fov,
        )
        return Rays(
            ring,
            self.ranges[sl],
            self.hit[sl],
            self.no_return[sl],
            self.unknown[sl],
            self.target[sl],
            self.wraps,  # the same columns
        )


def classify(scan: RangeScan) -> Rays:
    """The :class:`Rays` of a validated ``scan``: each ray a hit, a no return or unknown."""
    r = np.asarray(scan.ranges, dtype=np.float64)
    target = np.asarray(scan.target_mask, dtype=bool)
    other = ~target
    hit = np.isfinite(r)
    hit &= other
    no_return = r == np.inf
    no_return &= other
    unknown = hit | no_return
    np.logical_not(unknown, out=unknown)
    return Rays(scan, r, hit, no_return, unknown, target, wraps_around(scan))


def wraps_around(scan: RangeScan) -> bool:
    """True when the scan's azimuth columns close the circle (column w-1 borders column 0).

    The FoV must be 2*pi (within ``TOL.seam``) and the angle from the last column back to
    the first must be one (mean) azimuth step, within half a step.
    """
    az = np.asarray(scan.azimuths, dtype=np.float64)
    if az.size < 3 or scan.fov < 2.0 * np.pi - TOL.seam:
        return False
    span = float(az[-1]) - float(az[0])
    step = span / (az.size - 1)
    closing = 2.0 * np.pi - span
    return step > 0 and abs(closing - step) < 0.5 * step
