"""MuJoCo ray casting: the laser's default backend and the ground-truth line of sight."""

from __future__ import annotations

import itertools
import math

import mujoco
import numpy as np
from numpy.typing import NDArray

from aerial_vantage.sensing.casters import GroundPlane
from aerial_vantage.sensing.prism_caster import PrismBoxes

# Geom types as plain ints: an array compared with MuJoCo's enum objects is compared
# element by element in Python (0.1 s for 100,000 geoms).
_PLANE = int(mujoco.mjtGeom.mjGEOM_PLANE)
_HFIELD = int(mujoco.mjtGeom.mjGEOM_HFIELD)
_BOX = int(mujoco.mjtGeom.mjGEOM_BOX)


def geomgroup(*groups: int) -> NDArray[np.uint8]:
    """A MuJoCo geomgroup mask that includes exactly ``groups``."""
    mask = np.zeros(6, dtype=np.uint8)
    mask[list(groups)] = 1
    return mask


class MujocoRayCaster:
    """``mj_multiRay`` against the current MjData, excluding one body.

    ``cutoff`` only culls geoms whose bounding sphere is beyond it (it is not a maximum
    range; see NOTES on mj_multiRay): farther hits are the laser's to clip.

    Parts of the scene can be left out of :meth:`cast_into` when the caller handles them
    (the laser does; plain :meth:`cast` always casts everything):

    - the moving bodies: the bodies (other than ``exclude_body``) with geoms in
      ``moving_groups``, bounded by :meth:`moving_spheres`, for rays that cannot meet them
      (only if those groups hold no geom fixed to the world);
    - the static city (every other geom), to be cast at another moment, as it does not move;
    - the ground: when one of ``groups`` holds nothing but one horizontal plane of the
      world body, the first geom cast, :attr:`ground` describes it, for the caller to
      intersect analytically (:class:`~aerial_vantage.sensing.casters.GroundPlane`).

    :meth:`cast_static_sectors` casts the static city for many narrow azimuth sectors at
    once, each without the geoms it cannot meet (see there).
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        groups: NDArray[np.uint8],
        exclude_body: int = -1,
        cutoff: float = mujoco.mjMAXVAL,
        moving_groups: tuple[int, ...] = (),
    ) -> None:
        self.model = model
        self.data = data
        self.groups = np.asarray(groups, dtype=np.uint8)
        self.exclude_body = int(exclude_body)
        self.cutoff = float(cutoff)
        cast = _cast_geoms(model, self.groups, self.exclude_body)
        self.ground = _ground_plane(model, cast)
        """The plane :meth:`cast_into` leaves out when asked (``ground=False``), or None."""
        moving = [g for g in moving_groups if self.groups[g]]
        fixed = model.body_weldid[model.geom_bodyid[cast]] == 0
        moving_geom = np.isin(model.geom_group[cast], moving)
        if np.any(fixed & moving_geom):
            moving = []  # a group that also holds static geoms: no split
            moving_geom[:] = False
        self.static_fixed = bool(np.all(fixed | moving_geom))
        """Whether every geom cast but the moving bodies' is fixed to the world, so that
        ``cast_into(..., moving=False)`` may be called at any moment of a sweep."""
        geoms = cast[moving_geom]
        self._bodies = np.unique(model.geom_bodyid[geoms])
        self._xpos = data.xpos  # a view of MjData's body positions, updated in place
        b = self._bodies  # ids that run on are read as a view, cheaper than a gather
        if b.size and b[-1] - b[0] + 1 == b.size:
            self._rows: slice | NDArray[np.int64] = slice(int(b[0]), int(b[-1]) + 1)
        else:
            self._rows = b
        self._radii = np.array(
            [_reach(model, geoms[model.geom_bodyid[geoms] == b]) for b in self._bodies]
        )
        # The static geoms a sector cast may leave out: fixed to the world, neither a plane
        # nor a height field (mj_multiRay casts those whatever their group), moved for the
        # cast into a group no mask includes.
        spare = np.flatnonzero(self.groups == 0)
        self._spare_group = int(spare[-1]) if spare.size else None
        kind = model.geom_type[cast]
        self._sector_geoms = cast[fixed & ~moving_geom & (kind != _PLANE) & (kind != _HFIELD)]
        self.static_geoms = self._sector_geoms
        """Ids of the static geoms but planes and height fields (those of the city)."""
        self._footprints: _Footprints | None = None  # from the first sector cast's MjData
        self.sector_geoms_left_out = 0
        """Geoms left out of :meth:`cast_static_sectors` casts so far, summed over sectors."""
        # geomgroup masks by (static city cast, moving bodies cast, ground cast)
        ground_group = None if self.ground is None else int(model.geom_group[self.ground.geom])
        self._masks = {}
        for key in itertools.product((True, False), repeat=3):
            with_static, with_moving, with_ground = key
            mask = self.groups.copy() if with_static else np.zeros_like(self.groups)
            mask[moving] = self.groups[moving] if with_moving else 0
            if ground_group is not None:
                mask[ground_group] = with_ground and with_static
            self._masks[key] = mask

    def moving_spheres(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Centres (k, 3) (m, world frame) and radii (k,) of spheres holding every geom of
        the moving bodies, now (none without ``moving_groups``)."""
        return self._xpos[self._rows], self._radii

    def cast(
        self, origin: NDArray[np.float64], directions: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.int32]]:
        """Distances (n,) (inf = miss) and geom ids (n,) (-1 = miss) of unit ``directions``."""
        n = directions.shape[0]
        dist, geom = np.empty(n), np.empty(n, dtype=np.int32)
        self.cast_into(
            np.asarray(origin, dtype=np.float64),
            np.ascontiguousarray(directions, dtype=np.float64),
            dist,
            geom,
        )
        dist[geom < 0] = np.inf
        return dist, geom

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
        """:meth:`cast` into the contiguous ``dist`` (n,) float64 and ``geom`` (n,) int32,
        leaving a miss's distance as ``mj_multiRay`` reports it (-1); ``origin`` (3,) and
        ``directions`` (n, 3) must be contiguous float64. ``static=False`` leaves the static
        city out, ``moving=False`` the moving bodies, ``ground=False`` the :attr:`ground`
        plane."""
        mujoco.mj_multiRay(
            self.model,
            self.data,
            origin,
            directions.reshape(-1),
            self._masks[static, moving, ground],
            1,
            self.exclude_body,
            geom,
            dist,
            None,
            dist.shape[0],
            self.cutoff,
        )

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
        ground=ground)`` for every k, where every ray of ``directions[k]`` has a world
        azimuth (of its horizontal part) within ``half_width`` (rad) of ``azimuths[k]``;
        only for a caster whose static city does not move (:attr:`static_fixed`).

        The hits are the same, but each cast leaves out the static geoms whose footprint
        lies outside its sector as seen from its origin: a ray can only meet a geom whose
        footprint its horizontal part crosses. ``mj_multiRay`` bounds each geom by a box of
        azimuths and elevations from the origin, and one that straddles the -x direction
        (where the azimuth wraps) it tests against every ray; in a city, those are the
        buildings west of the tracker."""
        if not self.static_fixed:
            raise ValueError("cast_static_sectors: the caster's static city may move")
        if self._spare_group is None or not self._sector_geoms.size or half_width >= 0.5 * np.pi:
            for k, o in enumerate(origins):
                self.cast_into(o, directions[k], dist[k], geom[k], moving=False, ground=ground)
            return
        if self._footprints is None:
            self._footprints = _Footprints(self.model, self.data, self._sector_geoms)
        fp = self._footprints
        near, left_out = fp.outside(origins, azimuths, half_width, self.cutoff)
        self.sector_geoms_left_out += int(np.count_nonzero(left_out))
        ids, kept = fp.ids[near], fp.groups[near]
        rows = np.where(left_out, np.int32(self._spare_group), kept)
        groups = self.model.geom_group
        try:
            for k, o in enumerate(origins):
                groups[ids] = rows[k]
                self.cast_into(o, directions[k], dist[k], geom[k], moving=False, ground=ground)
        finally:
            groups[ids] = kept


class _Footprints:
    """Footprints on the (x, y) plane of static geoms, for :meth:`outside`: an upright
    box's rectangle; for any other geom, the square of half side its bounding radius about
    its centre, which holds it. Corners run counter-clockwise."""

    _TOL = 1e-6
    """How near (m) an origin may come to a footprint before it counts as inside (every
    azimuth can then meet it)."""

    _MARGIN = 1e-9
    """Angular margin (rad) on the sectors, far above the rounding of the directions."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, ids: NDArray[np.int64]):
        self.ids = np.asarray(ids, dtype=np.int64)
        self.groups = model.geom_group[self.ids].copy()
        rot = data.geom_xmat[self.ids].reshape(-1, 3, 3)
        size = model.geom_size[self.ids]
        box = (model.geom_type[self.ids] == _BOX) & (rot[:, 2, 2] == 1.0)
        # half sides along the in-plane axes (the box's, or the world's)
        rbound = model.geom_rbound[self.ids]
        hx = np.where(box, size[:, 0], rbound)
        hy = np.where(box, size[:, 1], rbound)
        ax = np.where(box[:, None], rot[:, :2, 0], [1.0, 0.0])
        ay = np.where(box[:, None], rot[:, :2, 1], [0.0, 1.0])
        ex, ey = ax * hx[:, None], ay * hy[:, None]
        c = data.geom_xpos[self.ids, :2]
        corners = np.stack([c + ex + ey, c - ex + ey, c - ex - ey, c + ex - ey])  # (4, n, 2)
        self.cx, self.cy = corners[..., 0].copy(), corners[..., 1].copy()  # (4, n)
        self.nx, self.ny = np.roll(self.cx, -1, axis=0), np.roll(self.cy, -1, axis=0)
        edge = np.hypot(self.nx - self.cx, self.ny - self.cy)
        self.slack = -self._TOL * edge  # (4, n): cross products of an origin within _TOL
        self.centre = c.copy()
        self.rbound = rbound  # mj_multiRay leaves a geom out beyond cutoff + this

    def outside(
        self,
        origins: NDArray[np.float64],
        azimuths: NDArray[np.float64],
        half_width: float,
        cutoff: float,
    ) -> tuple[NDArray[np.int64], NDArray[np.bool_]]:
        """The footprints ``mj_multiRay`` may consider from ``origins`` (k, 3) (a geom with
        its bounding sphere beyond ``cutoff`` it leaves out itself), as positions (m,) in
        :attr:`ids`, and (k, m) whether each lies outside the sector of world azimuths
        within ``half_width`` (< pi/2) of ``azimuths`` (k,) from each origin, so that no
        ray of the sector can meet its geom.

        Seen from an origin outside it, a convex footprint covers the smallest arc of
        azimuths that holds its corners, less than pi wide. With the corners' azimuths
        relative to the sector's middle in [-pi, pi], that arc misses the sector exactly
        when every corner lies beyond ``half_width`` and the arc does not pass through
        the middle: its corners all on one side, or spanning more than pi, so that the
        arc is the one round the back."""
        o = origins[:, :2]
        if cutoff < mujoco.mjMAXVAL:  # about the middle of the origins' bounding box
            o_lo, o_hi = o.min(axis=0), o.max(axis=0)
            (mx, my), (sx, sy) = 0.5 * (o_lo + o_hi), 0.5 * (o_hi - o_lo)
            d = np.hypot(self.centre[:, 0] - mx, self.centre[:, 1] - my)
            near = np.flatnonzero(d <= cutoff + math.hypot(sx, sy) + self.rbound)
        else:
            near = np.arange(self.ids.size)
        ox, oy = o[:, 0, None], o[:, 1, None]  # (k, 1)
        vx, vy = self.cx[:, None, near] - ox, self.cy[:, None, near] - oy  # (4, k, m)
        wx, wy = self.nx[:, None, near] - ox, self.ny[:, None, near] - oy
        inside = np.logical_and.reduce(vx * wy - vy * wx >= self.slack[:, None, near])
        c, s = np.cos(azimuths)[:, None], np.sin(azimuths)[:, None]
        ang = np.arctan2(vy * c - vx * s, vx * c + vy * s)  # relative to the sector's middle
        lo, hi = np.minimum.reduce(ang), np.maximum.reduce(ang)
        out = np.minimum.reduce(np.abs(ang)) > half_width + self._MARGIN
        out &= (hi - lo > np.pi) | (lo * hi > 0.0)
        out &= ~inside
        return near, out


def prism_boxes(model: mujoco.MjModel, data: mujoco.MjData, ids: NDArray[np.int64]) -> PrismBoxes:
    """The geoms ``ids`` as :class:`~aerial_vantage.sensing.prism_caster.PrismBoxes`, from
    their poses in ``data`` (after kinematics); ValueError unless each one is a box whose z
    axis is the world's."""
    ids = np.asarray(ids, dtype=np.int64)
    rot = data.geom_xmat[ids].reshape(-1, 3, 3)
    # A rotation about z only: the z axis is the world's (its cos^2 + sin^2 may round off 1).
    level = np.all(rot[:, 2, :2] == 0.0, axis=1) & np.all(rot[:, :2, 2] == 0.0, axis=1)
    upright = (model.geom_type[ids] == _BOX) & level
    upright &= np.abs(rot[:, 2, 2] - 1.0) <= 1e-12
    if not upright.all():
        raise ValueError(f"prism_boxes: geom {int(ids[~upright][0])} is not a box standing upright")
    return PrismBoxes(
        centre=data.geom_xpos[ids].copy(),
        axes=np.stack([rot[:, 0, 0], rot[:, 1, 0], rot[:, 0, 1], rot[:, 1, 1]], axis=1),
        half=model.geom_size[ids].copy(),
        rbound=model.geom_rbound[ids].copy(),
        geom=ids.astype(np.int32),
    )


def upright_boxes(model: mujoco.MjModel, ids: NDArray[np.int64]) -> bool:
    """Whether the world-fixed geoms ``ids`` are all boxes rotated about z only (from the
    model: the quaternions' x and y parts are zero)."""
    ids = np.asarray(ids, dtype=np.int64)
    quat = model.geom_quat[ids]
    return bool(
        np.all(model.geom_type[ids] == _BOX)
        and np.all(quat[:, 1:3] == 0.0)
        and np.all(model.body_weldid[model.geom_bodyid[ids]] == 0)
    )


def _cast_geoms(
    model: mujoco.MjModel, groups: NDArray[np.uint8], exclude_body: int
) -> NDArray[np.int64]:
    """Ids of the geoms ``mj_multiRay`` considers with the geomgroup mask ``groups`` and
    ``exclude_body``: in an included group (clamped to 0..5), visible (a geom or material
    alpha above 0), not of the excluded body."""
    alpha = model.geom_rgba[:, 3].copy()
    mat = model.geom_matid
    alpha[mat >= 0] = model.mat_rgba[mat[mat >= 0], 3]
    keep = groups[np.clip(model.geom_group, 0, 5)] > 0
    keep &= alpha != 0
    keep &= model.geom_bodyid != exclude_body
    return np.flatnonzero(keep)


def _reach(model: mujoco.MjModel, geoms: NDArray[np.int64]) -> float:
    """Radius about its body's origin of a sphere holding ``geoms`` (one body's)."""
    if not geoms.size:
        return 0.0
    return float((np.linalg.norm(model.geom_pos[geoms], axis=1) + model.geom_rbound[geoms]).max())


def _ground_plane(model: mujoco.MjModel, cast: NDArray[np.int64]) -> GroundPlane | None:
    """The ground among the ``cast`` geoms: a plane of the world body, facing up with its
    axes along the world's, alone in its group and first in MuJoCo's geom order (so that
    it wins ties, as in ``mj_multiRay``); else None."""
    planes = cast[model.geom_type[cast] == _PLANE]
    if planes.size != 1 or int(planes[0]) != int(cast.min()):
        return None
    g = int(planes[0])
    alone = np.count_nonzero(model.geom_group[cast] == model.geom_group[g]) == 1
    level = np.array_equal(model.geom_quat[g], [1.0, 0.0, 0.0, 0.0])
    if model.geom_bodyid[g] != 0 or not alone or not level:
        return None
    x, y, z = (float(v) for v in model.geom_pos[g])
    return GroundPlane(x, y, z, float(model.geom_size[g][0]), float(model.geom_size[g][1]), g)


def segment_clear(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    a: NDArray[np.float64],
    b: NDArray[np.float64],
    groups: NDArray[np.uint8],
) -> bool:
    """True if the segment a -> b meets no geom of ``groups``."""
    v = np.asarray(b, dtype=np.float64) - a
    length = float(np.linalg.norm(v))
    if length < 1e-12:
        return True
    gid = np.array([-1], dtype=np.int32)
    dist = mujoco.mj_ray(
        model, data, np.asarray(a, dtype=np.float64), v / length, groups, 1, -1, gid
    )
    return bool(gid[0] < 0 or dist >= length)


class BodyCaster:
    """MuJoCo rays against moving bodies only, cast just for the rays that can meet them.

    Each body is bounded by a sphere (its geoms' bounding spheres, about the body origin);
    only rays whose line passes within that sphere go to ``mj_multiRay``, so the cost no
    longer scales with the full image when the bodies are small in view.
    """

    def __init__(self, inner: MujocoRayCaster, body_ids: list[int]) -> None:
        self.inner = inner
        m = inner.model
        self.body_ids = list(body_ids)
        self.radius = []
        for bid in self.body_ids:
            self.radius.append(_reach(m, np.flatnonzero(m.geom_bodyid == bid)))

    def spheres(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Centres (k, 3) and radii (k,) of the bodies' bounding spheres, now."""
        return self.inner.data.xpos[self.body_ids], np.asarray(self.radius)

    def cast(
        self, origin: NDArray[np.float64], directions: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.int32]]:
        n = directions.shape[0]
        dist = np.full(n, np.inf)
        geom = np.full(n, -1, dtype=np.int32)
        near = np.zeros(n, dtype=bool)
        for bid, radius in zip(self.body_ids, self.radius, strict=True):
            c = self.inner.data.xpos[bid] - origin
            along = directions @ c
            perp2 = float(c @ c) - along**2
            near |= (perp2 <= radius**2) & (along >= -radius)
        if near.any():
            d, g = self.inner.cast(origin, directions[near])
            dist[near] = d
            geom[near] = g
        return dist, geom
