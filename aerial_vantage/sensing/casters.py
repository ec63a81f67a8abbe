"""The ray-casting backends the laser drives, as protocols (thesis 5.5.2: the 3-D sweeping
laser; the geometry behind it is the backend's).

A backend is at least a :class:`RayCaster`; the optional protocols let the laser hand it more
of a sweep at once: :class:`IntoCaster` (casts into the laser's buffers, with the moving
bodies and the static city apart), :class:`SectorCaster` and :class:`GridCaster` (the static
city of a whole sweep in one call), :class:`SplitCaster` (a static image and the moving
bodies) and :class:`BoundedCaster` (bounds of the moving bodies, so that column groups that
cannot see them skip them). :func:`merge_nearer` and :func:`merge_moving` combine two casts
of the same rays as ``mj_multiRay`` would.
"""

from __future__ import annotations

from typing import NamedTuple, Protocol

import numpy as np
from numpy.typing import NDArray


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


def merge_moving(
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
