"""The 2-D stealth tracker of thesis chapter 4, on the planar slice.

Each step (sec. 4.2.1): V′, the target's visibility inside V, and its stealth edges G′
(sec. 4.2.2, Theorem 2); the lookout regions S′_g of width L along them (sec. 4.2.3,
fig. 4.5; without the cap at O_v by default, sec. 4.4); the feasible region
𝓛 = R ∩ S − ∪C_j, kept inside V′ (eq. 4.2, Lemma 1); and the vertex of 𝓛 that minimises
the linearised risk (sec. 4.2.4, Theorem 3):

    v* = argmin_v Φ   s.t.   v* Δt ∈ 𝓛                                    (eq. 4.1)

The risk Φ is selectable: ``"sde"``, the shortest-distance-to-escape risk of [3] used in the
thesis' experiments (sec. 4.3), or ``"vantage"``, the relative-vantage risk of chapter 3. The
chapter-3 tracker of that risk (:class:`~aerial_vantage.tracking.planar.baselines.SDE2DTracker` or
:class:`~aerial_vantage.tracking.planar.tracker.Vantage2DTracker`) runs inside this one and gives
the unconstrained action; only its direction enters the linear program of Theorem 3.

Two engineering choices beyond the thesis, both parameters: the lookout band is the part of
S_g deeper than ``margin_fraction`` L inside V′, {q ∈ V′ : m L <= dist(q, G′) <= L} (the
estimated G′ carries the target estimate's error, so a tracker right on it may already be
hidden; the band stays within S_g, so a tracker in it can leave the target's sight within
Δt, as the ``exposed_steps`` metric checks against ground truth), and R has the radius
|v*| Δt of the request's speed, as for the chapter-3 trackers (a target in no danger asks for
no motion, where the vertex rule alone always jumps to the rim of 𝓛). V′ is built for the
predicted target x′ + v′ Δt (the problem statement of sec. 4.1.2 asks for x(t+1) ∈ S(t+1)).

Emergencies: a lost target triggers the chapter-3 tracker's local recovery (sec. 3.6.3, as
in the maze of sec. 4.3.4); a tracker whose 𝓛 is empty believes itself exposed and runs for
the nearest lookout region ("quickly run outside if it detects risk of exposure", chapter 4
introduction); with no stealth edge at all there is no cover, and it tracks as in
chapter 3 (eq. 3.22).

Symbols
-------
x, x′      tracker and target positions; the geometry is built relative to x (Δx coordinates)
V, V′      tracker's visibility polygon, target's visibility inside it
G′, O_v    stealth edge and its supporting obstacle vertex
L          lookout distance (m), L = V Δt by default, Δt = ``lookout_time`` (0.5 s)
S′_g, S    lookout region of one stealth edge, their union
R, C, 𝓛    reachable disc (radius V Δt), clearance region (eq. 3.24), feasible region
v*         the unconstrained action of the chosen risk (its direction is -∇Φ)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any, ClassVar

import numpy as np
import shapely
import shapely.affinity
import shapely.ops
from numpy.typing import NDArray

from aerial_vantage.errors import UserError
from aerial_vantage.numerics import TOL
from aerial_vantage.perception.scene import LocalScene, PlanarScene
from aerial_vantage.tracking.base import MODE_TRACK, TrackerOutput
from aerial_vantage.tracking.planar.baselines import SDE2DParams, SDE2DTracker
from aerial_vantage.tracking.planar.constraints import (
    braking_distance,
    obstacle_region,
    reachable_region,
    straight_moves_inside,
    visibility_region,
)
from aerial_vantage.tracking.planar.lookout import (
    FeasibleRegion,
    best_vertex,
    feasible_region,
    geometry_rings,
    lookout_regions,
)
from aerial_vantage.tracking.planar.tracker import Vantage2DParams, Vantage2DTracker, require_planar
from aerial_vantage.tracking.planar.visibility import StealthEdges, target_visibility
from aerial_vantage.tracking.registry import TrackerContext, build_params
from aerial_vantage.tracking.terms import StealthTerms

RISKS = ("sde", "vantage")
"""Selectable risk functions Φ."""

STATUS_STEALTH = "stealth"
"""The best vertex of 𝓛 (Theorem 3)."""
STATUS_TO_LOOKOUT = "to_lookout"
"""𝓛 is empty but a lookout region exists: run for the nearest one."""
STATUS_NO_COVER = "no_cover"
"""V′ has no stealth edge: plain chapter-3 tracking inside R ∩ V − C."""
STATUS_RECOVER = "recover"
"""The target is lost: the chapter-3 local recovery (sec. 3.6.3)."""


DEFAULT_LOOKOUT_TIME = 0.5
"""Default Δt (s) of L = V Δt. The thesis leaves Δt as "a determined time span" (sec. 4.1.2).
One control period (0.1 s, L = 0.2 m at V = 2 m/s) makes the lookout band thinner than what
the tracker can know of the target's view: the target estimate on the planar slice is off by
0.3-1 m where the target half hides behind a corner, exactly where the stealth edges move.
Five periods give L = 1 m at V = 2 m/s; the ``exposed_steps`` metric uses the same slack for
every tracker."""


@dataclass(frozen=True)
class StealthParams:
    """Parameters of the stealth tracker (``tracker_params`` of a run)."""

    lookout: float = 0.0
    """Lookout distance L (m) of sec. 4.1.2; 0 = V Δt with Δt = ``lookout_time``."""
    lookout_time: float = DEFAULT_LOOKOUT_TIME
    """Δt (s) of L = V Δt: the "determined time span" within which the tracker must be able to
    leave the target's sight (sec. 4.1.2)."""
    risk: str = "vantage"
    """Risk Φ: ``"vantage"`` (chapter 3) or ``"sde"`` (the thesis' experiments, sec. 4.3; it
    drives to the rim of 𝓛 even when the target is safe, and lost the target more often in
    the bundled worlds)."""
    drop_ov_cap: bool = True
    """Leave out the cap of S′_g about O_v (sec. 4.4, fig. 4.11)."""
    avoid_obstacles: bool = True
    """Subtract the clearance region C of eq. 3.24 from 𝓛."""
    sigma: float = 0.5
    """Heading spread σ (rad) of the vantage risk's prediction (sec. 3.5.1)."""
    recovery_steps: int = 10
    """Steps of the swing of sec. 3.6.3 before heading for the last seen position."""
    arrive_tolerance: float = 0.5
    """Distance (m) to the last seen position at which recovery gives up."""
    max_yaw_rate: float = 1.5
    """Yaw-rate bound (rad/s) for a limited FoV (eqs. 3.16-3.17)."""
    margin_fraction: float = 0.5
    """m, in [0, 1): the lookout band is {q ∈ V′ : m L <= dist(q, G′) <= L}, the part of
    S_g (sec. 4.1.2) at least m L deep. The estimated G′ is off by the target estimate's
    error (the centroid of last sweep's hits) and the laser's corner sampling, so a tracker
    right on it may already have lost the target; a band wider than S_g would leave it
    unable to run outside within Δt."""
    predict: bool = True
    """Build V′ for the predicted target x′(t+1) = x′ + v′ Δt: the problem statement of
    sec. 4.1.2 asks for x′(t+1) ∈ V(x(t+1)) and x(t+1) ∈ S(t+1)."""

    def __post_init__(self) -> None:
        if self.risk not in RISKS:
            raise UserError(
                f"tracker 'stealth2d': parameter 'risk' must be one of {', '.join(RISKS)}, "
                f"got {self.risk!r}"
            )
        for key in ("lookout", "recovery_steps"):
            value = getattr(self, key)
            if not (math.isfinite(value) and value >= 0):
                raise UserError(
                    f"tracker 'stealth2d': parameter {key!r} must be a number >= 0, got {value!r}"
                )
        if not (math.isfinite(self.lookout_time) and self.lookout_time > 0):
            raise UserError(
                "tracker 'stealth2d': parameter 'lookout_time' must be a time > 0 s, "
                f"got {self.lookout_time!r}"
            )
        if not (math.isfinite(self.margin_fraction) and 0.0 <= self.margin_fraction < 1.0):
            raise UserError(
                "tracker 'stealth2d': parameter 'margin_fraction' must be a number in [0, 1), "
                f"got {self.margin_fraction!r}"
            )
        for key in ("sigma", "arrive_tolerance", "max_yaw_rate"):
            value = getattr(self, key)
            if not (math.isfinite(value) and value > 0):
                raise UserError(
                    f"tracker 'stealth2d': parameter {key!r} must be a positive number, "
                    f"got {value!r}"
                )


@dataclass(frozen=True, eq=False)
class StealthPlan:
    """The geometry of one decision, in world coordinates (for tests and recordings).

    Attributes
    ----------
    v_prime : (m, 2) float64
        V′ (m).
    edges : StealthEdges
        Its stealth edges G′.
    lookouts : list of shapely.Polygon
        The lookout band of each stealth edge: S′_g of width L, minus the first
        ``margin_fraction`` L of depth into V′ (empty for unsupported edges).
    feasible : FeasibleRegion
        𝓛 (eq. 4.2).
    lookout : float
        L (m).
    """

    v_prime: NDArray[np.float64]
    edges: StealthEdges
    lookouts: list[shapely.Polygon]
    feasible: FeasibleRegion
    lookout: float


class StealthTracker:
    """Track the target on ``scene.planar`` from inside the lookout regions (chapter 4).

    Besides the chapter-3 tracker's, the terms of :meth:`act` hold its plan,
    :class:`~aerial_vantage.tracking.terms.StealthTerms`: the status (``STATUS_*``), L, V′,
    G′, the lookout regions and 𝓛 (rings, for recordings), whether the tracker stands in a
    lookout band and the O_v of every band it stands in (which lookout region it uses, so a
    switch between regions shows as a change of O_v).
    """

    name: ClassVar[str] = "stealth2d"
    planar: ClassVar[bool] = True

    def __init__(self, context: TrackerContext, params: StealthParams = StealthParams()) -> None:
        self.context = context
        self.params = params
        common: dict[str, Any] = dict(
            avoid_obstacles=params.avoid_obstacles,
            recovery_steps=params.recovery_steps,
            arrive_tolerance=params.arrive_tolerance,
            max_yaw_rate=params.max_yaw_rate,
        )
        # Without the guard of a target outside D (vantage2d's EDGE_GUARD): the step here is
        # bounded by the request's speed, and the guard's pre-emptive motion walks the tracker
        # to the rim of the lookout regions, where the target estimate's error exposes it
        # (fig. 4.6's corridor: 21 exposed steps of 250 instead of 11).
        self.risk_tracker: SDE2DTracker | Vantage2DTracker = (
            SDE2DTracker(context, SDE2DParams(**common))
            if params.risk == "sde"
            else Vantage2DTracker(
                context, Vantage2DParams(sigma=params.sigma, guard=False, **common)
            )
        )
        self.reset()

    @classmethod
    def from_params(cls, context: TrackerContext, params: dict[str, Any]) -> StealthTracker:
        return cls(context, build_params(StealthParams, cls.name, params))

    def reset(self) -> None:
        """Forget the chapter-3 tracker's recovery memory and heading history."""
        self.risk_tracker.reset()

    def lookout_distance(self, dt: float) -> float:
        """L (m): the parameter, or V Δt (sec. 4.1.2) with Δt = ``lookout_time`` (not the
        control period ``dt``, which only bounds one step's reach)."""
        if self.params.lookout > 0:
            return self.params.lookout
        return self.context.max_speed * self.params.lookout_time

    def plan(
        self,
        planar: PlanarScene,
        target: NDArray[np.float64],
        clearance: Any,
        dt: float,
        reach: float | None = None,
    ) -> StealthPlan:
        """V′, G′, S′_g and 𝓛 for the target at ``target`` (sec. 4.2), in world coordinates: the
        region in which :meth:`act` solves v* = argmin Φ s.t. v* Δt ∈ 𝓛 (eq. 4.1).

        Parameters
        ----------
        planar : PlanarScene
            The slice.
        target : (2,) float64
            Target position estimate x′ (m).
        clearance : shapely geometry or None
            ∪C_j relative to the tracker (eq. 3.24); None for none.
        dt : float
            Control period Δt (s).
        reach : float, optional
            Radius of R (m); default V Δt.
        """
        x = np.asarray(planar.origin, dtype=np.float64)[:2]
        vis = target_visibility(
            planar.polygon - x, np.zeros(2), target - x, planar.max_range, planar.is_obstacle
        )
        lookout = self.lookout_distance(dt)
        v_prime = vis.shape()
        margin = self.params.margin_fraction * lookout
        keep_in = v_prime.buffer(-margin, join_style="mitre") if margin > 0 else v_prime
        lookouts = [
            s.intersection(keep_in) if not s.is_empty else s
            for s in lookout_regions(vis.edges, lookout, self.params.drop_ov_cap)
        ]
        reach = self.context.max_speed * dt if reach is None else reach
        feasible = feasible_region(reachable_region(reach), lookouts, avoid=clearance)
        shift = shapely.affinity.translate
        world = FeasibleRegion(
            shift(feasible.region, *x), [p + x for p in feasible.pieces], feasible.vertices + x
        )
        edges = StealthEdges(
            vis.edges.start + x, vis.edges.end + x, vis.edges.side, vis.edges.supported
        )
        return StealthPlan(vis.polygon + x, edges, [shift(s, *x) for s in lookouts], world, lookout)

    def act(self, scene: LocalScene, dt: float) -> TrackerOutput:
        planar = require_planar(scene, self.name)
        # The chapter-3 tracker of the chosen risk: its request is v* of eq. 4.1 unconstrained,
        # its own constrained action and recovery are the emergencies.
        inner = self.risk_tracker.act(scene, dt)
        if inner.mode != MODE_TRACK:
            terms = replace(inner.terms, stealth=StealthTerms(STATUS_RECOVER))
            return TrackerOutput(inner.velocity, inner.yaw_rate, inner.mode, terms=terms)
        constraint = inner.terms.constraint
        request = (
            np.asarray(constraint.request, dtype=np.float64)[:2]
            if constraint is not None
            else np.zeros(2)
        )

        x = np.asarray(planar.origin, dtype=np.float64)[:2]
        v_now = np.nan_to_num(np.asarray(scene.tracker.velocity, dtype=np.float64)[:2])
        target = np.asarray(scene.target.position, dtype=np.float64)[:2]
        if self.params.predict:
            # x′(t+1) = x′ + v′ Δt with |v′| <= V (V′ <= V, sec. 3.1.2): the estimate is noisy
            v_t = np.nan_to_num(np.asarray(scene.target.velocity, dtype=np.float64)[:2])
            speed_t = float(np.linalg.norm(v_t))
            if speed_t > self.context.max_speed:
                v_t = v_t * (self.context.max_speed / speed_t)
            target = target + v_t * dt
        reach = self.context.max_speed * dt
        points, s_rb = self._clearances(planar, x, v_now, reach)
        c_region = obstacle_region(points, s_rb) if points.shape[0] else None
        # The request's speed bounds the step, as for the chapter-3 trackers (R = disc(|v| Δt)):
        # a target in no danger asks for no motion, and the vertex rule alone would always
        # jump to the rim of 𝓛.
        reach_request = min(float(np.linalg.norm(request)), self.context.max_speed) * dt
        plan = self.plan(planar, target, c_region, dt, reach_request)
        motion = reachable_region(reach)  # R ∩ V − C at full speed: where one straight step may go
        visibility = visibility_region(planar.polygon, x)
        if visibility is not None:
            motion = motion.intersection(visibility)
        if c_region is not None:
            motion = motion.difference(c_region)

        dx, status = self._choose(plan, x, request, motion, c_region)
        velocity = inner.velocity[:2] if status == STATUS_NO_COVER else dx / dt
        speed = float(np.linalg.norm(velocity))
        if speed > self.context.max_speed:
            velocity = velocity * (self.context.max_speed / speed)

        here = shapely.Point(x).buffer(TOL.cover)
        inside = np.array([not s.is_empty and s.intersects(here) for s in plan.lookouts], bool)
        stealth = StealthTerms(
            status=status,
            request=request,
            lookout=plan.lookout,
            v_prime=plan.v_prime,
            edges=np.stack([plan.edges.start, plan.edges.end], axis=1),
            lookout_regions=[r for s in plan.lookouts for r in geometry_rings(s)],
            feasible_region=geometry_rings(plan.feasible.region),
            feasible_pieces=plan.feasible.pieces,
            in_lookout=bool(inside.any()),
            lookout_vertices=plan.edges.start[inside].reshape(-1, 2),
        )
        # the chapter-3 tracker's constraints did not choose this step: its request is the
        # stealth plan's
        terms = replace(inner.terms, constraint=None, stealth=stealth)
        out = np.zeros(3)
        out[:2] = velocity
        return TrackerOutput(out, yaw_rate=inner.yaw_rate, mode=MODE_TRACK, terms=terms)

    # -- helpers -------------------------------------------------------------------------

    def _clearances(
        self, planar: PlanarScene, x: NDArray[np.float64], v_now: NDArray[np.float64], reach: float
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Obstacle points that can cut R (relative to x) and s_r + s_b for each (eq. 3.24)."""
        if not self.params.avoid_obstacles:
            return np.zeros((0, 2)), np.zeros(0)
        points = np.asarray(planar.obstacle_points, dtype=np.float64).reshape(-1, 2) - x
        points = points[np.all(np.isfinite(points), axis=1)]
        s_rb = self.context.radius + braking_distance(points, v_now, self.context.max_accel)
        near = np.linalg.norm(points, axis=1) < reach + s_rb
        return points[near], s_rb[near]

    def _choose(
        self,
        plan: StealthPlan,
        x: NDArray[np.float64],
        request: NDArray[np.float64],
        motion: Any,
        clearance: Any,
    ) -> tuple[NDArray[np.float64], str]:
        """Δx (relative to x) by Theorem 3, or the emergency step when 𝓛 is empty."""
        origin = shapely.Point(0.0, 0.0)
        if not plan.feasible.is_empty:
            region = shapely.affinity.translate(plan.feasible.region, *(-x))
            candidates = plan.feasible.vertices - x
            if motion.buffer(TOL.cover).contains(origin):
                # a vertex counts only if the straight move to it is collision-free
                candidates = candidates[straight_moves_inside(motion, candidates)]
            # else the tracker is already inside C: every vertex of 𝓛 lies outside C, and
            # any of them restores the clearance
            stay = bool(region.buffer(TOL.cover).contains(origin))
            if candidates.shape[0]:
                dx, _ = best_vertex(candidates, np.zeros(2), -request, include_stay=stay)
                return dx, STATUS_STEALTH
            if stay:
                return np.zeros(2), STATUS_STEALTH
        lookouts = [shapely.affinity.translate(s, *(-x)) for s in plan.lookouts if not s.is_empty]
        if not lookouts:
            return np.zeros(2), STATUS_NO_COVER
        cover = shapely.union_all(lookouts)
        if clearance is not None and not cover.difference(clearance).is_empty:
            cover = cover.difference(clearance)
        if cover.buffer(TOL.cover).contains(origin):
            return np.zeros(2), STATUS_STEALTH  # in S, and no step of the request's length helps
        # exposed: run for the nearest clear point of a lookout region, one step at most
        if motion.is_empty:
            return np.zeros(2), STATUS_TO_LOOKOUT
        goal = shapely.ops.nearest_points(cover, origin)[0]
        step = shapely.ops.nearest_points(motion, goal)[0]
        return np.array(step.coords[0]), STATUS_TO_LOOKOUT
