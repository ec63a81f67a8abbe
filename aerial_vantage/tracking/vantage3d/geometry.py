"""An occlusion plane's risk parameters for one target (thesis section 5.3.1, figs. 5.1b, 5.3,
5.5, 5.6, 5.8).

Every plane G carries a frame at the sensor origin x_R: r̂ in G towards B_e, n̂ normal to G
towards the visible side, p̂ along B_e. In that frame:

=======  ==============================================================================
r        distance from x_R to the line of B_e (along r̂); also the lever arm of the swing
e        signed distance of the target from the plane of G (positive on the visible side)
r'       in-plane distance of the target's projection beyond B_e (negative: in front of it)
d        distance from x_R to the occlusion vertex O_v of the nearer lateral edge O_e
d'       distance along O_e from O_v to the target's projection on O_e
β        angle between O_e and r̂ (sin β > 0 towards +p̂)
λ        signed lateral offset of the target from O_e in G, positive outside G (thesis -t_x)
E        the target's shortest distance to G (SDE), to its nearest feature of G
κ        swing lever: r'/r over O_p, d'/d beside O_e, 0 at B_e and O_v
=======  ==============================================================================

Regions (fig. 5.3). The danger zone D is split by the target's nearest feature of G: D_N
(the interior O_p: projection beyond B_e and inside both lateral edges), D_L (a lateral
edge O_e: λ > 0 and d' > 0), D_R (the obstacle edge B_e: projection in front of B_e, within
its ends) and D_V (an occlusion vertex, everything else). These are the Voronoi cells of
G's features, so the target lies in exactly one. The range edge O_r is left to the range
surface. A target on the hidden side of G beyond B_e (a lagging estimate) is treated as
lying on G (e clamped to 0).
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray

from aerial_vantage.numerics import TOL, all_finite, as_float, dot, norm, unit
from aerial_vantage.perception.scene import (
    OcclusionPlanes,
)

REGION_N = 0
"""Nearest point of G in its interior O_p (danger zone part D_N)."""
REGION_L = 1
"""Nearest point on a lateral occlusion edge O_e (D_L)."""
REGION_R = 2
"""Nearest point on the obstacle edge B_e (D_R)."""
REGION_V = 3
"""Nearest point is an occlusion vertex O_v (D_V)."""
REGION_NAMES = {REGION_N: "O_p", REGION_L: "O_e", REGION_R: "B_e", REGION_V: "O_v"}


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

    def subset(self, index: NDArray) -> PlaneGeometry:
        """The planes ``index`` (an index or boolean mask over the n planes)."""
        return PlaneGeometry(**{f.name: getattr(self, f.name)[index] for f in fields(self)})


def plane_geometry(planes: OcclusionPlanes, target: ArrayLike, eta: float = 1.0) -> PlaneGeometry:
    """The parameters e, r, r', d, d', β, λ, E and the region of the target for every plane
    (section 5.3.1, figs. 5.5, 5.6).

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
    q = as_float(target)
    if q.shape != (3,) or not all_finite(q):
        raise ValueError(f"target must be a finite (3,) position, got {q}")
    x_r = as_float(planes.origin)
    r_hat, n_hat, p_hat = planes.r_hat, planes.n_hat, planes.p_hat
    o_a, o_b = planes.edge_start, planes.edge_end  # the ends of B_e: the two O_v
    r = np.maximum(dot(o_a - x_r, r_hat), TOL.length)
    rel = q - x_r
    rho, e, pi = r_hat @ rel, n_hat @ rel, p_hat @ rel
    r_prime = rho - r
    # the lateral edges O_e from x_R through O_v = edge_start (a) and edge_end (b), in G's
    # (r̂, p̂) plane: O_v's offset along p̂, d, λ (positive outside G: -p̂ for a, +p̂ for b),
    # d' and the target's distance to O_v
    p_a = dot(o_a - x_r, p_hat)
    p_b = np.maximum(dot(o_b - x_r, p_hat), p_a)
    d_a, d_b = np.hypot(r, p_a), np.hypot(r, p_b)
    lam_a = (r_prime * p_a - (pi - p_a) * r) / d_a
    lam_b = ((pi - p_b) * r - r_prime * p_b) / d_b
    d_prime_a = ((pi - p_a) * p_a + r_prime * r) / d_a
    d_prime_b = ((pi - p_b) * p_b + r_prime * r) / d_b
    dist_a, dist_b = norm(q - o_a), norm(q - o_b)

    in_l_a, in_l_b = (lam_a > 0.0) & (d_prime_a > 0.0), (lam_b > 0.0) & (d_prime_b > 0.0)
    region = np.full(r.shape[0], REGION_V, dtype=np.int8)
    region[(r_prime <= 0.0) & (pi >= p_a) & (pi <= p_b)] = REGION_R
    region[in_l_a | in_l_b] = REGION_L
    region[(r_prime > 0.0) & (lam_a <= 0.0) & (lam_b <= 0.0)] = REGION_N
    # the lateral edge of the target: the nearer vertex in D_V, else the one it is beside
    use_b = np.where(region == REGION_V, dist_b < dist_a, (lam_b >= lam_a) & ~(in_l_a & ~in_l_b))
    p_side = np.where(use_b, p_b, p_a)
    d = np.where(use_b, d_b, d_a)
    lam = np.where(use_b, lam_b, lam_a)
    d_prime = np.where(use_b, d_prime_b, d_prime_a)
    dist_v = np.where(use_b, dist_b, dist_a)
    vertex = np.where(use_b[:, None], o_b, o_a)
    j_hat = (r[:, None] * r_hat + p_side[:, None] * p_hat) / d[:, None]
    i_hat = np.where(use_b[:, None], 1.0, -1.0) * (
        (r[:, None] * p_hat - p_side[:, None] * r_hat) / d[:, None]
    )
    beta = np.arctan2(p_side, r)

    # E and the direction ŝ from the nearest point of G to the target, region by region
    is_n, is_l, is_r = region == REGION_N, region == REGION_L, region == REGION_R
    beyond = is_n | is_l
    e_v = np.where(beyond, np.maximum(e, 0.0), e)
    sde = np.where(
        is_n, e_v, np.where(is_l, np.hypot(lam, e_v), np.where(is_r, np.hypot(r_prime, e), dist_v))
    )
    s_raw = np.where(
        is_n[:, None],
        n_hat,
        np.where(
            is_l[:, None],
            lam[:, None] * i_hat + e_v[:, None] * n_hat,
            np.where(is_r[:, None], r_prime[:, None] * r_hat + e[:, None] * n_hat, q - vertex),
        ),
    )
    kappa = np.where(
        is_n, np.maximum(r_prime, 0.0) / r, np.where(is_l, np.maximum(d_prime, 0.0) / d, 0.0)
    )
    return PlaneGeometry(
        r_hat=r_hat,
        n_hat=n_hat,
        p_hat=p_hat,
        r=r,
        e=e,
        e_v=e_v,
        r_prime=r_prime,
        region=region,
        sde=sde,
        dist=eta * r - sde,
        s_hat=unit(s_raw, n_hat),
        side=use_b.astype(np.int8),
        vertex=vertex,
        j_hat=j_hat,
        i_hat=i_hat,
        d=d,
        d_prime=d_prime,
        lam=lam,
        beta=beta,
        kappa=kappa,
    )


def to_plane_frame(v: ArrayLike, geom: PlaneGeometry) -> NDArray[np.float64]:
    """(n, 3) float64: (v_r, v_n, v_p) of world vectors v (n, 3) in each plane's frame."""
    v = as_float(v)
    return np.stack([dot(v, geom.r_hat), dot(v, geom.n_hat), dot(v, geom.p_hat)], axis=-1)


def valid_planes(planes: OcclusionPlanes) -> NDArray[np.bool_]:
    """(n,) bool: planes with finite data and a non-degenerate edge and frame.

    Planes valid by construction (perception's,
    :meth:`~aerial_vantage.perception.scene.OcclusionPlanes.trusted`) are not checked again,
    but for their origin."""
    if len(planes) == 0:
        return np.zeros(0, dtype=bool)
    if planes.validated:
        return np.full(len(planes), all_finite(planes.origin))
    vectors = (
        planes.edge_start,
        planes.edge_end,
        planes.r_hat,
        planes.n_hat,
        planes.p_hat,
        planes.far_start,
        planes.far_end,
    )
    ok = np.isfinite(np.concatenate(vectors, axis=1)).all(axis=1)
    edge = planes.edge_end - planes.edge_start
    ok &= dot(edge, edge) > TOL.length**2
    frames = np.stack([planes.r_hat, planes.n_hat, planes.p_hat], axis=1)  # (n, 3, 3)
    ok &= (np.abs(dot(frames, frames) - 1.0) < TOL.unit_frame).all(axis=1)
    return ok & all_finite(planes.origin)


def shortest_distance_to_escape(
    planes: OcclusionPlanes, tracker: ArrayLike, target: ArrayLike, max_range: float
) -> float:
    """SDE: the shortest distance (m) from the target to any escape surface (section 5.5.2).

    The minimum over the planes' E and the range surface's D_max - |q - x|; NaN when the
    target position is unknown.
    """
    q = as_float(target)
    if q.shape != (3,) or not np.all(np.isfinite(q)):
        return float("nan")
    sde = max(max_range - float(np.linalg.norm(q - as_float(tracker))), 0.0)
    if len(planes):
        geom = plane_geometry(planes, q)
        finite = geom.sde[np.isfinite(geom.sde)]
        if finite.size:
            sde = min(sde, float(finite.min()))
    return sde
