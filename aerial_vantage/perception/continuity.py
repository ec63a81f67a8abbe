"""Does a surface run on across a range jump? The geometry of test 2 of
:mod:`~aerial_vantage.perception.discontinuities` (after thesis 3.8 and 5.5.2).

A range jump between the neighbouring rays N and F is an occluding edge only if the
surfaces on either side do not continue into each other. Each surface is the line through
two of its points -- N' -> N on the near side, F' -> F on the far side -- and is extended:

* :func:`line_ray_range` -- where the extended line meets a ray (the near surface landing on
  the far ray near r_f, or the far surface on the near ray near r_n: a slanted surface seen
  at a grazing angle, or the ground running on behind a wall's shadow);
* :func:`surfaces_meet_between` -- whether the two lines meet between the rays of N and F (a
  concave corner: a building's foot on the ground, seen obliquely).

Both are the closest points of two lines p = P + t u and q = Q + s v: with w_0 = P - Q,
a = u.u, b = u.v, c = v.v, d = u.w_0, e = v.w_0 and den = a c - b^2,

    t = (b e - c d) / den,    s = (a e - b d) / den,

no solution when den <= TOL.parallel * a c (parallel lines).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from aerial_vantage.numerics import TOL, dot, norm


def line_ray_range(
    p_prev: NDArray[np.float64],
    p_near: NDArray[np.float64],
    origin: NDArray[np.float64],
    direction: NDArray[np.float64],
) -> NDArray[np.float64]:
    """Range along a ray at which the line p_prev -> p_near, extended past p_near, meets it.

    The two lines' closest approach (they are coplanar for rays of one column and nearly so
    for neighbouring columns).

    Parameters
    ----------
    p_prev, p_near : (m, 3) float64
        Two points of the near surface, N' and N (m).
    origin : (m, 3) float64
        Ray origins (m).
    direction : (m, 3) float64
        Unit ray directions.

    Returns
    -------
    (m,) float64
        The range s (m), ``inf`` where the extended line does not reach the ray in front of
        the origin (parallel, or meeting it only behind N or behind the origin).
    """
    p_prev = np.asarray(p_prev, dtype=np.float64)
    p_near = np.asarray(p_near, dtype=np.float64)
    origin = np.asarray(origin, dtype=np.float64)
    direction = np.asarray(direction, dtype=np.float64)
    for name, x in (
        ("p_prev", p_prev),
        ("p_near", p_near),
        ("origin", origin),
        ("direction", direction),
    ):
        if x.ndim != 2 or x.shape[1] != 3 or x.shape[0] != p_near.shape[0]:
            raise ValueError(f"line_ray_range: {name} must have shape (m, 3), got {x.shape}")
    with np.errstate(divide="ignore", invalid="ignore"):
        return ray_landing(p_prev, p_near, origin, direction)


def ray_landing(
    p_prev: NDArray[np.float64],
    p_near: NDArray[np.float64],
    origin: NDArray[np.float64],
    direction: NDArray[np.float64],
) -> NDArray[np.float64]:
    """:func:`line_ray_range` on arrays already checked, or on stacks (..., m, 3) of them
    (giving (..., m)); call it under ``np.errstate(divide="ignore", invalid="ignore")``.

    The closest points of the module docstring with the line P + t u, P = N, u = N - N', and
    the ray Q + s v, Q = the ray's origin, v its unit direction (c = 1)."""
    u = p_near - p_prev
    w0 = p_near - origin
    a = dot(u, u)
    b = dot(u, direction)
    d = dot(u, w0)
    e = dot(direction, w0)
    den = a - b * b
    ok = den > TOL.parallel * np.maximum(a, TOL.tiny)
    # Where not ``ok`` (parallel) the quotients are meaningless, or inf or NaN: masked out.
    t = b * e
    t -= d
    t /= den
    s = a * e
    s -= b * d
    s /= den
    ok &= t >= 0.0
    ok &= s > 0.0
    np.logical_not(ok, out=ok)
    np.putmask(s, ok, np.inf)
    return s


def surfaces_meet_between(
    p_outer: NDArray[np.float64],
    p_inner: NDArray[np.float64],
    origin: NDArray[np.float64],
    d_inner: NDArray[np.float64],
    tol: NDArray[np.float64],
) -> NDArray[np.bool_]:
    """Whether the near surface N' -> N, extended past N, and the far surface F' -> F,
    extended back past F, meet between the rays of N and F: a concave corner (a building's
    foot on the ground seen obliquely), not an occlusion.

    Parameters
    ----------
    p_outer : (2, m, 3) float64
        N' and F' (m).
    p_inner : (2, m, 3) float64
        N and F (m).
    origin : (m, 3) float64
        Ray origin of N (m).
    d_inner : (2, m, 3) float64
        Unit directions of the rays of N and F.
    tol : (m,) float64
        Largest gap (m) between the two lines that still counts as meeting.

    Returns
    -------
    (m,) bool
    """
    n, f = p_inner
    # The lines p = N + t u and q = F + s v, extended beyond N and F (t, s >= 0).
    u = n - p_outer[0]
    v = f - p_outer[1]
    w0 = n - f
    a, b, c = dot(u, u), dot(u, v), dot(v, v)
    d, e = dot(u, w0), dot(v, w0)
    ac = a * c
    den = ac - b * b
    ok = den > TOL.parallel * np.maximum(ac, TOL.tiny)
    safe = np.where(ok, den, 1.0)
    t = b * e
    t -= c * d
    t /= safe
    s = a * e
    s -= b * d
    s /= safe
    p = n + t[:, None] * u
    q = f + s[:, None] * v
    gap = norm(p - q)
    # The meeting point x lies in the wedge between the two rays: x = alpha d_n + beta d_f
    # (plus an out-of-plane part) with alpha, beta >= 0, i.e. x.d_n - cos x.d_f and
    # x.d_f - cos x.d_n are both >= 0, cos = d_n.d_f.
    d_n, d_f = d_inner
    x = 0.5 * (p + q) - origin
    cos = dot(d_n, d_f)
    x_n, x_f = dot(x, d_n), dot(x, d_f)
    meet = x_n - cos * x_f >= 0
    meet &= x_f - cos * x_n >= 0
    meet &= t >= 0
    meet &= s >= 0
    meet &= ok
    meet &= gap <= tol
    return meet
