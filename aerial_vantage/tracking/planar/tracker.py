"""The 2-D vantage tracker of thesis chapter 3, on the planar slice.

Each step: per-edge risks and actions (sections 3.4.1-3.4.2, :mod:`.occlusion`,
:mod:`.surfaces`), heading probabilities over the gap zones (eq. 3.21, :mod:`.heading`,
:mod:`.gaps`), v* = Σ p_i v_i* (eq. 3.20), its velocity constrained to L (section 3.6,
:mod:`.constraints`); the FoV edges set the yaw rate. A lost target triggers the local
recovery of section 3.6.3 (:mod:`.recovery`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import shapely
from numpy.typing import NDArray

from aerial_vantage.numerics import TOL
from aerial_vantage.perception.scene import (
    GAP_FOV,
    GAP_OCCLUSION,
    GAP_RANGE,
    LocalScene,
    PlanarScene,
)
from aerial_vantage.tracking.base import MODE_IDLE, MODE_RECOVER, MODE_TRACK, TrackerOutput
from aerial_vantage.tracking.planar.gaps import (
    fov_gap_sides,
    gap_geometries,
    gap_zones,
    probability_segments,
    shortest_escape_distance,
)
from aerial_vantage.tracking.planar.heading import (
    HeadingProbabilities,
    TargetHistory,
    action_velocity,
    combine_actions,
    heading_distribution,
    heading_probabilities,
    zones_intervals,
)
from aerial_vantage.tracking.planar.occlusion import (
    EDGE_ESCAPE,
    EDGE_SAFE,
    EDGE_VANTAGE,
    escape_action,
    occlusion_geometry,
    occlusion_risk,
)
from aerial_vantage.tracking.planar.recovery import RECOVER_DONE, PlanarRecovery
from aerial_vantage.tracking.planar.shared import (
    TWO_PI,
    check_non_negative,
    check_positive,
    constrained_output,
    require_planar,
)
from aerial_vantage.tracking.planar.surfaces import centring_yaw_rate, fov_risk, range_risk
from aerial_vantage.tracking.registry import TrackerContext, build_params
from aerial_vantage.tracking.terms import GapTerms, RecoveryTerms, TrackerTerms

KIND_MIN_RANGE = 3
"""Kind code of the D_min pseudo-edge appended to the scene's gaps (not a GapEdges kind)."""


@dataclass(frozen=True)
class Vantage2DParams:
    """Parameters of the 2-D vantage tracker (``[tracker]`` keys of a world file)."""

    sigma: float = 0.5
    """Heading spread σ of the target motion model (rad), section 3.1.2."""
    delta: float = 0.0
    """Gap-zone width δ (m), section 3.5.1; 0 = the target's one-step reach η V Δt."""
    eta: float = 1.0
    """η = V'/V, the assumed ratio of the target's speed bound to the tracker's."""
    gain: float = 3.0
    """Dimensionless gain of :func:`action_velocity` (1 = full speed one step deep in D).
    Section 3.6.1 moves at full speed along v* (the best vertex of L) whatever its size; a
    finite gain keeps the action fading to zero as the target leaves D, and 3 asks for full
    speed a third of a step deep."""
    max_yaw_rate: float = 1.5
    """Yaw-rate bound (rad/s) for guarding FoV edges (eqs. 3.16-3.17)."""
    escape_horizon: float = 3.0
    """τ (s) of :func:`escape_action`: an edge the target would cross within τ asks for the
    full speed (or yaw rate)."""
    min_range: float = 0.0
    """D_min (m) of a minimum-range edge (section 3.4.2); 0 = none."""
    avoid_obstacles: bool = True
    """Obstacle avoidance, eq. 3.24 (False: the point tracker of section 3.7.1)."""
    recovery_steps: int = 10
    """Steps of the swing of section 3.6.3 before heading for the last seen position."""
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
    fov_margin: float = math.radians(45.0)
    """Margin (rad) inside each FoV limit of the cone the velocity is kept in for a limited
    FoV (:func:`~aerial_vantage.tracking.planar.constraints.fov_cone`)."""
    fov_centring: float = 0.3
    """τ_c (s) of :func:`centring_yaw_rate`: a limited FoV turns with the target and centres
    it within τ_c; 0 = the escape-rate yaw of eqs. 3.16-3.17 over the FoV gap edges."""
    velocity_window: int = 6
    """Detections in the short history whose straight-line fit gives v' (section 3.5.1,
    :func:`history_velocity`); below 3 the perception's estimate is used as it is."""
    position_sigma: float = 0.1
    """σ_p (m): the standard deviation of a detected target position, for σ_v of the fit."""
    guard: bool = True
    """Theorem 1's action for a target outside D that closes on G (EDGE_GUARD, eq. 3.13, at
    the escape rate; :func:`occlusion_risk`); False: a target outside D asks for nothing."""

    def __post_init__(self) -> None:
        check_positive(
            self,
            (
                "sigma",
                "eta",
                "max_yaw_rate",
                "escape_horizon",
                "arrive_tolerance",
                "position_sigma",
            ),
        )
        check_non_negative(
            self,
            (
                "delta",
                "gain",
                "min_range",
                "recovery_steps",
                "search_time",
                "velocity_window",
                "fov_margin",
                "fov_centring",
            ),
        )


class Vantage2DTracker:
    """The vantage tracker of chapter 3 on ``scene.planar``.

    Each step: per-edge risks and actions (sections 3.4.1-3.4.2), heading probabilities over
    the gap zones (eq. 3.21), v* = Σ p_i v_i* (eq. 3.20), its velocity (:func:`action_velocity`)
    constrained to L (section 3.6); the FoV edges set the yaw rate. A lost target triggers
    the local recovery of section 3.6.3.
    """

    name: ClassVar[str] = "vantage2d"
    planar: ClassVar[bool] = True

    def __init__(self, context: TrackerContext, params: Vantage2DParams | None = None) -> None:
        self.context = context
        self.params = params = Vantage2DParams() if params is None else params
        self.recovery = PlanarRecovery(
            params.recovery_steps,
            params.arrive_tolerance,
            params.search_time,
            params.sweep,
        )
        self.history = TargetHistory(params.velocity_window, params.position_sigma)
        self.reset()

    @classmethod
    def from_params(cls, context: TrackerContext, params: dict[str, Any]) -> Vantage2DTracker:
        return cls(context, build_params(Vantage2DParams, cls.name, params))

    def reset(self) -> None:
        """Forget the recovery memory and the target's history."""
        self.recovery.reset()
        self.history.reset()

    # -- the steps of one decision ---------------------------------------------------------

    def edge_actions(
        self, planar: PlanarScene, target: NDArray, target_velocity: NDArray, dt: float
    ) -> dict[str, Any]:
        """Per-edge risk, mode and action for the scene's gaps (plus the D_min edge).

        Escape times are those of the current target motion with the tracker at rest (its
        own motion is what is being chosen).

        Returns
        -------
        dict
            (n,) / (n, 2) arrays over the n edges: ``risk`` (t_r.v for occlusion edges, t_esc
            for the others; s), ``t_esc`` (s), ``mode`` (EDGE_*), ``action`` (translation v_i*,
            s²/m), ``yaw`` (yaw v_i* of the FoV edges, s²/rad); ``fov`` the FovRisk.
        """
        gaps = planar.gaps
        g = len(gaps)
        n = g + (1 if self.params.min_range > 0 else 0)
        origin = np.asarray(planar.origin, dtype=np.float64)[:2]
        kind = np.asarray(gaps.kind, dtype=np.int64)
        V, tau = self.context.max_speed, self.params.escape_horizon
        risk = np.full(n, -np.inf)
        t_esc = np.full(n, np.inf)
        mode = np.zeros(n, dtype=np.int8)
        action = np.zeros((n, 2))
        yaw = np.zeros(n)

        occl = np.flatnonzero(kind == GAP_OCCLUSION)
        if occl.shape[0]:
            geom = occlusion_geometry(
                origin, gaps.start[occl], gaps.side[occl], target, target_velocity
            )
            occ = occlusion_risk(geom, V, dt, self.params.eta, tau, self.params.guard)
            risk[occl], t_esc[occl], mode[occl], action[occl] = (
                occ.phi,
                occ.t_esc,
                occ.mode,
                occ.action,
            )

        at_rest = np.zeros(2)
        rng = range_risk(
            origin, target, target_velocity, at_rest, planar.max_range, self.params.min_range
        )
        push = escape_action(rng.t_esc, rng.push, V, dt, tau)  # eqs. 3.18-3.19
        rows = [(i, 0) for i in np.flatnonzero(kind == GAP_RANGE)] + ([(g, 1)] if n > g else [])
        for i, j in rows:
            risk[i] = t_esc[i] = rng.t_esc[j]
            mode[i] = EDGE_ESCAPE if np.isfinite(rng.t_esc[j]) else EDGE_SAFE
            action[i] = push[j]

        w_max = self.params.max_yaw_rate
        fov = fov_risk(origin, planar.heading, planar.fov, target, target_velocity, at_rest, 0.0)
        turn = escape_action(fov.t_esc, np.array([-1.0, 1.0]), w_max, dt, tau)  # eqs. 3.16-3.17
        for i, side in enumerate(fov_gap_sides(planar)):
            if side >= 0:
                risk[i] = t_esc[i] = fov.t_esc[side]
                mode[i] = EDGE_ESCAPE if np.isfinite(fov.t_esc[side]) else EDGE_SAFE
                yaw[i] = turn[side]
        return {
            "risk": risk,
            "t_esc": t_esc,
            "mode": mode,
            "action": action,
            "yaw": yaw,
            "fov": fov,
            "turn": turn,
        }

    def edge_weights(
        self,
        planar: PlanarScene,
        edges: list[shapely.Geometry],
        target: NDArray,
        target_velocity: NDArray,
        velocity_sigma: float,
        dt: float,
    ) -> HeadingProbabilities:
        """Heading probabilities p_g over the gap zones (eq. 3.21)."""
        delta = (
            self.params.delta
            if self.params.delta > 0
            else self.params.eta * self.context.max_speed * dt
        )
        zones = gap_zones(planar, edges, delta)
        intervals = zones_intervals(zones, target)
        mu, spread = heading_distribution(target_velocity, velocity_sigma, self.params.sigma)
        return heading_probabilities(intervals, mu, spread)

    def act(self, scene: LocalScene, dt: float) -> TrackerOutput:
        planar = require_planar(scene, self.name)
        origin = np.asarray(planar.origin, dtype=np.float64)[:2]
        est = scene.target
        target = np.asarray(est.position, dtype=np.float64)[:2]
        edges = gap_geometries(planar, self.params.min_range)
        target_velocity, velocity_sigma = self.history.update(scene)  # section 3.5.1

        if est.tracked and np.all(np.isfinite(target)):
            if est.detected:
                self.recovery.observe(planar, target, edges, velocity=est.velocity)
            terms = self.edge_actions(planar, target, target_velocity, dt)
            probs = self.edge_weights(planar, edges, target, target_velocity, velocity_sigma, dt)
            p = probs.p
            v_star = combine_actions(p, terms["action"])  # eq. 3.20
            v_request = action_velocity(v_star, self.context.max_speed, dt, self.params.gain)
            yaw_rate = self._fov_yaw_rate(planar, terms, p, dt)
            occl = np.flatnonzero(np.asarray(planar.gaps.kind) == GAP_OCCLUSION)
            vantage_risk = np.where(
                terms["mode"][occl] == EDGE_VANTAGE, np.maximum(terms["risk"][occl], 0.0), 0.0
            )
            sde = shortest_escape_distance(edges, target)
            gaps = GapTerms(
                kind=_edge_kinds(planar, len(edges)),
                risk=terms["risk"],
                prob=p,
                action=terms["action"],
                t_esc=terms["t_esc"],
                mode=terms["mode"],
                yaw=terms["yaw"],
                prob_segments=probability_segments(origin, edges, p),
                heading_pieces=probs.pieces,
                heading_mass=probs.mass,
            )
            thought = TrackerTerms(
                risk=float(p[occl] @ vantage_risk) if occl.shape[0] else 0.0,
                sde=float(sde.min()) if sde.shape[0] else math.inf,
                v_star=v_star,
                target_velocity=target_velocity,
                gaps=gaps,
            )
            mode = MODE_TRACK
        else:
            v_request, phase = self.recovery.velocity(origin, self.context.max_speed, planar, dt)
            thought = TrackerTerms(risk=0.0, recovery=RecoveryTerms(phase))
            yaw_rate = self.recovery.yaw_rate(
                origin, planar.heading, planar.fov, phase, self.params.max_yaw_rate, dt
            )
            mode = MODE_IDLE if phase == RECOVER_DONE else MODE_RECOVER

        return constrained_output(self, planar, scene, v_request, yaw_rate, mode, thought, dt)

    def _fov_yaw_rate(
        self, planar: PlanarScene, terms: dict[str, Any], p: NDArray, dt: float
    ) -> float:
        """The body's yaw rate ω_R for a limited FoV (section 3.4.2).

        A target already outside the FoV (δθ < 0 on one side) is turned towards at full rate.
        Otherwise, with ``fov_centring`` > 0, :func:`centring_yaw_rate`; with 0,
        ω_R = gain (ω_max² / Δt) Σ p_i v_i* over the FoV edges (eqs. 3.17, 3.20), clipped (a
        scene that reports no FoV gap edges counts both FoV edges in full).
        """
        if planar.fov >= TWO_PI - TOL.full_turn:
            return 0.0
        w_max = self.params.max_yaw_rate
        outside = terms["fov"].delta_theta < 0
        if outside.any():
            return w_max * (1.0 if outside[1] else -1.0)
        if self.params.fov_centring > 0:
            return centring_yaw_rate(terms["fov"], self.params.fov_centring, w_max)
        if np.any(np.asarray(planar.gaps.kind) == GAP_FOV):
            demand = float(p @ terms["yaw"])
        else:
            demand = float(terms["turn"].sum())
        omega = demand * self.params.gain * w_max**2 / dt
        return float(
            np.clip(np.nan_to_num(omega, nan=0.0, posinf=w_max, neginf=-w_max), -w_max, w_max)
        )


def _edge_kinds(planar: PlanarScene, n: int) -> NDArray[np.int8]:
    kinds = np.asarray(planar.gaps.kind, dtype=np.int8)
    return np.append(kinds, np.full(n - kinds.shape[0], KIND_MIN_RANGE, dtype=np.int8))
