"""The 3-D vantage tracker (thesis chapter 5, on the framework of sections 3.2-3.6).

For each occlusion plane G the tracker estimates the vantage time t_r.v, the time it needs
to push the target out of the danger zone D of G (eq. 5.2), and the escape time t_esc, the
time the target needs to reach G (sections 3.3, 3.4.1). It optimises t_r.v while
t_r.v < t_esc and t_esc otherwise (the conservative switch of section 3.3). The range surface
contributes t_esc towards D_max (section 5.3.2), the scanner's elevation limits t_esc through
the FoV surfaces (section 3.4.2, eqs. 3.16-3.17). The per-surface actions are combined with
the escape probabilities of section 5.4 (v* = Σ p_i v_i*, eq. 3.20 / section 5.3.3) and then
limited by the shared constraints and recovery (sections 3.6, 3.6.3). By default each
action is weighted by its escape probability times its magnitude (the thesis' "the magnitude
of v acts as a weight", section 3.4.1), normalised; ``combination = "probability"`` gives
eq. 3.20 as printed (see :func:`combination_weights`).

Geometry (figs. 5.1b, 5.5, 5.6, 5.8). Every plane carries a frame at the sensor origin x_R:
r̂ in G towards B_e, n̂ normal to G towards the visible side, p̂ along B_e. In that frame:

=======  ==============================================================================
r        distance from x_R to the line of B_e (along r̂); also the lever arm of the swing
e        signed distance of the target from the plane of G (positive on the visible side)
r'       in-plane distance of the target's projection beyond B_e (negative: in front of it)
d        distance from x_R to the occlusion vertex O_v of the nearer lateral edge O_e
d'       distance along O_e from O_v to the target's projection on O_e
β        angle between O_e and r̂ (sin β > 0 towards +p̂)
λ        signed lateral offset of the target from O_e in G, positive outside G (thesis -t_x)
E        the target's shortest distance to G (SDE), to its nearest feature of G
η        V' / V; the danger zone is D = {q : dist(q, G) < η dist(x_R, G)}, D_safe = η r
ω_n      -(v_n / r) p̂: swing of G about B_e; a point r' beyond B_e moves by v_n r'/r
ω_p      ((v_p cos β - v_r sin β) / d) n̂: lateral swing of O_e about O_v
v_r, v_n, v_p   tracker velocity components along r̂, n̂, p̂
=======  ==============================================================================

Moving along +n̂ swings the part of G beyond B_e towards -n̂, away from the visible side's
targets (fig. 5.4b); moving along the outward lateral normal of O_e swings O_e inwards,
shifting G from under a target beside it (fig. 5.4c).

Regions (fig. 5.3). D is split by the target's nearest feature of G: D_N (the interior O_p:
projection beyond B_e and inside both lateral edges), D_L (a lateral edge O_e: λ > 0 and
d' > 0), D_R (the obstacle edge B_e: projection in front of B_e, within its ends) and D_V
(an occlusion vertex, everything else). These are the Voronoi cells of G's features, so
the target lies in exactly one; each region's exit time is only meaningful for targets in
it (its exit point P lies on that region's part of ∂D), so the lower bound of eq. 5.4 is
taken over the regions that contain the target, i.e. it is the time of the target's region.
The range edge O_r is left to the range surface. A target on the hidden side of G beyond
B_e (a lagging estimate) is treated as lying on G (e clamped to 0).

Times. t_DN is eq. 5.6, t_DR = t_DV eq. 5.9, t_DL the lower positive root of eq. 5.7
(printed with a missing factor 2 on the linear term; the expansion of
|x + w t| = η (r - v_r t) gives A t² + 2 B t + C = 0, used here). Positive times mean the
target is inside D; outside D the value is Dist / |v_eff| <= 0, the (negative) time margin.
All times are clipped to [-time_cap, time_cap].

Optimisation. For D_N, D_R, D_V and the first-order (small t) form of D_L the rate at
which ∂D gains on the target is linear in v, v_eff = a · v + c, so the best direction at a
given speed is a / |a| (eq. 5.6: r̂ + (r'/r) n̂; eq. 5.9: r̂). The exact D_L time is then
minimised on the speed sphere by a few Newton-Raphson steps (eq. 5.8), warm-started from
the previous step's solution of the same plane (planes are matched between steps by the
nearest B_e midpoint within ``match_radius``).

Conservative switch (section 3.3). As in eq. 3.7, t_r.v is optimised subject to
t_r.v < t_esc; to first order that is one linear condition g · v > h per plane (over O_p
exactly eq. 3.7's e v_r + v_n r' - r v'_e > 0), so the constrained optimum is the best
direction on the boundary of a spherical cap. Where no direction satisfies it, the plane is
in escape mode and t_esc is maximised instead, at full speed.

Speed. The speed of a plane's action is the least that makes the target leave D within
``horizon`` seconds (v_eff >= Dist / horizon) while keeping the condition; the thesis always
moves at V, which this reaches as ``horizon`` -> 0, and it lets the tracker stay put when
no escape surface threatens (fig. 3.11).

Symbols of this module: region constants, :func:`omega_n`, :func:`omega_p`, :func:`t_dn`,
:func:`t_dl`, :func:`t_dr`, :func:`t_esc_range`, :func:`time_from_rate`,
:class:`PlaneGeometry`, :func:`plane_geometry`, :func:`rates`,
:func:`vantage_time`, :func:`vantage_time_gradient` (and both at once,
:func:`vantage_time_and_gradient`), :func:`escape_time`,
:func:`newton_directions`, :func:`conservative_directions`, :func:`plane_actions`,
:class:`PlaneActions`, :func:`range_action`, :class:`RangeAction`, :func:`fov_action`,
:class:`FovAction`, :func:`to_plane_frame`, :func:`shortest_distance_to_escape`,
:func:`fov_yaw_rate`, :func:`valid_planes`,
:func:`check_params`, :func:`combination_weights`, :class:`VantageParams`,
:class:`VantageTracker`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import cached_property
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from aerial_vantage.errors import UserError
from aerial_vantage.perception.scene import (
    LocalScene,
    OcclusionPlanes,
)
from aerial_vantage.tracking.base import MODE_IDLE, MODE_RECOVER, MODE_TRACK, TrackerOutput
from aerial_vantage.tracking.constraints import (
    TOL,
    EmergencyParams,
    all_finite,
    constrain_for,
    cross3,
    row_norms,
    vector_norm,
)
from aerial_vantage.tracking.prediction import AZIMUTH_MODELS, escape_probabilities
from aerial_vantage.tracking.recovery import PHASE_UNKNOWN, TargetRecovery
from aerial_vantage.tracking.registry import TrackerContext, build_params

REGION_N = 0
"""Nearest point of G in its interior O_p (danger zone part D_N)."""
REGION_L = 1
"""Nearest point on a lateral occlusion edge O_e (D_L)."""
REGION_R = 2
"""Nearest point on the obstacle edge B_e (D_R)."""
REGION_V = 3
"""Nearest point is an occlusion vertex O_v (D_V)."""
REGION_NAMES = {REGION_N: "O_p", REGION_L: "O_e", REGION_R: "B_e", REGION_V: "O_v"}

_BRUTE_FORCE_PAIRS = 40_000
"""Warm-start matching compares all pairs of B_e midpoints below this many pairs."""

TIME_CAP = 100.0
"""Default bound (s) on every vantage / escape time."""


def _f(x: ArrayLike) -> NDArray[np.float64]:
    return np.asarray(x, dtype=np.float64)


def _dot(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Row-wise dot product over the last axis (the same sums for rows (n, 3) of equal shape,
    whose subscripts parse faster)."""
    if a.ndim == 2 and a.shape == b.shape:
        return np.einsum("ij,ij->i", a, b)
    return np.einsum("...j,...j->...", a, b)


def _unit(v: NDArray[np.float64], fallback: Any) -> NDArray[np.float64]:
    """Rows of v normalised; rows shorter than TOL.length become ``fallback``: a row, an array
    of v's shape, or a function returning one (called only when some row needs it)."""
    norm = np.sqrt(_dot(v, v))[..., None]
    unit = v / np.maximum(norm, TOL.length)
    long = norm > TOL.length
    if np.count_nonzero(long) == long.size:
        return unit
    return np.where(long, unit, fallback() if callable(fallback) else fallback)


def _finite(x: ArrayLike) -> NDArray[np.float64]:
    """x as float64 with non-finite entries replaced by 0 (an unknown target velocity); x
    itself when it is all finite."""
    x = _f(x)
    return x if all_finite(x) else np.where(np.isfinite(x), x, 0.0)


_QUIET: dict[str, Any] = {"divide": "ignore", "invalid": "ignore", "over": "ignore"}
"""np.errstate of the divisions below, whose degenerate results are replaced explicitly. The
public functions set it once; their private kernels (``_name``) run inside it."""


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
    return -_f(v_n) / np.maximum(_f(r), TOL.length)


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
    beta = _f(beta)
    return (_f(v_p) * np.cos(beta) - _f(v_r) * np.sin(beta)) / np.maximum(_f(d), TOL.length)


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
    with np.errstate(**_QUIET):
        return _time_from_rate(_f(dist), _f(v_eff), cap)


def _time_from_rate(dist: NDArray, v_eff: NDArray, cap: float) -> NDArray[np.float64]:
    """:func:`time_from_rate` (eqs. 3.4, 5.2) of float64 arrays, inside
    ``np.errstate(**_QUIET)``."""
    t_out = dist / np.maximum(np.abs(v_eff), TOL.speed)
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
    with np.errstate(**_QUIET):
        return _t_dn(_f(r), _f(e), _f(r_prime), _f(v_r), _f(v_n), _f(v_n_target), eta, cap)


def _t_dn(r, e, r_prime, v_r, v_n, v_n_target, eta: float, cap: float) -> NDArray[np.float64]:
    """:func:`t_dn` (eq. 5.6) of float64 arrays, inside ``np.errstate(**_QUIET)``."""
    r = np.maximum(r, TOL.length)
    dist = eta * r - e
    v_eff = eta * v_r + v_n * r_prime / r - v_n_target  # eq. 5.6
    return _time_from_rate(dist, v_eff, cap)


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
    with np.errstate(**_QUIET):
        return _t_dr(_f(r), _f(e), _f(v_r), _f(v_r_target), eta, cap)


def _t_dr(r, e, v_r, v_r_target, eta: float, cap: float) -> NDArray[np.float64]:
    """:func:`t_dr` (eq. 5.9) of float64 arrays, inside ``np.errstate(**_QUIET)``."""
    dist = eta * r - e
    v_eff = eta * v_r - v_r_target  # eq. 5.9
    return _time_from_rate(dist, v_eff, cap)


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
    t_x, e, v_x, v_z, r, v_r = np.broadcast_arrays(_f(t_x), _f(e), _f(v_x), _f(v_z), _f(r), _f(v_r))
    with np.errstate(**_QUIET):
        return _t_dl(t_x, e, v_x, v_z, r, v_r, eta, cap)


def _t_dl(t_x, e, v_x, v_z, r, v_r, eta: float, cap: float) -> NDArray[np.float64]:
    """:func:`t_dl` (eq. 5.7) of float64 arrays that broadcast together, inside
    ``np.errstate(**_QUIET)``."""
    radius = eta * r
    toward = -t_x * v_x + e * v_z  # the section rate's numerator
    a = v_x * v_x + v_z * v_z - (eta * v_r) ** 2
    b = toward + eta * eta * r * v_r
    dist2 = t_x * t_x + e * e
    c = dist2 - radius * radius
    disc = b * b - a * c
    sq = np.sqrt(np.maximum(disc, 0.0))
    # numerically stable pair of roots of a t² + 2 b t + c = 0
    qq = -(b + np.where(b >= 0.0, sq, -sq))
    roots = np.empty((2, *qq.shape))
    np.divide(qq, a, out=roots[0, ...])
    np.divide(c, qq, out=roots[1, ...])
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
        rate = eta * v_r + np.where(dist_x > TOL.length, toward / dist_x, v_z)
        t = np.where(inside, t, _time_from_rate(radius - dist_x, rate, cap))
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
    dist = np.maximum(d_max - _f(e), 0.0)
    den = _f(v_r_target) - _f(v_r)
    with np.errstate(**_QUIET):
        t = np.where(den > TOL.speed, dist / np.maximum(den, TOL.speed), cap)
    return np.where(np.isfinite(t), t, cap).clip(0.0, cap)


# --------------------------------------------------------------------------------------
# Risk parameters per plane (section 5.3.1, figs. 5.5, 5.6)
# --------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class PlaneGeometry:
    """Risk parameters of n planes for one target position (section 5.3.1), vectorised.

    Attributes
    ----------
    r_hat, n_hat, p_hat : (n, 3) float64
        Plane frames (unit).
    r : (n,) float64
        Distance from x_R to the line of B_e (m), >= TOL.length.
    e : (n,) float64
        Signed distance of the target from the plane of G (m), positive on the visible side.
    e_v : (n,) float64
        e clamped to >= 0 where the projection lies beyond B_e (a target behind G counts as
        on G); e itself in front of B_e.
    r_prime : (n,) float64
        r' (m): target projection's distance beyond B_e (negative in front).
    region : (n,) int8
        REGION_N, REGION_L, REGION_R or REGION_V.
    sde : (n,) float64
        E: the target's shortest distance to G (m).
    dist : (n,) float64
        Dist(T, D) = η r - E (m), positive inside D.
    s_hat : (n, 3) float64
        Unit direction from the target's nearest point of G to the target (n̂ when E = 0).
    side : (n,) int8
        The lateral edge used: 0 for edge_start's O_e, 1 for edge_end's (the one the target is
        laterally nearest to; in D_V the nearest vertex).
    vertex : (n, 3) float64
        Its occlusion vertex O_v (m).
    j_hat, i_hat : (n, 3) float64
        Direction of O_e (from x_R through O_v) and its outward normal in G.
    d, d_prime, lam, beta : (n,) float64
        d, d' (m), λ (m, positive outside G) and β (rad) of that lateral edge.
    kappa : (n,) float64
        Swing lever κ: the speed at which G's nearest point recedes from the target per unit
        tracker speed along ŝ; r'/r in D_N, d'/d in D_L, 0 at B_e and O_v.
    """

    r_hat: NDArray[np.float64]
    n_hat: NDArray[np.float64]
    p_hat: NDArray[np.float64]
    r: NDArray[np.float64]
    e: NDArray[np.float64]
    e_v: NDArray[np.float64]
    r_prime: NDArray[np.float64]
    region: NDArray[np.int8]
    sde: NDArray[np.float64]
    dist: NDArray[np.float64]
    s_hat: NDArray[np.float64]
    side: NDArray[np.int8]
    vertex: NDArray[np.float64]
    j_hat: NDArray[np.float64]
    i_hat: NDArray[np.float64]
    d: NDArray[np.float64]
    d_prime: NDArray[np.float64]
    lam: NDArray[np.float64]
    beta: NDArray[np.float64]
    kappa: NDArray[np.float64]

    def __len__(self) -> int:
        return int(self.r.shape[0])

    @cached_property
    def region_counts(self) -> tuple[int, int, int, int]:
        """Number of planes in D_N, D_L, D_R and D_V (indexed by the region constants)."""
        return tuple(np.bincount(self.region, minlength=4).tolist())


def plane_geometry(planes: OcclusionPlanes, target: ArrayLike, eta: float = 1.0) -> PlaneGeometry:
    """The parameters e, r, r', d, d', β, λ, E and the region of the target for every plane.

    Parameters
    ----------
    planes : OcclusionPlanes
        n planes with their frames at ``planes.origin`` (= x_R).
    target : (3,) float64
        Target position estimate q (m), finite.
    eta : float
        η = V'/V for D_safe = η r.

    Returns
    -------
    PlaneGeometry
    """
    q = _f(target)
    if q.shape != (3,) or not all_finite(q):
        raise ValueError(f"target must be a finite (3,) position, got {q}")
    xr = _f(planes.origin)
    r_hat, n_hat, p_hat = planes.r_hat, planes.n_hat, planes.p_hat
    va, vb = planes.edge_start, planes.edge_end
    n = va.shape[0]
    # both ends of B_e, the O_v of edge_start's and of edge_end's O_e, stacked (2, n, 3) so
    # that each row-wise product over them is one call
    ends = np.concatenate([va, vb]).reshape(2, n, 3)
    to_ab = ends - xr
    r = np.maximum(_dot(to_ab[0], r_hat), TOL.length)
    rel = q - xr
    rho = r_hat @ rel
    e = n_hat @ rel
    pi = p_hat @ rel
    rp = rho - r  # r'
    # The lateral edges O_e through O_v = edge_start (a) and edge_end (b), in G's (r̂, p̂)
    # plane: rows 0 and 1 of each quantity, in one buffer so that each plane's edge is
    # picked from all of them at once: p (along p̂), d, λ, d' and the distance to O_v.
    both = np.empty((5, 2, n))
    p_ab, d_ab, lam_ab, dp_ab, dist_ab = both[0], both[1], both[2], both[3], both[4]
    pa, pb = p_ab[0], p_ab[1]
    np.einsum("kij,ij->ki", to_ab, p_hat, out=p_ab)
    np.maximum(pb, pa, out=pb)
    np.hypot(r, p_ab, out=d_ab)
    pi_ab = pi - p_ab
    along, across = rp * p_ab, pi_ab * r
    lam_a, lam_b = lam_ab[0], lam_ab[1]
    np.subtract(along[0], across[0], out=lam_a)  # λ of edge_start's O_e
    np.subtract(across[1], along[1], out=lam_b)  # edge_end's: outwards is +p̂
    lam_ab /= d_ab
    np.multiply(pi_ab, p_ab, out=dp_ab)
    dp_ab += rp * r
    dp_ab /= d_ab
    q_ab = q - ends
    np.sqrt(np.einsum("kij,kij->ki", q_ab, q_ab), out=dist_ab)
    in_n = (rp > 0.0) & (lam_a <= 0.0) & (lam_b <= 0.0)
    in_l = (lam_ab > 0.0) & (dp_ab > 0.0)
    in_la, in_lb = in_l[0], in_l[1]
    in_r = (rp <= 0.0) & (pi >= pa) & (pi <= pb)
    region = np.full(n, REGION_V, dtype=np.int8)
    region[in_r] = REGION_R
    region[in_la | in_lb] = REGION_L
    region[in_n] = REGION_N
    is_r = region == REGION_R
    side_b = np.where(
        region == REGION_V, dist_ab[1] < dist_ab[0], (lam_b >= lam_a) & ~(in_la & ~in_lb)
    )
    side = side_b.astype(np.int8)
    picked = np.where(side_b, both[:, 1], both[:, 0])
    p_side, d, lam, d_prime, dist_v = picked[0], picked[1], picked[2], picked[3], picked[4]
    sb = side_b[:, None]
    vertex = np.where(sb, vb, va)
    r_col, d_col = r[:, None], d[:, None]
    r_p_hat = r_col * p_hat
    p_r_hat = p_side[:, None] * r_hat
    j_hat = (r_col * r_hat + p_side[:, None] * p_hat) / d_col
    i_hat = np.where(sb, r_p_hat - p_r_hat, p_r_hat - r_p_hat) / d_col
    beta = np.arctan2(p_side, r)
    # shortest distance E to G and the direction from the nearest point to the target: at
    # B_e or O_v, and (where some target lies beyond B_e) over O_p or beside O_e
    sde = np.where(is_r, np.hypot(rp, e), dist_v)
    s_raw = np.where(is_r[:, None], rp[:, None] * r_hat + e[:, None] * n_hat, q - vertex)
    beyond = region <= REGION_L
    if np.count_nonzero(beyond):
        is_n, is_l = region == REGION_N, region == REGION_L
        e_v = np.where(beyond, np.maximum(e, 0.0), e)
        sde = np.where(is_n, e_v, np.where(is_l, np.hypot(lam, e_v), sde))
        s_raw = np.where(
            is_n[:, None],
            n_hat,
            np.where(is_l[:, None], lam[:, None] * i_hat + e_v[:, None] * n_hat, s_raw),
        )
        kappa = np.where(
            is_n, np.maximum(rp, 0.0) / r, np.where(is_l, np.maximum(d_prime, 0.0) / d, 0.0)
        )
    else:  # the common case: the target is nearest to B_e or O_v of every plane
        e_v, kappa = e, np.zeros(n)
    s_hat = _unit(s_raw, n_hat)
    return PlaneGeometry(
        r_hat,
        n_hat,
        p_hat,
        r,
        e,
        e_v,
        rp,
        region,
        sde,
        eta * r - sde,
        s_hat,
        side,
        vertex,
        j_hat,
        i_hat,
        d,
        d_prime,
        lam,
        beta,
        kappa,
    )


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
    vt = _f(target_velocity)
    if vt.shape != (3,):
        raise ValueError(f"target_velocity must have shape (3,), got {vt.shape}")
    return _rates(geom, _finite(vt), eta)


def _rates(geom: PlaneGeometry, vt: NDArray[np.float64], eta: float) -> tuple:
    """:func:`rates` for a finite v' (3,)."""
    b = geom.kappa[:, None] * geom.s_hat
    a = eta * geom.r_hat + b
    c = geom.s_hat @ vt
    return a, c, b


def _components(v: NDArray[np.float64], *axes: NDArray[np.float64]) -> list[NDArray[np.float64]]:
    """Components of v (n, 3) or (n, K, 3) along per-plane axes (n, 3)."""
    if v.ndim == 2:
        return [_dot(v, ax) for ax in axes]
    return [np.einsum("nkj,nj->nk", v, ax) for ax in axes]


def _col(x: NDArray[Any], v: NDArray[np.float64]) -> NDArray[Any]:
    """Per-plane (n,) values shaped to broadcast against v's leading axes."""
    return x if v.ndim == 2 else x[:, None]


def _dl_section(geom: PlaneGeometry, vt: NDArray[np.float64], v: NDArray[np.float64]) -> tuple:
    """Section quantities of eq. 5.7: t_x, e, v_x, v_z, v_r, the lever k = d'/d, and v_n."""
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
) -> NDArray[np.float64]:
    """t_r.v of every plane for tracker velocities v (eq. 5.4 over the target's region).

    Parameters
    ----------
    geom : PlaneGeometry
    target_velocity : (3,) float64
        v' (m/s).
    v : (n, 3) or (n, K, 3) float64
        Tracker velocities (m/s), K per plane.

    Returns
    -------
    (n,) or (n, K) float64 in [-cap, cap].
    """
    with np.errstate(**_QUIET):
        return _vantage_time(geom, _finite(target_velocity), _f(v), eta, cap)


def _vantage_time(
    geom: PlaneGeometry,
    vt: NDArray[np.float64],
    v: NDArray[np.float64],
    eta: float,
    cap: float,
    c: NDArray[np.float64] | None = None,
    section: tuple | None = None,
) -> NDArray[np.float64]:
    """:func:`vantage_time` (eq. 5.4) for a finite v', inside ``np.errstate(**_QUIET)``; ``c``
    (ŝ · v' of :func:`rates`) and ``section`` (:func:`_dl_section`) if already known."""
    r = _col(geom.r, v)
    n_over, n_lateral = geom.region_counts[:2]
    if n_lateral and section is None:
        section = _dl_section(geom, vt, v)
    if n_lateral and n_lateral == len(geom):  # every plane in D_L (Newton's planes): eq. 5.7
        assert section is not None  # made above for any plane in D_L
        t_x, e_l, v_x, v_z, v_rl = section[:5]
        return _t_dl(t_x, e_l, v_x, v_z, r, v_rl, eta, cap)
    if section is not None:
        v_r, v_n = section[4], section[6]
    elif n_over:
        v_r, v_n = _components(v, geom.r_hat, geom.n_hat)
    else:
        (v_r,) = _components(v, geom.r_hat)
    c = geom.s_hat @ vt if c is None else c
    t = _t_dr(r, _col(geom.sde, v), v_r, _col(-c, v), eta, cap)
    if n_over:
        is_n = geom.region == REGION_N
        t_n = _t_dn(
            r,
            _col(geom.e_v, v),
            _col(geom.r_prime, v),
            v_r,
            v_n,
            _col(-(geom.n_hat @ vt), v),
            eta,
            cap,
        )
        t = np.where(_col(is_n, v), t_n, t)
    if n_lateral:
        assert section is not None
        t_x, e_l, v_x, v_z, v_rl = section[:5]
        is_l = geom.region == REGION_L
        t = np.where(_col(is_l, v), _t_dl(t_x, e_l, v_x, v_z, r, v_rl, eta, cap), t)
    return t


def vantage_time_gradient(
    geom: PlaneGeometry,
    target_velocity: ArrayLike,
    v: ArrayLike,
    eta: float = 1.0,
    cap: float = TIME_CAP,
) -> NDArray[np.float64]:
    """∇t_r.v with respect to the tracker velocity (eq. 5.5), world frame: the gradient of
    :func:`vantage_time_and_gradient`."""
    return vantage_time_and_gradient(geom, target_velocity, v, eta, cap)[1]


def vantage_time_and_gradient(
    geom: PlaneGeometry,
    target_velocity: ArrayLike,
    v: ArrayLike,
    eta: float = 1.0,
    cap: float = TIME_CAP,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """t_r.v (:func:`vantage_time`, eq. 5.4) and its gradient ∇t_r.v with respect to the
    tracker velocity (eq. 5.5), world frame, from one evaluation.

    The plane-frame components (∂t/∂v_r, ∂t/∂v_n, ∂t/∂v_p) are :func:`to_plane_frame` of the
    result. For the linear forms, ∇t = -Dist a / v_eff² (eqs. 5.6, 5.9); for eq. 5.7 the
    implicit derivative of the root, ∇t = -(t² ∇A + 2 t ∇B) / (2 (A t + B)). Zero where the
    time is clipped (no dependence on v within the bound).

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
    with np.errstate(**_QUIET):
        return _vantage_time_and_gradient(geom, _finite(target_velocity), _f(v), eta, cap)


def _vantage_time_and_gradient(
    geom: PlaneGeometry, vt: NDArray[np.float64], v: NDArray[np.float64], eta: float, cap: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """:func:`vantage_time_and_gradient` (eqs. 5.4, 5.5) for a finite v', inside
    ``np.errstate(**_QUIET)``."""
    a, c, _ = _rates(geom, vt, eta)
    dist = _col(geom.dist, v)
    section = _dl_section(geom, vt, v)
    t = _vantage_time(geom, vt, v, eta, cap, c, section)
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
    g_q = -(ex(t * t) * d_a + 2.0 * ex(t) * d_b) / ex(den)
    ok_q = quad & (np.abs(t) < cap) & (np.abs(den) > TOL.speed)
    g = np.where(ex(ok_q), g_q, 0.0)
    if np.count_nonzero(quad) < quad.size:  # some planes take the linear forms
        a_b = a if v.ndim == 2 else a[:, None, :]
        v_eff = _dot(v, a_b) + _col(c, v)
        live = (np.abs(t) < cap) & (np.abs(v_eff) > TOL.speed)
        sign = np.where(dist > 0.0, 1.0, np.sign(v_eff))
        g_lin = np.where(
            live[..., None],
            (-dist * sign / np.maximum(v_eff * v_eff, TOL.speed**2))[..., None] * a_b,
            0.0,
        )
        g = np.where(ex(quad), g, g_lin)
    return t, np.where(np.isfinite(g), g, 0.0)


def escape_time(
    geom: PlaneGeometry,
    target_velocity: ArrayLike,
    v: ArrayLike,
    eta: float = 1.0,
    cap: float = TIME_CAP,
) -> NDArray[np.float64]:
    """t_esc = Dist(T, G) / V_eff(T, G) (section 3.3, eq. 3.5; 2-D form in section 3.4.1).

    E / (v'_e - b · v), with v'_e = -v' · ŝ the target's speed towards G; ``cap`` when the
    target does not approach G faster than G recedes.

    Parameters
    ----------
    v : (n, 3) float64
        Tracker velocities (m/s).

    Returns
    -------
    (n,) float64 in [0, cap].
    """
    _, c, b = rates(geom, target_velocity, eta)
    with np.errstate(**_QUIET):
        return _escape_time(geom, c, b, _f(v), cap)


def _escape_time(
    geom: PlaneGeometry, c: NDArray, b: NDArray | None, v: NDArray[np.float64], cap: float
) -> NDArray[np.float64]:
    """:func:`escape_time` (eq. 3.5) from the rates ``c``, ``b`` of :func:`rates`, inside
    ``np.errstate(**_QUIET)``; ``b`` None where it is all zero (κ = 0: b · v is ±0, which
    leaves the time unchanged)."""
    den = -c if b is None else -c - _dot(v, b)
    t = np.where(den > TOL.speed, geom.sde / np.maximum(den, TOL.speed), cap)
    return np.where(np.isfinite(t), t, cap).clip(0.0, cap)


def to_plane_frame(v: ArrayLike, geom: PlaneGeometry) -> NDArray[np.float64]:
    """(n, 3) float64: (v_r, v_n, v_p) of world vectors v (n, 3) in each plane's frame."""
    v = _f(v)
    return np.stack([_dot(v, geom.r_hat), _dot(v, geom.n_hat), _dot(v, geom.p_hat)], axis=-1)


# --------------------------------------------------------------------------------------
# Minimisation (eqs. 5.5, 5.8) and the per-plane actions
# --------------------------------------------------------------------------------------


def _tangent_basis(u: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    ref = np.where(
        (np.abs(u[:, 2]) < 0.9)[:, None], np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])
    )
    e1 = _unit(cross3(u, ref), np.array([1.0, 0.0, 0.0]))
    return e1, cross3(u, e1)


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
    :func:`vantage_time_and_gradient` (eq. 5.5), the Hessian from forward differences of it;
    where the Hessian is not positive definite a bounded gradient step is taken instead. A
    step is kept only if it lowers t_r.v, so the result is never worse than the warm start
    u0. The time and gradient at a point and at its two tangent neighbours come from one
    evaluation, so a step costs one evaluation (the last one only the time).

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
    with np.errstate(**_QUIET):
        u, f = _newton_directions(
            geom, _finite(target_velocity), _f(u0), speed, steps, eta, cap, h, tol, alternative
        )
    return (u, f) if return_time else u


def _newton_directions(
    geom: PlaneGeometry,
    vt: NDArray[np.float64],
    u0: NDArray[np.float64],
    speed: float,
    steps: int,
    eta: float,
    cap: float,
    h: float,
    tol: float,
    alternative: ArrayLike | None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """:func:`newton_directions` (eq. 5.8) for a finite v', inside ``np.errstate(**_QUIET)``:
    the directions and their t_r.v."""
    u = _unit(u0, geom.r_hat)
    alt = None if alternative is None else _unit(_f(alternative), u)

    def result(u_, f_, t_alt_):
        """The better of u_ and the alternative, and its time."""
        if alt is not None:
            take = t_alt_ < f_
            u_, f_ = np.where(take[:, None], alt, u_), np.where(take, t_alt_, f_)
        return u_, f_

    if len(geom) == 0 or steps <= 0 or speed <= TOL.speed:
        t_alt = None if alt is None else _vantage_time(geom, vt, speed * alt, eta, cap)
        return result(u, _vantage_time(geom, vt, speed * u, eta, cap), t_alt)

    def probe(u_: NDArray[np.float64], extra: NDArray[np.float64] | None = None) -> tuple:
        """Basis, times and gradients at u_ and u_ + h e_k, with the neighbours' norms (and
        the time at ``extra``, evaluated alongside)."""
        e1, e2 = _tangent_basis(u_)
        basis = np.stack([e1, e2], axis=1)  # (m, 2, 3)
        shifted = u_[:, None, :] + h * basis
        norm = row_norms(shifted, axis=2)
        parts = [u_[:, None, :], shifted / norm[..., None]]
        if extra is not None:
            parts.append(extra[:, None, :])
        pts = np.concatenate(parts, axis=1)  # (m, 3 or 4, 3)
        t, g = _vantage_time_and_gradient(geom, vt, speed * pts, eta, cap)
        t_extra = t[:, 3] if extra is not None else None
        return basis, norm, pts[:, 1:3], t[:, 0], g[:, 0], g[:, 1:3], t_extra

    basis, norm, us, f0, g0, gs, t_alt = probe(u, alt)
    for step in range(int(steps)):
        grad = speed * np.einsum("mj,mkj->mk", g0, basis)
        # dv/dα_j at the shifted point: speed (e_j - u_s (u_s·e_j)) / |u + h e_k|
        along = np.einsum("mkj,mij->mki", us, basis)[..., None]
        proj = basis[:, None, :, :] - us[:, :, None, :] * along
        grad_s = speed * np.einsum("mkj,mkij->mki", gs, proj) / norm[..., None]
        hess = (grad_s - grad[:, None, :]) / h  # hess[m, k, i] = ∂²t/∂α_k∂α_i
        hess = 0.5 * (hess + np.swapaxes(hess, 1, 2))
        h11, h12, h22 = hess[:, 0, 0], hess[:, 0, 1], hess[:, 1, 1]
        det = h11 * h22 - h12 * h12
        pd = (h11 > 0.0) & (det > 1e-12 * np.maximum(h11 * h22, 1e-300))
        newton = (
            -np.stack(
                [h22 * grad[:, 0] - h12 * grad[:, 1], h11 * grad[:, 1] - h12 * grad[:, 0]],
                axis=1,
            )
            / det[:, None]
        )
        gnorm = row_norms(grad, axis=1, keepdims=True)
        descent = -0.25 * grad / np.maximum(gnorm, 1e-300)
        delta = np.where(
            pd[:, None] & np.isfinite(newton).all(axis=1, keepdims=True), newton, descent
        )
        dnorm = row_norms(delta, axis=1, keepdims=True)
        delta = np.where(dnorm > 0.5, delta * 0.5 / np.maximum(dnorm, 1e-300), delta)
        delta = np.where(gnorm > 0.0, delta, 0.0)
        if not (np.abs(delta) > tol).any():
            break  # converged (a warm start from the previous step usually is)
        u_new = _unit(u + delta[:, :1] * basis[:, 0] + delta[:, 1:] * basis[:, 1], u)
        if step == int(steps) - 1:
            f1 = _vantage_time(geom, vt, speed * u_new, eta, cap)
            better = f1 < f0
            u = np.where(better[:, None], u_new, u)
            f0 = np.where(better, f1, f0)
            break
        basis1, norm1, us1, f1, g1, gs1, _ = probe(u_new)
        better = f1 < f0
        b1, b2 = better[:, None], better[:, None, None]
        u = np.where(b1, u_new, u)
        f0 = np.where(better, f1, f0)
        g0 = np.where(b1, g1, g0)
        basis = np.where(b2, basis1, basis)
        norm = np.where(b1, norm1, norm)
        us = np.where(b2, us1, us)
        gs = np.where(b2, gs1, gs)
    return result(u, f0, t_alt)


def _subset_geometry(geom: PlaneGeometry, index: NDArray) -> PlaneGeometry:
    return PlaneGeometry(*(getattr(geom, f)[index] for f in geom.__dataclass_fields__))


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


def conservative_directions(
    geom: PlaneGeometry,
    target_velocity: ArrayLike,
    u: ArrayLike,
    speed: float,
    eta: float = 1.0,
    plane_rates: tuple[NDArray, NDArray, NDArray] | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_]]:
    """Keep t_r.v < t_esc (eq. 3.7, section 3.3) when choosing the direction of v = speed · u.

    With the first-order rates of :func:`rates`, t_r.v = Dist / (a·v + c) and
    t_esc = E / (-c - b·v), and t_r.v < t_esc becomes the linear condition g · v > h with
    g = E a + Dist b and h = -c η r. Over O_p this is exactly eq. 3.7's
    e v_r + v_n r' - r v'_e > 0. Directions u that violate it are replaced by the best
    direction on the boundary of the feasible cap (the maximiser of a · u subject to
    g · u = h / speed); where no direction satisfies it the plane is in escape mode.

    Parameters
    ----------
    u : (n, 3) float64
        Proposed unit directions (the unconstrained minimisers of t_r.v).
    speed : float
        |v| (m/s), > 0.
    plane_rates : (a, c, b), optional
        :func:`rates` of these planes, if already computed.

    Returns
    -------
    u : (n, 3) float64
        Directions satisfying the condition where possible.
    changed : (n,) bool
        The condition moved the direction.
    infeasible : (n,) bool
        Inside D and no direction satisfies it: t_esc is to be optimised instead.
    """
    a, c, b = rates(geom, target_velocity, eta) if plane_rates is None else plane_rates
    u = _f(u)
    with np.errstate(**_QUIET):
        u_c, fix, infeasible, _, _, _ = _conservative(geom, a, c, b, u, speed, eta)
    return (u_c.copy() if u_c is u else u_c), fix, infeasible


def _conservative(
    geom: PlaneGeometry, a: NDArray, c: NDArray, b: NDArray, u: NDArray, speed: float, eta: float
) -> tuple:
    """:func:`conservative_directions` (eq. 3.7) from the rates a, c, b, inside
    ``np.errstate(**_QUIET)``: (u, changed, infeasible, g, h, g · u); u is the input array
    itself when no direction violates the condition (g · u is then that of the result, else
    None)."""
    g = geom.sde[:, None] * a + geom.dist[:, None] * b
    h = -c * eta * geom.r  # eq. 3.7 in 3-D: g · v > h
    g_u = _dot(g, u)
    violated = (geom.dist > 0.0) & (speed * g_u <= h)
    if not np.count_nonzero(violated):
        return u, violated, violated.copy(), g, h, g_u
    g_norm = row_norms(g)
    g_hat = _unit(g, geom.r_hat)
    cos = h / np.maximum(speed * g_norm, TOL.speed) + 1e-9
    infeasible = violated & ((cos >= 1.0) | (g_norm <= TOL.length))
    a_perp = a - _dot(a, g_hat)[:, None] * g_hat
    a_perp_hat = _unit(a_perp, lambda: _unit(cross3(g_hat, geom.p_hat), geom.n_hat))
    cos = cos.clip(-1.0, 1.0)
    boundary = cos[:, None] * g_hat + np.sqrt(1.0 - cos * cos)[:, None] * a_perp_hat
    fix = violated & ~infeasible
    return np.where(fix[:, None], boundary, u), fix, infeasible, g, h, None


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
    """v_i* and the optimised time of every plane (sections 3.3, 5.2, 5.3.1).

    1. Direction minimising t_r.v: a / |a| of :func:`rates` (eq. 5.6; pure r̂ at B_e and O_v,
       eq. 5.9); in D_L refined on eq. 5.7 by :func:`newton_directions` from ``warm_start``
       (rows that are not finite unit vectors start from a / |a|), keeping the better one.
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
    vt = _finite(target_velocity)
    if vt.shape != (3,):
        raise ValueError(f"target_velocity must have shape (3,), got {vt.shape}")
    a, c, b = _rates(geom, vt, eta)
    u = _unit(a, geom.r_hat)
    speed = max(float(max_speed), TOL.speed)
    inside = geom.dist > 0.0
    if geom.region_counts[REGION_L] and newton_steps > 0:
        lateral = (geom.region == REGION_L) & inside
        if refine is not None:
            lateral &= np.asarray(refine, dtype=bool)
        lat = lateral.nonzero()[0]
    else:
        lat = np.zeros(0, dtype=np.intp)
    if lat.size:
        sub = _subset_geometry(geom, lat)
        start = u[lat]
        if warm_start is not None:
            w = _f(warm_start)[lat]
            good = np.isfinite(w).all(axis=1) & (np.abs(row_norms(w) - 1.0) < 1e-6)
            start = np.where(good[:, None], w, start)
        # Never worse than the first-order direction a / |a| (compared on t_r.v).
        u[lat] = newton_directions(
            sub, vt, start, speed, newton_steps, eta, cap, alternative=u[lat]
        )
    with np.errstate(**_QUIET):
        u, _, infeasible, g, h, g_u = _conservative(geom, a, c, b, u, speed, eta)
        # G's nearest point moves under the tracker only over O_p and beside O_e (κ != 0)
        still = not np.count_nonzero(geom.kappa)
        v_full = speed * u
        t_rv = _vantage_time(geom, vt, v_full, eta, cap, c)
        t_esc = _escape_time(geom, c, None if still else b, v_full, cap)
        # speed along u: v_eff = s a·u + c >= Dist / τ, and s g·u >= h to keep eq. 3.7
        rate = _dot(a, u)
        need = geom.dist / max(horizon, TOL.speed) - c
        if g_u is None:
            g_u = _dot(g, u)
        s = np.where(
            rate > TOL.speed,
            need / np.maximum(rate, TOL.speed),
            np.where(need > 0.0, max_speed, 0.0),
        )
        s_cons = np.where(inside & (g_u > TOL.speed), h / np.maximum(g_u, TOL.speed), 0.0)
        s = np.maximum(np.where(np.isfinite(s), s, 0.0), np.where(np.isfinite(s_cons), s_cons, 0.0))
        s = np.where(infeasible, max_speed, s.clip(0.0, max_speed))
        action = (s[:, None] * u).reshape(-1, 3)
        risk = t_rv
        escape_mode = infeasible
        if np.count_nonzero(infeasible):
            escape_mode = infeasible & (row_norms(b) > TOL.length)
        if np.count_nonzero(escape_mode):
            v_esc = max_speed * _unit(b, geom.n_hat)
            action = np.where(escape_mode[:, None], v_esc, action)
            risk = np.where(
                escape_mode, _escape_time(geom, c, None if still else b, v_esc, cap), t_rv
            )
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
    over = geom.region == REGION_N
    mu = -geom.lam
    near_end = over & (geom.dist > 0.0) & (mu >= 0.0) & (mu < zone)
    if not np.count_nonzero(near_end):
        return np.zeros((len(geom), 3))
    cos_b = np.abs(np.cos(geom.beta))
    with np.errstate(divide="ignore", invalid="ignore"):
        v_p = (
            (mu + margin)
            * geom.d
            / (
                np.maximum(geom.d_prime, TOL.length)
                * np.maximum(cos_b, 0.1)
                * max(horizon, TOL.speed)
            )
        )
    v_p = np.where(near_end & np.isfinite(v_p), np.minimum(v_p, max_speed), 0.0)
    towards_end = np.where(geom.side.astype(bool), 1.0, -1.0)  # side 1: the end at edge_end (+p̂)
    return (v_p * towards_end)[:, None] * geom.p_hat


@dataclass(frozen=True, eq=False)
class RangeAction:
    """The range surface's risk and action (section 5.3.2).

    Attributes
    ----------
    t_esc : float
        Escape time towards D_max at the action (s), eq. 5.10.
    action : (3,) float64
        Velocity (m/s) along r̂_T, the direction from the tracker to the target.
    distance : float
        D_max - e: the target's distance to the range surface along r̂_T (m).
    """

    t_esc: float
    action: NDArray[np.float64]
    distance: float


def range_action(
    tracker: ArrayLike,
    target: ArrayLike,
    target_velocity: ArrayLike,
    *,
    max_range: float,
    standoff: float,
    max_speed: float,
    horizon: float,
    cap: float = TIME_CAP,
) -> RangeAction:
    """Eq. 5.10: move along r̂_T, towards the target, to maximise t_esc towards D_max.

    t_esc = (D_max - e) / (v'_r - v_r) grows as the tracker closes in, which is the visual
    servo behaviour of section 5.3.2; the inner range limit D_min (here the stand-off;
    section 3.4.2: "the analysis for D_min is identical", the tracker backs away) bounds it.
    The radial speed matches the target's radial speed v'_r and closes the distance to D_min
    within τ: v_r = v'_r + (e - D_min) / τ, clipped to [-V, V].

    Parameters
    ----------
    tracker, target : (3,) float64
        Positions (m).
    target_velocity : (3,) float64
        v' (m/s).
    max_range, standoff : float
        D_max and D_min (m).
    max_speed : float
        V (m/s).
    horizon : float
        τ (s), > 0.

    Returns
    -------
    RangeAction
    """
    x, q = _f(tracker), _f(target)
    vt = _finite(target_velocity)
    rel = q - x
    e = vector_norm(rel)
    if e <= TOL.length or not math.isfinite(e):
        return RangeAction(float(cap), np.zeros(3), float(max_range))
    r_hat_t = rel / e
    v_rt = float(vt @ r_hat_t)
    v_r = v_rt + (e - standoff) / max(horizon, TOL.speed)
    v_r = min(max(v_r, -max_speed), max_speed)
    # eq. 5.10 (t_esc_range) on floats
    dist, den = max(max_range - e, 0.0), v_rt - v_r
    t = dist / max(den, TOL.speed) if den > TOL.speed else cap
    t = min(max(t, 0.0), cap) if math.isfinite(t) else cap
    return RangeAction(float(t), v_r * r_hat_t, float(max_range - e))


@dataclass(frozen=True, eq=False)
class FovAction:
    """The elevation FoV surfaces' risk and action (section 3.4.2).

    Attributes
    ----------
    t_esc : float
        Escape time through the nearer elevation limit at the action (s), eq. 3.16.
    action : (3,) float64
        Velocity (m/s) along ê, the upward normal to the line of sight in its vertical plane.
    margin : float
        Angular distance (rad) of the target from the nearer elevation limit.
    """

    t_esc: float
    action: NDArray[np.float64]
    margin: float


def fov_action(
    tracker: ArrayLike,
    target: ArrayLike,
    target_velocity: ArrayLike,
    *,
    elevation_min: float,
    elevation_max: float,
    max_speed: float,
    horizon: float,
    cap: float = TIME_CAP,
) -> FovAction:
    """Eqs. 3.16-3.17 for the scanner's elevation limits, with translation for rotation.

    The sensor cannot pitch, but moving the tracker along ê (perpendicular to the line of
    sight, upwards) lowers the target's elevation ε_T at the rate v · ê / L. With
    ω_T = v' · ê / L, the escape time through the upper limit is
    t_esc = δθ / (ω_T - ω_R) (eq. 3.16), δθ = ε_max - ε_T, and likewise for the lower one.
    The action is the least effort along ê that keeps both escape times at least τ:
    v' · ê - δθ_top L / τ <= v · ê <= v' · ê + δθ_bottom L / τ, clipped to [-V, V]; a target
    well inside the band needs no action.

    Parameters
    ----------
    tracker, target : (3,) float64
        Positions (m).
    target_velocity : (3,) float64
        v' (m/s).
    elevation_min, elevation_max : float
        Scanned elevation band (rad).
    max_speed : float
        V (m/s).
    horizon : float
        τ (s), > 0.

    Returns
    -------
    FovAction
    """
    x, q = _f(tracker), _f(target)
    vt = _finite(target_velocity)
    rel = q - x
    length = vector_norm(rel)
    rx, ry, rz = rel.tolist()
    rho = float(np.hypot(rx, ry))
    if length <= TOL.length or not math.isfinite(length):
        return FovAction(float(cap), np.zeros(3), float(elevation_max - elevation_min) / 2)
    hx, hy = (rx / rho, ry / rho) if rho > TOL.length else (1.0, 0.0)  # ĥ, horizontal
    # ê = (ρ ẑ - rel_z ĥ) / L, component by component
    e_hat = np.array([rho * 0.0 - rz * hx, rho * 0.0 - rz * hy, rho * 1.0 - rz * 0.0]) / length
    elevation = float(np.arctan2(rz, rho))
    top, bottom = elevation_max - elevation, elevation - elevation_min
    tau = max(horizon, TOL.speed)
    vt_e = float(vt @ e_hat)
    lo = vt_e - top * length / tau
    hi = vt_e + bottom * length / tau
    v_e = max(lo, min(0.0, hi)) if lo <= hi else 0.5 * (lo + hi)
    v_e = min(max(v_e, -max_speed), max_speed)
    omega = (vt_e - v_e) / length  # ω_T - ω_R, positive towards the upper limit
    t_top = top / omega if omega > TOL.angle else cap
    t_bottom = bottom / -omega if omega < -TOL.angle else cap
    # a target outside the band (a lagging estimate) has already escaped
    t = 0.0 if min(top, bottom) < 0 else max(min(t_top, t_bottom, cap), 0.0)
    return FovAction(t, v_e * e_hat, float(min(top, bottom)))


def shortest_distance_to_escape(
    planes: OcclusionPlanes, tracker: ArrayLike, target: ArrayLike, max_range: float
) -> float:
    """SDE: the shortest distance (m) from the target to any escape surface (section 5.5.2).

    The minimum over the planes' E and the range surface's D_max - |q - x|; NaN when the
    target position is unknown.
    """
    q = _f(target)
    if q.shape != (3,) or not np.all(np.isfinite(q)):
        return float("nan")
    sde = max(max_range - float(np.linalg.norm(q - _f(tracker))), 0.0)
    if len(planes):
        geom = plane_geometry(planes, q)
        finite = geom.sde[np.isfinite(geom.sde)]
        if finite.size:
            sde = min(sde, float(finite.min()))
    return sde


def fov_yaw_rate(scene: LocalScene, fov: float, gain: float) -> float:
    """Yaw rate (rad/s) that keeps the target centred in a limited FoV (eqs. 3.16-3.17).

    The tracker turns its sensor towards the target estimate's azimuth with a proportional
    gain; with an omnidirectional sensor (fov >= 2π) no turning is needed.
    """
    if fov >= 2.0 * np.pi - 1e-9:
        return 0.0
    q = _f(scene.target.position)
    if not scene.target.tracked or not np.all(np.isfinite(q)):
        q = _f(scene.target.last_seen_position)
    if not np.all(np.isfinite(q)):
        return 0.0
    rel = q - _f(scene.tracker.position)
    if np.hypot(rel[0], rel[1]) <= TOL.length:
        return 0.0
    err = np.arctan2(rel[1], rel[0]) - scene.tracker.heading
    err = (err + np.pi) % (2.0 * np.pi) - np.pi
    return float(gain * err)


def valid_planes(planes: OcclusionPlanes) -> NDArray[np.bool_]:
    """(n,) bool: planes with finite data and a non-degenerate edge and frame.

    Planes valid by construction (perception's,
    :meth:`~aerial_vantage.perception.scene.OcclusionPlanes.trusted`) are not checked again,
    but for their origin."""
    if len(planes) == 0:
        return np.zeros(0, dtype=bool)
    if planes.validated:
        return np.full(len(planes), all_finite(planes.origin))
    fields = (
        planes.edge_start,
        planes.edge_end,
        planes.r_hat,
        planes.n_hat,
        planes.p_hat,
        planes.far_start,
        planes.far_end,
    )
    stack = np.concatenate(fields, axis=1)  # (n, 21): one row of all seven vectors per plane
    ok = np.isfinite(stack).all(axis=1)
    edge = planes.edge_end - planes.edge_start
    ok &= _dot(edge, edge) > TOL.length**2
    frame = stack.reshape(-1, 7, 3)[:, 2:5]
    ok &= (np.abs(np.einsum("nkj,nkj->nk", frame, frame) - 1.0) < 2e-3).all(axis=1)
    return ok & all_finite(planes.origin)


# --------------------------------------------------------------------------------------
# The tracker
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class VantageParams(EmergencyParams):
    """Parameters of the 3-D vantage tracker (plus the shared emergency parameters)."""

    sigma: float = 0.35
    """Floor σ_min (rad) of the heading's zenith standard deviation (section 5.4)."""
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
    p = np.maximum(_f(prob), 0.0)
    if mode == "probability":
        return p
    if mode != "urgency":
        raise ValueError(f"mode must be one of {COMBINATIONS}, got {mode!r}")
    a = _f(actions)
    score = p * np.sqrt(_dot(a, a))
    total = float(score.sum())
    return score / total if total > 0 else np.zeros_like(p)


def _empty_diagnostics(n: int) -> dict[str, Any]:
    return {
        "plane_risk": np.zeros(n),
        "plane_prob": np.zeros(n),
        "plane_weight": np.zeros(n),
        "plane_action": np.zeros((n, 3)),
        "plane_region": np.full(n, -1, dtype=np.int8),
        "plane_escape_mode": np.zeros(n, dtype=bool),
        "range_risk": float("nan"),
        "range_prob": 0.0,
        "range_weight": 0.0,
        "range_action": np.zeros(3),
        "fov_risk": float("nan"),
        "fov_prob": 0.0,
        "fov_weight": 0.0,
        "fov_action": np.zeros(3),
        "risk": float("nan"),
        "components": np.zeros(3),
        "dominant": -1,
        "sde": float("nan"),
    }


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
        self.recovery = TargetRecovery(context.max_speed, params.recovery_steps)
        self.reset()

    @classmethod
    def from_params(cls, context: TrackerContext, params: dict[str, Any]) -> VantageTracker:
        p = build_params(VantageParams, cls.name, params)
        check_params(
            cls.name,
            p,
            positive=("horizon", "range_horizon", "fov_horizon", "sigma", "eta", "time_cap"),
            nonnegative=(
                "delta",
                "lateral_zone",
                "lateral_margin",
                "standoff",
                "newton_steps",
                "newton_min_prob",
                "match_radius",
                "clearance",
                "recovery_steps",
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
            diag = _empty_diagnostics(n) | rec.diagnostics
            diag |= {
                "recovery_phase": rec.phase,
                "unconstrained": out.unconstrained,
                "constraints": out.active,
                "constrained": out.constrained,
            }
            mode = MODE_IDLE if rec.phase == PHASE_UNKNOWN else MODE_RECOVER
            return TrackerOutput(out.velocity, yaw, mode, diag)

        ok = valid_planes(scene.planes)
        all_ok = np.count_nonzero(ok) == ok.size
        planes = scene.planes if all_ok else scene.planes.subset(ok)
        # where the valid planes' values go in the per-plane diagnostics (n,)
        index: slice | NDArray[np.intp] = slice(None) if all_ok else ok.nonzero()[0]
        vt = _finite(target.velocity)
        geom = plane_geometry(planes, q, p.eta)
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
        lateral = (
            ((geom.region == REGION_L) & (geom.dist > 0.0)).nonzero()[0]
            if geom.region_counts[REGION_L]
            else np.empty(0, dtype=np.intp)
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
            norm = row_norms(action, axis=1, keepdims=True)
            action = np.where(
                norm > ctx.max_speed, action * ctx.max_speed / np.maximum(norm, TOL.speed), action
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
        dominant = dominant_sub  # an index into the valid planes: back to the scene's
        if dominant_sub >= 0 and isinstance(index, np.ndarray):
            dominant = int(index[dominant_sub])
        self.recovery.observe(scene, dominant)
        out = self._constrain(v_star, scene, dt)

        sde = max(scene.max_range - vector_norm(q - scene.tracker.position), 0.0)
        if len(geom):
            sde = min(sde, float(geom.sde.min()))
        plane: dict[str, Any]
        if all_ok:  # the per-plane diagnostics are the arrays at hand
            plane = {
                "plane_risk": acts.risk.copy() if acts.risk is acts.t_rv else acts.risk,
                "plane_prob": probs.plane,
                "plane_weight": w_plane,
                "plane_action": acts.action,
                "plane_region": geom.region,
                "plane_escape_mode": acts.escape_mode,
            }
            t_rv, t_esc = acts.t_rv, acts.t_esc
        else:  # invalid planes keep the values of _empty_diagnostics
            plane = _empty_diagnostics(n)
            plane["plane_risk"][index] = acts.risk
            plane["plane_prob"][index] = probs.plane
            plane["plane_weight"][index] = w_plane
            plane["plane_action"][index] = acts.action
            plane["plane_region"][index] = geom.region
            plane["plane_escape_mode"][index] = acts.escape_mode
            t_rv, t_esc = _scatter(n, index, acts.t_rv), _scatter(n, index, acts.t_esc)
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
        # the keys in the order of _empty_diagnostics, then the step's own
        diag = {
            "plane_risk": plane["plane_risk"],
            "plane_prob": plane["plane_prob"],
            "plane_weight": plane["plane_weight"],
            "plane_action": plane["plane_action"],
            "plane_region": plane["plane_region"],
            "plane_escape_mode": plane["plane_escape_mode"],
            "range_risk": rng.t_esc,
            "range_prob": probs.range,
            "range_weight": float(weight[-2]),
            "range_action": rng.action,
            "fov_risk": fov.t_esc,
            "fov_prob": probs.fov,
            "fov_weight": float(weight[-1]),
            "fov_action": fov.action,
            "risk": risk,
            "components": components,
            "dominant": dominant,
            "sde": sde,
            "plane_t_rv": t_rv,
            "plane_t_esc": t_esc,
            "sigma": probs.model.sigma,
            "unconstrained": out.unconstrained,
            "constraints": out.active,
            "constrained": out.constrained,
        }
        return TrackerOutput(out.velocity, yaw, MODE_TRACK, diag)


def _scatter(
    n: int, index: slice | NDArray[np.intp], values: NDArray[np.float64]
) -> NDArray[np.float64]:
    full = np.full(n, np.nan)
    full[index] = values
    return full
