"""The planar slice: the scan's horizontal ring as a 2-D scene (thesis 3.1.1 and 3.8).

Section 3.8 builds the visibility polygon from a radial scan: "the data points with
max-range readings form the range edges", occlusion edges come from "thresholding the range
value change in adjacent data points", and "two additional edges are added at the
orientation of the min/max angular limits to form the FoV limits". Section 3.1.1 names the
three kinds of escape gaps.

The ring is the elevation row nearest 0. Its rays give the star-shaped visibility polygon V
around the tracker x (2-D):

* vertices at the rays' world angles (increasing, counter-clockwise), at the measured range
  for a return and at D_max for no return; dropouts and target rays (transparent) give no
  vertex;
* for a FoV below 360 deg the polygon closes through x: x is the first vertex, at range 0
  along the first ray, so ``polygon == x + ranges * (cos angles, sin angles)`` for every
  vertex and ``angles``, ``ranges``, ``is_obstacle`` and ``polygon`` have one row per vertex.

Gap edges (:class:`GapEdges`):

* occlusion gap, at each range discontinuity of the ring: ``start`` = the obstacle vertex
  O_v (the near ray's vertex), ``end`` = the point at D_max on the same ray; ``side`` = +1
  when the hidden region lies counter-clockwise of the edge (the far ray is clockwise of the
  near ray), -1 otherwise;
* range gap, one per maximal run of no-return vertices: ``start`` / ``end`` = the arc's
  clockwise / counter-clockwise end points at D_max, ``side`` = 0;
* FoV gap, one per FoV limit: from x (``start``) to the boundary ray's vertex (``end``);
  ``side`` = -1 at the right (clockwise) limit, +1 at the left one.

Gaps are ordered by the angle of their ray (the first ray of a range gap).
"""

from __future__ import annotations

import math

import numpy as np
import shapely
from numpy.typing import NDArray

from aerial_vantage.numerics import TOL
from aerial_vantage.perception.config import DEFAULT_CONFIG, PerceptionConfig
from aerial_vantage.perception.discontinuities import find_discontinuities
from aerial_vantage.perception.neighbours import FAR_CW
from aerial_vantage.perception.rays import Rays
from aerial_vantage.perception.scene import GAP_FOV, GAP_OCCLUSION, GAP_RANGE, GapEdges, PlanarScene


def ring_row(elevations: NDArray[np.float64]) -> int:
    """Index of the elevation row nearest 0 (the horizontal ring)."""
    el = np.asarray(elevations, dtype=np.float64)
    if el.ndim != 1 or el.size == 0:
        raise ValueError(
            f"ring_row: elevations must be a non-empty (h,) array, got shape {el.shape}"
        )
    return int(np.argmin(np.abs(el)))


def _runs(flag: NDArray[np.bool_], circular: bool) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """First and last index of each maximal run of True in ``flag`` (k,); a run may wrap
    from the end to the start when ``circular``. All True and circular gives one run
    (0, k-1)."""
    k = flag.size
    if k == 0 or not flag.any():
        return np.zeros(0, np.intp), np.zeros(0, np.intp)
    if flag.all():
        return np.array([0]), np.array([k - 1])
    f = flag.astype(np.int8)
    d = np.diff(np.concatenate([[0], f, [0]]))
    first = np.flatnonzero(d == 1)
    last = np.flatnonzero(d == -1) - 1
    if circular and flag[0] and flag[-1]:
        # The run at the end continues into the run at the start.
        first = np.concatenate([first[1:-1], first[-1:]])
        last = np.concatenate([last[1:-1], last[:1]])
    return first, last


def planar_scene(rays: Rays, config: PerceptionConfig = DEFAULT_CONFIG) -> PlanarScene:
    """The planar slice of a scan (section 3.8; conventions in the module docstring).

    Parameters
    ----------
    rays : Rays
        The classified scan.
    config : PerceptionConfig
        Thresholds of the ring's range discontinuities (as in 3-D).

    Returns
    -------
    PlanarScene
        Empty polygon and gaps for an empty scan.
    """
    scan = rays.scan
    h, w = scan.shape
    D = float(scan.max_range)
    limited = scan.fov < 2.0 * np.pi - TOL.full_circle
    if h == 0 or w == 0:
        origin = np.asarray(scan.origins[-1][:2] if w else np.zeros(2), dtype=np.float64)
        z2 = np.zeros((0, 2))
        return PlanarScene(
            origin,
            float(scan.heading),
            np.zeros(0),
            np.zeros(0),
            z2,
            np.zeros(0, bool),
            GapEdges.empty(),
            z2,
            z2,
            D,
            float(scan.fov),
        )
    ring_rays = rays.row(ring_row(scan.elevations))
    ring = ring_rays.scan
    x = np.asarray(ring.origin[:2], dtype=np.float64)
    d2 = ring.directions[0, :, :2]
    phi = np.unwrap(np.arctan2(d2[:, 1], d2[:, 0]))
    r = ring.ranges[0]
    hit, no_return = ring_rays.hit[0], ring_rays.no_return[0]
    known = np.flatnonzero(hit | no_return)
    angles = phi[known]
    ranges = np.where(hit[known], r[known], D)
    is_obstacle = hit[known]
    n_ray = known.size
    ray_u = np.column_stack([np.cos(angles), np.sin(angles)])
    if limited and n_ray:
        angles = np.concatenate([angles[:1], angles])
        ranges = np.concatenate([[0.0], ranges])
        is_obstacle = np.concatenate([[False], is_obstacle])
    polygon = x + ranges[:, None] * np.column_stack([np.cos(angles), np.sin(angles)])
    ray_vertex = polygon[1:] if limited and n_ray else polygon

    # Occlusion gaps: the ring's range discontinuities.
    disc = find_discontinuities(ring_rays, config)
    jn = disc.near[:, 1]
    un = np.stack([np.cos(phi[jn]), np.sin(phi[jn])], axis=1)
    occ_start = x + disc.near_range[:, None] * un
    occ_end = x + D * un
    occ_side = np.where(disc.direction == FAR_CW, 1, -1)
    occ_key = phi[jn]

    # Range gaps: maximal runs of no-return vertices.
    first, last = _runs(no_return[known], circular=ring_rays.wraps)
    rng_start = x + D * ray_u[first]
    rng_end = x + D * ray_u[last]
    rng_key = phi[known][first]

    # FoV gaps: the two boundary rays of a limited FoV.
    if limited and n_ray:
        fov_start = np.stack([x, x])
        fov_end = ray_vertex[[0, n_ray - 1]]
        fov_side = np.array([-1, 1])
        fov_key = phi[known][[0, n_ray - 1]]
    else:
        fov_start = fov_end = np.zeros((0, 2))
        fov_side = np.zeros(0, np.intp)
        fov_key = np.zeros(0)

    start = np.concatenate([occ_start, rng_start, fov_start]).reshape(-1, 2)
    end = np.concatenate([occ_end, rng_end, fov_end]).reshape(-1, 2)
    kind = np.concatenate(
        [
            np.full(len(occ_key), GAP_OCCLUSION),
            np.full(len(rng_key), GAP_RANGE),
            np.full(len(fov_key), GAP_FOV),
        ]
    ).astype(np.int8)
    side = np.concatenate([occ_side, np.zeros(len(rng_key), np.intp), fov_side]).astype(np.int8)
    order = np.argsort(np.concatenate([occ_key, rng_key, fov_key]), kind="stable")
    gaps = GapEdges(start[order], end[order], kind[order], side[order])

    pts = np.asarray(ring.hit_points()[0][hit][:, :2], dtype=np.float64).reshape(-1, 2)
    return PlanarScene(
        origin=x,
        heading=float(scan.heading),
        angles=angles,
        ranges=ranges,
        polygon=polygon,
        is_obstacle=is_obstacle,
        gaps=gaps,
        obstacle_vertices=gaps.start[gaps.kind == GAP_OCCLUSION],
        obstacle_points=pts,
        max_range=D,
        fov=float(scan.fov),
    )


# --------------------------------------------------------------------------------------
# Range gaps as arcs (the slice's geometry, for the planar trackers and the recording)
# --------------------------------------------------------------------------------------

ARC_STEP = math.radians(2.0)
"""Angular step (rad) of the polyline that stands for a range gap's arc."""
_TWO_PI = 2.0 * math.pi


def _wrap(angle: NDArray[np.float64]) -> NDArray[np.float64]:
    """Angles wrapped to (-π, π] (the arithmetic of tracking.mobility.wrap_angle)."""
    return np.pi - np.mod(np.pi - angle, 2.0 * np.pi)


def range_arc(scene: PlanarScene, i: int) -> shapely.Geometry:
    """The arc at D_max of the range gap ``i`` of the slice (m, world frame), sampled every
    :data:`ARC_STEP`, running the way round that the scene reports as free (no return): the
    range gap as the planar trackers and the recording draw it."""
    gaps = scene.gaps
    return _range_arc(
        scene,
        np.asarray(scene.origin, dtype=np.float64)[:2],
        np.asarray(gaps.start[i], dtype=np.float64),
        np.asarray(gaps.end[i], dtype=np.float64),
    )


def _range_arc(scene: PlanarScene, o: NDArray, a: NDArray, b: NDArray) -> shapely.Geometry:
    rho = float(scene.max_range)
    t0 = math.atan2(a[1] - o[1], a[0] - o[0])
    sweep = float(np.mod(math.atan2(b[1] - o[1], b[0] - o[0]) - t0, _TWO_PI))
    if sweep <= TOL.length:
        return shapely.Point(a)
    angles = np.asarray(scene.angles, dtype=np.float64)
    ranges = np.asarray(scene.ranges, dtype=np.float64)
    if angles.shape[0] and ranges.shape == angles.shape:
        # The counter-clockwise arc unless its middle has a return (then the arc runs clockwise).
        mid = t0 + 0.5 * sweep
        nearest = int(np.argmin(np.abs(_wrap(angles - mid))))
        if ranges[nearest] < 0.99 * rho:
            sweep -= _TWO_PI
    n = max(int(math.ceil(abs(sweep) / ARC_STEP)), 1)
    t = t0 + np.linspace(0.0, sweep, n + 1)
    return shapely.LineString(np.stack([o[0] + rho * np.cos(t), o[1] + rho * np.sin(t)], axis=1))
