"""Eqs. 3.6-3.11 as printed, in the plane frame of each occlusion gap (thesis section 3.4.1):
the reference that :func:`~aerial_vantage.tracking.planar.occlusion.occlusion_risk` is
tested against.

:func:`~aerial_vantage.tracking.planar.occlusion.occlusion_risk` computes the same
quantities in the world frame, V_eff as v · w - v_e' with w = r̂ + (r'/r) n̂, which sums
eq. 3.6's v_n r'/r + v_r - v_e' in another order (it agrees with :func:`effective_velocity`
to ~1e-12, ``tests/tracking/planar/test_reference.py``); the bundled worlds' reference
trajectories were recorded with that order, so it stays. These functions are the equations
a reader holds beside the thesis.

Symbols as in :mod:`aerial_vantage.tracking.planar.occlusion`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray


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
