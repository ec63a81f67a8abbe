"""MuJoCo ray casting: the laser's default backend and the ground-truth line of sight."""

from __future__ import annotations

import mujoco
import numpy as np
from numpy.typing import NDArray


def geomgroup(*groups: int) -> NDArray[np.uint8]:
    """A MuJoCo geomgroup mask that includes exactly ``groups``."""
    mask = np.zeros(6, dtype=np.uint8)
    mask[list(groups)] = 1
    return mask


class MujocoRayCaster:
    """``mj_multiRay`` against the current MjData, excluding one body.

    ``cutoff`` only culls geoms whose bounding sphere is beyond it (it is not a maximum
    range; see NOTES on mj_multiRay): farther hits are the laser's to clip.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        groups: NDArray[np.uint8],
        exclude_body: int = -1,
        cutoff: float = mujoco.mjMAXVAL,
    ) -> None:
        self.model = model
        self.data = data
        self.groups = np.asarray(groups, dtype=np.uint8)
        self.exclude_body = int(exclude_body)
        self.cutoff = float(cutoff)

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
    ) -> None:
        """:meth:`cast` into the contiguous ``dist`` (n,) float64 and ``geom`` (n,) int32,
        leaving a miss's distance as ``mj_multiRay`` reports it (-1); ``origin`` (3,) and
        ``directions`` (n, 3) must be contiguous float64."""
        mujoco.mj_multiRay(
            self.model,
            self.data,
            origin,
            directions.reshape(-1),
            self.groups,
            1,
            self.exclude_body,
            geom,
            dist,
            None,
            dist.shape[0],
            self.cutoff,
        )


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
            geoms = np.flatnonzero(m.geom_bodyid == bid)
            reach = np.linalg.norm(m.geom_pos[geoms], axis=1) + m.geom_rbound[geoms]
            self.radius.append(float(reach.max()) if geoms.size else 0.0)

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
