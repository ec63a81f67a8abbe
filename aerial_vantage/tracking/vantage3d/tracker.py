"""The 3-D vantage tracker (thesis chapter 5, on the framework of sections 3.2-3.6).

Each control step: the risk parameters of every occlusion plane (:mod:`.geometry`), their
vantage and escape times (:mod:`.times`) and actions under the conservative switch
(:mod:`.optimise`), the range and FoV surfaces' actions (:mod:`.surfaces`), the escape
probabilities of section 5.4 (:mod:`aerial_vantage.tracking.prediction`), their combination
v* = Σ w_i v_i* (eq. 3.20 / section 5.3.3, :func:`combination_weights`), and the shared
constraints and recovery (sections 3.6, 3.6.3). By default each action is weighted by its
escape probability times its magnitude (the thesis' "the magnitude of v acts as a weight",
section 3.4.1), normalised; ``combination = "probability"`` gives eq. 3.20 as printed.

The state kept between steps is the previous step's best direction per plane, the warm start
of the Newton-Raphson steps (eq. 5.8), matched between steps by the nearest B_e midpoint
within ``match_radius``, and the recovery memory.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from aerial_vantage.errors import UserError
from aerial_vantage.numerics import TOL, all_finite, as_float, norm
from aerial_vantage.perception.scene import LocalScene, OcclusionPlanes
from aerial_vantage.tracking.base import MODE_IDLE, MODE_RECOVER, MODE_TRACK, TrackerOutput
from aerial_vantage.tracking.constraints import ConstrainedAction, constrain_for
from aerial_vantage.tracking.prediction import AZIMUTH_MODELS, FOV_VIEWS, escape_probabilities
from aerial_vantage.tracking.recovery import PHASE_UNKNOWN, TargetRecovery
from aerial_vantage.tracking.registry import TrackerContext, build_params
from aerial_vantage.tracking.terms import (
    PlaneTerms,
    RecoveryTerms,
    SurfaceTerms,
    TrackerTerms,
)
from aerial_vantage.tracking.vantage3d.geometry import REGION_L, plane_geometry, valid_planes
from aerial_vantage.tracking.vantage3d.optimise import lateral_shift, plane_actions
from aerial_vantage.tracking.vantage3d.params import (
    COMBINATIONS,
    COMBINED_SPEEDS,
    VantageParams,
    check_params,
    preset_params,
)
from aerial_vantage.tracking.vantage3d.surfaces import fov_action, fov_yaw_rate, range_action
from aerial_vantage.tracking.vantage3d.times import finite_velocity

_BRUTE_FORCE_PAIRS = 40_000
"""Warm-start matching compares all pairs of B_e midpoints below this many pairs."""


def combination_weights(
    prob: ArrayLike, actions: ArrayLike, mode: str = "urgency"
) -> NDArray[np.float64]:
    """Weights w_i of the per-surface actions in v* = Σ w_i v_i* (eq. 3.20, section 5.3.3).

    ``"probability"``: w_i = p_i, eq. 3.20 as printed. ``"urgency"``: w_i = p_i |v_i*| /
    Σ_j p_j |v_j*|. The thesis moves at V along Σ p_i v_i*, where "the magnitude of v acts as
    a weight when there are multiple gap edges" (section 3.4.1); with actions that ask only
    for the speed a surface needs, surfaces needing none would otherwise scale v* down in
    proportion to their probability. The weights are continuous in the actions, v* is a
    convex combination of them (within the speed bound) and zero when none asks for motion.

    Parameters
    ----------
    prob : (k,) float64
        Escape probabilities p_i of the k surfaces.
    actions : (k, 3) float64
        Their actions v_i* (m/s).
    mode : str
        ``"urgency"`` or ``"probability"``.

    Returns
    -------
    (k,) float64, non-negative; summing to 1 (urgency, when any p_i |v_i*| > 0) or to Σ p_i.
    """
    p = np.maximum(as_float(prob), 0.0)
    if mode == "probability":
        return p
    if mode != "urgency":
        raise ValueError(f"mode must be one of {COMBINATIONS}, got {mode!r}")
    score = p * norm(as_float(actions))
    total = float(score.sum())
    return score / total if total > 0 else np.zeros_like(p)


class VantageTracker:
    """The 3-D vantage tracker of chapter 5 behind the Tracker interface.

    State kept between steps: the previous step's best directions per plane (warm start of
    the Newton-Raphson steps, matched by B_e midpoint) and the recovery memory.
    """

    name: ClassVar[str] = "vantage"
    planar: ClassVar[bool] = False

    def __init__(self, context: TrackerContext, params: VantageParams = VantageParams()) -> None:
        self.context = context
        self.params = params
        self.recovery = TargetRecovery(
            context.max_speed,
            params.recovery_steps,
            search_time=params.search_time,
            elevation_limits=(context.elevation_min, context.elevation_max),
            fov_margin=params.fov_margin,
        )
        self.reset()

    @classmethod
    def from_params(cls, context: TrackerContext, params: dict[str, Any]) -> VantageTracker:
        p = build_params(VantageParams, cls.name, preset_params(cls.name, params, context))
        check_params(
            cls.name,
            p,
            positive=("horizon", "range_horizon", "fov_horizon", "sigma", "eta", "time_cap"),
            nonnegative=(
                "heading_accel",
                "delta",
                "lateral_zone",
                "lateral_margin",
                "standoff",
                "newton_steps",
                "newton_min_prob",
                "match_radius",
                "yaw_gain",
            ),
        )
        if p.combination not in COMBINATIONS:
            raise UserError(
                f"tracker {cls.name!r}: parameter 'combination' must be one of "
                f"{', '.join(COMBINATIONS)}, got {p.combination!r}"
            )
        if p.combined_speed not in COMBINED_SPEEDS:
            raise UserError(
                f"tracker {cls.name!r}: parameter 'combined_speed' must be one of "
                f"{', '.join(COMBINED_SPEEDS)}, got {p.combined_speed!r}"
            )
        if p.fov_view not in FOV_VIEWS:
            raise UserError(
                f"tracker {cls.name!r}: parameter 'fov_view' must be one of "
                f"{', '.join(FOV_VIEWS)}, got {p.fov_view!r}"
            )
        if p.azimuth not in AZIMUTH_MODELS:
            raise UserError(
                f"tracker {cls.name!r}: parameter 'azimuth' must be one of "
                f"{', '.join(AZIMUTH_MODELS)}, got {p.azimuth!r}"
            )
        return cls(context, p)

    def reset(self) -> None:
        """Forget warm starts and the recovery memory."""
        self._prev_mid = np.zeros((0, 3))
        self._prev_dir = np.zeros((0, 3))
        self.recovery.reset()

    def _warm_start(self, planes: OcclusionPlanes, rows: NDArray[np.intp]) -> NDArray[np.float64]:
        """Previous directions for the planes ``rows``, matched by the nearest B_e midpoint."""
        warm = np.full((len(planes), 3), np.nan)
        if self._prev_mid.shape[0] == 0 or rows.size == 0:
            return warm
        mid = 0.5 * (planes.edge_start[rows] + planes.edge_end[rows])
        prev = self._prev_mid
        if rows.size * prev.shape[0] <= _BRUTE_FORCE_PAIRS:
            # A few hundred planes: all pairwise distances cost less than building a tree.
            d2 = ((mid[:, None, :] - prev[None, :, :]) ** 2).sum(axis=2)
            j = np.argmin(d2, axis=1)
            hit = d2[np.arange(j.size), j] <= self.params.match_radius**2
        else:
            dist, j = cKDTree(prev).query(mid, distance_upper_bound=self.params.match_radius)
            hit = np.isfinite(dist)
        warm[rows[hit]] = self._prev_dir[j[hit]]
        return warm

    def _constrain(self, v: NDArray[np.float64], scene: LocalScene, dt: float):
        return constrain_for(v, scene, self.context, self.params, dt)

    def act(self, scene: LocalScene, dt: float) -> TrackerOutput:
        """One control step: risk per surface, probabilities, combination, constraints."""
        p, ctx = self.params, self.context
        n = len(scene.planes)
        yaw = fov_yaw_rate(scene, ctx.fov, p.yaw_gain)
        target = scene.target
        q = np.asarray(target.position, dtype=np.float64)
        if not target.tracked or not all_finite(q):
            rec = self.recovery.act(scene, dt)
            out = self._constrain(rec.velocity, scene, dt)
            mode = MODE_IDLE if rec.phase == PHASE_UNKNOWN else MODE_RECOVER
            return TrackerOutput(out.velocity, yaw, mode, terms=recovery_terms(n, rec.terms, out))

        ok = valid_planes(scene.planes)
        all_ok = np.count_nonzero(ok) == ok.size
        planes = scene.planes if all_ok else scene.planes.subset(ok)
        # where the valid planes' values go in the per-plane terms (n,)
        index: NDArray[np.intp] = ok.nonzero()[0]
        vt = finite_velocity(target.velocity)
        geom = plane_geometry(planes, q, p.eta)
        if p.heading_accel > 0:
            # the velocity's uncertainty over the horizon (VantageParams.heading_accel)
            target = replace(
                target,
                velocity_sigma=math.hypot(target.velocity_sigma, p.heading_accel * p.horizon),
            )
        probs = escape_probabilities(
            planes,
            scene.range_surface,
            target,
            sigma_min=p.sigma,
            delta=p.delta,
            azimuth=p.azimuth,
            distances=geom.sde,
            elevation_limits=(ctx.elevation_min, ctx.elevation_max),
            sensor_position=scene.tracker.position,
            max_range=scene.max_range,
            fov_view=p.fov_view,
        )
        lateral: NDArray[np.intp] = (
            ((geom.region == REGION_L) & (geom.dist > 0.0)).nonzero()[0]
            if geom.region_counts[REGION_L]
            else np.zeros(0, dtype=np.intp)
        )
        acts = plane_actions(
            geom,
            vt,
            max_speed=ctx.max_speed,
            horizon=p.horizon,
            newton_steps=p.newton_steps,
            warm_start=self._warm_start(planes, lateral) if len(lateral) else None,
            eta=p.eta,
            cap=p.time_cap,
            refine=probs.plane >= p.newton_min_prob,
        )
        shift = lateral_shift(
            geom,
            max_speed=ctx.max_speed,
            horizon=p.horizon,
            zone=p.lateral_zone,
            margin=p.lateral_margin,
        )
        if np.count_nonzero(shift):
            action = acts.action + shift
            speed = np.linalg.norm(action, axis=-1, keepdims=True)
            action = np.where(
                speed > ctx.max_speed, action * ctx.max_speed / np.maximum(speed, TOL.speed), action
            )
            acts = replace(acts, action=action)
        self._prev_mid = 0.5 * (planes.edge_start + planes.edge_end)
        self._prev_dir = acts.direction
        rng = range_action(
            scene.tracker.position,
            q,
            vt,
            max_range=scene.max_range,
            standoff=p.standoff,
            max_speed=ctx.max_speed,
            horizon=p.range_horizon,
            cap=p.time_cap,
        )
        fov = fov_action(
            scene.tracker.position,
            q,
            vt,
            elevation_min=ctx.elevation_min,
            elevation_max=ctx.elevation_max,
            max_speed=ctx.max_speed,
            horizon=p.fov_horizon,
            cap=p.time_cap,
            target_radius=scene.target_radius if p.fov_whole_target else 0.0,
        )
        # eq. 3.20 / section 5.3.3 over the planes, the range and the FoV surfaces
        actions = np.concatenate([acts.action, rng.action[None], fov.action[None]])
        prob = np.concatenate([probs.plane, [probs.range, probs.fov]])
        weight = combination_weights(prob, actions, p.combination)
        v_star = weight @ actions
        if p.combined_speed == "weighted":
            # the direction of Σ w_i v_i*, the speed Σ w_i |v_i*| (VantageParams.combined_speed)
            v_norm = float(np.linalg.norm(v_star))
            if v_norm > TOL.speed:
                v_star = v_star * (float(weight @ np.linalg.norm(actions, axis=1)) / v_norm)
        if p.range_constraint:
            # the range surface's radial interval as a constraint on v*
            v_star = rng.constrain(v_star)
        if p.fov_constraint:
            # the FoV surface's band of velocities along ê as a constraint on v*
            v_star = fov.constrain(v_star)
        risk = float(prob @ np.concatenate([acts.risk, [rng.t_esc, fov.t_esc]]))  # Φ = Σ p_i φ_i
        w_plane = weight[: len(planes)]
        dominant_sub = -1
        if len(planes):
            rank = w_plane if w_plane.max() > 0 else probs.plane
            best = int(rank.argmax())
            dominant_sub = best if rank[best] > 0 else -1
        dominant = -1 if dominant_sub < 0 else dominant_sub if all_ok else int(index[dominant_sub])
        self.recovery.observe(scene, dominant)
        out = self._constrain(v_star, scene, dt)

        sde = max(scene.max_range - float(np.linalg.norm(q - scene.tracker.position)), 0.0)
        if len(geom):
            sde = min(sde, float(geom.sde.min()))
        if all_ok:  # the per-plane terms are the arrays at hand
            planes_terms = PlaneTerms(
                risk=acts.risk.copy() if acts.risk is acts.t_rv else acts.risk,
                prob=probs.plane,
                weight=w_plane,
                action=acts.action,
                region=geom.region,
                escape_mode=acts.escape_mode,
                t_rv=acts.t_rv,
                t_esc=acts.t_esc,
            )
        else:  # invalid planes keep the values of PlaneTerms.empty
            empty = PlaneTerms.empty(n)
            empty.risk[index] = acts.risk
            empty.prob[index] = probs.plane
            empty.weight[index] = w_plane
            empty.action[index] = acts.action
            empty.region[index] = geom.region
            empty.escape_mode[index] = acts.escape_mode
            planes_terms = replace(
                empty, t_rv=_scatter(n, index, acts.t_rv), t_esc=_scatter(n, index, acts.t_esc)
            )
        if dominant_sub >= 0:
            act_dom = acts.action[dominant_sub]
            components = np.array(
                [
                    act_dom @ geom.r_hat[dominant_sub],
                    act_dom @ geom.n_hat[dominant_sub],
                    act_dom @ geom.p_hat[dominant_sub],
                ]
            )
        else:
            components = np.zeros(3)
        terms = TrackerTerms(
            risk=risk,
            sde=sde,
            planes=planes_terms,
            range=SurfaceTerms(rng.t_esc, probs.range, float(weight[-2]), rng.action),
            fov=SurfaceTerms(fov.t_esc, probs.fov, float(weight[-1]), fov.action),
            components=components,
            dominant=dominant,
            sigma=probs.model.sigma,
            constraint=out.report(),
        )
        return TrackerOutput(out.velocity, yaw, MODE_TRACK, terms=terms)


def recovery_terms(n: int, recovery: RecoveryTerms, out: ConstrainedAction) -> TrackerTerms:
    """The terms of a 3-D tracker's recovery step over n planes: the planes unused, the
    surfaces not computed, the recovery and the constraints on its velocity."""
    return TrackerTerms(
        planes=PlaneTerms.empty(n),
        range=SurfaceTerms(),
        fov=SurfaceTerms(),
        components=np.zeros(3),
        recovery=recovery,
        constraint=out.report(),
    )


def _scatter(n: int, index: NDArray, values: NDArray[np.float64]) -> NDArray[np.float64]:
    full = np.full(n, np.nan)
    full[index] = values
    return full
