"""An analytic laser backend for a city of upright boxes, cast a column of the sweep at a time.

The laser's rays form a grid (:class:`~aerial_vantage.sensing.casters.SweepGrid`): the rays of
one column share an origin (their group's) and a world azimuth, so they all lie in one
vertical half-plane. An upright box -- a building, any yaw -- meets that half-plane, if at
all, in a rectangle: horizontal distances ``[s_a, s_b]`` along the column (the 2-D slab test
of the footprint) times the box's heights ``[z_a, z_b]`` relative to the origin. A ray of
elevation e meets the rectangle exactly when tan e lies between the slopes z / s of its
corners, and enters it at ``t = max(s_a / cos e, z-slab entry)``. So the sweep costs one 2-D
test per (column, box) pair whose footprint the column's azimuth can cross, and one distance
per (ray, box) the box covers, instead of one 3-D test per (ray, geom) as in
``mj_multiRay``. That pass is compiled (:mod:`~aerial_vantage.sensing.prism_kernel`).
Measured in ``urban_blocks`` episodes, the static city of a sweep costs 0.18 ms (0.66 as
NumPy array operations; MuJoCo's sector casts 1.90); a whole sweep at 99,856 buildings 0.99
ms (MuJoCo 12.6, Embree 5.6), as only the boxes near the sweep are gathered, from an
STRtree.

Symbols (per column j, box b, row i)
------------------------------------
o          : the column's origin (its group's), (3,) m
u_j        : (cos a_j, sin a_j), the column's horizontal direction (world azimuth a_j)
s_a, s_b   : where the line o + s u_j enters and leaves b's footprint (s_a clamped at 0), m
z_a, z_b   : b's bottom and top, relative to o's height, m
c_i, z_i   : cos e_i, sin e_i of row i; the ray is (c_i u_j, z_i), unit

The distances agree with MuJoCo's ray-box test to rounding (1e-13 m on the bundled worlds);
of two hits at the same distance (the coplanar roofs of overlapping boxes) the lower geom id
is reported, as MuJoCo does.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from aerial_vantage.sensing.casters import GroundPlane, IntoCaster, SweepGrid

TREE_MIN_BOXES = 256
"""From this many boxes a sweep first gathers the boxes near its origins from an STRtree of
their bounding squares (shapely), instead of testing every box's distance."""


class PrismBoxes(NamedTuple):
    """Upright boxes (structure of arrays, m boxes): each one's centre, horizontal axes,
    half sizes, bounding radius and geom id."""

    centre: NDArray[np.float64]
    """(m, 3) float64: centres (m, world frame)."""
    axes: NDArray[np.float64]
    """(m, 4) float64: (ux, uy, vx, vy), the world (x, y) of the box's own x and y axes."""
    half: NDArray[np.float64]
    """(m, 3) float64: half sizes along the box's axes (m)."""
    rbound: NDArray[np.float64]
    """(m,) float64: radius of a sphere about the centre that holds the box (m), as
    ``mj_multiRay`` culls by it."""
    geom: NDArray[np.int32]
    """(m,) int32: the geom id each box reports as its hit."""

    def __len__(self) -> int:
        return self.geom.shape[0]


def cast_prisms(
    boxes: PrismBoxes,
    origins: NDArray[np.float64],
    grid: SweepGrid,
    cutoff: float,
    dist: NDArray[np.float64],
    geom: NDArray[np.int32],
    near: NDArray[np.intp] | None = None,
) -> bool:
    """Cast the sweep ``grid`` against ``boxes``, group k from ``origins[k]``, into the flat
    images ``dist`` (h*w,) float64 and ``geom`` (h*w,) int32 (ray (i, j) at i * w + j): the
    nearest hit's distance and geom id, or inf and -1 for a miss.

    Like ``mj_multiRay`` with ``cutoff``, a box whose bounding sphere lies wholly beyond
    ``cutoff`` of an origin is left out of that group; nearer ones report every hit, also
    beyond the cutoff. ``near`` (positions in ``boxes``) restricts the search to those boxes
    (a superset of the ones within the cutoff). Every row's elevation must be within
    (-90, 90) deg.

    Returns False, the buffers undefined, if an origin lies inside (or on) a box, where
    ``mj_multiRay`` reports the box's far side.

    The pass itself is compiled (:func:`~aerial_vantage.sensing.prism_kernel.sweep`,
    numba): as NumPy array operations it cost several times more, mostly in laying out the
    few (ray, box) elements of each (column, box) pair.
    """
    if not len(boxes):
        dist.fill(np.inf)
        geom.fill(-1)
        return True
    centre, axes, half = boxes.centre, boxes.axes, boxes.half
    n_boxes = len(boxes) if near is None else near.size
    if near is not None:
        centre, axes, half = centre[near], axes[near], half[near]
        rbound, ids = boxes.rbound[near], boxes.geom[near]
    else:
        rbound, ids = boxes.rbound, boxes.geom
    # The nearest hit per ray and its box as one int64 key: t >= 0, whose bits order as
    # integers as the numbers do, with its lowest bits replaced by the box's position
    # (sorted by geom id; all ones for a miss). This shortens t by less than 2**bits units
    # in its last place (1e-13 m at 60 m for 1,000 boxes), and of hits that close (the
    # coplanar roofs of overlapping boxes) the lowest geom id wins, as in MuJoCo.
    bits = (n_boxes + 1).bit_length()
    table = np.full((1 << bits), -1, dtype=np.int32)
    table[:n_boxes] = ids
    from aerial_vantage.sensing.prism_kernel import sweep

    return sweep(
        np.ascontiguousarray(centre),
        np.ascontiguousarray(axes),
        np.ascontiguousarray(half),
        np.ascontiguousarray(rbound),
        np.ascontiguousarray(origins, dtype=np.float64),
        grid.row_slope,
        grid.row_tables,
        grid.col_cos,
        grid.col_sin,
        grid.col_key,
        grid.group_mid,
        grid.half_width < 0.5 * math.pi,
        grid.starts,
        grid.widths,
        float(cutoff),
        bits,
        table,
        dist.view(np.int64),  # the keys are built in place in ``dist``
        geom,
    )


class PrismCity(NamedTuple):
    """Boxes and, from :data:`TREE_MIN_BOXES` of them on, an STRtree of their bounding
    squares (``shapely``) that gathers the boxes near a sweep; read-only, so that casters
    of the same city may share it."""

    boxes: PrismBoxes
    tree: Any
    """``shapely.STRtree`` of the boxes' bounding squares, or None (few boxes)."""


def prism_city(boxes: PrismBoxes) -> PrismCity:
    """The :class:`PrismCity` of ``boxes``."""
    if len(boxes) < TREE_MIN_BOXES:
        return PrismCity(boxes, None)
    import shapely

    c, r = boxes.centre, boxes.rbound
    return PrismCity(
        boxes, shapely.STRtree(shapely.box(c[:, 0] - r, c[:, 1] - r, c[:, 0] + r, c[:, 1] + r))
    )


class PrismCaster:
    """The laser backend of a static city of upright boxes: :func:`cast_prisms` for the
    static city of a whole sweep, ``inner`` (MuJoCo's rays) for the moving bodies and for
    any cast that is not a sweep's grid.

    Parameters
    ----------
    inner : IntoCaster
        A caster whose static city does not move (``static_fixed``) and whose ``ground`` the
        laser intersects itself; it casts everything else.
    city : callable
        Returns the :func:`prism_city` of every static geom ``inner`` casts but the ground;
        called at the first sweep (when the geoms' poses are known). Casters of the same
        city may share one.
    cutoff : float
        ``inner``'s cutoff (m): boxes whose bounding sphere lies beyond it are left out.
    """

    def __init__(
        self,
        inner: IntoCaster,
        city: Callable[[], PrismCity],
        cutoff: float = np.inf,
    ) -> None:
        if not getattr(inner, "static_fixed", False):
            raise ValueError("PrismCaster: the inner caster's static city may move")
        self.inner = inner
        self.static_fixed = True
        self.ground: GroundPlane | None = inner.ground
        self.cutoff = float(cutoff)
        self._city = city
        self._boxes: PrismBoxes | None = None
        self._tree: Any = None  # the city's STRtree, or None
        for name in ("moving_spheres", "cast_static_sectors"):  # optional, as inner has them
            method = getattr(inner, name, None)
            if callable(method):
                setattr(self, name, method)
        self.fallbacks = 0
        """Sweeps declined, for the laser to cast through ``inner`` (an origin inside a
        box, the ground asked for, a row looking straight up or down)."""

    @property
    def boxes(self) -> PrismBoxes:
        """The static boxes (built at the first use)."""
        if self._boxes is None:
            self._boxes, self._tree = self._city()
        return self._boxes

    @property
    def city(self) -> PrismCity:
        """The static boxes and their index (built at the first use)."""
        return PrismCity(self.boxes, self._tree)

    def cast(
        self, origin: NDArray[np.float64], directions: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.int32]]:
        """``inner.cast``: every geom, ray by ray."""
        return self.inner.cast(origin, directions)

    def cast_into(self, origin, directions, dist, geom, *, static=True, moving=True, ground=True):
        """``inner.cast_into`` (see :class:`~aerial_vantage.sensing.casters.IntoCaster`)."""
        self.inner.cast_into(
            origin, directions, dist, geom, static=static, moving=moving, ground=ground
        )

    def _near(self, origins: NDArray[np.float64]) -> NDArray[np.intp] | None:
        """Positions of the boxes whose bounding square comes within the cutoff of the
        origins' bounding box (None: test them all)."""
        if self._tree is None or not math.isfinite(self.cutoff):
            return None
        lo, hi = origins[:, :2].min(axis=0) - self.cutoff, origins[:, :2].max(axis=0) + self.cutoff
        import shapely

        return np.sort(self._tree.query(shapely.box(lo[0], lo[1], hi[0], hi[1])))

    def cast_static_grid(
        self,
        origins: NDArray[np.float64],
        grid: SweepGrid,
        dist: NDArray[np.float64],
        geom: NDArray[np.int32],
        *,
        ground: bool = True,
    ) -> bool:
        """The static city of a whole sweep by :func:`cast_prisms` (see
        :class:`~aerial_vantage.sensing.casters.GridCaster`); declined (False) when the ground
        is asked for, an origin lies inside a box or a row looks straight up or down: the
        laser then casts the sweep through ``inner``."""
        if not ground and grid.row_cos.min() > 0.0:
            near = self._near(origins)
            if cast_prisms(self.boxes, origins, grid, self.cutoff, dist, geom, near):
                return True
        self.fallbacks += 1
        return False


def segment_blocked(city: PrismCity, a: NDArray[np.float64], b: NDArray[np.float64]) -> bool:
    """Whether the segment ``a`` -> ``b`` (3,) meets a box of ``city`` before ``b``, as
    ``mj_ray`` from ``a`` towards ``b`` would report it: the first hit nearer than ``b``
    (from inside a box, its far side). The boxes whose bounding squares the segment's
    footprint crosses are gathered from the city's STRtree (every box without one); a slab
    test in each box's frame decides, box by box (they are a handful)."""
    ax, ay, az = (float(v) for v in a)
    dx, dy, dz = float(b[0]) - ax, float(b[1]) - ay, float(b[2]) - az
    length = math.sqrt(dx * dx + dy * dy + dz * dz)
    if length < 1e-12:
        return False
    boxes = city.boxes
    if city.tree is not None:
        import shapely

        line = shapely.linestrings([(ax, ay), (float(b[0]), float(b[1]))])
        idx = city.tree.query(line, predicate="intersects").tolist()
    else:
        idx = range(len(boxes))
    ux, uy, uz = dx / length, dy / length, dz / length
    centre, axes, half = boxes.centre, boxes.axes, boxes.half
    for i in idx:
        cx, cy, cz = centre[i].tolist()
        e_ux, e_uy, e_vx, e_vy = axes[i].tolist()
        px, py, pz = ax - cx, ay - cy, az - cz
        t_in, t_out = -math.inf, math.inf
        for p, u, h in (
            (px * e_ux + py * e_uy, ux * e_ux + uy * e_uy, float(half[i, 0])),
            (px * e_vx + py * e_vy, ux * e_vx + uy * e_vy, float(half[i, 1])),
            (pz, uz, float(half[i, 2])),
        ):
            if u == 0.0:
                if abs(p) > h:
                    t_in = math.inf  # parallel to the slab and outside it
                continue
            t1, t2 = (-h - p) / u, (h - p) / u
            t_in, t_out = max(t_in, min(t1, t2)), min(t_out, max(t1, t2))
        if t_in <= t_out and t_out >= 0.0 and (t_in if t_in >= 0.0 else t_out) < length:
            return True
    return False
