"""Occlusion edges on the planar slice (thesis section 3.4.1, fig. 3.7; sections 3.3 and
Theorem 1, eqs. 3.6-3.13).

The danger zone D of each occlusion gap G is split into D_N and D_R; its risk φ = t_r.v
(eqs. 3.6, 3.9) is minimised conservatively, subject to t_r.v < t_esc (eq. 3.7, 3.10), and
t_esc is maximised only where that is infeasible (section 3.3). Outside D the action of
Theorem 1 (eq. 3.13) keeps ∂D away from a target closing on G.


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
:func:`~.heading.action_velocity` turns the combined v* into a velocity. Edges whose t_esc is
maximised take the direction of ∇t_esc (eqs. 3.17, 3.19) with a magnitude set by the escape rate
1/t_esc (:func:`escape_action`), not by |∇t_esc|: |∇t_esc| = t_esc / v_eff grows as the
escape gets *less* imminent, and let any receding target's range edge swamp the occlusion
edges in the combination (:mod:`.heading`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from aerial_vantage.numerics import TOL
from aerial_vantage.tracking.planar.shared import vec2

# Per-edge modes (GapTerms.mode).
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
    x = vec2(origin, "origin")
    x_t = vec2(target, "target")
    v_t = vec2(target_velocity, "target_velocity")
    o_v = np.asarray(vertex, dtype=np.float64).reshape(-1, 2)
    s = np.asarray(side, dtype=np.float64).reshape(-1)
    if s.shape[0] != o_v.shape[0]:
        raise ValueError(f"side must have shape ({o_v.shape[0]},), got {s.shape}")
    d = o_v - x
    r = np.linalg.norm(d, axis=1)
    r_hat = d / np.where(r > TOL.length, r, 1.0)[:, None]
    r_hat[r <= TOL.length] = 0.0
    perp = np.stack([-r_hat[:, 1], r_hat[:, 0]], axis=1)
    # The hidden region is on the `side` of G; n_hat points away from it.
    n_hat = -np.where(s == 0, 1.0, np.sign(s))[:, None] * perp
    q = x_t - o_v  # (g, 2)
    along = np.einsum("gi,gi->g", q, r_hat)
    in_dn = along > 0
    q_norm = np.linalg.norm(q, axis=1)
    e = np.where(in_dn, np.maximum(np.einsum("gi,gi->g", q, n_hat), 0.0), q_norm)
    r_prime = np.where(in_dn, along, 0.0)
    toward_vertex = -q / np.where(q_norm > TOL.length, q_norm, 1.0)[:, None]
    path = np.where(in_dn[:, None], -n_hat, toward_vertex)
    v_e = path @ v_t
    return OcclusionGeometry(r, r_hat, n_hat, e, r_prime, v_e, in_dn)


def occlusion_escape_time(
    e: ArrayLike, r: ArrayLike, r_prime: ArrayLike, v_n: ArrayLike, v_e: ArrayLike
) -> NDArray:
    """t_esc = Dist(T, G) / V_eff(T, G) = e / (v_e' - v_n r'/r) (eq. 3.5; section 3.4.1, after
    eq. 3.6).

    Returns
    -------
    (g,) float64 (s); inf where the target does not close on G (a closing speed of at most
    TOL.speed m/s: rounding noise, which would otherwise give t_esc = 0 for a target on G that
    does not move towards it).
    """
    e = np.asarray(e, dtype=np.float64)
    den = np.asarray(v_e) - np.asarray(v_n) * np.asarray(r_prime) / np.asarray(r, dtype=np.float64)
    closing = den > TOL.speed
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        return np.where(closing, e / np.where(closing, den, 1.0), np.inf)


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
    valid = r > TOL.length
    k = rp / np.where(valid, r, 1.0)
    w = geom.r_hat + k[:, None] * geom.n_hat
    c = e[:, None] * geom.r_hat + (eta * rp)[:, None] * geom.n_hat
    beta = eta * r * v_e
    w_norm = np.linalg.norm(w, axis=1)
    c_norm = np.linalg.norm(c, axis=1)
    v = max_speed * w / np.where(w_norm > TOL.length, w_norm, 1.0)[:, None]
    free = valid & (np.einsum("gi,gi->g", v, c) > beta)
    chord = valid & ~free & (max_speed * c_norm > beta + TOL.speed)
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

    φ = t_r.v = Dist(T, D) / V_eff(T, D) (eq. 3.4): eq. 3.6 in D_N, eq. 3.9 in D_R (r' = 0),
    with V_eff = v · w - v_e', w = r̂ + (r'/r) n̂, in the world frame (eq. 3.6's
    v_n r'/r + v_r - v_e' summed in another order; :mod:`.reference` has it as printed).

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
    valid = r > TOL.length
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
        depth = eta * r - e
        phi = np.where(
            valid, depth / np.where(np.abs(v_eff) > TOL.speed, v_eff, TOL.speed), -np.inf
        )
    t_esc = occlusion_escape_time(e, r_safe, rp, 0.0, v_e)
    vantage = in_d & feasible & (v_eff > TOL.speed)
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
        w_hat = w[guarded] / np.where(w_norm[guarded] > TOL.length, w_norm[guarded], 1.0)[:, None]
        action[guarded] = rate[guarded][:, None] * w_hat  # eq. 3.13: v_r / v_n = r / r'
    if escape.any():
        # the swing's lever r'/r, bounded: a tracker next to O_v (r -> 0) gains nothing more
        lever = np.minimum(k[escape], MAX_LEVER)[:, None] * geom.n_hat[escape]
        swing = escape_action(t_esc[escape], lever, max_speed, dt, horizon)
        swing_speed = np.linalg.norm(swing, axis=1) * max_speed**2 / dt
        left = np.clip(1.0 - swing_speed / max_speed, 0.0, 1.0)
        towards = w[escape] / np.where(w_norm[escape] > TOL.length, w_norm[escape], 1.0)[:, None]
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
        rate = np.where(np.isfinite(t), horizon / np.maximum(t, TOL.speed), 0.0)
    # An escape within one control period is as urgent as it gets: beyond that the rate
    # would only grow without bound as t_esc -> 0 and swamp every other edge.
    rate = np.minimum(rate, horizon / max(dt, TOL.speed))
    scale = (dt / bound) * rate
    return scale[:, None] * d if d.ndim == 2 else scale * d
