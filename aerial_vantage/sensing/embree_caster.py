"""A BVH ray-casting backend for the static city (Embree through ``embreex``), with the
moving bodies left to another caster (MuJoCo's rays against the helicopters only).

``mj_multiRay`` tests every geom for every ray, so its cost grows linearly with the number of
buildings; Embree's BVH grows about logarithmically. Embree works in float32: a distance is
off by about 6e-8 of the coordinates' and the range's size (measured on the bundled worlds
and a 3,025-building city: at most 0.015 mm from MuJoCo's float64 distance; 0.1 mm would
take a tracker 1.5 km from the world origin), far below the 1 mm the backends must agree to.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from aerial_vantage.sensing.casters import RayCaster, merge_nearer

RANGE_SLACK = 1.0
"""Static hits are searched up to the laser's range plus this (m): 50 sigma of the largest
range noise the tests use, so noise never pulls a hit the search skipped back into range."""


def embree_available() -> bool:
    """True if ``embreex`` can be imported (``pip install embreex``)."""
    try:
        import embreex  # noqa: F401
    except ImportError:
        return False
    return True


def embree_scene(vertices: NDArray[np.float64], faces: NDArray[np.int64]) -> tuple | None:
    """An Embree scene (BVH) of the triangles, as ``(scene, mesh)`` (the mesh holds the
    buffers the scene reads), for :class:`HybridCaster` to share; None without triangles."""
    from embreex import rtcore_scene
    from embreex.mesh_construction import TriangleMesh

    faces = np.asarray(faces)
    if not faces.shape[0]:
        return None
    scene = rtcore_scene.EmbreeScene()
    mesh = TriangleMesh(scene, np.asarray(vertices).astype(np.float32), faces.astype(np.int32))
    return scene, mesh


class HybridCaster:
    """Static triangles through Embree, the ground plane analytically, dynamic geoms through
    ``dynamic``.

    Embree's per-ray cost is dominated by how far a ray travels through the BVH, so each
    ray's search is cut at the nearer of the laser's range and its own hit on the ground
    plane z = ``ground[0]`` (solved exactly in float64, within the plane's half extent): a
    ray that reaches the ground first, or leaves the range, costs Embree almost nothing.

    Parameters
    ----------
    vertices : (nv, 3) float64
        Static mesh vertices (m, world frame), without the ground.
    faces : (nf, 3) int
        Triangles.
    face_geom : (nf,) int32
        The MuJoCo geom id each triangle belongs to (reported as the hit geom).
    dynamic : RayCaster
        Caster for everything that moves (it must ignore the static geoms).
    ground : (z, half_extent, geom_id) or None
        The ground plane, intersected analytically from above (half_extent <= 0: unbounded);
        None for no ground.
    max_range : float
        The laser's range (m). Static hits beyond ``max_range + RANGE_SLACK`` are reported as
        misses (inf); nearer ones are kept even past the range, as ``mj_multiRay`` reports
        them, so that the laser's noise and clipping see the same hits with either backend.
    scene : tuple, optional
        :func:`embree_scene` of these vertices and faces, built once and shared by casters
        of the same city (Embree only reads it); built here if not given.
    """

    def __init__(
        self,
        vertices: NDArray[np.float64],
        faces: NDArray[np.int64],
        face_geom: NDArray[np.int32],
        dynamic: RayCaster,
        ground: tuple[float, float, int] | None = None,
        max_range: float = np.inf,
        scene: tuple | None = None,
    ) -> None:
        self.vertices = np.asarray(vertices, dtype=np.float64)
        self.faces = np.asarray(faces, dtype=np.int64)
        if self.vertices.ndim != 2 or self.vertices.shape[1] != 3:
            raise ValueError(f"vertices must be (nv, 3), got {self.vertices.shape}")
        if self.faces.ndim != 2 or self.faces.shape[1] != 3:
            raise ValueError(f"faces must be (nf, 3), got {self.faces.shape}")
        self.face_geom = np.asarray(face_geom, dtype=np.int32)
        if self.face_geom.shape != (self.faces.shape[0],):
            raise ValueError(
                f"face_geom must be ({self.faces.shape[0]},), got {self.face_geom.shape}"
            )
        if not max_range > 0:
            raise ValueError(f"max_range must be > 0, got {max_range}")
        self.ground = (
            None if ground is None else (float(ground[0]), float(ground[1]), int(ground[2]))
        )
        self.max_range = float(max_range)
        self.reach = self.max_range + RANGE_SLACK
        self.dynamic = dynamic
        # float32 copy of the last read-only direction array (the laser's, one per heading).
        self._dirs_key: NDArray[np.float64] | None = None
        self._dirs32 = np.zeros((0, 3), dtype=np.float32)
        if scene is None:
            scene = embree_scene(self.vertices, self.faces)
        self.scene, self._mesh = (None, None) if scene is None else scene

    def _ground_hit(
        self, origins: NDArray[np.float64], directions: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """(n,) distance to the ground plane (inf where the ray misses it or its extent);
        ``origins`` (3,) or (n, 3)."""
        n = directions.shape[0]
        if self.ground is None:
            return np.full(n, np.inf)
        z, extent, _ = self.ground
        o = origins.T  # (3,) or (3, n): o[k] broadcasts against directions[:, k]
        dz = directions[:, 2]
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            t = (z - o[2]) / dz
            t[~((t > 0) & (dz < 0))] = np.inf  # like mj_rayPlane: from above only
            if extent > 0:
                # inf * 0 is NaN and fails the comparison: misses stay misses.
                out = np.abs(o[0] + t * directions[:, 0]) > extent
                out |= np.abs(o[1] + t * directions[:, 1]) > extent
                t[out] = np.inf
        return t

    def cast_static(
        self, origins: NDArray[np.float64], directions: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.int32]]:
        """The static city only (boxes and ground), one origin (3,) or one per ray (n, 3).

        Returns distances (n,) (inf = miss, or a hit beyond the reach) and geom ids (n,)
        (-1 = miss).
        """
        origins = np.asarray(origins, dtype=np.float64)
        directions = np.asarray(directions, dtype=np.float64)
        n = directions.shape[0]
        if origins.shape not in ((3,), (n, 3)):
            raise ValueError(f"origins must be (3,) or ({n}, 3), got {origins.shape}")
        dist = self._ground_hit(origins, directions)
        geom = np.full(n, -1, dtype=np.int32)
        if self.ground is not None:
            geom[dist < np.inf] = self.ground[2]
        if self.scene is not None and n:
            # Embree's search stops at tfar: the nearer of the reach and the ground hit, with
            # a little slack so float32 cannot miss a face exactly at the limit.
            tfar = np.minimum(dist, self.reach).astype(np.float32)
            tfar += np.float32(1e-3)
            o32 = np.empty((n, 3), dtype=np.float32)
            o32[:] = origins
            hit = self.scene.run(o32, self._float32(directions), dists=tfar, output=1)
            prim = hit["primID"]
            t = hit["tfar"].astype(np.float64)  # the hit distance where prim >= 0
            nearer = (prim >= 0) & (t < dist)
            np.copyto(dist, t, where=nearer)
            np.copyto(geom, self.face_geom[prim], where=nearer)
        far = dist > self.reach
        dist[far] = np.inf
        geom[far] = -1
        return dist, geom

    def _float32(self, directions: NDArray[np.float64]) -> NDArray[np.float32]:
        """``directions`` in float32. The copy of a frozen array (read-only, and so is what
        it views: the laser's direction cache of one heading) is kept for the next sweep."""
        key = self._dirs_key
        if key is not None and directions.__array_interface__ == key.__array_interface__:
            return self._dirs32
        d32 = directions.astype(np.float32)
        base = directions.base
        if not directions.flags.writeable and (
            not isinstance(base, np.ndarray) or not base.flags.writeable
        ):
            self._dirs_key, self._dirs32 = directions, d32  # the key keeps the memory alive
        return d32

    def cast_dynamic(
        self, origin: NDArray[np.float64], directions: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.int32]]:
        """The moving bodies only (the ``dynamic`` caster)."""
        return self.dynamic.cast(origin, directions)

    def moving_spheres(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Bounding spheres of the moving bodies (:class:`~aerial_vantage.sensing.laser.
        BoundedCaster`), if the dynamic caster knows them; else one infinite sphere."""
        spheres = getattr(self.dynamic, "spheres", None)
        if callable(spheres):
            return spheres()
        return np.zeros((1, 3)), np.array([np.inf])

    def cast(
        self, origin: NDArray[np.float64], directions: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.int32]]:
        """Distances (n,) (inf = miss) and geom ids (n,) (-1 = miss)."""
        dist, geom = self.cast_static(origin, directions)
        return merge_nearer(dist, geom, *self.cast_dynamic(origin, directions))
