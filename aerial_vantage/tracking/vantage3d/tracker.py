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
from dataclasses import dataclass, replace
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from aerial_vantage.errors import UserError
from aerial_vantage.numerics import TOL, all_finite, as_float, norm
from aerial_vantage.perception.scene import LocalScene, OcclusionPlanes
from aerial_vantage.tracking.base import MODE_IDLE, MODE_RECOVER, MODE_TRACK, TrackerOutput
from aerial_vantage.tracking.constraints import ConstrainedAction, EmergencyParams, constrain_for
from aerial_vantage.tracking.prediction import AZIMUTH_MODELS, escape_probabilities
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
from aerial_vantage.tracking.vantage3d.surfaces import fov_action, fov_yaw_rate, range_action
from aerial_vantage.tracking.vantage3d.times import finite_velocity

_BRUTE_FORCE_PAIRS = 40_000
"""Warm-start matching compares all pairs of B_e midpoints below this many pairs."""


@dataclass(frozen=True)
class VantageParams(EmergencyParams):
    """Parameters of the 3-D vantage tracker (plus the shared emergency parameters)."""

    preset: str = "default"
    """``"default"``, or ``"thesis"``: the thesis' rules where this project adds its own
    (:data:`PRESETS`) -- eq. 3.20's weights (``combination = "probability"``), no lateral
    shift (``lateral_zone = 0``), the plane actions at full speed V (``horizon`` ->
    :data:`FULL_SPEED_HORIZON`) and D_min the sensor's minimum range (``standoff``); any
    parameter given beside it still applies over the preset."""
    sigma: float = 0.35
    """Floor σ_min (rad) of the heading's zenith standard deviation (section 5.4)."""
    heading_accel: float = 0.0
    """a_h (m/s^2), or 0 for none: the heading distribution is that of the target's velocity
    over the horizon τ, not now: its uncertainty ``velocity_sigma`` is widened to
    ``hypot(velocity_sigma, a_h τ)`` (an acceleration a_h held for τ changes the velocity by
    a_h τ) before σ = max(σ_min, atan2(., |v'|)). This project's addition, not the thesis'
    (sec. 5.4 takes the estimate's own uncertainty): a confident estimator (the Kalman
    filter's) would otherwise claim the heading of the next τ seconds to within σ_min."""
    azimuth: str = "uniform"
    """Azimuth model of the heading: ``"uniform"`` (eq. 5.12) or ``"gaussian"``."""
    delta: float = 1.0
    """Gap-zone half-width δ (m), eq. 3.21."""
    lateral_zone: float = 2.0
    """Band (m) inside each lateral edge O_e where a target over G near its end is answered by
    shifting G from under it along p̂ (see :func:`lateral_shift`); 0 disables the shift."""
    lateral_margin: float = 1.0
    """Distance (m) by which the lateral shift carries O_e past the target."""
    eta: float = 1.0
    """η = V'/V assumed for the danger zone (D_safe = η r), section 3.3."""
    horizon: float = 2.0
    """τ (s): a plane's action is the least speed that pushes the target out of D within τ."""
    range_horizon: float = 2.0
    """τ (s) in which the range surface's action closes the distance to the stand-off."""
    standoff: float = 6.0
    """D_min (m): the inner range limit the range surface keeps the target beyond."""
    combination: str = "urgency"
    """How the surfaces' actions are combined: ``"probability"``, v* = Σ p_i v_i* (eq. 3.20),
    or ``"urgency"``, weights p_i |v_i*| normalised (the magnitude of an action weighs it,
    section 3.4.1 after eq. 3.8), so surfaces that ask for no action do not dilute the rest."""
    fov_horizon: float = 3.0
    """τ (s): the elevation FoV action keeps the target from leaving the band within τ."""
    newton_steps: int = 3
    """Newton-Raphson steps per control step for D_L planes (eq. 5.8)."""
    newton_min_prob: float = 1e-3
    """Escape probability below which a plane's D_L direction is not refined by Newton steps
    (its action weighs at most this much in v*)."""
    match_radius: float = 2.0
    """Distance (m) within which B_e midpoints match a previous step's plane (warm start)."""
    time_cap: float = 100.0
    """Bound (s) on all vantage and escape times."""
    yaw_gain: float = 1.5
    """Gain (1/s) of the yaw rate towards the target for a limited FoV (eqs. 3.16-3.17)."""


def check_params(
    name: str, params: Any, positive: tuple[str, ...] = (), nonnegative: tuple[str, ...] = ()
) -> None:
    """Raise UserError naming the tracker and key for out-of-range parameters."""
    for key in positive:
        if not getattr(params, key) > 0:
            raise UserError(
                f"tracker {name!r}: parameter {key!r} must be > 0, got {getattr(params, key)!r}"
            )
    for key in nonnegative:
        if not getattr(params, key) >= 0:
            raise UserError(
                f"tracker {name!r}: parameter {key!r} must be >= 0, got {getattr(params, key)!r}"
            )
    if not params.ground_clearance < params.ceiling:
        raise UserError(f"tracker {name!r}: parameter 'ground_clearance' must be below 'ceiling'")


COMBINATIONS = ("urgency", "probability")

FULL_SPEED_HORIZON = 1e-3
"""τ (s) of the thesis preset's plane actions: the least speed that pushes the target out
of D within 1 ms exceeds any speed bound, so the action moves at V, as the thesis' does
(sec. 5.3.1; :mod:`~aerial_vantage.tracking.vantage3d.optimise`)."""

SENSOR_MIN_RANGE = "sensor_min_range"
"""Placeholder of :data:`PRESETS` for the tracker's own sensor D_min
(:attr:`TrackerContext.min_range`)."""

PRESETS: dict[str, dict[str, Any]] = {
    "default": {},
    "thesis": {
        "combination": "probability",
        "lateral_zone": 0.0,
        "horizon": FULL_SPEED_HORIZON,
        "standoff": SENSOR_MIN_RANGE,
    },
}
"""The parameter values each ``preset`` stands for (under the parameters given with it)."""


def preset_params(name: str, params: dict[str, Any], context: TrackerContext) -> dict[str, Any]:
    """``params`` with its ``preset`` expanded: the preset's values (:data:`PRESETS`), then
    every parameter given, the preset's name kept for the record."""
    preset = params.get("preset", "default")
    if preset not in PRESETS:
        raise UserError(
            f"tracker {name!r}: parameter 'preset' must be one of {', '.join(PRESETS)}, "
            f"got {preset!r}"
        )
    values = {
        key: context.min_range if value == SENSOR_MIN_RANGE else value
        for key, value in PRESETS[preset].items()
    }
    return {**values, **params}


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
            context.max_speed, params.recovery_steps, search_time=params.search_time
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
                "clearance",
                "recovery_steps",
                "search_time",
                "yaw_gain",
            ),
        )
        if p.combination not in COMBINATIONS:
            raise UserError(
                f"tracker {cls.name!r}: parameter 'combination' must be one of "
                f"{', '.join(COMBINATIONS)}, got {p.combination!r}"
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
        )
        # eq. 3.20 / section 5.3.3 over the planes, the range and the FoV surfaces
        actions = np.concatenate([acts.action, rng.action[None], fov.action[None]])
        prob = np.concatenate([probs.plane, [probs.range, probs.fov]])
        weight = combination_weights(prob, actions, p.combination)
        v_star = weight @ actions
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
