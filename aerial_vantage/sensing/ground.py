"""The ground plane, intersected analytically once per sweep (for a caster that leaves the
ground to the laser, :attr:`~aerial_vantage.sensing.casters.IntoCaster.ground`).

The ground is a horizontal plane z = const facing up: a ray meets it at t = -(o_z - z) / d_z,
so a row's rays (one d_z) from a group's origin (one o_z) share one distance. The laser merges
these distances into its image as MuJoCo's ray-plane test would decide them.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from aerial_vantage.numerics import TOL
from aerial_vantage.sensing.casters import GroundPlane

MIN_DOWN = 1e-15
"""A ray meets the ground only if its z is at most minus this (MuJoCo's mjMINVAL, as in its
ray-plane test)."""


class GroundCast:
    """The ground plane of a caster, for one laser's ray grid.

    Parameters
    ----------
    plane : GroundPlane
        The plane and its extent.
    row_sin, row_cos : (h,) float64
        sin and cos of each row's elevation: every ray of a row has the z component
        ``row_sin`` and a horizontal part no longer than ``|row_cos|``, whatever the heading.
    widths : (groups,) int
        Columns of each column group.
    """

    def __init__(
        self,
        plane: GroundPlane,
        row_sin: NDArray[np.float64],
        row_cos: NDArray[np.float64],
        widths: NDArray[np.intp],
    ) -> None:
        self.plane = plane
        self.row_dz = row_sin
        self.row_cos = np.abs(row_cos)
        self.widths = widths
        self.rows = int(np.count_nonzero(self.row_dz <= -MIN_DOWN))
        """The rows that can meet the ground from above (they come first)."""

    def merge(
        self,
        r: NDArray[np.float64],
        geom: NDArray[np.int32],
        o: NDArray[np.float64],
        dirs: NDArray[np.float64],
        max_range: float,
        exact: bool,
    ) -> None:
        """Merge the ground plane into the raw image ``r``, ``geom`` (h, w) of a sweep cast
        without it (a miss's distance negative), from the groups' origins ``o`` (groups, 3)
        along ``dirs`` (h, w, 3): the nearer hit wins, the ground on a tie (its id is the
        lowest, as in ``mj_multiRay``); distances exactly as MuJoCo's ray-plane test gives
        them, -(o_z - z) / d_z for d_z <= -MIN_DOWN and a result >= 0, within the extent.

        A row's rays share d_z and a group's rays their origin, so the distances are a
        (rows, groups) table; only rows whose hits may leave the plane's extent within the
        range that matters are checked ray by ray. Without noise, a hit beyond the range
        ends as no return whatever it is, so rows whose ground lies beyond it are skipped
        (unless ``exact``: with noise, a hit beyond the range can come back in).
        """
        g, n = self.plane, self.rows
        if n == 0:
            return
        # d_z <= -MIN_DOWN on these rows
        t = np.negative(o[:, 2] - g.z) / self.row_dz[:n, None]  # (n, groups)
        np.copyto(t, np.inf, where=t < 0)  # the plane is behind the sensor
        if not exact:
            # t grows row by row towards the horizon: keep the rows that reach the ground
            n = int(np.count_nonzero(t.min(axis=1) <= max_range))
            if n == 0:
                return
            t = t[:n]
        tg = t.repeat(self.widths, axis=1)  # (n, w)
        if (g.half_x > 0 or g.half_y > 0) and (exact or not self._within(o, max_range)):
            # |hit - plane centre| per axis is at most |o - c| + t cos(e): inside for sure?
            reach = t * self.row_cos[:n, None]
            reach *= 1.0 + TOL.reach
            sure = np.ones(t.shape, dtype=bool)
            for c, half, axis in ((g.x, g.half_x, 0), (g.y, g.half_y, 1)):
                if half > 0:
                    sure &= np.abs(o[:, axis] - c) + reach <= half
            unsure = ~sure & (np.isfinite(t) if exact else t <= max_range)
            if unsure.any():
                self._extent(tg, np.flatnonzero(unsure.any(axis=1)), o, dirs)
        # The ground wins a tie (it has the lowest id) and where the cast found nothing.
        head = r[:n]
        use = tg <= head
        use |= head < 0
        np.copyto(head, tg, where=use)
        np.copyto(geom[:n], np.int32(g.geom), where=use)

    def _within(self, o: NDArray[np.float64], reach: float) -> bool:
        """Whether every ray from the origins ``o`` (groups, 3) meets the plane inside its
        extent when it meets it within ``reach`` (m): every origin lies ``reach`` inside it."""
        g = self.plane
        lo, hi = o.min(axis=0).tolist(), o.max(axis=0).tolist()
        reach *= 1.0 + TOL.reach
        for c, half, axis in ((g.x, g.half_x, 0), (g.y, g.half_y, 1)):
            if half > 0 and not (c - half <= lo[axis] - reach and hi[axis] + reach <= c + half):
                return False
        return True

    def _extent(
        self,
        tg: NDArray[np.float64],
        rows: NDArray[np.intp],
        o: NDArray[np.float64],
        dirs: NDArray[np.float64],
    ) -> None:
        """Set ``tg`` (ground distances of the first rows, (n, w)) to inf on ``rows`` where
        the hit falls outside the plane's extent (MuJoCo's test, ray by ray)."""
        g = self.plane
        origins = o.repeat(self.widths, axis=0)  # (w, 3)
        t = tg[rows]
        d = dirs[rows]
        out = np.zeros(t.shape, dtype=bool)
        with np.errstate(invalid="ignore"):
            for c, half, axis in ((g.x, g.half_x, 0), (g.y, g.half_y, 1)):
                if half > 0:
                    out |= np.abs((origins[:, axis] - c) + t * d[..., axis]) > half
        t[out] = np.inf
        tg[rows] = t
