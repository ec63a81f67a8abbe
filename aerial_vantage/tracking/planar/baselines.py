"""The planar baselines of thesis section 3.4.3: the visual servo and the SDE tracker.

* **servo2d** — "the tracker tries to minimize its distance to the target": fly at the target
  estimate, stopping at a stand-off; on a lost target it heads straight for the last seen
  position (section 3.7.2).
* **sde2d** — the shortest-distance-to-escape tracker of [3] (González-Baños et al.): for an
  occlusion edge its risk is a monotonic function of r/e and ignores r' (section 3.4.3):

      φ_SDE = (r / e)²,
      -∇φ_SDE = 2 (r / e²) r̂ + 2 (r² / e³) n̂,

  with n̂ the swing direction of the edge, taken to raise e at unit rate (so the action does
  not depend on where along the edge the target is, fig. 3.12). Without velocity prediction
  the edges are weighted by their proximity to the target, p_i ∝ 1/e_i (fig. 3.14a: the
  closer edge gets the higher risk), normalised over the occlusion and range edges.

Both get the vantage tracker's emergency actions, as in the thesis' comparisons (section
3.7.1): the constraints of section 3.6 (:mod:`~aerial_vantage.tracking.planar.constraints`,
with the FoV cone of a limited FoV) and, for sde2d, the local recovery of section 3.6.3. The
sensor-limit edges (section 3.4.2) use the shared terms of
:mod:`~aerial_vantage.tracking.planar.tracker` for sde2d — the target velocity from the same short
history of detections, the same range-edge term and FoV yaw, the same gain — so that the
comparison with vantage2d isolates the occlusion risk; servo2d turns its FoV onto the target.

Symbols as in :mod:`aerial_vantage.tracking.planar` (r, r̂, n̂, e, r', δθ).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from aerial_vantage.numerics import TOL
from aerial_vantage.perception.scene import GAP_OCCLUSION, GAP_RANGE, LocalScene
from aerial_vantage.tracking.base import MODE_IDLE, MODE_RECOVER, MODE_TRACK, TrackerOutput
from aerial_vantage.tracking.planar.gaps import probability_segments
from aerial_vantage.tracking.planar.recovery import bearing_yaw_rate
from aerial_vantage.tracking.planar.tracker import (
    RECOVER_DONE,
    TWO_PI,
    PlanarRecovery,
    TargetHistory,
    centring_yaw_rate,
    check_non_negative,
    check_positive,
    combine_actions,
    constrained_output,
    escape_action,
    fov_risk,
    gap_geometries,
    occlusion_geometry,
    range_risk,
    require_planar,
    shortest_escape_distance,
)
from aerial_vantage.tracking.registry import TrackerContext, build_params
from aerial_vantage.tracking.terms import GapTerms, RecoveryTerms, TrackerTerms

SDE_EPS = 0.05
"""Floor (m) on e in the SDE risk, so a target on the edge gives a large but finite action."""


def sde_risk(r: ArrayLike, e: ArrayLike) -> NDArray[np.float64]:
    """φ_SDE = (r / e)² of each occlusion edge ([3], section 3.4.3).

    Parameters
    ----------
    r, e : (g,) float64
        Tracker's distance to O_v and target's shortest distance to escape (m).

    Returns
    -------
    (g,) float64 (dimensionless)
    """
    r = np.asarray(r, dtype=np.float64)
    e = np.maximum(np.asarray(e, dtype=np.float64), SDE_EPS)
    return (r / e) ** 2


def sde_gradient(
    r: ArrayLike, e: ArrayLike, r_hat: ArrayLike, n_hat: ArrayLike
) -> NDArray[np.float64]:
    """-∇φ_SDE = 2 (r / e²) r̂ + 2 (r² / e³) n̂ (module docstring), per edge.

    Parameters
    ----------
    r, e : (g,) float64
    r_hat, n_hat : (g, 2) float64

    Returns
    -------
    (g, 2) float64 (1/m)
    """
    r = np.asarray(r, dtype=np.float64)
    e = np.maximum(np.asarray(e, dtype=np.float64), SDE_EPS)
    return (2.0 * r / e**2)[:, None] * np.asarray(r_hat) + (2.0 * r**2 / e**3)[
        :, None
    ] * np.asarray(n_hat)


def sde_weights(e: ArrayLike) -> NDArray[np.float64]:
    """p_i ∝ 1 / e_i, normalised to sum 1 (closer edges weigh more, fig. 3.14a)."""
    e = np.maximum(np.asarray(e, dtype=np.float64).reshape(-1), SDE_EPS)
    w = 1.0 / e
    return w / w.sum() if w.shape[0] else w


def _clip(v: NDArray[np.float64], bound: float) -> NDArray[np.float64]:
    v = np.nan_to_num(np.asarray(v, dtype=np.float64))
    speed = float(np.linalg.norm(v))
    return v * (bound / speed) if speed > bound else v


@dataclass(frozen=True)
class Servo2DParams:
    """Parameters of the planar visual servo."""

    standoff: float = 2.0
    """Distance (m) kept from the target estimate."""
    gain: float = 1.0
    """Proportional gain (1/s) on the distance error."""
    max_yaw_rate: float = 1.5
    """Yaw-rate bound (rad/s) for keeping the target centred in a limited FoV."""
    avoid_obstacles: bool = True
    """Obstacle avoidance, eq. 3.24."""
    fov_margin: float = math.radians(45.0)
    """Margin (rad) of the FoV cone the velocity is kept in for a limited FoV (shared with
    the other planar trackers; the servo flies at the target, inside the cone)."""
    local_recovery: bool = False
    """Use the local recovery of section 3.6.3 instead of heading straight for the last seen
    position (the thesis' servo does the latter, section 3.7.2)."""
    recovery_steps: int = 10
    """Swing steps of the local recovery (with ``local_recovery``)."""
    arrive_tolerance: float = 0.5
    """Distance (m) to the last seen position at which a recovery gives up."""
    search_time: float = 0.0
    """Seconds (s) of search at the last seen position before giving up, or 0 to stop there
    as section 3.6.3 does (:class:`~aerial_vantage.tracking.planar.recovery.PlanarRecovery`;
    this project's addition)."""
    sweep: bool = True
    """With a limited FoV and nothing left to fly to while the target is lost (at the last
    seen position P, the search over, or the target never seen), turn at the yaw bound,
    starting the short way towards P, until it is found
    (:meth:`~aerial_vantage.tracking.planar.recovery.PlanarRecovery.yaw_rate`; this
    project's addition); False: hold still, facing P."""

    def __post_init__(self) -> None:
        check_positive(self, ("gain", "max_yaw_rate", "arrive_tolerance"))
        check_non_negative(self, ("standoff", "recovery_steps", "fov_margin", "search_time"))


class Servo2DTracker:
    """Visual servo on the planar slice (section 3.4.3)."""

    name: ClassVar[str] = "servo2d"
    planar: ClassVar[bool] = True

    def __init__(self, context: TrackerContext, params: Servo2DParams | None = None) -> None:
        self.context = context
        self.params = params = Servo2DParams() if params is None else params
        swing = params.recovery_steps if params.local_recovery else 0
        self.recovery = PlanarRecovery(
            swing, params.arrive_tolerance, params.search_time, params.sweep
        )

    @classmethod
    def from_params(cls, context: TrackerContext, params: dict[str, Any]) -> Servo2DTracker:
        return cls(context, build_params(Servo2DParams, cls.name, params))

    def reset(self) -> None:
        """Forget the recovery memory."""
        self.recovery.reset()

    def act(self, scene: LocalScene, dt: float) -> TrackerOutput:
        planar = require_planar(scene, self.name)
        origin = np.asarray(planar.origin, dtype=np.float64)[:2]
        est = scene.target
        target = np.asarray(est.position, dtype=np.float64)[:2]
        if est.tracked and np.all(np.isfinite(target)):
            if est.detected:
                self.recovery.observe(planar, target, velocity=est.velocity)
            offset = target - origin
            dist = float(np.linalg.norm(offset))
            speed = min(
                self.context.max_speed, self.params.gain * max(dist - self.params.standoff, 0.0)
            )
            v_request = offset / dist * speed if dist > TOL.length else np.zeros(2)
            edges = gap_geometries(planar)
            sde = shortest_escape_distance(edges, target)
            thought = TrackerTerms(
                risk=0.0,
                sde=float(sde.min()) if sde.shape[0] else math.inf,
                v_star=v_request.copy(),
            )
            mode = MODE_TRACK
            yaw_rate = 0.0
            if planar.fov < TWO_PI - TOL.full_turn:
                yaw_rate = bearing_yaw_rate(
                    origin, planar.heading, target, self.params.max_yaw_rate, dt
                )
        else:
            v_request, phase = self.recovery.velocity(origin, self.context.max_speed, planar, dt)
            thought = TrackerTerms(risk=0.0, recovery=RecoveryTerms(phase))
            mode = MODE_IDLE if phase == RECOVER_DONE else MODE_RECOVER
            yaw_rate = self.recovery.yaw_rate(
                origin, planar.heading, planar.fov, phase, self.params.max_yaw_rate, dt
            )
        return constrained_output(self, planar, scene, v_request, yaw_rate, mode, thought, dt)


@dataclass(frozen=True)
class SDE2DParams:
    """Parameters of the planar SDE tracker."""

    gain: float = 3.0
    """Dimensionless gain: the velocity is gain V² Δt Σ p_i (-∇φ_i), clipped to V, and the
    range edge's gain V² / Δt (the shared term); the same value as vantage2d's gain."""
    max_yaw_rate: float = 1.5
    """Yaw-rate bound (rad/s) for guarding FoV edges (eqs. 3.16-3.17)."""
    escape_horizon: float = 3.0
    """τ (s) of the shared sensor-limit terms
    (:func:`~aerial_vantage.tracking.planar.occlusion.escape_action`)."""
    avoid_obstacles: bool = True
    """Obstacle avoidance, eq. 3.24."""
    fov_margin: float = math.radians(45.0)
    """Margin (rad) of the FoV cone the velocity is kept in for a limited FoV, as vantage2d."""
    fov_centring: float = 0.3
    """τ_c (s) of the FoV yaw, as vantage2d
    (:func:`~aerial_vantage.tracking.planar.surfaces.centring_yaw_rate`); 0 = the escape-rate
    yaw."""
    velocity_window: int = 6
    """Detections of the target's short history for v' of the sensor-limit terms, as
    vantage2d (:class:`~aerial_vantage.tracking.planar.heading.TargetHistory`)."""
    position_sigma: float = 0.1
    """σ_p (m) of a detected target position."""
    recovery_steps: int = 10
    """Swing steps of the local recovery of section 3.6.3."""
    arrive_tolerance: float = 0.5
    """Distance (m) to the last seen position at which recovery gives up."""
    search_time: float = 0.0
    """Seconds (s) of search at the last seen position before giving up, or 0 to stop there
    as section 3.6.3 does (:class:`~aerial_vantage.tracking.planar.recovery.PlanarRecovery`;
    this project's addition)."""
    sweep: bool = True
    """With a limited FoV and nothing left to fly to while the target is lost (at the last
    seen position P, the search over, or the target never seen), turn at the yaw bound,
    starting the short way towards P, until it is found
    (:meth:`~aerial_vantage.tracking.planar.recovery.PlanarRecovery.yaw_rate`; this
    project's addition); False: hold still, facing P."""

    def __post_init__(self) -> None:
        check_positive(
            self, ("max_yaw_rate", "escape_horizon", "arrive_tolerance", "position_sigma")
        )
        check_non_negative(
            self,
            (
                "gain",
                "recovery_steps",
                "fov_margin",
                "fov_centring",
                "velocity_window",
                "search_time",
            ),
        )


class SDE2DTracker:
    """The shortest-distance-to-escape tracker of [3] with the vantage tracker's emergency
    actions (sections 3.4.3 and 3.7.1)."""

    name: ClassVar[str] = "sde2d"
    planar: ClassVar[bool] = True

    def __init__(self, context: TrackerContext, params: SDE2DParams | None = None) -> None:
        self.context = context
        self.params = params = SDE2DParams() if params is None else params
        self.recovery = PlanarRecovery(
            params.recovery_steps,
            params.arrive_tolerance,
            params.search_time,
            params.sweep,
        )
        self.history = TargetHistory(params.velocity_window, params.position_sigma)
        self.reset()

    @classmethod
    def from_params(cls, context: TrackerContext, params: dict[str, Any]) -> SDE2DTracker:
        return cls(context, build_params(SDE2DParams, cls.name, params))

    def reset(self) -> None:
        """Forget the recovery memory and the target's history."""
        self.recovery.reset()
        self.history.reset()

    def act(self, scene: LocalScene, dt: float) -> TrackerOutput:
        planar = require_planar(scene, self.name)
        origin = np.asarray(planar.origin, dtype=np.float64)[:2]
        heading = float(planar.heading)
        est = scene.target
        target = np.asarray(est.position, dtype=np.float64)[:2]
        V = self.context.max_speed
        target_velocity, _ = self.history.update(scene)

        if not (est.tracked and np.all(np.isfinite(target))):
            v_request, phase = self.recovery.velocity(origin, V, planar, dt)
            thought = TrackerTerms(risk=0.0, recovery=RecoveryTerms(phase))
            yaw_rate = self.recovery.yaw_rate(
                origin, heading, planar.fov, phase, self.params.max_yaw_rate, dt
            )
            mode = MODE_IDLE if phase == RECOVER_DONE else MODE_RECOVER
            return constrained_output(self, planar, scene, v_request, yaw_rate, mode, thought, dt)

        edges = gap_geometries(planar)
        if est.detected:
            self.recovery.observe(planar, target, edges, velocity=est.velocity)
        gaps = planar.gaps
        kind = np.asarray(gaps.kind)
        g = len(gaps)
        risk = np.zeros(g)
        action = np.zeros((g, 2))
        e_all = shortest_escape_distance(edges, target)

        occl = np.flatnonzero(kind == GAP_OCCLUSION)
        if occl.shape[0]:
            geom = occlusion_geometry(
                origin, gaps.start[occl], gaps.side[occl], target, target_velocity
            )
            ok = geom.r > TOL.length
            risk[occl] = np.where(ok, sde_risk(geom.r, geom.e), 0.0)
            action[occl] = np.where(
                ok[:, None], sde_gradient(geom.r, geom.e, geom.r_hat, geom.n_hat), 0.0
            )
            e_all[occl] = geom.e
        weighted = np.flatnonzero((kind == GAP_OCCLUSION) | (kind == GAP_RANGE))
        p = np.zeros(g)
        if weighted.shape[0]:
            p[weighted] = sde_weights(e_all[weighted])
        v_star = combine_actions(p, action)  # eq. 3.20 with the SDE weights
        v_occlusion = _clip(v_star * (self.params.gain * V**2 * dt), V)

        # Sensor-limit edges: the shared t_esc terms of section 3.4.2.
        at_rest = np.zeros(2)
        tau = self.params.escape_horizon
        rng = range_risk(origin, target, target_velocity, at_rest, planar.max_range)
        range_idx = np.flatnonzero(kind == GAP_RANGE)
        v_range = np.zeros(2)
        if range_idx.shape[0]:
            push = escape_action(rng.t_esc[:1], rng.push[:1], V, dt, tau)[0]
            v_range = _clip(push * (p[range_idx].sum() * self.params.gain * V**2 / dt), V)
            risk[range_idx] = rng.t_esc[0]
        v_request = _clip(v_occlusion + v_range, V)

        yaw_rate = 0.0
        if planar.fov < TWO_PI - TOL.full_turn:
            fov = fov_risk(origin, heading, planar.fov, target, target_velocity, at_rest, 0.0)
            w_max = self.params.max_yaw_rate
            if (fov.delta_theta < 0).any():
                yaw_rate = w_max * (1.0 if fov.delta_theta[1] < 0 else -1.0)
            elif self.params.fov_centring > 0:
                yaw_rate = centring_yaw_rate(fov, self.params.fov_centring, w_max)
            else:
                turn = escape_action(fov.t_esc, np.array([-1.0, 1.0]), w_max, dt, tau)
                omega = float(turn.sum()) * self.params.gain * w_max**2 / dt
                yaw_rate = float(
                    np.clip(np.nan_to_num(omega, posinf=w_max, neginf=-w_max), -w_max, w_max)
                )

        gap_terms = GapTerms(
            kind=kind.astype(np.int8),
            risk=risk,
            prob=p,
            action=action,
            prob_segments=probability_segments(origin, edges[:g], p),
        )
        thought = TrackerTerms(
            risk=float(p @ np.where(kind == GAP_OCCLUSION, risk, 0.0)) if g else 0.0,
            sde=float(e_all.min()) if g else math.inf,
            v_star=v_star,
            gaps=gap_terms,
        )
        return constrained_output(self, planar, scene, v_request, yaw_rate, MODE_TRACK, thought, dt)
