"""The 2-D vantage tracker of thesis chapter 3, on the planar slice.

Sections implemented here:

* 3.3   vantage time t_r.v (eq. 3.4) vs escape time t_esc (eq. 3.5); t_r.v is optimised
        conservatively, subject to t_r.v < t_esc, and t_esc only where that is infeasible.
* 3.4.1 occlusion edges: the danger zone D split into D_N and D_R, the risk φ (eqs. 3.6,
        3.9), its gradient (eqs. 3.8, 3.11) and the constrained optimum of eqs. 3.7, 3.10;
        outside D, the action of Theorem 1 (eq. 3.13) for a target closing on G.
* 3.4.2 sensor limits: FoV edges by rotating the body (ω_R, eqs. 3.16-3.17: turning with
        the target and centring it), range edges D_max and D_min (eqs. 3.18-3.19).
* 3.5   multiple edges: the target's velocity from a short history of detections, heading
        probabilities over gap zones of width δ with the overlap split of eq. 3.21, and the
        combination v* = Σ p_i v_i* (eq. 3.20).
* 3.6.3 local target recovery.

The constraints of section 3.6 (feasible region, eq. 3.24, vertex choice, and the FoV cone
of a rigidly mounted sensor with a limited FoV) are in
:mod:`aerial_vantage.tracking.planar_constraints`.

Symbols (fig. 3.7), per occlusion gap G abutting the obstacle vertex O_v:

x, x'    tracker and target positions (m); v' target velocity (m/s)
r        tracker's shortest distance to G, |O_v - x| (m)
r_hat    unit vector from the tracker towards O_v, along G (radial)
n_hat    unit normal of G pointing to the visible side: moving along it swings G about O_v
         away from the targets in view (tangential)
e        target's shortest distance to G (m)
r'       distance from O_v to the foot of the perpendicular from the target to G (m);
         0 in D_R, where the nearest point of G is O_v itself
v_e'     target's velocity component along its shortest path to G (m/s)
v_r, v_n tracker velocity components along r_hat and n_hat (m/s)
v_eff    V_eff(T, D): speed at which ∂D approaches the target (m/s)
η        V'/V (the thesis uses η = 1)
φ        risk: t_r.v for occlusion edges, t_esc for range and FoV edges (s)
δθ, ω_T  angular distance of the target to a FoV edge (rad), its angular rate (rad/s)
ω_R      tracker's yaw rate (rad/s)
δ        width of the gap zones (m)
p_g      heading probability of gap g (eq. 3.21)

Gradients with respect to the action are "per unit velocity" quantities (s²/m);
:func:`action_velocity` turns the combined v* into a velocity. Edges whose t_esc is maximised
take the direction of ∇t_esc (eqs. 3.17, 3.19) with a magnitude set by the escape rate
1/t_esc (:func:`escape_action`), not by |∇t_esc|: |∇t_esc| = t_esc / v_eff grows as the
escape gets *less* imminent, and let any receding target's range edge swamp the occlusion
edges in the combination.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray
from scipy.special import erf

from aerial_vantage.errors import UserError
from aerial_vantage.perception.scene import (
    GAP_FOV,
    GAP_OCCLUSION,
    GAP_RANGE,
    LocalScene,
    PlanarScene,
)
from aerial_vantage.tracking.base import MODE_IDLE, MODE_RECOVER, MODE_TRACK, TrackerOutput
from aerial_vantage.tracking.mobility import wrap_angle
from aerial_vantage.tracking.planar_constraints import constrain_action, fov_cone
from aerial_vantage.tracking.registry import TrackerContext, build_params

EPS = 1e-9
"""Lengths (m), speeds (m/s) and rates below this are treated as zero."""
TWO_PI = 2.0 * math.pi
UNIFORM_SIGMA = TWO_PI
"""Heading spreads (rad) at or above this are replaced by the uniform distribution."""
ARC_STEP = math.radians(2.0)
"""Angular step (rad) of the polyline that stands for a range gap's arc."""
PROB_SEGMENT_LENGTH = 5.0
"""Length (m) of a heading-probability segment of probability 1 (fig. 3.16 recordings)."""

# Per-edge modes (diagnostics "gap_mode").
EDGE_SAFE = 0
"""Target outside D and not closing on G (or the edge does not threaten it): no action."""
EDGE_VANTAGE = 1
"""t_r.v minimised (eqs. 3.7 / 3.10 feasible)."""
EDGE_ESCAPE = 2
"""t_esc maximised (escape unavoidable by eq. 3.7, or a sensor-limit edge)."""
EDGE_GUARD = 3
"""Target outside D but closing on G: the action of Theorem 1 (eq. 3.13) keeps ∂D away from
it, sized by the escape rate (:func:`occlusion_risk`)."""
EDGE_MODE_NAMES = {
    EDGE_SAFE: "safe",
    EDGE_VANTAGE: "vantage",
    EDGE_ESCAPE: "escape",
    EDGE_GUARD: "guard",
}

KIND_MIN_RANGE = 3
"""Kind code of the D_min pseudo-edge appended to the scene's gaps (not a GapEdges kind)."""

RECOVER_SWING = "swing"
RECOVER_LAST_SEEN = "last_seen"
RECOVER_DONE = "done"


# --------------------------------------------------------------------------------------
# 3.4.1  Occlusion edges
# --------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class OcclusionGeometry:
    """The fig. 3.7 quantities of g occlusion gaps for one target.

    Attributes
    ----------
    r : (g,) float64
        Tracker's distance to G (to O_v), m.
    r_hat, n_hat : (g, 2) float64
        Radial and tangential unit vectors (module docstring).
    e : (g,) float64
        Target's shortest distance to G (m), >= 0.
    r_prime : (g,) float64
        r' (m), >= 0; 0 in D_R.
    v_e : (g,) float64
        v_e' (m/s), positive when the target closes on G.
    in_dn : (g,) bool
        True in D_N (the nearest point of G is not O_v).
    """

    r: NDArray[np.float64]
    r_hat: NDArray[np.float64]
    n_hat: NDArray[np.float64]
    e: NDArray[np.float64]
    r_prime: NDArray[np.float64]
    v_e: NDArray[np.float64]
    in_dn: NDArray[np.bool_]


def occlusion_geometry(
    origin: ArrayLike,
    vertex: ArrayLike,
    side: ArrayLike,
    target: ArrayLike,
    target_velocity: ArrayLike,
) -> OcclusionGeometry:
    """r, r̂, n̂, e, r', v_e' of each occlusion gap (section 3.4.1, fig. 3.7).

    G is the ray from O_v away from the tracker. With q = x' - O_v: in D_N (q·r̂ > 0) the
    target's nearest point of G is the foot of its perpendicular, e = q·n̂ and r' = q·r̂, and
    its shortest path to G runs along -n̂; in D_R the nearest point is O_v, e = |q|, r' = 0 and
    the path runs along -q/|q|. Both cases agree on the boundary q·r̂ = 0.

    Parameters
    ----------
    origin : (2,) float64
        Tracker position x (m).
    vertex : (g, 2) float64
        Obstacle vertices O_v (m).
    side : (g,) int
        ``GapEdges.side``: +1 if the hidden region lies counter-clockwise of G seen from the
        tracker, -1 if clockwise.
    target : (2,) float64
        Target position x' (m).
    target_velocity : (2,) float64
        Target velocity v' (m/s).

    Returns
    -------
    OcclusionGeometry
        A gap whose O_v coincides with the tracker (r = 0) gets r̂ = n̂ = 0 and r = 0.
    """
    x = _vec2(origin, "origin")
    x_t = _vec2(target, "target")
    v_t = _vec2(target_velocity, "target_velocity")
    o_v = np.asarray(vertex, dtype=np.float64).reshape(-1, 2)
    s = np.asarray(side, dtype=np.float64).reshape(-1)
    if s.shape[0] != o_v.shape[0]:
        raise ValueError(f"side must have shape ({o_v.shape[0]},), got {s.shape}")
    d = o_v - x
    r = np.linalg.norm(d, axis=1)
    r_hat = d / np.where(r > EPS, r, 1.0)[:, None]
    r_hat[r <= EPS] = 0.0
    perp = np.stack([-r_hat[:, 1], r_hat[:, 0]], axis=1)
    # The hidden region is on the `side` of G; n_hat points away from it.
    n_hat = -np.where(s == 0, 1.0, np.sign(s))[:, None] * perp
    q = x_t - o_v  # (g, 2)
    along = np.einsum("gi,gi->g", q, r_hat)
    in_dn = along > 0
    q_norm = np.linalg.norm(q, axis=1)
    e = np.where(in_dn, np.maximum(np.einsum("gi,gi->g", q, n_hat), 0.0), q_norm)
    r_prime = np.where(in_dn, along, 0.0)
    toward_vertex = -q / np.where(q_norm > EPS, q_norm, 1.0)[:, None]
    path = np.where(in_dn[:, None], -n_hat, toward_vertex)
    v_e = path @ v_t
    return OcclusionGeometry(r, r_hat, n_hat, e, r_prime, v_e, in_dn)


def effective_velocity(
    v_r: ArrayLike, v_n: ArrayLike, r: ArrayLike, r_prime: ArrayLike, v_e: ArrayLike
) -> NDArray:
    """V_eff(T, D) = v_n r'/r + v_r - v_e' (section 3.4.1, denominator of eq. 3.6; eq. 3.9
    with r' = 0).

    Parameters
    ----------
    v_r, v_n, r, r_prime, v_e : (g,) float64
        As in the module docstring; r > 0.

    Returns
    -------
    (g,) float64 (m/s)
    """
    r = np.asarray(r, dtype=np.float64)
    return np.asarray(v_n) * np.asarray(r_prime) / r + np.asarray(v_r) - np.asarray(v_e)


def vantage_time(
    r: ArrayLike,
    e: ArrayLike,
    r_prime: ArrayLike,
    v_r: ArrayLike,
    v_n: ArrayLike,
    v_e: ArrayLike,
    eta: float = 1.0,
) -> NDArray:
    """t_r.v = φ = Dist(T, D) / V_eff(T, D) = (η r - e) / (v_n r'/r + v_r - v_e') (eq. 3.6).

    In D_R r' = 0 and this is eq. 3.9, (r - e) / (v_r - v_e'). Dist(T, D) = η r - e is the
    target's depth inside D (negative outside); η = 1 gives the thesis' r - e.

    Returns
    -------
    (g,) float64 (s); ±inf where V_eff = 0.
    """
    dist = eta * np.asarray(r, dtype=np.float64) - np.asarray(e, dtype=np.float64)
    v_eff = effective_velocity(v_r, v_n, r, r_prime, v_e)
    with np.errstate(divide="ignore", invalid="ignore"):
        return dist / v_eff


def occlusion_escape_time(
    e: ArrayLike, r: ArrayLike, r_prime: ArrayLike, v_n: ArrayLike, v_e: ArrayLike
) -> NDArray:
    """t_esc = Dist(T, G) / V_eff(T, G) = e / (v_e' - v_n r'/r) (section 3.4.1, after eq. 3.6).

    Returns
    -------
    (g,) float64 (s); inf where the target does not close on G (a closing speed of at most
    EPS m/s: rounding noise, which would otherwise give t_esc = 0 for a target on G that
    does not move towards it).
    """
    e = np.asarray(e, dtype=np.float64)
    den = np.asarray(v_e) - np.asarray(v_n) * np.asarray(r_prime) / np.asarray(r, dtype=np.float64)
    closing = den > EPS
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        return np.where(closing, e / np.where(closing, den, 1.0), np.inf)


def vantage_conditions(
    r: ArrayLike,
    e: ArrayLike,
    r_prime: ArrayLike,
    v_r: ArrayLike,
    v_n: ArrayLike,
    v_e: ArrayLike,
    eta: float = 1.0,
) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    """The two constraints of eq. 3.7 (eq. 3.10 in D_R, where r' = 0).

    * D gains on the target: v_n r' + v_r r - v_e' r > 0 (V_eff > 0);
    * conservative, t_r.v < t_esc: e v_r + η (v_n r' - r v_e') > 0 (η = 1 gives the thesis'
      e v_r + v_n r' - r v_e' > 0).

    Returns
    -------
    gains, conservative : (g,) bool
    """
    r = np.asarray(r, dtype=np.float64)
    e, r_prime = np.asarray(e, dtype=np.float64), np.asarray(r_prime, dtype=np.float64)
    v_r, v_n, v_e = (np.asarray(a, dtype=np.float64) for a in (v_r, v_n, v_e))
    gains = v_n * r_prime + v_r * r - v_e * r > 0
    conservative = e * v_r + eta * (v_n * r_prime - r * v_e) > 0
    return gains, conservative


def vantage_gradient(
    phi: ArrayLike,
    v_eff: ArrayLike,
    r: ArrayLike,
    r_prime: ArrayLike,
    r_hat: ArrayLike,
    n_hat: ArrayLike,
) -> NDArray[np.float64]:
    """-∇φ = (φ / v_eff) ((r'/r) n̂ + r̂) (eq. 3.8; eq. 3.11 when r' = 0).

    Parameters
    ----------
    phi, v_eff, r, r_prime : (g,) float64
    r_hat, n_hat : (g, 2) float64

    Returns
    -------
    (g, 2) float64
        The per-edge action v_i* (s²/m per unit of the combined action).
    """
    phi = np.asarray(phi, dtype=np.float64)
    scale = phi / np.asarray(v_eff, dtype=np.float64)
    k = np.asarray(r_prime, dtype=np.float64) / np.asarray(r, dtype=np.float64)
    return scale[:, None] * (k[:, None] * np.asarray(n_hat) + np.asarray(r_hat))


@dataclass(frozen=True, eq=False)
class OcclusionRisk:
    """Risk and action of g occlusion gaps (section 3.4.1).

    Attributes
    ----------
    phi : (g,) float64
        t_r.v at the optimum of eq. 3.7 (s); negative when the target is outside D.
    t_esc : (g,) float64
        t_esc of the tracker at rest (s); inf when the target does not close on G.
    v_eff : (g,) float64
        V_eff at the optimum (m/s).
    action : (g, 2) float64
        v_i*: -∇t_r.v (eqs. 3.8 / 3.11) along the optimum of eq. 3.7 in EDGE_VANTAGE (at
        least the escape rate of EDGE_GUARD); in EDGE_ESCAPE ∇t_esc, then the speed it leaves
        along eq. 3.8's direction; in EDGE_GUARD the escape rate along eq. 3.13's direction
        (:func:`occlusion_risk`); 0 in EDGE_SAFE.
    mode : (g,) int8
        EDGE_SAFE, EDGE_VANTAGE, EDGE_ESCAPE or EDGE_GUARD.
    """

    phi: NDArray[np.float64]
    t_esc: NDArray[np.float64]
    v_eff: NDArray[np.float64]
    action: NDArray[np.float64]
    mode: NDArray[np.int8]


def vantage_optimum(
    geom: OcclusionGeometry, max_speed: float, eta: float = 1.0
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """The optimum of eq. 3.7 (eq. 3.10 in D_R): the velocity that minimises t_r.v.

    Minimising t_r.v = (η r - e) / V_eff for a target inside D maximises
    V_eff = v·w - v_e' with w = r̂ + (r'/r) n̂, subject to |v| <= V and the conservative
    constraint t_r.v < t_esc, e v_r + η (v_n r' - r v_e') > 0, i.e. v·c > β with
    c = e r̂ + η r' n̂ and β = η r v_e' (a half-plane). Without the half-plane the optimum is
    v = V w / |w| (the direction of eq. 3.8, eq. 3.13). When that point violates it but the
    half-plane still cuts the disc (V |c| > β), the optimum lies on the chord v·c = β, at
    the end with the larger v·w. When V |c| <= β no action keeps t_r.v below t_esc: the
    problem is infeasible and the edge switches to t_esc (section 3.3). The "gains"
    constraint of eq. 3.7 (V_eff > 0) is checked on the result by the caller.

    Parameters
    ----------
    geom : OcclusionGeometry
        g gaps; those with r = 0 are reported infeasible.
    max_speed : float
        V (m/s).
    eta : float
        η = V'/V.

    Returns
    -------
    v : (g, 2) float64
        The optimal velocity (m/s); 0 where infeasible.
    feasible : (g,) bool
    """
    r, e, rp, v_e = geom.r, geom.e, geom.r_prime, geom.v_e
    valid = r > EPS
    k = rp / np.where(valid, r, 1.0)
    w = geom.r_hat + k[:, None] * geom.n_hat
    c = e[:, None] * geom.r_hat + (eta * rp)[:, None] * geom.n_hat
    beta = eta * r * v_e
    w_norm = np.linalg.norm(w, axis=1)
    c_norm = np.linalg.norm(c, axis=1)
    v = max_speed * w / np.where(w_norm > EPS, w_norm, 1.0)[:, None]
    free = valid & (np.einsum("gi,gi->g", v, c) > beta)
    chord = valid & ~free & (max_speed * c_norm > beta + EPS)
    if chord.any():
        c_hat = c[chord] / c_norm[chord, None]
        c_perp = np.stack([-c_hat[:, 1], c_hat[:, 0]], axis=1)
        foot = (beta[chord] / c_norm[chord])[:, None] * c_hat
        half = np.sqrt(np.maximum(max_speed**2 - np.einsum("gi,gi->g", foot, foot), 0.0))
        side = np.where(np.einsum("gi,gi->g", c_perp, w[chord]) >= 0.0, 1.0, -1.0)
        v[chord] = foot + (side * half)[:, None] * c_perp
    feasible = free | chord
    v[~feasible] = 0.0
    return v, feasible


def occlusion_risk(
    geom: OcclusionGeometry,
    max_speed: float,
    dt: float,
    eta: float = 1.0,
    horizon: float = 3.0,
    guard: bool = True,
) -> OcclusionRisk:
    """Risk φ and action v_i* of each occlusion gap with the conservative switch of section 3.3.

    Inside D (η r > e) t_r.v is minimised subject to the constraints of eq. 3.7 (eq. 3.10)
    (:func:`vantage_optimum`). Where the optimum exists and D gains on the target there
    (V_eff > 0), the edge is in EDGE_VANTAGE with φ = t_r.v at the optimum and the action
    along the optimal velocity, sized by the gradient of eq. 3.8, |∇φ| = (φ / V_eff) |w|
    ("the magnitude of v acts as a weight", section 3.4.1): without the conservative
    constraint active this is exactly -∇φ = (φ / V_eff) ((r'/r) n̂ + r̂) of eq. 3.8 (eq. 3.11
    in D_R).

    Otherwise losing the target through G cannot be prevented and t_esc is maximised
    instead (section 3.3): ∇t_esc = e (r'/r) / v_e'² n̂ for the tracker at rest, the swing n̂
    with the lever r'/r, sized by the escape rate (:func:`escape_action`). t_esc does not
    depend on v_r, and in D_R, where the target's nearest point of G is O_v, not on the
    action at all; the speed the swing leaves over (at unit gain, V - |swing| V²/Δt) therefore
    goes to the secondary objective, t_r.v, along eq. 3.8's direction (r r̂ + r' n̂) — the
    direction of the local recovery of section 3.6.3 that follows the escape — instead of
    idling while the target walks to the gap.

    Outside D the target cannot escape through G as long as its distance to ∂D does not
    decrease (Theorem 1, eqs. 3.12-3.15). A target that closes on G (finite t_esc with the
    tracker at rest) closes on ∂D too, so with ``guard`` the edge is in EDGE_GUARD and takes
    the action of the proof, v_r / v_n = r / r' (eq. 3.13: the direction w / |w| of eq. 3.8,
    w = r̂ + (r'/r) n̂). It moves ∂D away from the target fastest, and its r̂ part brings the
    tracker towards O_v, where D (η r wide, eq. 3.2) shrinks and G can be eliminated: the
    "future risk" of section 3.3 (fig. 3.3 c). It is sized by the escape rate,
    (Δt / V)(τ / t_esc) (:func:`escape_action`), t_esc measuring "how much time the tracker
    has before the target escapes" (section 3.3). Without it the target walks up to ∂D
    before the tracker moves and then rides ∂D, where one step of reaction in discrete time
    loses it; and an occluder hidden behind G, which swinging G uncovers farther from the
    tracker, finds the tracker far behind. In EDGE_VANTAGE the size is at least the same
    escape rate, so that the action is continuous across ∂D as well, where |∇φ| -> 0. A
    target outside D that does not close on G (t_esc = inf) is safe: no action. Without
    ``guard`` the edge outside D asks for nothing and EDGE_VANTAGE has no floor.

    At r' = 0 both cases of D meet with identical φ and action in every mode, so the action
    is continuous across the D_N / D_R boundary (remark after eq. 3.11).
    """
    r, e, rp, v_e = geom.r, geom.e, geom.r_prime, geom.v_e
    valid = r > EPS
    r_safe = np.where(valid, r, 1.0)
    k = rp / r_safe
    w = geom.r_hat + k[:, None] * geom.n_hat
    w_norm = np.linalg.norm(w, axis=1)
    v_opt, feasible = vantage_optimum(geom, max_speed, eta)
    v_eff = np.einsum("gi,gi->g", v_opt, w) - v_e
    no_opt = ~feasible
    # Where eq. 3.7 has no optimum, report V_eff of the unconstrained direction.
    v_eff[no_opt] = max_speed * w_norm[no_opt] - v_e[no_opt]
    in_d = (eta * r - e > 0) & valid
    with np.errstate(divide="ignore", invalid="ignore"):
        phi = np.where(valid, (eta * r - e) / np.where(np.abs(v_eff) > EPS, v_eff, EPS), -np.inf)
    t_esc = occlusion_escape_time(e, r_safe, rp, 0.0, v_e)
    vantage = in_d & feasible & (v_eff > EPS)
    escape = in_d & ~vantage
    guarded = valid & ~in_d & np.isfinite(t_esc) if guard else np.zeros_like(valid)
    # The size of Theorem 1's action, (Δt / V)(τ / t_esc); 0 where the target does not close.
    rate = escape_action(t_esc, np.ones(r.shape[0]), max_speed, dt, horizon)
    action = np.zeros((r.shape[0], 2))
    if vantage.any():
        size = phi[vantage] / v_eff[vantage] * w_norm[vantage]  # |∇φ| of eq. 3.8
        if guard:
            size = np.maximum(size, rate[vantage])  # continuous with EDGE_GUARD across ∂D
        action[vantage] = (size / max_speed)[:, None] * v_opt[vantage]
    if guarded.any():
        w_hat = w[guarded] / np.where(w_norm[guarded] > EPS, w_norm[guarded], 1.0)[:, None]
        action[guarded] = rate[guarded][:, None] * w_hat  # eq. 3.13: v_r / v_n = r / r'
    if escape.any():
        # the swing's lever r'/r, bounded: a tracker next to O_v (r -> 0) gains nothing more
        lever = np.minimum(k[escape], MAX_LEVER)[:, None] * geom.n_hat[escape]
        swing = escape_action(t_esc[escape], lever, max_speed, dt, horizon)
        swing_speed = np.linalg.norm(swing, axis=1) * max_speed**2 / dt
        left = np.clip(1.0 - swing_speed / max_speed, 0.0, 1.0)
        towards = w[escape] / np.where(w_norm[escape] > EPS, w_norm[escape], 1.0)[:, None]
        action[escape] = swing + (left * dt / max_speed)[:, None] * towards
    mode = np.full(r.shape[0], EDGE_SAFE, dtype=np.int8)
    mode[vantage] = EDGE_VANTAGE
    mode[escape] = EDGE_ESCAPE
    mode[guarded] = EDGE_GUARD
    return OcclusionRisk(phi, t_esc, v_eff, action, mode)


MAX_LEVER = 10.0
"""Bound on the lever r'/r of an escape-mode swing (a tracker at O_v has r -> 0)."""


def escape_action(
    t_esc: ArrayLike, direction: ArrayLike, bound: float, dt: float, horizon: float
) -> NDArray[np.float64]:
    """The action v_i* of an edge whose t_esc is maximised (section 3.3, eqs. 3.17 and 3.19).

    Along ``direction`` (∇t_esc's direction: ∇v_r, ∇ω_R or the swing n̂ with its lever), sized
    by the escape rate: (Δt / B) (τ / t_esc) direction, in the units of the other per-edge
    actions, so that after :func:`action_velocity` the edge asks for B τ / t_esc — the full
    bound B when the target would escape within the horizon τ, proportionally less when
    later, nothing when it does not close on the edge (t_esc = inf).

    Parameters
    ----------
    t_esc : (g,) float64
        Escape times (s), > 0 or inf.
    direction : (g, 2) or (g,) float64
        Direction of each action (unit vectors, signed unit yaw, or a lever-scaled vector).
    bound : float
        The speed bound V (m/s), or the yaw-rate bound (rad/s) for FoV edges.
    dt : float
        Control period Δt (s).
    horizon : float
        τ (s).

    Returns
    -------
    Same shape as ``direction``.
    """
    t = np.asarray(t_esc, dtype=np.float64)
    d = np.asarray(direction, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        rate = np.where(np.isfinite(t), horizon / np.maximum(t, EPS), 0.0)
    # An escape within one control period is as urgent as it gets: beyond that the rate
    # would only grow without bound as t_esc -> 0 and swamp every other edge.
    rate = np.minimum(rate, horizon / max(dt, EPS))
    scale = (dt / bound) * rate
    return scale[:, None] * d if d.ndim == 2 else scale * d


# --------------------------------------------------------------------------------------
# 3.4.2  Sensor limits
# --------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class RangeRisk:
    """Escape through the range edges D_max and D_min (eqs. 3.18-3.19).

    Attributes
    ----------
    e : (2,) float64
        Target's distance to D_max and to D_min (m); NaN for D_min when it is not modelled.
    v_eff : (2,) float64
        v_e' - v_r: speed at which the target closes on each edge (m/s).
    t_esc : (2,) float64
        φ = e / v_eff (s); inf when v_eff <= 0.
    gradient : (2, 2) float64
        ∇φ = (e / v_eff²) ∇v_r for each edge (eq. 3.19); 0 when the edge does not threaten.
    push : (2, 2) float64
        ∇v_r: the unit direction that pushes each edge away from the target, towards it for
        D_max and away from it for D_min.
    """

    e: NDArray[np.float64]
    v_eff: NDArray[np.float64]
    t_esc: NDArray[np.float64]
    gradient: NDArray[np.float64]
    push: NDArray[np.float64]


def range_risk(
    origin: ArrayLike,
    target: ArrayLike,
    target_velocity: ArrayLike,
    tracker_velocity: ArrayLike,
    max_range: float,
    min_range: float = 0.0,
) -> RangeRisk:
    """t_esc of the range edges and its gradient (eqs. 3.18-3.19).

    With û the unit vector from the tracker to the target at distance ρ: for D_max,
    e = D_max - ρ, v_e' = v'·û and v_r = v·û (the tracker pushes the edge by moving towards
    the target); for D_min, e = ρ - D_min, v_e' = -v'·û and v_r = -v·û. t_esc uses the current
    velocities of both (section 3.3: "given the current position, velocity of the tracker and
    the target").

    Parameters
    ----------
    origin, target : (2,) float64
        Tracker and target positions (m).
    target_velocity, tracker_velocity : (2,) float64
        v' and v (m/s).
    max_range : float
        D_max (m).
    min_range : float
        D_min (m); 0 disables the D_min edge.
    """
    x = _vec2(origin, "origin")
    d = _vec2(target, "target") - x
    v_t = _vec2(target_velocity, "target_velocity")
    v = _vec2(tracker_velocity, "tracker_velocity")
    rho = float(np.linalg.norm(d))
    u = d / rho if rho > EPS else np.zeros(2)
    push = np.array([u, -u])  # ∇v_r of each edge
    e = np.array([max_range - rho, rho - min_range if min_range > 0 else np.nan])
    v_eff = np.array([v_t @ u - v @ u, -(v_t @ u) + v @ u])  # eq. 3.18: v_e' - v_r
    active = np.isfinite(e) & (v_eff > EPS) & (rho > EPS)
    e_pos = np.maximum(np.nan_to_num(e, nan=0.0), 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        t_esc = np.where(active, e_pos / np.where(active, v_eff, 1.0), np.inf)
        weight = np.where(active, e_pos / np.where(active, v_eff, 1.0) ** 2, 0.0)  # eq. 3.19
    return RangeRisk(e, v_eff, t_esc, weight[:, None] * push, push)


@dataclass(frozen=True, eq=False)
class FovRisk:
    """Escape through the two FoV edges by rotation (eqs. 3.16-3.17).

    Index 0 is the right (clockwise) edge at heading - fov/2, index 1 the left edge at
    heading + fov/2.

    Attributes
    ----------
    delta_theta : (2,) float64
        δθ: the target's angular distance to each edge (rad); negative when the target is
        outside the FoV beyond that edge.
    omega_eff : (2,) float64
        ω_eff = ω_T - ω_R towards each edge (rad/s).
    t_esc : (2,) float64
        φ = δθ / ω_eff (eq. 3.16), inf when ω_eff <= 0.
    yaw_gradient : (2,) float64
        ∇φ = (φ / ω_eff) ∇ω_R (eq. 3.17) as a signed yaw rate direction (+ = counter-clockwise),
        s²/rad; 0 when the edge does not threaten.
    """

    delta_theta: NDArray[np.float64]
    omega_eff: NDArray[np.float64]
    t_esc: NDArray[np.float64]
    yaw_gradient: NDArray[np.float64]


def fov_risk(
    origin: ArrayLike,
    heading: float,
    fov: float,
    target: ArrayLike,
    target_velocity: ArrayLike,
    tracker_velocity: ArrayLike,
    yaw_rate: float = 0.0,
) -> FovRisk:
    """t_esc of the FoV edges and the yaw-rate gradient (eqs. 3.16-3.17).

    ω_T is the target's angular rate about the tracker, (d × (v' - v)) / |d|² with d = x' - x;
    it closes on the left edge at ω_T - ω_R and on the right one at -(ω_T - ω_R). Turning
    with the target (ω_R towards it) lengthens t_esc, so ∇φ = (δθ / ω_eff²) points the yaw
    towards the threatened edge. A FoV of 2π has no FoV edges (all zeros, t_esc inf).
    """
    x = _vec2(origin, "origin")
    d = _vec2(target, "target") - x
    v_rel = _vec2(target_velocity, "target_velocity") - _vec2(tracker_velocity, "tracker_velocity")
    if fov >= TWO_PI - EPS:
        z = np.zeros(2)
        return FovRisk(np.full(2, np.inf), z, np.full(2, np.inf), z.copy())
    rho2 = float(d @ d)
    theta_t = wrap_angle(math.atan2(d[1], d[0]) - heading)  # bearing relative to the heading
    omega_t = (d[0] * v_rel[1] - d[1] * v_rel[0]) / rho2 if rho2 > EPS else 0.0
    half = 0.5 * fov
    delta_theta = np.array([theta_t + half, half - theta_t])
    omega_eff = np.array([-(omega_t - yaw_rate), omega_t - yaw_rate])
    active = omega_eff > EPS
    with np.errstate(divide="ignore", invalid="ignore"):
        t_esc = np.where(active, delta_theta / np.where(active, omega_eff, 1.0), np.inf)  # eq. 3.16
        grad = np.where(
            active, np.maximum(delta_theta, 0.0) / np.where(active, omega_eff, 1.0) ** 2, 0.0
        )
    return FovRisk(delta_theta, omega_eff, t_esc, grad * np.array([-1.0, 1.0]))  # eq. 3.17


def centring_yaw_rate(fov: FovRisk, horizon: float, max_yaw_rate: float) -> float:
    """Yaw rate (rad/s) that guards both FoV edges and centres the target (section 3.4.2).

    With the body turning at ω_R = ω_T the target's bearing stays put, so neither FoV edge
    gains on it: both escape times of eq. 3.16 are infinite. The thesis prefers the target
    "within the boundaries of FoV, preferably around its center", so the bearing θ from the
    FoV centre is turned away within ``horizon`` τ_c on top: ω_R = ω_T + θ / τ_c, clipped to
    the yaw-rate bound. A FoV of 2π has nothing to guard (0).

    Parameters
    ----------
    fov : FovRisk
        :func:`fov_risk` of the tracker at rest (ω_eff of the left edge is then ω_T).
    horizon : float
        τ_c (s), > 0.
    max_yaw_rate : float
        Yaw-rate bound (rad/s).
    """
    if not np.all(np.isfinite(fov.delta_theta)):
        return 0.0
    theta = 0.5 * float(fov.delta_theta[0] - fov.delta_theta[1])  # eq. 3.16's δθ: θ + f/2, f/2 - θ
    omega = float(fov.omega_eff[1]) + theta / horizon
    return float(np.clip(np.nan_to_num(omega), -max_yaw_rate, max_yaw_rate))


# --------------------------------------------------------------------------------------
# 3.5  Multiple edges: prediction and combination
# --------------------------------------------------------------------------------------


def history_velocity(
    times: ArrayLike, positions: ArrayLike, position_sigma: float
) -> tuple[NDArray[np.float64], float]:
    """The target velocity v' from a short history of its positions (section 3.5.1).

    "We maintain an estimate of v' by storing a short history of the target trajectory and
    extrapolating": the least-squares straight line x'(t) = x'_0 + v' t through the stored
    detections, v' = Σ (t_k - t̄) x'_k / Σ (t_k - t̄)². With independent position noise of
    standard deviation σ_p per axis its standard deviation per axis is
    σ_v = σ_p / sqrt(Σ (t_k - t̄)²).

    Parameters
    ----------
    times : (n,) float64
        Detection times (s), n >= 2, not all equal.
    positions : (n, 2) float64
        Detected positions (m).
    position_sigma : float
        σ_p (m).

    Returns
    -------
    velocity : (2,) float64
        v' (m/s).
    sigma : float
        σ_v (m/s); inf when the times do not span an interval.
    """
    t = np.asarray(times, dtype=np.float64).reshape(-1)
    x = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    if t.shape[0] != x.shape[0]:
        raise ValueError(f"times has {t.shape[0]} entries but positions has {x.shape[0]} rows")
    tc = t - t.mean()
    sxx = float(tc @ tc)
    if not sxx > EPS:
        return np.zeros(2), math.inf
    return tc @ (x - x.mean(axis=0)) / sxx, position_sigma / math.sqrt(sxx)


class TargetHistory:
    """The short history of detections behind :func:`history_velocity` (section 3.5.1).

    Keeps the last ``window`` detected positions of the target with their times; forgets
    them when the target is lost (old positions would give a meaningless velocity on
    re-detection). With fewer than three detections, or ``window`` < 3, the perception's own
    estimate is used.
    """

    def __init__(self, window: int, position_sigma: float) -> None:
        self.window = int(window)
        self.position_sigma = float(position_sigma)
        self.reset()

    def reset(self) -> None:
        self.times: list[float] = []
        self.positions: list[NDArray[np.float64]] = []

    def update(self, scene: LocalScene) -> tuple[NDArray[np.float64], float]:
        """Record this scan's detection and return (v' (2,) m/s, σ_v m/s)."""
        est = scene.target
        velocity = np.nan_to_num(np.asarray(est.velocity, dtype=np.float64)[:2])
        sigma = float(est.velocity_sigma)
        if not est.tracked:
            self.reset()
            return velocity, sigma
        position = np.asarray(est.position, dtype=np.float64)[:2]
        time = float(scene.tracker.time)
        if self.window >= 3 and est.detected and np.all(np.isfinite(position)):
            if self.times and time <= self.times[-1]:
                self.reset()  # a new episode (time ran back)
            self.times.append(time)
            self.positions.append(position.copy())
            del self.times[: -self.window], self.positions[: -self.window]
        if len(self.times) < 3:
            return velocity, sigma
        return history_velocity(self.times, self.positions, self.position_sigma)


def heading_distribution(
    velocity: ArrayLike, velocity_sigma: float, sigma: float
) -> tuple[float, float]:
    """Mean and spread of the target's heading f(θ) (sections 3.1.2 and 3.5.1).

    The heading is that of the velocity estimate v'; its spread combines the model's σ with
    the estimate's own uncertainty, sqrt(σ² + (σ_v / |v'|)²). Without a usable velocity (speed
    ~ 0, σ_v infinite) the spread is infinite: f is uniform, the "circular bound" of
    section 3.1.2.

    Returns
    -------
    mu : float
        Mean heading (rad), 0 when uniform.
    spread : float
        Standard deviation (rad); ``inf`` for the uniform distribution.
    """
    v = _vec2(velocity, "velocity")
    speed = float(np.linalg.norm(v))
    if not np.isfinite(speed) or speed <= 1e-6 or not np.isfinite(velocity_sigma):
        return 0.0, math.inf
    spread = math.hypot(sigma, velocity_sigma / speed)
    if spread >= UNIFORM_SIGMA:
        return 0.0, math.inf
    return math.atan2(v[1], v[0]), spread


def wrapped_normal_mass(
    a: ArrayLike, b: ArrayLike, mu: float, spread: float
) -> NDArray[np.float64]:
    """∫_a^b f(θ) dθ for the wrapped Gaussian f of mean ``mu`` and deviation ``spread``.

    Sums the unwrapped Gaussian's mass (with scipy.special.erf) over the 2πk images of the
    interval; ``spread = inf`` gives the uniform density 1/(2π).

    Parameters
    ----------
    a, b : (n,) float64
        Interval ends (rad), 0 <= b - a <= 2π.

    Returns
    -------
    (n,) float64
        Probabilities in [0, 1].
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    if not np.isfinite(spread):
        return (b - a) / TWO_PI
    if not spread > 0:
        raise ValueError(f"spread must be positive, got {spread}")
    k_max = int(math.ceil(5.0 * spread / TWO_PI)) + 1
    shifts = TWO_PI * np.arange(-k_max, k_max + 1)
    scale = spread * math.sqrt(2.0)
    hi = erf((b[..., None] - mu + shifts) / scale)
    lo = erf((a[..., None] - mu + shifts) / scale)
    return np.clip(0.5 * (hi - lo).sum(axis=-1), 0.0, 1.0)


def subtended_interval(ring: ArrayLike, point: ArrayLike) -> tuple[float, float]:
    """Angular range [lo, hi] (rad, hi - lo <= 2π) of directions from ``point`` that hit the
    region bounded by the closed ring (Θ_G of section 3.5.1).

    The angle of the ring's vertices seen from the point is unwrapped along the ring; for a
    region that does not contain the point its extent is the range swept. A ring that winds
    around the point (or touches it) subtends every direction: hi - lo = 2π.

    Parameters
    ----------
    ring : (n, 2) float64
        Ring vertices (m), closed or not.
    point : (2,) float64
        Viewpoint (m).
    """
    coords = np.asarray(ring, dtype=np.float64).reshape(-1, 2)
    if coords.shape[0] == 0:
        return 0.0, 0.0
    lo, hi = _subtended(coords, np.zeros(coords.shape[0], dtype=np.intp), 1, point)[0]
    return float(lo), float(hi)


def _subtended(
    coords: NDArray[np.float64], ring: NDArray[np.intp], n: int, point: ArrayLike
) -> NDArray[np.float64]:
    """:func:`subtended_interval` of ``n`` rings at once: ``coords`` (m, 2) holds their
    vertices one ring after the other, ``ring`` (m,) the ring of each (each ring non-empty).
    Returns (n, 2) [lo, hi] rows. Each ring's angles are summed in its own row of a padded
    table, in the order of its vertices, as one ring alone would be."""
    d = coords - _vec2(point, "point")
    first: NDArray[np.intp] = np.searchsorted(ring, np.arange(n))
    count: NDArray[Any] = np.diff(np.append(first, ring.shape[0]))  # (n,) int
    a = np.arctan2(d[:, 1], d[:, 0])
    # Each vertex's step to the next one, the last one's back to its ring's first.
    nxt = np.arange(1, ring.shape[0] + 1)
    nxt[first + count - 1] = first
    steps = wrap_angle(a.take(nxt) - a)
    col = np.arange(ring.shape[0]) - first.take(ring)
    table = np.zeros((n, int(count.max())))
    table[ring, col] = steps
    turned = np.cumsum(table, axis=1)
    valid = np.arange(table.shape[1]) < count[:, None]
    t_min = np.minimum(np.where(valid, turned, np.inf).min(axis=1), 0.0)
    t_max = np.maximum(np.where(valid, turned, -np.inf).max(axis=1), 0.0)
    total = turned[np.arange(n), count - 1]
    a0 = a.take(first)
    out = np.stack([a0 + t_min, a0 + t_max], axis=1)
    # Winding number ±1, or the ring touches the point: every direction.
    near = np.zeros(n, dtype=bool)
    np.logical_or.at(near, ring, np.linalg.norm(d, axis=1) <= EPS)
    around = np.abs(total) > math.pi
    out[around] = np.stack([a0 - math.pi, a0 + math.pi], axis=1)[around]
    out[near] = (-math.pi, math.pi)
    return out


def zone_intervals(zone: shapely.Geometry, point: ArrayLike) -> NDArray[np.float64]:
    """Θ_G of a gap zone (possibly in several pieces): one [lo, hi] row per polygon piece.

    Returns
    -------
    (n, 2) float64
        Intervals (rad); (0, 2) for an empty zone.
    """
    return zones_intervals([zone], point)[0]


def zones_intervals(zones: list[shapely.Geometry], point: ArrayLike) -> list[NDArray[np.float64]]:
    """:func:`zone_intervals` of every zone, all their pieces at once."""
    parts, zone = shapely.get_parts(np.asarray(zones, dtype=object), return_index=True)
    ok = shapely.get_type_id(parts) == shapely.GeometryType.POLYGON
    ok &= ~shapely.is_empty(parts)
    ok[ok] = shapely.area(parts[ok]) > 0
    parts, zone = parts[ok], zone[ok]
    out = np.zeros((0, 2))
    if parts.size:
        coords, ring = shapely.get_coordinates(shapely.get_exterior_ring(parts), return_index=True)
        out = _subtended(coords, ring, parts.size, point)
    first = np.searchsorted(zone, np.arange(len(zones) + 1))
    return [out[first[i] : first[i + 1]] for i in range(len(zones))]


@dataclass(frozen=True, eq=False)
class HeadingProbabilities:
    """The result of eq. 3.21.

    Attributes
    ----------
    p : (z,) float64
        p_g of each gap zone; Σ p <= 1 (the rest is the target heading into the open).
    pieces : (q, 2) float64
        Elementary angular pieces [θ_a, θ_b] (rad) between the zones' interval ends.
    mass : (q,) float64
        ∫ f over each piece.
    h : (q,) int
        h(θ): number of gap zones hit by the rays of each piece.
    """

    p: NDArray[np.float64]
    pieces: NDArray[np.float64]
    mass: NDArray[np.float64]
    h: NDArray[np.int64]


def heading_probabilities(
    intervals: list[NDArray[np.float64]], mu: float, spread: float
) -> HeadingProbabilities:
    """p_g = ∫_{Θ_G} f(θ) / h(θ) dθ (eq. 3.21) for every gap zone.

    The circle is cut at every interval end into elementary pieces on which h(θ) is constant;
    each piece's Gaussian mass (erf) is split evenly between the zones it meets.

    Parameters
    ----------
    intervals : list of (n_i, 2) float64
        Θ_G of each zone as [lo, hi] rows (rad, hi - lo <= 2π); a zone may have several rows.
    mu, spread : float
        The heading distribution (:func:`heading_distribution`).
    """
    z = len(intervals)
    rows = [np.asarray(iv, dtype=np.float64).reshape(-1, 2) for iv in intervals]
    ends = [np.mod(r, TWO_PI).ravel() for r in rows if r.shape[0]]
    cuts = np.unique(np.concatenate([np.zeros(1), *ends])) if ends else np.zeros(1)
    pieces = np.stack([cuts, np.append(cuts[1:], TWO_PI)], axis=1)
    pieces = pieces[pieces[:, 1] - pieces[:, 0] > 1e-12]
    mid = pieces.mean(axis=1)
    member = np.zeros((z, pieces.shape[0]), dtype=bool)
    for i, r in enumerate(rows):
        for lo, hi in r:
            width = hi - lo
            if width >= TWO_PI - 1e-12:
                member[i] = True
            elif width > 0:
                member[i] |= np.mod(mid - lo, TWO_PI) <= width
    h = member.sum(axis=0)
    mass = wrapped_normal_mass(pieces[:, 0], pieces[:, 1], mu, spread)
    share = np.where(h > 0, mass / np.maximum(h, 1), 0.0)
    return HeadingProbabilities(member @ share if z else np.zeros(0), pieces, mass, h)


def combine_actions(p: ArrayLike, actions: ArrayLike) -> NDArray[np.float64]:
    """v* = Σ_i p_i v_i* (eq. 3.20).

    Parameters
    ----------
    p : (g,) float64
        Weights p_i.
    actions : (g, 2) float64
        Per-edge actions v_i*.

    Returns
    -------
    (2,) float64
    """
    p = np.asarray(p, dtype=np.float64).reshape(-1)
    a = np.asarray(actions, dtype=np.float64).reshape(-1, 2)
    if p.shape[0] != a.shape[0]:
        raise ValueError(f"p has {p.shape[0]} weights but actions has {a.shape[0]} rows")
    return p @ a if p.shape[0] else np.zeros(2)


def action_velocity(
    v_star: ArrayLike, max_speed: float, dt: float, gain: float = 1.0
) -> NDArray[np.float64]:
    """The velocity of the combined action v*: gain (V² / Δt) v*, clipped to |v| <= V.

    v* is a gradient of a time with respect to the action (s²/m). V²/Δt converts it so that a
    target one control step's reach (V Δt) deep inside D of a single edge with V_eff = V asks
    for full speed; shallower targets ask proportionally less, so the action fades to zero as
    the target leaves D instead of jumping. The same scaling is used for FoV yaw rates
    (ω_max² / Δt).
    """
    v = np.asarray(v_star, dtype=np.float64) * (gain * max_speed**2 / dt)
    if not np.all(np.isfinite(v)):
        v = np.where(np.isfinite(v), v, np.sign(np.nan_to_num(v, nan=0.0)) * max_speed)
    speed = float(np.linalg.norm(v))
    return v * (max_speed / speed) if speed > max_speed else v


# --------------------------------------------------------------------------------------
# Gap geometry of the scene
# --------------------------------------------------------------------------------------


def gap_geometries(scene: PlanarScene, min_range: float = 0.0) -> list[shapely.Geometry]:
    """The escape edges of the slice as shapely lines (m, world frame), one per gap, plus the
    D_min circle when ``min_range > 0``.

    An occlusion gap runs from O_v along its ray to the far surface seen by the neighbouring
    ray (fig. 3.1a), not on to D_max behind that surface; a FoV gap is its segment start-end;
    a range gap is its arc at D_max between start and end, sampled every ARC_STEP, running
    the way round that the scene reports as free (no return).
    """
    o = np.asarray(scene.origin, dtype=np.float64)[:2]
    gaps = scene.gaps
    out: list[shapely.Geometry] = []
    for i in range(len(gaps)):
        a = np.asarray(gaps.start[i], dtype=np.float64)
        b = np.asarray(gaps.end[i], dtype=np.float64)
        kind = int(gaps.kind[i])
        if kind == GAP_RANGE:
            out.append(_range_arc(scene, o, a, b))
            continue
        if kind == GAP_OCCLUSION:
            b = _far_end(scene, o, a, b)
        out.append(shapely.LineString([a, b]) if np.linalg.norm(b - a) > EPS else shapely.Point(a))
    if min_range > 0:
        out.append(shapely.Point(o).buffer(min_range, quad_segs=16).exterior)
    return out


def range_arc(scene: PlanarScene, i: int) -> shapely.Geometry:
    """The arc at D_max of the range gap ``i`` of the slice, as :func:`gap_geometries` gives
    it (for a caller that needs only the range gaps' geometry)."""
    gaps = scene.gaps
    return _range_arc(
        scene,
        np.asarray(scene.origin, dtype=np.float64)[:2],
        np.asarray(gaps.start[i], dtype=np.float64),
        np.asarray(gaps.end[i], dtype=np.float64),
    )


def _far_end(scene: PlanarScene, o: NDArray, a: NDArray, b: NDArray) -> NDArray:
    """Where the occlusion gap through O_v = ``a`` meets the far surface (m): at the range of
    the farther neighbour of O_v's ray; ``b`` when the scene's rays do not tell."""
    angles = np.asarray(scene.angles, dtype=np.float64)
    ranges = np.asarray(scene.ranges, dtype=np.float64)
    d = a - o
    rho_near = float(np.linalg.norm(d))
    if angles.shape[0] < 3 or ranges.shape != angles.shape or rho_near <= EPS:
        return b
    i = int(np.argmin(np.abs(wrap_angle(angles - math.atan2(d[1], d[0])))))
    neighbours = ranges[[(i - 1) % angles.shape[0], (i + 1) % angles.shape[0]]]
    rho_far = float(np.max(neighbours))
    if not np.isfinite(rho_far) or rho_far <= rho_near:
        return b
    return o + d * (min(rho_far, float(np.linalg.norm(b - o))) / rho_near)


def _range_arc(scene: PlanarScene, o: NDArray, a: NDArray, b: NDArray) -> shapely.Geometry:
    rho = float(scene.max_range)
    t0 = math.atan2(a[1] - o[1], a[0] - o[0])
    sweep = float(np.mod(math.atan2(b[1] - o[1], b[0] - o[0]) - t0, TWO_PI))
    if sweep <= EPS:
        return shapely.Point(a)
    angles = np.asarray(scene.angles, dtype=np.float64)
    ranges = np.asarray(scene.ranges, dtype=np.float64)
    if angles.shape[0] and ranges.shape == angles.shape:
        # The counter-clockwise arc unless its middle has a return (then the arc runs clockwise).
        mid = t0 + 0.5 * sweep
        nearest = int(np.argmin(np.abs(wrap_angle(angles - mid))))
        if ranges[nearest] < 0.99 * rho:
            sweep -= TWO_PI
    n = max(int(math.ceil(abs(sweep) / ARC_STEP)), 1)
    t = t0 + np.linspace(0.0, sweep, n + 1)
    return shapely.LineString(np.stack([o[0] + rho * np.cos(t), o[1] + rho * np.sin(t)], axis=1))


def gap_zones(
    scene: PlanarScene, edges: list[shapely.Geometry], delta: float
) -> list[shapely.Geometry]:
    """G(𝒢) = {q ∈ V : Dist(q, 𝒢) <= δ}, the gap zones of section 3.5.1 (m, world frame).

    The δ-neighbourhood of each edge, restricted to the visible side: for an occlusion or
    FoV gap the band on the hidden side (``GapEdges.side``) is removed; a range arc keeps the
    part inside D_max. The sampled visibility polygon is not used to clip: between the ray
    through O_v and its neighbour it cuts off the very strip along the gap edge through which
    the target leaves.

    Parameters
    ----------
    scene : PlanarScene
    edges : list of shapely.Geometry
        :func:`gap_geometries` of the scene (its gaps, then the optional D_min circle).
    delta : float
        δ (m).
    """
    if not edges:
        return []
    width = max(delta, 1e-6)
    o = np.asarray(scene.origin, dtype=np.float64)[:2]
    n = len(edges)
    kinds = np.full(n, -1, dtype=np.int64)  # the D_min circle after the gaps: no kind
    sides = np.zeros(n, dtype=np.float64)
    g = min(n, len(scene.gaps))
    kinds[:g] = np.asarray(scene.gaps.kind)[:g]
    sides[:g] = np.asarray(scene.gaps.side)[:g]
    # Every edge's buffer in one vectorised call (GEOS per geometry, as edge.buffer does).
    geoms = np.empty(n, dtype=object)
    geoms[:] = edges
    zones = shapely.buffer(geoms, width, quad_segs=4)
    lines = np.array([isinstance(e, shapely.LineString) for e in edges], dtype=bool)
    sided = np.isin(kinds, (GAP_OCCLUSION, GAP_FOV)) & (sides != 0) & lines
    if sided.any():
        # Single-sided buffers grow to the left of the line for a positive distance; a line
        # from the tracker outwards has the counter-clockwise side on its left.
        hidden = shapely.buffer(
            geoms[sided], sides[sided] * 1.01 * width, quad_segs=16, single_sided=True
        )
        zones[sided] = shapely.difference(zones[sided], hidden)
    ranged = kinds == GAP_RANGE
    if ranged.any():
        disk = shapely.Point(o).buffer(scene.max_range, quad_segs=32)
        zones[ranged] = shapely.intersection(zones[ranged], disk)
    return list(zones)


def shortest_escape_distance(
    edges: list[shapely.Geometry], target: ArrayLike
) -> NDArray[np.float64]:
    """Distance (m) from the target to each escape edge; its minimum is the SDE of [3]."""
    if not edges:
        return np.zeros(0)
    return np.asarray(
        shapely.distance(shapely.Point(_vec2(target, "target")), np.array(edges, dtype=object))
    )


def fov_gap_sides(scene: PlanarScene) -> NDArray[np.int64]:
    """For each gap, 0 = right FoV edge, 1 = left FoV edge, -1 = not a FoV gap."""
    gaps = scene.gaps
    out = np.full(len(gaps), -1, dtype=np.int64)
    o = np.asarray(scene.origin, dtype=np.float64)[:2]
    for i in np.flatnonzero(np.asarray(gaps.kind) == GAP_FOV):
        far = np.asarray(gaps.end[i], dtype=np.float64) - o
        rel = wrap_angle(math.atan2(far[1], far[0]) - scene.heading)
        out[i] = 1 if rel > 0 else 0
    return out


# --------------------------------------------------------------------------------------
# 3.6.3  Local target recovery
# --------------------------------------------------------------------------------------


def recovery_velocity(
    origin: ArrayLike, vertex: ArrayLike, escape_point: ArrayLike, max_speed: float
) -> NDArray[np.float64]:
    """v = V (r r̂ + r' n̂) / sqrt(r² + r'²) (section 3.6.3, fig. 3.21).

    r = |O - x| with r̂ towards the occlusion vertex O of the gap the target escaped through,
    r' = |OP| with P the possible escape position, and n̂ ⊥ r̂ on the side away from P, the
    swing that sweeps the gap over P.

    Returns
    -------
    (2,) float64
        Velocity (m/s) of magnitude V; zero when the tracker is at O and P = O.
    """
    x = _vec2(origin, "origin")
    o_v = _vec2(vertex, "vertex")
    p = _vec2(escape_point, "escape_point")
    d = o_v - x
    r = float(np.linalg.norm(d))
    r_prime = float(np.linalg.norm(p - o_v))
    if r <= EPS:
        return (p - x) / r_prime * max_speed if r_prime > EPS else np.zeros(2)
    r_hat = d / r
    perp = np.array([-r_hat[1], r_hat[0]])
    cross = r_hat[0] * (p - o_v)[1] - r_hat[1] * (p - o_v)[0]
    n_hat = -math.copysign(1.0, cross) * perp if abs(cross) > EPS else np.zeros(2)
    return max_speed * (r * r_hat + r_prime * n_hat) / math.hypot(r, r_prime)


class PlanarRecovery:
    """Local target recovery (section 3.6.3): swing about the escape vertex, then search.

    While the target is seen, :meth:`observe` remembers the last seen position P and the
    occlusion vertex O of the gap nearest to it (the gap it is most likely to leave by; a
    scan without occlusion gaps keeps the previous O).
    Once the target is lost, :meth:`velocity` runs the recovery velocity of section 3.6.3 for
    ``swing_steps`` steps, then heads for P ("the tracker moves to eliminate the gap") and
    stops there: beyond that the problem is a search.
    """

    def __init__(self, swing_steps: int, arrive_tolerance: float) -> None:
        self.swing_steps = int(swing_steps)
        self.arrive_tolerance = float(arrive_tolerance)
        self.reset()

    def reset(self) -> None:
        self.vertex: NDArray[np.float64] | None = None
        self.last_seen: NDArray[np.float64] | None = None
        self.steps = 0

    def observe(
        self, scene: PlanarScene, target: ArrayLike, edges: list[shapely.Geometry] | None = None
    ) -> None:
        """Remember the target's position and the occlusion vertex of the gap nearest to it."""
        p = _vec2(target, "target")
        self.last_seen = p.copy()
        self.steps = 0
        occl = np.flatnonzero(np.asarray(scene.gaps.kind) == GAP_OCCLUSION)
        if occl.shape[0] == 0:
            # A scan without occlusion gaps (the edge flickered out of perception) keeps the
            # vertex remembered from earlier scans.
            return
        edges = gap_geometries(scene) if edges is None else edges
        dist = shortest_escape_distance([edges[i] for i in occl], p)
        all_dist = shortest_escape_distance(edges[: len(scene.gaps)], p)
        nearest = int(occl[int(np.argmin(dist))])
        # Only an occlusion gap that is the nearest escape edge overall has a vertex to swing about.
        self.vertex = (
            np.asarray(scene.gaps.start[nearest], dtype=np.float64).copy()
            if dist.min() <= all_dist.min() + EPS
            else None
        )

    def velocity(self, origin: ArrayLike, max_speed: float) -> tuple[NDArray[np.float64], str]:
        """The recovery velocity (m/s) and the phase: RECOVER_SWING, RECOVER_LAST_SEEN or
        RECOVER_DONE."""
        x = _vec2(origin, "origin")
        if self.last_seen is None:
            return np.zeros(2), RECOVER_DONE
        self.steps += 1
        if self.vertex is not None and self.steps <= self.swing_steps:
            return recovery_velocity(x, self.vertex, self.last_seen, max_speed), RECOVER_SWING
        to_p = self.last_seen - x
        dist = float(np.linalg.norm(to_p))
        if dist <= self.arrive_tolerance:
            return np.zeros(2), RECOVER_DONE
        return to_p / dist * max_speed, RECOVER_LAST_SEEN


def bearing_yaw_rate(
    origin: ArrayLike, heading: float, point: ArrayLike, max_yaw_rate: float, dt: float
) -> float:
    """Yaw rate (rad/s) that turns half the bearing error to ``point`` per step, bounded by
    ``max_yaw_rate``; 0 at the point itself. (A dead-beat turn of the whole error oscillated
    in the simulation, whose scan heading lags the command by a step.)"""
    d = _vec2(point, "point") - _vec2(origin, "origin")
    if float(np.linalg.norm(d)) <= EPS or not np.all(np.isfinite(d)):
        return 0.0
    error = wrap_angle(math.atan2(d[1], d[0]) - heading)
    return float(np.clip(0.5 * error / dt, -max_yaw_rate, max_yaw_rate))


# --------------------------------------------------------------------------------------
# The tracker
# --------------------------------------------------------------------------------------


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
    fov_margin: float = math.radians(45.0)
    """Margin (rad) inside each FoV limit of the cone the velocity is kept in for a limited
    FoV (:func:`~aerial_vantage.tracking.planar_constraints.fov_cone`)."""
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
        self.recovery = PlanarRecovery(params.recovery_steps, params.arrive_tolerance)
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
        diagnostics: dict[str, Any] = {"sde": math.nan, "risk": 0.0}
        target_velocity, velocity_sigma = self.history.update(scene)  # section 3.5.1

        if est.tracked and np.all(np.isfinite(target)):
            if est.detected:
                self.recovery.observe(planar, target, edges)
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
            diagnostics.update(
                gap_risk=terms["risk"],
                gap_t_esc=terms["t_esc"],
                gap_mode=terms["mode"],
                gap_kind=_edge_kinds(planar, len(edges)),
                gap_prob=p,
                gap_action=terms["action"],
                gap_yaw=terms["yaw"],
                prob_segments=probability_segments(origin, edges, p),
                heading_pieces=probs.pieces,
                heading_mass=probs.mass,
                v_star=v_star,
                target_velocity=target_velocity,
                risk=float(p[occl] @ vantage_risk) if occl.shape[0] else 0.0,
                sde=float(sde.min()) if sde.shape[0] else math.inf,
            )
            mode = MODE_TRACK
        else:
            v_request, phase = self.recovery.velocity(origin, self.context.max_speed)
            diagnostics["recovery_phase"] = phase
            aim = self.recovery.last_seen if self.recovery.last_seen is not None else origin
            yaw_rate = 0.0
            if planar.fov < TWO_PI - EPS:
                yaw_rate = bearing_yaw_rate(
                    origin, planar.heading, aim, self.params.max_yaw_rate, dt
                )
            mode = MODE_IDLE if phase == RECOVER_DONE else MODE_RECOVER

        return constrained_output(self, planar, scene, v_request, yaw_rate, mode, diagnostics, dt)

    def _fov_yaw_rate(
        self, planar: PlanarScene, terms: dict[str, Any], p: NDArray, dt: float
    ) -> float:
        """The body's yaw rate ω_R for a limited FoV (section 3.4.2).

        A target already outside the FoV (δθ < 0 on one side) is turned towards at full rate.
        Otherwise, with ``fov_centring`` > 0, :func:`centring_yaw_rate`; with 0,
        ω_R = gain (ω_max² / Δt) Σ p_i v_i* over the FoV edges (eqs. 3.17, 3.20), clipped (a
        scene that reports no FoV gap edges counts both FoV edges in full).
        """
        if planar.fov >= TWO_PI - EPS:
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


def probability_segments(
    origin: ArrayLike, edges: list[shapely.Geometry], p: ArrayLike
) -> NDArray[np.float64]:
    """Fig. 3.16 segments: from the tracker towards each edge's nearest point, length p · 5 m.

    Returns
    -------
    (g, 2, 2) float64
        [start, end] of each segment (m).
    """
    o = _vec2(origin, "origin")
    p = np.asarray(p, dtype=np.float64).reshape(-1)
    out = np.repeat(o[None, None, :], p.shape[0], axis=0).repeat(2, axis=1)
    if p.shape[0] == 0:
        return out
    lines = shapely.shortest_line(shapely.Point(o), np.array(edges[: p.shape[0]], dtype=object))
    near = np.array([shapely.get_coordinates(line)[-1] for line in lines])
    d = near - o
    norm = np.linalg.norm(d, axis=1)
    ok = norm > EPS
    out[ok, 1] = o + d[ok] / norm[ok, None] * (p[ok, None] * PROB_SEGMENT_LENGTH)
    return out


# --------------------------------------------------------------------------------------
# Shared by the planar trackers
# --------------------------------------------------------------------------------------


def require_planar(scene: LocalScene, name: str) -> PlanarScene:
    """``scene.planar``, or ValueError naming the tracker when perception did not make it."""
    if scene.planar is None:
        raise ValueError(
            f"tracker {name!r} needs scene.planar (ask perception for the planar slice)"
        )
    return scene.planar


def constrained_output(
    tracker: Any,
    planar: PlanarScene,
    scene: LocalScene,
    v_request: NDArray,
    yaw_rate: float,
    mode: str,
    diagnostics: dict[str, Any],
    dt: float,
) -> TrackerOutput:
    """Apply the constraints of section 3.6 and package the TrackerOutput (z = 0).

    With a limited FoV and a tracked target the request is first kept within
    fov/2 - ``tracker.params.fov_margin`` of the target's bearing (:func:`fov_cone`), then
    the obstacle constraint of eq. 3.24 and the vertex choice of section 3.6.1 apply.
    """
    ctx = tracker.context
    target = np.asarray(scene.target.position, dtype=np.float64)[:2]
    if planar.fov < TWO_PI - EPS and scene.target.tracked and np.all(np.isfinite(target)):
        # A rigid sensor with a limited FoV: keep moving within fov/2 - margin of the target.
        d = target - np.asarray(planar.origin, dtype=np.float64)[:2]
        if float(np.linalg.norm(d)) > EPS:
            half = max(0.5 * planar.fov - tracker.params.fov_margin, 0.0)
            v_request = fov_cone(v_request, math.atan2(d[1], d[0]), half)
    constrained = constrain_action(
        v_request,
        planar,
        np.nan_to_num(np.asarray(scene.tracker.velocity, dtype=np.float64)[:2]),
        ctx.radius,
        ctx.max_accel,
        ctx.max_speed,
        dt,
        avoid_obstacles=tracker.params.avoid_obstacles,
    )
    v = np.zeros(3)
    v[:2] = constrained.velocity
    diagnostics.update(
        v_request=np.asarray(v_request, dtype=np.float64), constraint=constrained.status
    )
    return TrackerOutput(v, yaw_rate=float(yaw_rate), mode=mode, diagnostics=diagnostics)


def _edge_kinds(planar: PlanarScene, n: int) -> NDArray[np.int8]:
    kinds = np.asarray(planar.gaps.kind, dtype=np.int8)
    return np.append(kinds, np.full(n - kinds.shape[0], KIND_MIN_RANGE, dtype=np.int8))


def _vec2(value: ArrayLike, name: str) -> NDArray[np.float64]:
    v = np.asarray(value, dtype=np.float64).reshape(-1)
    if v.shape[0] < 2:
        raise ValueError(
            f"{name} must have at least 2 components (x, y), got shape {np.shape(value)}"
        )
    return v[:2]


def check_positive(params: Any, names: tuple[str, ...]) -> None:
    """UserError unless every named field of a Params dataclass is a finite number > 0."""
    for key in names:
        value = getattr(params, key)
        if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
            raise UserError(f"tracker parameter {key!r} must be a positive number, got {value!r}")


def check_non_negative(params: Any, names: tuple[str, ...]) -> None:
    """UserError unless every named field of a Params dataclass is a finite number >= 0."""
    for key in names:
        value = getattr(params, key)
        if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
            raise UserError(f"tracker parameter {key!r} must be a number >= 0, got {value!r}")
