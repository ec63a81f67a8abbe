"""Shared fixtures.

Perception: an analytic ray caster for axis-aligned boxes, an optional ground plane z = 0
and an optional spherical target, producing :class:`RangeScan` objects on the default laser
grid (360 azimuth columns at 1 deg, CCW from the heading; 91 elevation rows from -60 to +30
deg), so perception can be tested on hand-made scenes without MuJoCo.

Tracking: :func:`planes_from_edges`, occlusion planes made by hand from obstacle edges (a
plain function, importable as ``from conftest import planes_from_edges``, since test modules
build their scenes at import time).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import pytest
from hypothesis import settings
from numpy.typing import ArrayLike

from aerial_vantage.numerics import as_float, cross, dot, unit
from aerial_vantage.perception.scene import (
    PLANE_HORIZONTAL,
    PLANE_OBLIQUE,
    PLANE_VERTICAL,
    OcclusionPlanes,
)
from aerial_vantage.sensing.scan import RangeScan

# Property tests draw their examples from a fixed seed, like every other random source of
# the project: a test run is the same run on every machine and every time.
settings.register_profile("deterministic", derandomize=True, database=None)
settings.load_profile("deterministic")


def planes_from_edges(
    origin: ArrayLike,
    starts: ArrayLike,
    ends: ArrayLike,
    hidden: ArrayLike,
    max_range: float = 60.0,
) -> OcclusionPlanes:
    """Occlusion planes seen from ``origin`` through obstacle edges B_e (for hand-made scenes).

    Parameters
    ----------
    origin : (3,) float64
        Sensor position x_R (m).
    starts, ends : (n, 3) float64
        Ends of each B_e (m).
    hidden : (n, 3) or (3,) float64
        A point on the hidden side of each plane (e.g. on the obstacle below a wall top):
        n_hat is chosen to point away from it.
    max_range : float
        D_max (m): the far ends lie at this distance from ``origin``.

    Returns
    -------
    OcclusionPlanes
        Support 10 each; kinds by 30 deg from the vertical and the horizontal.
    """
    o = as_float(origin)
    a = as_float(starts).reshape(-1, 3)
    b = as_float(ends).reshape(-1, 3)
    h = np.broadcast_to(as_float(hidden), a.shape)
    if o.shape != (3,) or a.shape != b.shape:
        raise ValueError("origin must be (3,), starts and ends (n, 3) of the same shape")
    p_hat = unit(b - a, np.array([1.0, 0.0, 0.0]))
    foot = a + dot(o - a, p_hat)[:, None] * p_hat
    r_hat = unit(foot - o, np.array([0.0, 1.0, 0.0]))
    n_hat = unit(cross(r_hat, p_hat), np.array([0.0, 0.0, 1.0]))
    n_hat = np.where((dot(h - a, n_hat) > 0)[:, None], -n_hat, n_hat)
    far_start = o + max_range * unit(a - o, r_hat)
    far_end = o + max_range * unit(b - o, r_hat)
    nz = np.abs(n_hat[:, 2])
    kind = np.where(
        nz > np.cos(np.radians(30)),
        PLANE_HORIZONTAL,
        np.where(nz < np.sin(np.radians(30)), PLANE_VERTICAL, PLANE_OBLIQUE),
    )
    return OcclusionPlanes(
        o,
        a,
        b,
        r_hat,
        n_hat,
        p_hat,
        far_start,
        far_end,
        kind.astype(np.int8),
        np.full(a.shape[0], 10, np.int32),
    )


def _box_hits(o: np.ndarray, d: np.ndarray, boxes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Slab test: nearest entry range of each ray into each box, (n,) range and box index."""
    n = d.shape[0]
    if boxes.shape[0] == 0:
        return np.full(n, np.inf), np.full(n, -1)
    lo, hi = boxes[:, 0], boxes[:, 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / d
        t1 = (lo[None] - o[:, None]) * inv[:, None]
        t2 = (hi[None] - o[:, None]) * inv[:, None]
    # A ray parallel to a slab and outside it never enters; inside, the slab is no limit.
    par = d[:, None, :] == 0
    inside = (o[:, None] >= lo[None]) & (o[:, None] <= hi[None])
    t_lo = np.where(par, np.where(inside, -np.inf, np.inf), np.minimum(t1, t2))
    t_hi = np.where(par, np.where(inside, np.inf, -np.inf), np.maximum(t1, t2))
    t_in = t_lo.max(axis=2)
    t_out = t_hi.min(axis=2)
    ok = (t_in <= t_out) & (t_in > 0)
    t = np.where(ok, t_in, np.inf)
    idx = np.argmin(t, axis=1)
    best = t[np.arange(n), idx]
    return best, np.where(np.isfinite(best), idx, -1)


def cast_scan(
    origin: Sequence[float],
    boxes: Sequence[tuple[Sequence[float], Sequence[float]]] = (),
    *,
    ground: bool = True,
    target: tuple[Sequence[float], float] | None = None,
    heading: float = 0.0,
    fov_deg: float = 360.0,
    max_range: float = 60.0,
    min_range: float = 0.3,
    noise_sigma: float = 0.0,
    dropout: float = 0.0,
    rng: np.random.Generator | None = None,
    azimuth_resolution_deg: float = 1.0,
    elevation_min_deg: float = -60.0,
    elevation_max_deg: float = 30.0,
    elevation_resolution_deg: float = 1.0,
    time: float = 0.0,
) -> RangeScan:
    """Ray-cast a scene of axis-aligned boxes ``(lo, hi)`` from a fixed origin.

    Geom ids: boxes 0..B-1, ground B, target B+1. Noise (additive Gaussian on hits) and
    dropout (NaN) need ``rng``.
    """
    o = np.asarray(origin, dtype=np.float64)
    box_arr = np.asarray(boxes, dtype=np.float64).reshape(-1, 2, 3)
    res = np.deg2rad(azimuth_resolution_deg)
    if fov_deg >= 360.0:
        fov = 2.0 * np.pi
        az = np.arange(int(round(360.0 / azimuth_resolution_deg))) * res
    else:
        fov = np.deg2rad(fov_deg)
        n_az = int(round(fov_deg / azimuth_resolution_deg)) + 1
        az = np.linspace(-fov / 2.0, fov / 2.0, n_az)
    n_el = int(round((elevation_max_deg - elevation_min_deg) / elevation_resolution_deg)) + 1
    el = np.deg2rad(np.linspace(elevation_min_deg, elevation_max_deg, n_el))
    yaw = heading + az
    E, Y = np.meshgrid(el, yaw, indexing="ij")
    dirs = np.stack([np.cos(E) * np.cos(Y), np.cos(E) * np.sin(Y), np.sin(E)], axis=-1)
    d = dirs.reshape(-1, 3)
    n = d.shape[0]
    origins = np.broadcast_to(o, (n, 3))
    rng_box, gid = _box_hits(origins, d, box_arr)
    ranges = rng_box.copy()
    ids = gid.copy()
    if ground:
        with np.errstate(divide="ignore", invalid="ignore"):
            tg = np.where(d[:, 2] < 0, -o[2] / d[:, 2], np.inf)
        closer = tg < ranges
        ranges = np.where(closer, tg, ranges)
        ids = np.where(closer, box_arr.shape[0], ids)
    is_target = np.zeros(n, dtype=bool)
    if target is not None:
        c = np.asarray(target[0], dtype=np.float64)
        rad = float(target[1])
        oc = o - c
        b = d @ oc
        disc = b * b - (oc @ oc - rad * rad)
        with np.errstate(invalid="ignore"):
            tt = np.where(disc >= 0, -b - np.sqrt(np.maximum(disc, 0)), np.inf)
        tt = np.where(tt > 0, tt, np.inf)
        closer = tt < ranges
        ranges = np.where(closer, tt, ranges)
        ids = np.where(closer, box_arr.shape[0] + 1, ids)
        is_target = closer
    ranges = np.where(ranges > max_range, np.inf, ranges)
    ids = np.where(np.isfinite(ranges), ids, -1)
    is_target &= np.isfinite(ranges)
    if noise_sigma > 0 or dropout > 0:
        if rng is None:
            raise ValueError("cast_scan: noise or dropout needs rng")
        finite = np.isfinite(ranges)
        ranges = np.where(finite, ranges + rng.normal(0.0, noise_sigma, n) * finite, ranges)
        drop = rng.random(n) < dropout
        ranges = np.where(drop, np.nan, ranges)
        ids = np.where(drop, -1, ids)
        is_target &= ~drop
    ranges = np.where(ranges < min_range, np.nan, ranges)
    h, w = el.size, az.size
    return RangeScan(
        origins=np.tile(o, (w, 1)),
        directions=dirs,
        ranges=ranges.reshape(h, w),
        geom_ids=ids.reshape(h, w).astype(np.int32),
        target_mask=is_target.reshape(h, w),
        azimuths=az,
        elevations=el,
        times=np.full(w, time),
        heading=heading,
        min_range=min_range,
        max_range=max_range,
        fov=fov,
    ).validate()


@pytest.fixture(scope="session")
def raycast() -> Callable[..., RangeScan]:
    """The analytic box/ground/target ray caster :func:`cast_scan`."""
    return cast_scan


@pytest.fixture(scope="session")
def ring_laser() -> dict:
    """:func:`cast_scan` keywords of the laser of section 3.8 as a planar ring: one row, a
    180 deg view at 0.5 deg, 8 m, and no ground."""
    return dict(
        elevation_min_deg=0.0,
        elevation_max_deg=0.0,
        azimuth_resolution_deg=0.5,
        max_range=8.0,
        fov_deg=180.0,
        ground=False,
    )


def wall_box(
    start: Sequence[float], end: Sequence[float], height: float, thickness: float = 0.3
) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """An axis-aligned wall from ``start`` to ``end`` (x, y), as a ``(lo, hi)`` box."""
    (x0, y0), (x1, y1) = start, end
    half = thickness / 2.0
    if y0 == y1:
        return (min(x0, x1), y0 - half, 0.0), (max(x0, x1), y0 + half, height)
    if x0 == x1:
        return (x0 - half, min(y0, y1), 0.0), (x0 + half, max(y0, y1), height)
    raise ValueError("wall_box: only axis-aligned walls")


@pytest.fixture(scope="session")
def make_wall() -> Callable[..., tuple]:
    """:func:`wall_box`: an axis-aligned wall as a box."""
    return wall_box


CITY_BOXES = (
    ((10.0, -6.0, 0.0), (18.0, 4.0, 12.0)),
    ((-20.0, 5.0, 0.0), (-12.0, 15.0, 8.0)),
    ((-5.0, -25.0, 0.0), (5.0, -15.0, 20.0)),
    ((22.0, 15.0, 0.0), (30.0, 25.0, 16.0)),
    ((-30.0, -20.0, 0.0), (-22.0, -8.0, 6.0)),
    ((0.0, 18.0, 0.0), (6.0, 26.0, 10.0)),
)
"""A small multi-box scene around the origin (lo, hi corners, m)."""


@pytest.fixture(scope="session")
def city_boxes() -> tuple:
    """:data:`CITY_BOXES`."""
    return CITY_BOXES


# --------------------------------------------------------------------------------------
# Planar scenes (chapters 3-4): the laser ring over 2-D obstacle segments
# --------------------------------------------------------------------------------------


def ring_ranges(
    segments: np.ndarray, origin: Sequence[float], angles: np.ndarray, max_range: float
) -> np.ndarray:
    """Range of each ray (angle) from ``origin`` to the nearest segment, inf beyond max_range."""
    seg = np.asarray(segments, dtype=np.float64).reshape(-1, 2, 2)
    o = np.asarray(origin, dtype=np.float64)
    u = np.column_stack([np.cos(angles), np.sin(angles)])
    if seg.shape[0] == 0:
        return np.full(angles.shape, np.inf)
    a = seg[:, 0]
    e = seg[:, 1] - seg[:, 0]

    def cross(m: np.ndarray, n: np.ndarray) -> np.ndarray:
        return m[..., 0] * n[..., 1] - m[..., 1] * n[..., 0]

    den = cross(u[:, None], e[None])
    with np.errstate(divide="ignore", invalid="ignore"):
        t = cross((a - o)[None], e[None]) / den
        s = cross((a - o)[None], u[:, None]) / den
    ok = (np.abs(den) > 1e-15) & (t > 1e-9) & (s >= 0.0) & (s <= 1.0)
    r = np.where(ok, t, np.inf).min(axis=1)
    return np.where(r > max_range, np.inf, r)


@pytest.fixture
def planar_scene_factory() -> Callable[..., object]:
    """Build a :class:`PlanarScene` as the laser's horizontal ring sees 2-D segments.

    ``factory(segments (n, 2, 2), origin (2,), *, max_range=60.0, heading=0.0,
    fov_deg=360.0, resolution_deg=1.0)``: the segments are cast on one elevation-0 row of
    rays and the row goes through perception's planar slice.
    """
    from aerial_vantage.perception.planar import planar_scene
    from aerial_vantage.perception.rays import classify

    def factory(
        segments: np.ndarray,
        origin: Sequence[float],
        *,
        max_range: float = 60.0,
        heading: float = 0.0,
        fov_deg: float = 360.0,
        resolution_deg: float = 1.0,
    ):
        o2 = np.asarray(origin, dtype=np.float64)
        res = np.deg2rad(resolution_deg)
        if fov_deg >= 360.0:
            fov = 2.0 * np.pi
            az = np.arange(int(round(360.0 / resolution_deg))) * res
        else:
            fov = np.deg2rad(fov_deg)
            az = np.linspace(-fov / 2.0, fov / 2.0, int(round(fov_deg / resolution_deg)) + 1)
        yaw = heading + az
        r = ring_ranges(segments, o2, yaw, max_range)
        w = az.size
        dirs = np.stack([np.cos(yaw), np.sin(yaw), np.zeros(w)], axis=-1)[None]
        scan = RangeScan(
            origins=np.tile([o2[0], o2[1], 0.0], (w, 1)),
            directions=dirs,
            ranges=r[None],
            geom_ids=np.where(np.isfinite(r), 0, -1).astype(np.int32)[None],
            target_mask=np.zeros((1, w), dtype=bool),
            azimuths=az,
            elevations=np.zeros(1),
            times=np.zeros(w),
            heading=heading,
            min_range=0.0,
            max_range=max_range,
            fov=fov,
        ).validate()
        return planar_scene(classify(scan))

    return factory


# --------------------------------------------------------------------------------------
# Hand-made planar scenes for the chapter-3 trackers, built without perception
# --------------------------------------------------------------------------------------


def _ring_hits(
    segments: np.ndarray, origin: np.ndarray, angles: np.ndarray, max_range: float
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`ring_ranges` plus the index of the segment each ray hits (-1 for none)."""
    seg = np.asarray(segments, dtype=np.float64).reshape(-1, 2, 2)
    r = ring_ranges(seg, origin, angles, max_range)
    if seg.shape[0] == 0:
        return r, np.full(angles.shape, -1)
    per = np.stack(
        [ring_ranges(seg[k : k + 1], origin, angles, np.inf) for k in range(seg.shape[0])], axis=1
    )
    return r, np.where(np.isfinite(r), np.argmin(per, axis=1), -1)


def exact_planar_scene(
    segments: np.ndarray,
    origin: Sequence[float],
    *,
    target: Sequence[float] | None = None,
    target_velocity: Sequence[float] = (0.0, 0.0),
    velocity_sigma: float = 0.05,
    tracked: bool = True,
    detected: bool | None = None,
    tracker_velocity: Sequence[float] = (0.0, 0.0),
    heading: float = 0.0,
    fov: float = 2.0 * np.pi,
    max_range: float = 30.0,
    n_rays: int = 720,
    jump: float = 0.5,
):
    """A LocalScene whose ``planar`` slice is cast exactly on 2-D segments (chapter 3).

    Rays at ``n_rays`` angles (over the FoV, both ends included, when ``fov < 2π``) hit the
    segments (:func:`ring_ranges`). A range jump above max(``jump``, 10 % of the nearer range)
    between neighbouring rays whose nearer end is a return, and that hit different segments,
    makes an occlusion gap (start = that return, O_v; end at max range along its ray; side
    +1 when the hidden region, the nearer obstacle's shadow, lies counter-clockwise of the
    edge). Runs without return make
    range gaps; a FoV below 2π adds the two FoV gaps (start = origin). The target is not
    cast (a segmented target is transparent).
    """
    from aerial_vantage.perception.scene import (
        GAP_FOV,
        GAP_OCCLUSION,
        GAP_RANGE,
        GapEdges,
        LocalScene,
        OcclusionPlanes,
        PlanarScene,
        RangeSurface,
        TargetEstimate,
        TrackerState,
    )

    o = np.asarray(origin, dtype=np.float64)
    full = fov >= 2.0 * np.pi - 1e-12
    if full:
        angles = heading + np.arange(n_rays) * (2.0 * np.pi / n_rays)
    else:
        angles = heading + np.linspace(-fov / 2.0, fov / 2.0, n_rays)
    r, seg = _ring_hits(segments, o, angles, max_range)
    hit = np.isfinite(r)
    rho = np.where(hit, r, max_range)
    u = np.column_stack([np.cos(angles), np.sin(angles)])
    pts = o + rho[:, None] * u

    start, end, kind, side = [], [], [], []
    pairs = [(i, (i + 1) % n_rays) for i in range(n_rays if full else n_rays - 1)]
    for i, j in pairs:
        # Relative part: neighbouring returns on a far wall differ by about rho * dtheta;
        # two returns from one segment are one surface (a wall seen at a grazing angle).
        if abs(rho[i] - rho[j]) <= max(jump, 0.1 * min(rho[i], rho[j])) or (
            hit[j] and seg[i] == seg[j]
        ):
            continue
        near = i if rho[i] < rho[j] else j
        if not hit[near]:
            continue
        start.append(pts[near])
        end.append(o + max_range * u[near])
        kind.append(GAP_OCCLUSION)
        # The shadow of the nearer obstacle lies on the nearer ray's side of the edge.
        side.append(-1 if near == i else 1)
    free = ~hit
    if free.all():
        runs = [(0, n_rays - 1)]
        order = np.arange(n_rays)
    else:
        # Start a full ring at a return so that no run of free rays wraps around index 0.
        order = (np.arange(n_rays) + int(np.argmax(hit))) % n_rays if full else np.arange(n_rays)
        steps = np.diff(np.r_[0, free[order].astype(int), 0])
        runs = list(zip(np.flatnonzero(steps == 1), np.flatnonzero(steps == -1) - 1, strict=True))
    for a, b in runs:
        if b > a:
            start.append(pts[order[a]])
            end.append(pts[order[b]])
            kind.append(GAP_RANGE)
            side.append(0)
    if not full:
        for idx, s in ((0, -1), (n_rays - 1, 1)):
            start.append(o.copy())
            end.append(pts[idx])
            kind.append(GAP_FOV)
            side.append(s)
    gaps = GapEdges(
        np.array(start, dtype=np.float64).reshape(-1, 2),
        np.array(end, dtype=np.float64).reshape(-1, 2),
        np.array(kind, dtype=np.int8),
        np.array(side, dtype=np.int8),
    )
    polygon = pts if full else np.vstack([o[None], pts])
    planar = PlanarScene(
        origin=o.copy(),
        heading=float(heading),
        angles=angles,
        ranges=rho,
        polygon=polygon,
        is_obstacle=hit,
        gaps=gaps,
        obstacle_vertices=gaps.start[gaps.kind == GAP_OCCLUSION],
        obstacle_points=pts[hit],
        max_range=float(max_range),
        fov=float(fov if not full else 2.0 * np.pi),
    )
    if target is None:
        est = TargetEstimate.unknown()
    else:
        p3 = np.array([target[0], target[1], 1.5])
        v3 = np.array([target_velocity[0], target_velocity[1], 0.0])
        est = TargetEstimate(
            detected=tracked if detected is None else detected,
            tracked=tracked,
            position=p3,
            velocity=v3,
            velocity_sigma=velocity_sigma,
            steps_since_seen=0 if tracked else 5,
            last_seen_position=p3.copy(),
        )
    o3 = np.array([o[0], o[1], 1.5])
    state = TrackerState(
        o3, np.array([tracker_velocity[0], tracker_velocity[1], 0.0]), heading=float(heading)
    )
    surface = RangeSurface(
        mask=free[None],
        directions=np.zeros((0, 3)),
        coverage=float(free.mean()),
        max_range=float(max_range),
        fov=float(planar.fov),
    )
    return LocalScene(
        tracker=state,
        planes=OcclusionPlanes.empty(o3),
        range_surface=surface,
        obstacle_points=np.column_stack(
            [planar.obstacle_points, np.full(len(planar.obstacle_points), 1.5)]
        ),
        target=est,
        planar=planar,
        max_range=float(max_range),
    )


def box_segments(lo: Sequence[float], hi: Sequence[float]) -> np.ndarray:
    """The 4 sides (4, 2, 2) of the axis-aligned rectangle [lo, hi]."""
    (x0, y0), (x1, y1) = lo, hi
    c = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=np.float64)
    return np.stack([c, np.roll(c, -1, axis=0)], axis=1)


@pytest.fixture(scope="session")
def planar_scene_from_segments() -> Callable[..., object]:
    """:func:`exact_planar_scene`: a LocalScene with an exactly cast planar slice."""
    return exact_planar_scene


@pytest.fixture(scope="session")
def box_sides() -> Callable[..., np.ndarray]:
    """:func:`box_segments`: the sides of an axis-aligned rectangle."""
    return box_segments
