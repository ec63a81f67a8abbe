"""Each occlusion plane's action: t_r.v minimised under the conservative switch (thesis
sections 3.3, 5.2, 5.3.1; eqs. 3.7, 5.5, 5.8; figs. 5.2b, 5.4, 5.12).

For D_N, D_R, D_V and the first-order (small t) form of D_L the rate at which ∂D gains on
the target is linear in v, v_eff = a · v + c (:func:`~.times.rates`), so the best direction
at a given speed is a / |a| (eq. 5.6: r̂ + (r'/r) n̂; eq. 5.9: r̂). The exact D_L time is
then minimised on the speed sphere by a few Newton-Raphson steps (eq. 5.8), warm-started
from the previous step's solution of the same plane.

Conservative switch (section 3.3). As in eq. 3.7, t_r.v is optimised subject to
t_r.v < t_esc; to first order that is one linear condition g · v > h per plane (over O_p
exactly eq. 3.7's e v_r + v_n r' - r v'_e > 0), so the constrained optimum is the best
direction on the boundary of a spherical cap. Where no direction satisfies it, the plane is
in escape mode and t_esc is maximised instead, at full speed.

Speed. The speed of a plane's action is the least that makes the target leave D within
``horizon`` seconds (v_eff >= Dist / horizon) while keeping the condition; the thesis always
moves at V, which this reaches as ``horizon`` -> 0, and it lets the tracker stay put when
no escape surface threatens (fig. 3.11).

Moving along +n̂ swings the part of G beyond B_e towards -n̂, away from the visible side's
targets (fig. 5.4b); moving along the outward lateral normal of O_e swings O_e inwards,
shifting G from under a target beside it (fig. 5.4c, :func:`lateral_shift`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from aerial_vantage.numerics import TOL, as_float, cross, dot, norm, unit
from aerial_vantage.tracking.vantage3d.geometry import REGION_L, REGION_N, PlaneGeometry
from aerial_vantage.tracking.vantage3d.times import (
    TIME_CAP,
    escape_time,
    finite_velocity,
    quiet,
    rates,
    vantage_time,
    vantage_time_and_gradient,
)

_X, _Z = np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])


def _tangent_basis(u: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Two unit vectors (m, 3) spanning the tangent plane of the unit sphere at each u."""
    ref = np.where((np.abs(u[:, 2]) < 0.9)[:, None], _Z, _X)
    e1 = unit(cross(u, ref), _X)
    return e1, cross(u, e1)


def newton_directions(
    geom: PlaneGeometry,
    target_velocity: ArrayLike,
    u0: ArrayLike,
    speed: float,
    steps: int,
    eta: float = 1.0,
    cap: float = TIME_CAP,
    h: float = 1e-4,
    *,
    tol: float = 1e-3,
    alternative: ArrayLike | None = None,
    return_time: bool = False,
) -> NDArray[np.float64] | tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Minimise t_r.v over the directions u of v = speed · u by Newton-Raphson (eq. 5.8).

    Each step works in the tangent plane of the unit sphere at u: the gradient comes from
    :func:`~.times.vantage_time_and_gradient` (eq. 5.5), the Hessian from forward
    differences of it; where the Hessian is not positive definite a bounded gradient step is
    taken instead. A step is kept only if it lowers t_r.v, so the result is never worse than
    the warm start u0. The time and gradient at a point and at its two tangent neighbours
    come from one evaluation, so a step costs one evaluation (the last one only the time).

    Parameters
    ----------
    geom : PlaneGeometry
        m planes.
    u0 : (m, 3) float64
        Warm-start unit directions.
    speed : float
        |v| (m/s), > 0.
    steps : int
        Most Newton-Raphson steps.
    tol : float
        Converged (no further step) when every tangent step is below this (rad).
    alternative : (m, 3) float64, optional
        Unit directions evaluated with the first step (no extra evaluation): where one has
        the lower t_r.v, it is returned instead of the iteration's result.
    return_time : bool
        Also return t_r.v at the result.

    Returns
    -------
    u : (m, 3) float64
        Unit directions.
    t : (m,) float64
        t_r.v at ``speed * u`` (only with ``return_time``).
    """
    vt = finite_velocity(target_velocity)
    u = unit(as_float(u0), geom.r_hat)
    alt = None if alternative is None else unit(as_float(alternative), u)

    def result(u_, f_, t_alt_):
        """The better of u_ and the alternative, and its time."""
        if alt is not None:
            take = t_alt_ < f_
            u_, f_ = np.where(take[:, None], alt, u_), np.where(take, t_alt_, f_)
        return (u_, f_) if return_time else u_

    if len(geom) == 0 or steps <= 0 or speed <= TOL.speed:
        t_alt = None if alt is None else vantage_time(geom, vt, speed * alt, eta, cap)
        return result(u, vantage_time(geom, vt, speed * u, eta, cap), t_alt)

    def probe(u_: NDArray[np.float64], extra: NDArray[np.float64] | None = None) -> tuple:
        """Basis, times and gradients at u_ and u_ + h e_k, with the neighbours' norms (and
        the time at ``extra``, evaluated alongside)."""
        basis = np.stack(_tangent_basis(u_), axis=1)  # (m, 2, 3)
        shifted = u_[:, None, :] + h * basis
        length = np.linalg.norm(shifted, axis=-1)
        parts = [u_[:, None, :], shifted / length[..., None]]
        if extra is not None:
            parts.append(extra[:, None, :])
        pts = np.concatenate(parts, axis=1)  # (m, 3 or 4, 3)
        t, g = vantage_time_and_gradient(geom, vt, speed * pts, eta, cap)
        t_extra = t[:, 3] if extra is not None else None
        return basis, length, pts[:, 1:3], t[:, 0], g[:, 0], g[:, 1:3], t_extra

    with quiet():
        basis, length, us, f0, g0, gs, t_alt = probe(u, alt)
        for step in range(int(steps)):
            grad = speed * np.einsum("mj,mkj->mk", g0, basis)
            # dv/dα_j at the shifted point: speed (e_j - u_s (u_s·e_j)) / |u + h e_k|
            along = np.einsum("mkj,mij->mki", us, basis)[..., None]
            proj = basis[:, None, :, :] - us[:, :, None, :] * along
            grad_s = speed * np.einsum("mkj,mkij->mki", gs, proj) / length[..., None]
            hess = (grad_s - grad[:, None, :]) / h  # hess[m, k, i] = ∂²t/∂α_k∂α_i
            hess = 0.5 * (hess + np.swapaxes(hess, 1, 2))
            h11, h12, h22 = hess[:, 0, 0], hess[:, 0, 1], hess[:, 1, 1]
            det = h11 * h22 - h12 * h12
            pd = (h11 > 0.0) & (det > TOL.singular * np.maximum(h11 * h22, TOL.tiny))
            newton = (
                -np.stack(
                    [h22 * grad[:, 0] - h12 * grad[:, 1], h11 * grad[:, 1] - h12 * grad[:, 0]],
                    axis=1,
                )
                / det[:, None]
            )  # eq. 5.8: Δα = -H⁻¹ ∇t
            gnorm = norm(grad)[:, None]
            descent = -0.25 * grad / np.maximum(gnorm, TOL.tiny)
            delta = np.where(
                pd[:, None] & np.isfinite(newton).all(axis=1, keepdims=True), newton, descent
            )
            dnorm = norm(delta)[:, None]
            delta = np.where(dnorm > 0.5, delta * 0.5 / np.maximum(dnorm, TOL.tiny), delta)
            delta = np.where(gnorm > 0.0, delta, 0.0)
            if not (np.abs(delta) > tol).any():
                break  # converged (a warm start from the previous step usually is)
            u_new = unit(u + delta[:, :1] * basis[:, 0] + delta[:, 1:] * basis[:, 1], u)
            if step == int(steps) - 1:
                f1 = vantage_time(geom, vt, speed * u_new, eta, cap)
                better = f1 < f0
                u = np.where(better[:, None], u_new, u)
                f0 = np.where(better, f1, f0)
                break
            basis1, length1, us1, f1, g1, gs1, _ = probe(u_new)
            better = f1 < f0
            b1, b2 = better[:, None], better[:, None, None]
            u = np.where(b1, u_new, u)
            f0 = np.where(better, f1, f0)
            g0 = np.where(b1, g1, g0)
            basis = np.where(b2, basis1, basis)
            length = np.where(b1, length1, length)
            us = np.where(b2, us1, us)
            gs = np.where(b2, gs1, gs)
    return result(u, f0, t_alt)


def conservative_condition(
    geom: PlaneGeometry, plane_rates: tuple[NDArray, NDArray, NDArray], eta: float = 1.0
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Eq. 3.7 in 3-D: t_r.v < t_esc as the linear condition g · v > h on the velocity.

    With the first-order rates a, c, b of :func:`~.times.rates`, t_r.v = Dist / (a·v + c)
    and t_esc = E / (-c - b·v), so t_r.v < t_esc is g · v > h with g = E a + Dist b and
    h = -c η r. Over O_p this is exactly eq. 3.7's e v_r + v_n r' - r v'_e > 0.

    Returns
    -------
    g : (n, 3) float64
    h : (n,) float64
    """
    a, c, b = plane_rates
    g = geom.sde[:, None] * a + geom.dist[:, None] * b
    h = -c * eta * geom.r  # eq. 3.7
    return g, h


def conservative_directions(
    geom: PlaneGeometry,
    target_velocity: ArrayLike,
    u: ArrayLike,
    speed: float,
    eta: float = 1.0,
    plane_rates: tuple[NDArray, NDArray, NDArray] | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_]]:
    """Keep t_r.v < t_esc (eq. 3.7, section 3.3) when choosing the direction of v = speed · u.

    Directions u that violate :func:`conservative_condition` are replaced by the best
    direction on the boundary of the feasible cap (the maximiser of a · u subject to
    g · u = h / speed); where no direction satisfies it the plane is in escape mode.

    Parameters
    ----------
    u : (n, 3) float64
        Proposed unit directions (the unconstrained minimisers of t_r.v).
    speed : float
        |v| (m/s), > 0.
    plane_rates : (a, c, b), optional
        :func:`~.times.rates` of these planes, if already computed.

    Returns
    -------
    u : (n, 3) float64
        Directions satisfying the condition where possible (the input array itself when no
        direction violates it).
    changed : (n,) bool
        The condition moved the direction.
    infeasible : (n,) bool
        Inside D and no direction satisfies it: t_esc is to be optimised instead.
    """
    plane_rates = rates(geom, target_velocity, eta) if plane_rates is None else plane_rates
    a = plane_rates[0]
    g, h = conservative_condition(geom, plane_rates, eta)
    u = as_float(u)
    violated = (geom.dist > 0.0) & (speed * dot(g, u) <= h)
    if not np.count_nonzero(violated):
        return u, violated, violated.copy()
    g_norm = np.linalg.norm(g, axis=-1)
    g_hat = unit(g, geom.r_hat)
    # cos of the cap's boundary from ĝ, nudged inside the cap
    cos = h / np.maximum(speed * g_norm, TOL.speed) + TOL.cap_inside
    infeasible = violated & ((cos >= 1.0) | (g_norm <= TOL.length))
    a_perp = a - dot(a, g_hat)[:, None] * g_hat
    a_perp_hat = unit(a_perp, lambda: unit(cross(g_hat, geom.p_hat), geom.n_hat))
    cos = cos.clip(-1.0, 1.0)
    boundary = cos[:, None] * g_hat + np.sqrt(1.0 - cos * cos)[:, None] * a_perp_hat
    fix = violated & ~infeasible
    return np.where(fix[:, None], boundary, u), fix, infeasible


@dataclass(frozen=True, eq=False)
class PlaneActions:
    """Per-plane risk and action of one step.

    Attributes
    ----------
    t_rv : (n,) float64
        Vantage time at the best full-speed direction (s).
    t_esc : (n,) float64
        Escape time at that velocity (s).
    escape_mode : (n,) bool
        True where t_r.v >= t_esc and the tracker can influence t_esc: t_esc is optimised.
    risk : (n,) float64
        The optimised time per plane: t_r.v, or t_esc (at its own optimum) in escape mode.
    direction : (n, 3) float64
        Best unit direction for t_r.v (the warm start of the next step).
    action : (n, 3) float64
        v_i* (m/s), |v_i*| <= V.
    """

    t_rv: NDArray[np.float64]
    t_esc: NDArray[np.float64]
    escape_mode: NDArray[np.bool_]
    risk: NDArray[np.float64]
    direction: NDArray[np.float64]
    action: NDArray[np.float64]


def plane_actions(
    geom: PlaneGeometry,
    target_velocity: ArrayLike,
    *,
    max_speed: float,
    horizon: float,
    newton_steps: int = 3,
    warm_start: ArrayLike | None = None,
    eta: float = 1.0,
    cap: float = TIME_CAP,
    refine: NDArray[np.bool_] | None = None,
) -> PlaneActions:
    """v_i* and the optimised time of every plane (sections 3.3, 5.2, 5.3.1): eq. 5.3, the
    minimiser of t_r.v over the target's region.

    1. Direction minimising t_r.v: a / |a| of :func:`~.times.rates` (eq. 5.6; pure r̂ at B_e
       and O_v, eq. 5.9); in D_L refined on eq. 5.7 by :func:`newton_directions` from
       ``warm_start`` (rows that are not finite unit vectors start from a / |a|), keeping the
       better one.
    2. The conservative condition t_r.v < t_esc (eq. 3.7) by :func:`conservative_directions`;
       where it cannot hold, escape mode: maximise t_esc (v = V b / |b|, the fastest recession
       of G from the target), unless the tracker cannot move G's nearest point (B_e, O_v).
    3. Speed: the least with v_eff >= Dist / τ that keeps the condition, at most V.

    Parameters
    ----------
    geom : PlaneGeometry
    target_velocity : (3,) float64
        v' (m/s).
    max_speed : float
        V (m/s).
    horizon : float
        τ (s), > 0.
    newton_steps : int
        Newton-Raphson steps for D_L planes.
    warm_start : (n, 3) float64, optional
        Previous step's directions for these planes (NaN rows: none).
    refine : (n,) bool, optional
        Planes whose D_L direction is refined by Newton-Raphson (default: all); the others
        keep the first-order direction (the tracker skips planes the target will hardly
        escape through, whose actions carry no weight in v*).

    Returns
    -------
    PlaneActions
    """
    vt = finite_velocity(target_velocity)
    plane_rates = rates(geom, vt, eta)
    a, c, b = plane_rates
    u = unit(a, geom.r_hat)
    speed = max(float(max_speed), TOL.speed)
    inside = geom.dist > 0.0
    lat = np.zeros(0, dtype=np.intp)
    if geom.region_counts[REGION_L] and newton_steps > 0:
        lateral = (geom.region == REGION_L) & inside
        if refine is not None:
            lateral &= np.asarray(refine, dtype=bool)
        lat = lateral.nonzero()[0]
    if lat.size:
        start = u[lat]
        if warm_start is not None:
            w = as_float(warm_start)[lat]
            unit_length = np.abs(norm(w) - 1.0) < TOL.unit_warm_start
            good = np.isfinite(w).all(axis=1) & unit_length
            start = np.where(good[:, None], w, start)
        # Never worse than the first-order direction a / |a| (compared on t_r.v).
        u[lat] = newton_directions(
            geom.subset(lat), vt, start, speed, newton_steps, eta, cap, alternative=u[lat]
        )
    with quiet():
        u, _, infeasible = conservative_directions(geom, vt, u, speed, eta, plane_rates)
        g, h = conservative_condition(geom, plane_rates, eta)
        v_full = speed * u
        t_rv = vantage_time(geom, vt, v_full, eta, cap, c=c)
        t_esc = escape_time(geom, vt, v_full, eta, cap, plane_rates=plane_rates)
        # speed along u: v_eff = s a·u + c >= Dist / τ, and s g·u >= h to keep eq. 3.7
        rate = dot(a, u)
        need = geom.dist / max(horizon, TOL.speed) - c
        g_u = dot(g, u)
        s = np.where(
            rate > TOL.speed,
            need / np.maximum(rate, TOL.speed),
            np.where(need > 0.0, max_speed, 0.0),
        )
        s_cons = np.where(inside & (g_u > TOL.speed), h / np.maximum(g_u, TOL.speed), 0.0)
        s = np.maximum(np.where(np.isfinite(s), s, 0.0), np.where(np.isfinite(s_cons), s_cons, 0.0))
        s = np.where(infeasible, max_speed, s.clip(0.0, max_speed))
        action = s[:, None] * u
        risk = t_rv
        escape_mode = infeasible & (norm(b) > TOL.length)
        if np.count_nonzero(escape_mode):
            v_esc = max_speed * unit(b, geom.n_hat)
            action = np.where(escape_mode[:, None], v_esc, action)
            t_esc_max = escape_time(geom, vt, v_esc, eta, cap, plane_rates=plane_rates)
            risk = np.where(escape_mode, t_esc_max, t_rv)
    return PlaneActions(t_rv, t_esc, escape_mode, risk, u, action)


def lateral_shift(
    geom: PlaneGeometry,
    *,
    max_speed: float,
    horizon: float,
    zone: float,
    margin: float,
) -> NDArray[np.float64]:
    """The lateral swing that shifts G from under a target near one of its ends (fig. 5.2b,
    fig. 5.12 CASE III, fig. 5.4c).

    A target over the interior O_p (region D_N) at the in-plane distance μ = -λ < ``zone``
    from the lateral edge O_e of its nearer end can be kept from escaping through G without
    swinging G at all: moving towards that end along ±p̂ turns O_e about O_v (ω_p of section
    5.3.1) towards the target, and once O_e has passed it the target is no longer over G;
    its shortest distance of escape grows from e to hypot(λ, e). A point of O_e at d' from
    O_v moves at ω_p d' = v_p cos β d' / d, so the speed that carries O_e past the target
    plus ``margin`` within τ is v_p = (μ + margin) d / (d' cos β τ), bounded by V.

    Parameters
    ----------
    geom : PlaneGeometry
        n planes.
    max_speed : float
        V (m/s).
    horizon : float
        τ (s), > 0.
    zone : float
        Width (m) of the band inside each lateral edge where the shift applies; 0 disables it.
    margin : float
        Distance (m) by which O_e is carried past the target (its size plus estimate noise).

    Returns
    -------
    (n, 3) float64
        The shift velocity of each plane (zero outside the band, or where the target is not
        in the danger zone).
    """
    if not geom.region_counts[REGION_N]:
        return np.zeros((len(geom), 3))
    mu = -geom.lam
    near_end = (geom.region == REGION_N) & (geom.dist > 0.0) & (mu >= 0.0) & (mu < zone)
    if not np.count_nonzero(near_end):
        return np.zeros((len(geom), 3))
    cos_b = np.maximum(np.abs(np.cos(geom.beta)), 0.1)
    d_prime = np.maximum(geom.d_prime, TOL.length)
    with quiet():
        v_p = (mu + margin) * geom.d / (d_prime * cos_b * max(horizon, TOL.speed))
    v_p = np.where(near_end & np.isfinite(v_p), np.minimum(v_p, max_speed), 0.0)
    towards_end = np.where(geom.side.astype(bool), 1.0, -1.0)  # side 1: the end at edge_end (+p̂)
    return (v_p * towards_end)[:, None] * geom.p_hat
