"""Vantage and escape times of an occlusion plane (thesis sections 3.3, 5.2, 5.3.1; eqs. 3.4,
3.5, 5.2, 5.4-5.7, 5.9, 5.10).

For each plane G the tracker estimates the vantage time t_r.v, the time it needs to push
the target out of the danger zone D of G (eq. 5.2), and the escape time t_esc, the time the
target needs to reach G (sections 3.3, 3.4.1). Each region of D (:mod:`.geometry`) has its
own exit time: t_DN is eq. 5.6, t_DR = t_DV eq. 5.9, t_DL the lower positive root of eq. 5.7
(printed with a missing factor 2 on the linear term; the expansion of
|x + w t| = η (r - v_r t) gives A t² + 2 B t + C = 0, used here). Each region's exit time is
only meaningful for targets in it, so the lower bound of eq. 5.4 is the time of the
target's region. Positive times mean the target is inside D; outside D the value is
Dist / |v_eff| <= 0, the (negative) time margin. All times are clipped to
[-time_cap, time_cap].

Symbols beyond :mod:`.geometry`'s: η = V'/V (D_safe = η r); ω_n = -(v_n / r) p̂, the swing
of G about B_e (a point r' beyond B_e moves by v_n r'/r); ω_p = ((v_p cos β - v_r sin β) / d)
n̂, the lateral swing of O_e about O_v; v_r, v_n, v_p the tracker velocity along r̂, n̂, p̂.
"""

from __future__ import annotations

from typing import TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from aerial_vantage.numerics import TOL, all_finite, as_float, dot
from aerial_vantage.tracking.vantage3d.geometry import REGION_L, REGION_N, PlaneGeometry

TIME_CAP = 100.0
"""Default bound (s) on every vantage / escape time."""

_Value = TypeVar("_Value", bound=np.generic)


def quiet() -> np.errstate:
    """np.errstate of the divisions whose degenerate results are replaced explicitly."""
    return np.errstate(divide="ignore", invalid="ignore", over="ignore")


def finite_velocity(x: ArrayLike) -> NDArray[np.float64]:
    """x as float64 with non-finite entries replaced by 0 (an unknown target velocity); x
    itself when it is all finite."""
    x = as_float(x)
    return x if all_finite(x) else np.where(np.isfinite(x), x, 0.0)


# --------------------------------------------------------------------------------------
# The thesis' formulas, in its symbols (broadcasting over any shape)
# --------------------------------------------------------------------------------------


def omega_n(v_n: ArrayLike, r: ArrayLike) -> NDArray[np.float64]:
    """ω_n = -(v_n / r) p̂ (section 5.3.1): the p̂ component (rad/s) of the swing about B_e.

    Parameters
    ----------
    v_n : (...) float64
        Tracker velocity along n̂ (m/s).
    r : (...) float64
        Distance to B_e (m); clamped to TOL.length.
    """
    return -as_float(v_n) / np.maximum(as_float(r), TOL.length)


def omega_p(v_p: ArrayLike, v_r: ArrayLike, beta: ArrayLike, d: ArrayLike) -> NDArray[np.float64]:
    """ω_p = ((v_p cos β - v_r sin β) / d) n̂ (section 5.3.1, fig. 5.6): the n̂ component (rad/s).

    Parameters
    ----------
    v_p, v_r : (...) float64
        Tracker velocity along p̂ and r̂ (m/s).
    beta : (...) float64
        Angle between O_e and r̂ (rad).
    d : (...) float64
        Distance from the tracker to O_v (m); clamped to TOL.length.
    """
    beta = as_float(beta)
    return (as_float(v_p) * np.cos(beta) - as_float(v_r) * np.sin(beta)) / np.maximum(
        as_float(d), TOL.length
    )


def time_from_rate(dist: ArrayLike, v_eff: ArrayLike, cap: float = TIME_CAP) -> NDArray[np.float64]:
    """t = Dist / V_eff (eqs. 3.4, 5.2), bounded.

    Inside D (Dist > 0) the time is Dist / v_eff, or ``cap`` when ∂D does not gain on the
    target (v_eff <= 0). Outside D (Dist <= 0) it is Dist / |v_eff| <= 0, minus the time
    scale of the target's margin. The result lies in [-cap, cap].

    Parameters
    ----------
    dist : (...) float64
        Dist(T, D) (m), positive inside D.
    v_eff : (...) float64
        Rate (m/s) at which ∂D approaches the target.
    cap : float
        Bound (s).
    """
    dist, v_eff = as_float(dist), as_float(v_eff)
    t_out = dist / np.maximum(np.abs(v_eff), TOL.speed)  # eq. 5.2
    # where v_eff > TOL.speed, Dist / v_eff is t_out; elsewhere inside D, ∂D does not gain
    t_in = np.where(v_eff > TOL.speed, np.minimum(t_out, cap), cap)
    t = np.where(dist > 0.0, t_in, np.maximum(t_out, -cap))
    return np.where(np.isfinite(t), t, cap)


def t_dn(
    r: ArrayLike,
    e: ArrayLike,
    r_prime: ArrayLike,
    v_r: ArrayLike,
    v_n: ArrayLike,
    v_n_target: ArrayLike,
    eta: float = 1.0,
    cap: float = TIME_CAP,
) -> NDArray[np.float64]:
    """Eq. 5.6: t_DN = (D_safe - e) / (v_r + ω_n r' - v'_n), with D_safe = η r.

    With η != 1 the shrinking of D_safe contributes η v_r.

    Parameters
    ----------
    r, e, r_prime : (...) float64
        r, e (>= 0 on the visible side) and r' (m).
    v_r, v_n : (...) float64
        Tracker velocity components (m/s).
    v_n_target : (...) float64
        v'_n: the target's velocity towards G (m/s), i.e. -v' · n̂.
    eta : float
        η = V'/V.
    cap : float
        Time bound (s).
    """
    r = np.maximum(as_float(r), TOL.length)
    dist = eta * r - as_float(e)
    v_r, v_n, r_prime, v_n_target = map(as_float, (v_r, v_n, r_prime, v_n_target))
    v_eff = eta * v_r + v_n * r_prime / r - v_n_target  # eq. 5.6
    return time_from_rate(dist, v_eff, cap)


def t_dr(
    r: ArrayLike,
    e: ArrayLike,
    v_r: ArrayLike,
    v_r_target: ArrayLike,
    eta: float = 1.0,
    cap: float = TIME_CAP,
) -> NDArray[np.float64]:
    """Eq. 5.9: t_DR = t_DV = (r - e) / (v_r - v'_r), with D_safe = η r.

    Parameters
    ----------
    r : (...) float64
        Distance from the tracker to B_e (m).
    e : (...) float64
        Target's distance to B_e (D_R) or to O_v (D_V) (m).
    v_r : (...) float64
        Tracker velocity along r̂ (m/s).
    v_r_target : (...) float64
        v'_r: the target's velocity towards B_e / O_v (m/s).
    """
    dist = eta * as_float(r) - as_float(e)
    v_eff = eta * as_float(v_r) - as_float(v_r_target)  # eq. 5.9
    return time_from_rate(dist, v_eff, cap)


def t_dl(
    t_x: ArrayLike,
    e: ArrayLike,
    v_x: ArrayLike,
    v_z: ArrayLike,
    r: ArrayLike,
    v_r: ArrayLike,
    eta: float = 1.0,
    cap: float = TIME_CAP,
) -> NDArray[np.float64]:
    """Eq. 5.7: t_DL, the lower positive root of |x + w t|_ik = D_safe - v_r t.

    In the section AA' perpendicular to O_e (fig. 5.8) the target is at x = (-t_x, e)
    from O_e (lateral outwards, normal) and moves relative to O_e with w = (v_x, v_z); the
    danger zone's radius is η (r - v_r t). Squaring gives
    (v_x² + v_z² - η² v_r²) t² + 2 (-t_x v_x + e v_z + η² r v_r) t + (t_x² + e² - η² r²) = 0,
    whose lowest positive root with a non-negative radius is t_DL. Outside the zone
    (|x| >= η r) the first-order form Dist / |v_eff| of :func:`time_from_rate` is used.

    Parameters
    ----------
    t_x, e : (...) float64
        Target coordinates from O_e (m): -t_x laterally outwards, e along n̂.
    v_x, v_z : (...) float64
        Target velocity relative to O_e in the section (m/s), same axes.
    r, v_r : (...) float64
        Tracker distance to B_e (m) and velocity along r̂ (m/s).

    Returns
    -------
    (...) float64 in [-cap, cap].
    """
    t_x, e, v_x, v_z, r, v_r = map(as_float, (t_x, e, v_x, v_z, r, v_r))
    radius = eta * r
    toward = -t_x * v_x + e * v_z  # the section rate's numerator
    a = v_x * v_x + v_z * v_z - (eta * v_r) ** 2  # eq. 5.7: a t² + 2 b t + c = 0
    b = toward + eta * eta * r * v_r
    dist2 = t_x * t_x + e * e
    c = dist2 - radius * radius
    disc = b * b - a * c
    sq = np.sqrt(np.maximum(disc, 0.0))
    # the numerically stable pair of roots; a vanishing divisor gives no root (inf)
    qq = -(b + np.where(b >= 0.0, sq, -sq))
    roots = np.full((2, *np.broadcast_shapes(qq.shape, a.shape, c.shape)), np.inf)
    np.divide(qq, a, out=roots[0, ...], where=a != 0.0)
    np.divide(c, qq, out=roots[1, ...], where=qq != 0.0)
    ok = (
        (disc >= 0.0)
        & np.isfinite(roots)
        & (roots > 0.0)
        & (eta * (r - v_r * roots) >= -TOL.length)
    )
    both = np.where(ok, roots, np.inf)
    t = np.minimum(np.minimum(both[0], both[1]), cap)
    inside = c < 0
    if np.count_nonzero(inside) < inside.size:  # outside the zone: the first-order form
        dist_x = np.sqrt(dist2)
        rate = eta * v_r + np.where(
            dist_x > TOL.length, toward / np.maximum(dist_x, TOL.length), v_z
        )
        t = np.where(inside, t, time_from_rate(radius - dist_x, rate, cap))
    return np.where(np.isfinite(t), t, cap)


def t_esc_range(
    d_max: float, e: ArrayLike, v_r: ArrayLike, v_r_target: ArrayLike, cap: float = TIME_CAP
) -> NDArray[np.float64]:
    """Eq. 5.10: t_esc = (D_max - e) / (v'_r - v_r) towards the range surface, bounded.

    e is the tracker-target distance, v'_r the target's speed away from the tracker, v_r the
    tracker's speed towards the target. (The thesis writes the denominator as v_r - v'_r and
    minimises; both give the same action, towards the target.) The time is ``cap`` when the
    target does not outrun the tracker, 0 when it is already beyond D_max.
    """
    dist = np.maximum(d_max - as_float(e), 0.0)
    den = as_float(v_r_target) - as_float(v_r)
    t = np.where(den > TOL.speed, dist / np.maximum(den, TOL.speed), cap)  # eq. 5.10
    return np.where(np.isfinite(t), t, cap).clip(0.0, cap)


# --------------------------------------------------------------------------------------
# Every plane at once: the time of the target's region and its gradient
# --------------------------------------------------------------------------------------


def rates(
    geom: PlaneGeometry, target_velocity: ArrayLike, eta: float = 1.0
) -> tuple[NDArray, NDArray, NDArray]:
    """First-order kinematics of D and G: v_eff = a · v + c and the recession rate b · v.

    v_eff is the rate at which ∂D approaches the target (eqs. 5.6, 5.9, and the small-t form
    of eq. 5.7); b · v is the rate at which G's nearest point recedes from the target under
    the tracker's motion (for t_esc). With κ the swing lever (r'/r in D_N, d'/d in D_L, 0 at
    B_e and O_v, which do not move): b = κ ŝ and a = η r̂ + b; c = v' · ŝ.

    Parameters
    ----------
    geom : PlaneGeometry
    target_velocity : (3,) float64
        v' (m/s).

    Returns
    -------
    a : (n, 3) float64
    c : (n,) float64
    b : (n, 3) float64
    """
    vt = finite_velocity(target_velocity)
    if vt.shape != (3,):
        raise ValueError(f"target_velocity must have shape (3,), got {vt.shape}")
    b = geom.kappa[:, None] * geom.s_hat
    a = eta * geom.r_hat + b
    c = geom.s_hat @ vt
    return a, c, b


def _components(v: NDArray[np.float64], *axes: NDArray[np.float64]) -> list[NDArray[np.float64]]:
    """Components of v (n, 3) or (n, K, 3) along per-plane axes (n, 3)."""
    if v.ndim == 2:
        return [dot(v, ax) for ax in axes]
    return [np.einsum("nkj,nj->nk", v, ax) for ax in axes]


def _col(x: NDArray[_Value], v: NDArray[np.float64]) -> NDArray[_Value]:
    """Per-plane (n,) values shaped to broadcast against v's leading axes."""
    return x if v.ndim == 2 else x[:, None]


def lateral_section(geom: PlaneGeometry, vt: NDArray[np.float64], v: NDArray[np.float64]) -> tuple:
    """The section quantities of eq. 5.7 for tracker velocities v (n, 3) or (n, K, 3):
    t_x, e, v_x, v_z, v_r, the lever k = d'/d, and v_n."""
    v_r, v_n, v_i = _components(v, geom.r_hat, geom.n_hat, geom.i_hat)
    k = _col(np.maximum(geom.d_prime, 0.0) / np.maximum(geom.d, TOL.length), v)
    v_x = _col(geom.i_hat @ vt, v) + k * v_i  # lateral: the edge point moves by -(d'/d) v·î
    v_z = _col(geom.n_hat @ vt, v) + k * v_n
    return _col(-geom.lam, v), _col(geom.e_v, v), v_x, v_z, v_r, k, v_n


def vantage_time(
    geom: PlaneGeometry,
    target_velocity: ArrayLike,
    v: ArrayLike,
    eta: float = 1.0,
    cap: float = TIME_CAP,
    *,
    c: NDArray[np.float64] | None = None,
    section: tuple | None = None,
) -> NDArray[np.float64]:
    """t_r.v of every plane for tracker velocities v (eq. 5.4 over the target's region).

    Parameters
    ----------
    geom : PlaneGeometry
    target_velocity : (3,) float64
        v' (m/s).
    v : (n, 3) or (n, K, 3) float64
        Tracker velocities (m/s), K per plane.
    c, section : optional
        ŝ · v' (:func:`rates`) and :func:`lateral_section` of v, if already known.

    Returns
    -------
    (n,) or (n, K) float64 in [-cap, cap].
    """
    vt, v = finite_velocity(target_velocity), as_float(v)
    r = _col(geom.r, v)
    n_over, n_lateral = geom.region_counts[:2]
    if n_lateral and section is None:
        section = lateral_section(geom, vt, v)
    if n_lateral and n_lateral == len(geom):  # every plane in D_L (Newton's planes): eq. 5.7
        assert section is not None
        t_x, e_l, v_x, v_z, v_rl = section[:5]
        return t_dl(t_x, e_l, v_x, v_z, r, v_rl, eta, cap)
    if section is not None:
        v_r, v_n = section[4], section[6]
    elif n_over:
        v_r, v_n = _components(v, geom.r_hat, geom.n_hat)
    else:
        (v_r,) = _components(v, geom.r_hat)
    c = geom.s_hat @ vt if c is None else c
    t = t_dr(r, _col(geom.sde, v), v_r, _col(-c, v), eta, cap)  # eq. 5.4 over D_R, D_V
    if n_over:
        v_n_target = _col(-(geom.n_hat @ vt), v)
        t_n = t_dn(r, _col(geom.e_v, v), _col(geom.r_prime, v), v_r, v_n, v_n_target, eta, cap)
        t = np.where(_col(geom.region == REGION_N, v), t_n, t)
    if n_lateral:
        assert section is not None
        t_x, e_l, v_x, v_z, v_rl = section[:5]
        t_l = t_dl(t_x, e_l, v_x, v_z, r, v_rl, eta, cap)
        t = np.where(_col(geom.region == REGION_L, v), t_l, t)
    return t


def vantage_time_and_gradient(
    geom: PlaneGeometry,
    target_velocity: ArrayLike,
    v: ArrayLike,
    eta: float = 1.0,
    cap: float = TIME_CAP,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """t_r.v (:func:`vantage_time`, eq. 5.4) and its gradient ∇t_r.v with respect to the
    tracker velocity (eq. 5.5), world frame, from one evaluation.

    The plane-frame components (∂t/∂v_r, ∂t/∂v_n, ∂t/∂v_p) are
    :func:`~.geometry.to_plane_frame` of the result. For the linear forms,
    ∇t = -Dist a / v_eff² (eqs. 5.6, 5.9); for eq. 5.7 the implicit derivative of the root,
    ∇t = -(t² ∇A + 2 t ∇B) / (2 (A t + B)). Zero where the time is clipped (no dependence on
    v within the bound).

    Parameters
    ----------
    v : (n, 3) or (n, K, 3) float64
        Tracker velocities (m/s).

    Returns
    -------
    t : (n,) or (n, K) float64
        t_r.v in [-cap, cap] (s).
    grad : same shape as v, float64
        ∇t_r.v (s^2/m).
    """
    vt, v = finite_velocity(target_velocity), as_float(v)
    a, c, _ = rates(geom, vt, eta)
    dist = _col(geom.dist, v)
    section = lateral_section(geom, vt, v)
    t = vantage_time(geom, vt, v, eta, cap, c=c, section=section)
    t_x, e_l, v_x, v_z, v_r, k, _ = section
    r = _col(geom.r, v)
    aa = v_x * v_x + v_z * v_z - (eta * v_r) ** 2
    bb = -t_x * v_x + e_l * v_z + eta * eta * r * v_r
    ex = lambda x: x[..., None]  # noqa: E731 - broadcast helper
    r_hat = geom.r_hat if v.ndim == 2 else geom.r_hat[:, None, :]
    n_hat = geom.n_hat if v.ndim == 2 else geom.n_hat[:, None, :]
    i_hat = geom.i_hat if v.ndim == 2 else geom.i_hat[:, None, :]
    d_a = 2.0 * ex(k) * (ex(v_x) * i_hat + ex(v_z) * n_hat) - 2.0 * eta * eta * ex(v_r) * r_hat
    d_b = ex(k) * (ex(-t_x) * i_hat + ex(e_l) * n_hat) + eta * eta * ex(r) * r_hat
    den = 2.0 * (aa * t + bb)
    quad = (_col(geom.region, v) == REGION_L) & (dist > 0.0)
    ok_q = quad & (np.abs(t) < cap) & (np.abs(den) > TOL.speed)
    den = np.where(ok_q, den, 1.0)
    g_q = -(ex(t * t) * d_a + 2.0 * ex(t) * d_b) / ex(den)  # eq. 5.5 of eq. 5.7's root
    g = np.where(ex(ok_q), g_q, 0.0)
    if np.count_nonzero(quad) < quad.size:  # some planes take the linear forms
        a_b = a if v.ndim == 2 else a[:, None, :]
        v_eff = dot(v, a_b) + _col(c, v)
        live = (np.abs(t) < cap) & (np.abs(v_eff) > TOL.speed)
        sign = np.where(dist > 0.0, 1.0, np.sign(v_eff))
        g_lin = np.where(
            live[..., None],
            (-dist * sign / np.maximum(v_eff * v_eff, TOL.speed**2))[..., None] * a_b,
            0.0,
        )  # eq. 5.5 of eqs. 5.6, 5.9
        g = np.where(ex(quad), g, g_lin)
    return t, np.where(np.isfinite(g), g, 0.0)


def escape_time(
    geom: PlaneGeometry,
    target_velocity: ArrayLike,
    v: ArrayLike,
    eta: float = 1.0,
    cap: float = TIME_CAP,
    *,
    plane_rates: tuple[NDArray, NDArray, NDArray] | None = None,
) -> NDArray[np.float64]:
    """t_esc = Dist(T, G) / V_eff(T, G) (section 3.3, eq. 3.5; 2-D form in section 3.4.1).

    E / (v'_e - b · v), with v'_e = -v' · ŝ the target's speed towards G; ``cap`` when the
    target does not approach G faster than G recedes.

    Parameters
    ----------
    v : (n, 3) float64
        Tracker velocities (m/s).
    plane_rates : (a, c, b), optional
        :func:`rates` of these planes, if already computed.

    Returns
    -------
    (n,) float64 in [0, cap].
    """
    _, c, b = rates(geom, target_velocity, eta) if plane_rates is None else plane_rates
    den = -c - dot(as_float(v), b)
    t = np.where(den > TOL.speed, geom.sde / np.maximum(den, TOL.speed), cap)  # eq. 3.5
    return np.where(np.isfinite(t), t, cap).clip(0.0, cap)
