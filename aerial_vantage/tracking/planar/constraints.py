"""Constraints on the planar trackers' action (thesis section 3.6).

The action v* of eq. 3.20 must keep the tracker in the feasible region L (eq. 3.22):

    L = R - ∪_i C_i            (section 3.6; R = reachable region, C_i = constraint regions)
    v* = argmin_v Φ   s.t.   v* Δt ∈ L                                     (eq. 3.22)

Here R is the disc of radius |v| Δt the tracker can reach in one control period (section
3.1.1), cut to the visibility polygon V (the tracker only moves where it has seen free space),
and the one constraint is obstacle avoidance, eq. 3.24, applied to the laser's obstacle
points directly as on the hardware of section 3.8:

    C = { q : d(q, B) <= s_r + s_b }                                         (eq. 3.24)

with s_r the tracker's radius and s_b its braking distance towards each point. A sensor with
a limited FoV adds a second constraint (:func:`fov_cone`): its rigid mounting turns the FoV
with the body, and a base that turns to face its velocity (the differential drive of section
3.8) would turn it off the target by moving outside the cone of half-angle fov/2 - margin
about the target's bearing. Linearising
the risk about the tracker position (eq. 3.23), φ(x + Δx) ≈ φ(x) + ∇φ·Δx, the constrained
minimum lies at a vertex of L; the vertices are projected on v* = -∇Φ and the best one is
taken (section 3.6.1).

Every region is built with shapely in displacement coordinates Δx (tracker at the origin), so
the geometry stays well conditioned far from the world origin.

Symbols
-------
Δx      displacement in one control period (m); Δx = v Δt
s_r     tracker radius (m)
s_b     braking distance (m): v_b² / (2 a_max), v_b = approach speed towards a point
R, C, L reachable, constraint and feasible regions (shapely geometries)
β       bearing of the target from the tracker (rad); ψ the cone's half-angle (rad)
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray

from aerial_vantage.numerics import TOL
from aerial_vantage.perception.scene import PlanarScene

QUAD_SEGS = 16
"""Segments per quarter circle of the polygonised discs (R has 4 * QUAD_SEGS vertices)."""
POINT_QUAD_SEGS = 4
"""Segments per quarter circle of each obstacle point's clearance disc."""


STATUS_FREE = "free"
"""The unconstrained action is feasible and kept exactly."""
STATUS_VERTEX = "vertex"
"""The unconstrained action leaves L; the best vertex of L was taken (section 3.6.1)."""
STATUS_STAY = "stay"
"""No vertex of L lowers the linearised risk: stay put."""
STATUS_CLEARANCE = "clearance"
"""The tracker is already inside C: back away from the violated obstacle points, keeping the
part of the request that slides along them."""


def fov_cone(velocity: ArrayLike, bearing: float, half_angle: float) -> NDArray[np.float64]:
    """Keep a velocity inside the cone of half-angle ψ about the target's bearing β.

    The FoV constraint of a rigidly mounted sensor with a limited FoV (section 3.4.2: "if
    the sensor is attached rigidly to the tracker base, the turning of the tracker itself
    acts to rotate the FoV"): a base that turns to face its velocity keeps the target in
    view only while it moves within ψ = fov/2 - margin of β. A velocity outside the cone is
    replaced by its projection on the nearer side of the cone (zero if it points away from
    both), which is continuous in the velocity; one inside is kept exactly.

    Parameters
    ----------
    velocity : (2,) float64
        Requested velocity (m/s).
    bearing : float
        β (rad).
    half_angle : float
        ψ (rad), >= 0; ψ >= π leaves every velocity unchanged.

    Returns
    -------
    (2,) float64
        The constrained velocity (m/s), never longer than ``velocity``.
    """
    v = np.asarray(velocity, dtype=np.float64)
    if v.shape != (2,):
        raise ValueError(f"velocity must have shape (2,), got {v.shape}")
    if not half_angle >= 0:
        raise ValueError(f"half_angle must be >= 0, got {half_angle}")
    if half_angle >= np.pi or not np.any(v) or not np.isfinite(bearing):
        return v.copy()
    off = float(np.angle(np.exp(1j * (np.arctan2(v[1], v[0]) - bearing))))  # wrapped to (-π, π]
    if abs(off) <= half_angle:
        return v.copy()
    side = bearing + np.copysign(half_angle, off)
    b = np.array([np.cos(side), np.sin(side)])
    return max(float(v @ b), 0.0) * b


def sagitta(step: float, radius: ArrayLike) -> NDArray[np.float64]:
    """Depth (m) by which a straight step of length ``step`` between two points of a circle
    of ``radius`` dips inside it, step² / (8 radius): the slack that lets a tracker on the
    boundary of C slide along it in straight steps."""
    r = np.maximum(np.asarray(radius, dtype=np.float64), TOL.length)
    return step**2 / (8.0 * r)


@dataclass(frozen=True, eq=False)
class ConstrainedAction:
    """The action after the constraints of section 3.6.

    Attributes
    ----------
    velocity : (2,) float64
        Feasible velocity (m/s), |velocity| <= |requested|.
    requested : (2,) float64
        The unconstrained velocity that was asked for (m/s).
    status : str
        STATUS_FREE, STATUS_VERTEX, STATUS_STAY or STATUS_CLEARANCE.
    n_vertices : int
        Number of candidate vertices of L examined (0 when the request was feasible).
    """

    velocity: NDArray[np.float64]
    requested: NDArray[np.float64]
    status: str
    n_vertices: int = 0


def braking_distance(
    points: ArrayLike, velocity: ArrayLike, max_accel: float
) -> NDArray[np.float64]:
    """Braking distance s_b towards each obstacle point (section 3.6.2, eq. 3.24).

    s_b = v_b² / (2 a_max) with v_b = max(v · p̂, 0) the tracker's approach speed towards the
    point p (section 3.8: "estimated based on the relative velocity and the maximum relative
    acceleration towards the data point"). Points are static obstacles, so the relative
    velocity is the tracker's own.

    Parameters
    ----------
    points : (m, 2) float64
        Obstacle points relative to the tracker (m).
    velocity : (2,) float64
        Tracker velocity (m/s).
    max_accel : float
        Maximum deceleration a_max (m/s²), > 0.

    Returns
    -------
    (m,) float64
        s_b (m), >= 0; 0 for a point at the tracker's position.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    v = np.asarray(velocity, dtype=np.float64)
    if v.shape != (2,):
        raise ValueError(f"velocity must have shape (2,), got {v.shape}")
    if not max_accel > 0:
        raise ValueError(f"max_accel must be positive, got {max_accel}")
    dist = np.linalg.norm(p, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        v_b = np.where(dist > 0, p @ v / np.where(dist > 0, dist, 1.0), 0.0)
    v_b = np.maximum(v_b, 0.0)
    return v_b**2 / (2.0 * max_accel)


def obstacle_region(points: ArrayLike, clearance: ArrayLike) -> shapely.Geometry:
    """C of eq. 3.24 on the scan points: the union of discs of radius s_r + s_b about them.

    Parameters
    ----------
    points : (m, 2) float64
        Obstacle points (m), in the frame of the region.
    clearance : (m,) float64 or float
        s_r + s_b per point (m), > 0.

    Returns
    -------
    shapely.Geometry
        A (Multi)Polygon containing every disc (each polygonised disc circumscribes the true
        one); an empty polygon when there are no points.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    s = np.broadcast_to(np.asarray(clearance, dtype=np.float64), (p.shape[0],))
    if p.shape[0] == 0:
        return shapely.Polygon()
    # Circumscribed polygons: every point of the true disc stays inside C.
    s_outer = s / np.cos(np.pi / (4 * POINT_QUAD_SEGS))
    discs = shapely.buffer(shapely.points(p), s_outer, quad_segs=POINT_QUAD_SEGS)
    return shapely.union_all(discs)


def reachable_region(reach: float) -> shapely.Geometry:
    """R: the disc of radius ``reach`` = |v| Δt about the tracker (section 3.1.1), polygonised.

    Returns an empty polygon for ``reach <= 0``.
    """
    if not reach > 0:
        return shapely.Polygon()
    return shapely.Point(0.0, 0.0).buffer(reach, quad_segs=QUAD_SEGS)


def visibility_region(polygon: ArrayLike, origin: ArrayLike) -> shapely.Geometry | None:
    """The visibility polygon V in displacement coordinates, repaired if self-intersecting.

    Parameters
    ----------
    polygon : (k, 2) float64
        The scene's polygon (m, world frame).
    origin : (2,) float64
        Tracker position (m).

    Returns
    -------
    shapely.Geometry or None
        V - origin, or None when the polygon is degenerate (fewer than 3 vertices, not finite,
        or of zero area) so that callers skip it.
    """
    poly = np.asarray(polygon, dtype=np.float64)
    o = np.asarray(origin, dtype=np.float64)
    if poly.ndim != 2 or poly.shape[1] != 2 or poly.shape[0] < 3 or not np.all(np.isfinite(poly)):
        return None
    v = shapely.make_valid(shapely.Polygon(poly - o))
    v = shapely.union_all(
        [g for g in shapely.get_parts(v) if isinstance(g, shapely.Polygon | shapely.MultiPolygon)]
    )
    if v.is_empty or v.area <= 0:
        return None
    return v


def feasible_region(
    reach: float,
    points: ArrayLike,
    clearance: ArrayLike,
    visibility: shapely.Geometry | None = None,
) -> shapely.Geometry:
    """L = (R ∩ V) - C (section 3.6, eq. 3.22), in displacement coordinates.

    Parameters
    ----------
    reach : float
        Radius of R (m).
    points : (m, 2) float64
        Obstacle points relative to the tracker (m).
    clearance : (m,) float64 or float
        s_r + s_b per point (m).
    visibility : shapely.Geometry or None
        V relative to the tracker (see :func:`visibility_region`); None skips it.
    """
    region = reachable_region(reach)
    if visibility is not None and not region.is_empty:
        region = shapely.intersection(region, visibility)
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if p.shape[0] and not region.is_empty:
        s = np.broadcast_to(np.asarray(clearance, dtype=np.float64), (p.shape[0],))
        # Only points whose disc can reach R matter.
        near = np.linalg.norm(p, axis=1) < reach + s
        if near.any():
            region = shapely.difference(region, obstacle_region(p[near], s[near]))
    return region


def region_vertices(region: shapely.Geometry) -> NDArray[np.float64]:
    """Every vertex of the polygon rings of ``region`` ((n, 2) float64, m; closing repeats
    removed)."""
    parts = [
        g for g in shapely.get_parts(region) if isinstance(g, shapely.Polygon) and not g.is_empty
    ]
    if not parts:
        return np.zeros((0, 2))
    rings = shapely.get_rings(parts)
    coords = [shapely.get_coordinates(ring)[:-1] for ring in rings]
    return np.concatenate(coords, axis=0) if coords else np.zeros((0, 2))


def straight_moves_inside(region: shapely.Geometry, targets: ArrayLike) -> NDArray[np.bool_]:
    """Which straight moves 0 -> Δx stay inside ``region`` (vectorised over the targets).

    Parameters
    ----------
    targets : (n, 2) float64
        End points Δx (m).

    Returns
    -------
    (n,) bool
    """
    t = np.asarray(targets, dtype=np.float64).reshape(-1, 2)
    if t.shape[0] == 0 or region.is_empty:
        return np.zeros(t.shape[0], dtype=bool)
    segments = np.stack([np.zeros_like(t), t], axis=1)
    lines = shapely.linestrings(segments)
    return np.asarray(shapely.covers(region.buffer(TOL.cover, quad_segs=2), lines), dtype=bool)


def clear_moves(
    targets: ArrayLike,
    points: ArrayLike,
    clearance: ArrayLike,
    visibility: shapely.Geometry | None = None,
    slack: ArrayLike = 0.0,
) -> NDArray[np.bool_]:
    """Which straight moves 0 -> Δx keep eq. 3.24 and stay in V.

    A move is clear when no obstacle point comes nearer to the segment than its s_r + s_b
    less ``slack`` (shapely's exact point-segment distances, not the polygonised discs of C)
    and the segment lies in V.

    Parameters
    ----------
    targets : (n, 2) float64
        End points Δx (m).
    points : (m, 2) float64
        Obstacle points relative to the tracker (m).
    clearance : (m,) float64 or float
        s_r + s_b per point (m).
    visibility : shapely.Geometry or None
        V relative to the tracker; None skips the test.
    slack : (m,) float64 or float
        Tolerated depth (m) inside each disc (:func:`sagitta`).

    Returns
    -------
    (n,) bool
    """
    t = np.asarray(targets, dtype=np.float64).reshape(-1, 2)
    if t.shape[0] == 0:
        return np.zeros(0, dtype=bool)
    lines = shapely.linestrings(np.stack([np.zeros_like(t), t], axis=1))
    ok = np.ones(t.shape[0], dtype=bool)
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if p.shape[0]:
        s = np.broadcast_to(np.asarray(clearance, dtype=np.float64), (p.shape[0],))
        dist = shapely.distance(shapely.points(p)[:, None], lines[None, :])  # (m, n)
        slack = np.broadcast_to(np.asarray(slack, dtype=np.float64), (p.shape[0],))
        ok &= np.all(dist >= (s - slack)[:, None] - TOL.cover, axis=0)
    if visibility is not None:
        ok &= np.asarray(
            shapely.covers(visibility.buffer(TOL.cover, quad_segs=2), lines), dtype=bool
        )
    return ok


def best_vertex(
    direction: ArrayLike,
    region: shapely.Geometry,
    accept: Callable[[NDArray[np.float64]], NDArray[np.bool_]] | None = None,
) -> tuple[NDArray[np.float64], int]:
    """Section 3.6.1: the vertex of L with the least linearised risk φ + ∇φ·Δx (eq. 3.23).

    With v* = -∇Φ the vertex maximising v*·Δx is taken among the vertices of L that the
    tracker reaches by a straight move inside L; Δx = 0 (stay put) is always a candidate.

    Parameters
    ----------
    direction : (2,) float64
        v* (any positive scale).
    region : shapely.Geometry
        L in displacement coordinates.
    accept : callable, optional
        ``accept(targets (n, 2)) -> (n,) bool``: which straight moves are allowed; default:
        those inside ``region`` (:func:`straight_moves_inside`).

    Returns
    -------
    dx : (2,) float64
        The chosen displacement (m).
    n_candidates : int
        Number of vertices examined.
    """
    d = np.asarray(direction, dtype=np.float64)
    if d.shape != (2,):
        raise ValueError(f"direction must have shape (2,), got {d.shape}")
    vertices = region_vertices(region)
    if vertices.shape[0] == 0 or not np.all(np.isfinite(d)):
        return np.zeros(2), int(vertices.shape[0])
    gain = vertices @ d
    order = np.argsort(-gain)
    candidates = vertices[order][gain[order] > 0]
    if candidates.shape[0] == 0:
        return np.zeros(2), int(vertices.shape[0])
    ok = (accept or (lambda t: straight_moves_inside(region, t)))(candidates)
    if not ok.any():
        return np.zeros(2), int(vertices.shape[0])
    return candidates[int(np.argmax(ok))].copy(), int(vertices.shape[0])


def constrain_action(
    velocity: ArrayLike,
    scene: PlanarScene,
    tracker_velocity: ArrayLike,
    radius: float,
    max_accel: float,
    max_speed: float,
    dt: float,
    avoid_obstacles: bool = True,
) -> ConstrainedAction:
    """Keep the requested velocity in L (eqs. 3.1, 3.22: v* Δt ∈ L), choosing a vertex when it
    is not (section 3.6.1).

    The requested velocity v (already within the speed bound) sets R = disc(|v| Δt). If the
    straight move v Δt keeps eq. 3.24 and stays in V (:func:`clear_moves`) it is returned
    unchanged (it is then also the linearised optimum over R, which lies on R's boundary
    along -∇φ); otherwise the best vertex of L (section 3.6.1) that is reached by a clear
    straight move gives the move. A tracker already inside C backs away from the violated
    points (the only way back to L), keeping the part of the request that slides along them.

    Parameters
    ----------
    velocity : (2,) float64
        Requested velocity v* (m/s).
    scene : PlanarScene
        The slice: visibility polygon and obstacle points.
    tracker_velocity : (2,) float64
        Current tracker velocity (m/s), for the braking distance s_b.
    radius : float
        Tracker radius s_r (m).
    max_accel : float
        Maximum deceleration (m/s²).
    max_speed : float
        Speed bound V (m/s) of the back-away move inside C.
    dt : float
        Control period Δt (s), > 0.
    avoid_obstacles : bool
        Apply eq. 3.24 (False: only R ∩ V, the point tracker of section 3.7.1).
    """
    v = np.asarray(velocity, dtype=np.float64)
    if v.shape != (2,):
        raise ValueError(f"velocity must have shape (2,), got {v.shape}")
    if not dt > 0:
        raise ValueError(f"dt must be positive, got {dt}")
    if not np.all(np.isfinite(v)):
        v = np.zeros(2)
    speed = float(np.linalg.norm(v))
    origin = np.asarray(scene.origin, dtype=np.float64)[:2]
    points = np.asarray(scene.obstacle_points, dtype=np.float64).reshape(-1, 2) - origin
    points = points[np.all(np.isfinite(points), axis=1)]
    if avoid_obstacles and points.shape[0]:
        clearance = radius + braking_distance(
            points, np.asarray(tracker_velocity, dtype=np.float64)[:2], max_accel
        )
    else:
        points, clearance = np.zeros((0, 2)), np.zeros(0)

    slack = sagitta(speed * dt, clearance) if points.shape[0] else np.zeros(0)
    violated = np.linalg.norm(points, axis=1) < clearance - slack - TOL.cover
    if violated.any():
        # Inside C: restore the clearance (deficit / Δt along the mean away direction) while
        # keeping the part of the request that does not close on a violated point.
        dist = np.linalg.norm(points[violated], axis=1)
        away = -points[violated] / np.maximum(dist, TOL.length)[:, None]
        push = away.sum(axis=0)
        norm = float(np.linalg.norm(push))
        if norm <= TOL.speed:
            return ConstrainedAction(np.zeros(2), v, STATUS_CLEARANCE)
        n_hat = push / norm
        slide = v - min(float(v @ n_hat), 0.0) * n_hat
        deficit = float(np.max(clearance[violated] - dist))
        out = slide + n_hat * (deficit / dt)
        speed_out = float(np.linalg.norm(out))
        if speed_out > max_speed:
            out *= max_speed / speed_out
        return ConstrainedAction(out, v, STATUS_CLEARANCE)
    if speed <= TOL.speed:
        return ConstrainedAction(np.zeros(2), v, STATUS_FREE)

    reach = speed * dt
    visibility = visibility_region(scene.polygon, origin)

    # The exact straight move along v, tested against V - C (not against the polygonised R).
    def accept(targets: NDArray[np.float64]) -> NDArray[np.bool_]:
        return clear_moves(targets, points, clearance, visibility, slack)

    if bool(accept((v * dt)[None])[0]):
        return ConstrainedAction(v.copy(), v, STATUS_FREE)
    region = feasible_region(reach, points, clearance, visibility)
    dx, n = best_vertex(v, region, accept)
    if not np.any(dx):
        return ConstrainedAction(np.zeros(2), v, STATUS_STAY, n)
    return ConstrainedAction(dx / dt, v, STATUS_VERTEX, n)
