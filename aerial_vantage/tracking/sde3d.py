"""The SDE tracker (González-Baños, Lee, Latombe, ICRA 2002) lifted to 3-D occlusion planes.

Thesis section 3.4.3 describes the baseline: its risk for an occlusion edge is a monotonic
function of r / e (the tracker's distance to the occluding edge over the target's shortest
distance to escape, SDE) and ignores r'; it has no velocity prediction; its gap weights are
proportional to the SDE (section 3.5.1, fig. 3.16). Here, per escape surface i:

    φ_i = r_i / E_i,     -∇φ_i = (1 / E_i) r̂ + (r_i / E_i²) m̂,     w_i = E_i / Σ_j E_j,

with m̂ the direction of tracker motion that moves G's nearest point away from the target at
unit efficiency (n̂ over O_p, the section direction ŝ beside O_e, none at B_e or O_v, which
do not move): unlike eq. 3.8, which weighs the swing by r'/r, the SDE tracker swings by
r/E, hardest when the target is close to G whatever its lever r'. The range surface is one
more surface with r = |q - x| (the tracker-target distance) and E = D_max - |q - x|, its
gradient along r̂_T towards the target (reversed inside the stand-off). The action is
v* = gain · Σ_i w_i (-∇φ_i), then the shared constraints and recovery (as in section 3.7.1,
"we provided the SDE tracker the same emergency actions").

Symbols: r, E, r̂, m̂, w_i as above; D_max the sensor range; gain (m²/s).

Symbols of this module: :func:`sde_gradients`, :class:`SDEParams`, :class:`SDETracker`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from aerial_vantage.numerics import TOL
from aerial_vantage.perception.scene import LocalScene
from aerial_vantage.tracking.base import MODE_IDLE, MODE_RECOVER, MODE_TRACK, TrackerOutput
from aerial_vantage.tracking.constraints import EmergencyParams, constrain_for
from aerial_vantage.tracking.recovery import PHASE_UNKNOWN, TargetRecovery
from aerial_vantage.tracking.registry import TrackerContext, build_params
from aerial_vantage.tracking.terms import PlaneTerms, SurfaceTerms, TrackerTerms
from aerial_vantage.tracking.vantage3d import (
    REGION_L,
    REGION_N,
    PlaneGeometry,
    check_params,
    fov_yaw_rate,
    plane_geometry,
    valid_planes,
)
from aerial_vantage.tracking.vantage3d.tracker import recovery_terms


def sde_gradients(
    geom: PlaneGeometry, min_sde: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """SDE risk φ = r / E per plane, its negative gradient and the SDE E used.

    Parameters
    ----------
    geom : PlaneGeometry
        n planes for the current target estimate.
    min_sde : float
        Floor on E (m), > 0, so that φ stays bounded for a target on G.

    Returns
    -------
    phi : (n,) float64
        r / E (dimensionless).
    descent : (n, 3) float64
        -∇φ with respect to the tracker position (1/m), world frame.
    sde : (n,) float64
        E, floored (m).
    """
    e = np.maximum(geom.sde, min_sde)
    phi = geom.r / e
    swing = np.isin(geom.region, (REGION_N, REGION_L))
    m_hat = np.where(swing[:, None], geom.s_hat, 0.0)
    descent = (1.0 / e)[:, None] * geom.r_hat + (geom.r / (e * e))[:, None] * m_hat
    return phi, descent, e


def _range_gradient(
    tracker: ArrayLike, target: ArrayLike, max_range: float, standoff: float, min_sde: float
):
    """φ_R = e / (D_max - e) for the range surface: (φ_R, -∇φ_R (3,), E_R)."""
    rel = np.asarray(target, dtype=np.float64) - np.asarray(tracker, dtype=np.float64)
    e = float(np.linalg.norm(rel))
    e_r = max(max_range - e, min_sde)
    if e <= TOL.length:
        return 0.0, np.zeros(3), e_r
    # dφ/de = D_max / (D_max - e)²; approaching the target lowers e
    magnitude = max_range / (e_r * e_r)
    direction = rel / e if e >= standoff else -rel / e
    return e / e_r, magnitude * direction, e_r


@dataclass(frozen=True)
class SDEParams(EmergencyParams):
    """Parameters of the SDE baseline (plus the shared emergency parameters)."""

    gain: float = 60.0
    """Gain (m^2/s) from the weighted risk gradient (1/m) to the velocity."""
    standoff: float = 5.0
    """Distance (m) inside which the range surface's pull towards the target reverses."""
    min_sde: float = 0.1
    """Floor (m) on the SDE in φ = r / E."""


class SDETracker:
    """Shortest-distance-to-escape tracker on 3-D occlusion planes, same interface as vantage."""

    name: ClassVar[str] = "sde"
    planar: ClassVar[bool] = False

    def __init__(self, context: TrackerContext, params: SDEParams = SDEParams()) -> None:
        self.context = context
        self.params = params
        self.recovery = TargetRecovery(
            context.max_speed,
            params.recovery_steps,
            search_time=params.search_time,
            elevation_limits=(context.elevation_min, context.elevation_max),
            fov_margin=params.fov_margin,
        )

    @classmethod
    def from_params(cls, context: TrackerContext, params: dict[str, Any]) -> SDETracker:
        p = build_params(SDEParams, cls.name, params)
        check_params(
            cls.name,
            p,
            positive=("gain", "min_sde"),
            nonnegative=("standoff",),
        )
        return cls(context, p)

    def reset(self) -> None:
        """Forget the recovery memory (the SDE tracker keeps no other state)."""
        self.recovery.reset()

    def _constrain(self, v: NDArray[np.float64], scene: LocalScene, dt: float):
        return constrain_for(v, scene, self.context, self.params, dt)

    def act(self, scene: LocalScene, dt: float) -> TrackerOutput:
        """One step: SDE-weighted risk gradients, then constraints (or recovery when lost)."""
        p, ctx = self.params, self.context
        n = len(scene.planes)
        yaw = fov_yaw_rate(scene, ctx.fov, 1.5)
        q = np.asarray(scene.target.position, dtype=np.float64)
        if not scene.target.tracked or not np.all(np.isfinite(q)):
            rec = self.recovery.act(scene, dt)
            out = self._constrain(rec.velocity, scene, dt)
            mode = MODE_IDLE if rec.phase == PHASE_UNKNOWN else MODE_RECOVER
            return TrackerOutput(out.velocity, yaw, mode, terms=recovery_terms(n, rec.terms, out))

        ok = valid_planes(scene.planes)
        index = np.flatnonzero(ok)
        planes = scene.planes if bool(np.all(ok)) else scene.planes.subset(ok)
        geom = plane_geometry(planes, q)
        phi, descent, sde = sde_gradients(geom, p.min_sde)
        phi_r, descent_r, sde_r = _range_gradient(
            scene.tracker.position, q, scene.max_range, p.standoff, p.min_sde
        )
        total = float(sde.sum() + sde_r)
        w = sde / total  # weights proportional to the SDE (section 3.5.1, fig. 3.16)
        w_r = sde_r / total
        action = p.gain * descent
        action_r = p.gain * descent_r
        v_star = w @ action + w_r * action_r
        nearest = int(np.argmin(geom.sde)) if len(geom) else -1
        dominant = int(index[nearest]) if nearest >= 0 else -1
        self.recovery.observe(scene, dominant)
        out = self._constrain(v_star, scene, dt)

        plane_terms = PlaneTerms.empty(n)
        plane_terms.risk[index] = phi
        plane_terms.prob[index] = w
        plane_terms.action[index] = action
        plane_terms.region[index] = geom.region
        sde_all = max(scene.max_range - float(np.linalg.norm(q - scene.tracker.position)), 0.0)
        if len(geom):
            sde_all = min(sde_all, float(geom.sde.min()))
        terms = TrackerTerms(
            risk=float(w @ phi + w_r * phi_r),
            sde=sde_all,
            planes=plane_terms,
            range=SurfaceTerms(risk=phi_r, prob=w_r, action=action_r),
            fov=SurfaceTerms(),
            components=np.array(
                [
                    action[nearest] @ geom.r_hat[nearest],
                    action[nearest] @ geom.n_hat[nearest],
                    action[nearest] @ geom.p_hat[nearest],
                ]
            )
            if nearest >= 0
            else np.zeros(3),
            dominant=dominant,
            constraint=out.report(),
        )
        return TrackerOutput(out.velocity, yaw, MODE_TRACK, terms=terms)
