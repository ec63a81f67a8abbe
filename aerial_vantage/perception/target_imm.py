"""An interacting multiple model (IMM) filter of the target: a quiet and a manoeuvring
constant-velocity model, mixed by a Markov chain.

This is this project's estimator, not the thesis' (which fits a quadratic through the last
three positions, sec. 3.1.2). It is the IMM of Bar-Shalom, Li & Kirubarajan, *Estimation
with Applications to Tracking and Navigation* (2001), sec. 11.6.6, on the measurement and
the two motion models of :mod:`~aerial_vantage.perception.target_filter`:

* model 0, *quiet*: the white acceleration of standard deviation ``target_accel_sigma``
  (straight flight); model 1, *manoeuvre*: ``target_maneuver_accel_sigma`` (a corner, a
  random walk's turns). Both have the state x = (x', v') (6,) and the same F, H and R.
* The mode is a continuous-time Markov chain: mode j lasts ``tau_j`` on average
  (``target_imm_quiet_time``, ``target_imm_maneuver_time``, s), so over dt it stays with
  ``p_jj = exp(-dt / tau_j)`` and switches with ``1 - p_jj``.
* One cycle over dt, with the mode probabilities mu (2,) of the last update:
  the predicted mode probabilities ``c_j = sum_i p_ij mu_i``; the mixing weights
  ``mu_i|j = p_ij mu_i / c_j``; each model's mixed start ``x0_j = sum_i mu_i|j x_i``,
  ``P0_j = sum_i mu_i|j (P_i + (x_i - x0_j)(x_i - x0_j)^T)`` (eq. 11.6.6-9/10); each model
  predicted and updated by its own Kalman filter; the likelihood of its innovation,
  ``L_j = N(y_j; 0, S_j)``; ``mu_j = L_j c_j / sum_k L_k c_k`` (eq. 11.6.6-15).
* The estimate handed on is the moment-matched mixture ``x = sum_j mu_j x_j``,
  ``P = sum_j mu_j (P_j + (x_j - x)(x_j - x)^T)`` (eq. 11.6.6-17/18); a prediction past the
  last update (to the scan's time, through missed scans) mixes and predicts the models the
  same way and combines them with c.

Against the single filter's switch of process noise on a large innovation
(:class:`~aerial_vantage.perception.target_filter.KalmanTargetFilter`), the IMM weighs both
models on every scan: it leaves the quiet model as soon as the innovations grow, and returns
to it as they shrink, with a covariance that says how sure it is of either.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from aerial_vantage.perception.config import DEFAULT_CONFIG, PerceptionConfig
from aerial_vantage.perception.target_filter import _H, KalmanTargetFilter, predict, update


def mode_transition(dt: float, sojourns: tuple[float, ...]) -> NDArray[np.float64]:
    """The Markov chain's transition matrix Pi (r, r) over ``dt`` >= 0 (s): mode j stays
    with ``exp(-dt / tau_j)`` (``sojourns`` tau_j > 0, s) and otherwise switches to one of
    the others, evenly. Rows sum to 1."""
    r = len(sojourns)
    stay = np.exp(-max(dt, 0.0) / np.asarray(sojourns, dtype=np.float64))
    if r == 1:
        return np.ones((1, 1))
    Pi = np.repeat(((1.0 - stay) / (r - 1))[:, None], r, axis=1)
    np.fill_diagonal(Pi, stay)
    return Pi


def mix(
    xs: NDArray[np.float64], Ps: NDArray[np.float64], weights: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The moment-matched Gaussian of the mixture of means ``xs`` (r, n), covariances ``Ps``
    (r, n, n) and ``weights`` (r,) (summing to 1): mean (n,), covariance (n, n)."""
    x = weights @ xs
    d = xs - x
    P = np.einsum("j,jab->ab", weights, Ps) + np.einsum("j,ja,jb->ab", weights, d, d)
    return x, 0.5 * (P + P.T)


def gaussian_log_likelihood(y: NDArray[np.float64], S: NDArray[np.float64]) -> float:
    """log N(y; 0, S) of an innovation ``y`` (k,) with covariance ``S`` (k, k)."""
    sign, logdet = np.linalg.slogdet(S)
    if sign <= 0:
        return -math.inf
    return -0.5 * (float(y @ np.linalg.solve(S, y)) + logdet + len(y) * math.log(2 * math.pi))


class ImmTargetFilter(KalmanTargetFilter):
    """Stateful target estimator: the IMM of a quiet and a manoeuvring constant-velocity
    filter (the module docstring gives the equations); the measurement, the timing, the
    missed scans and the loss as in :class:`KalmanTargetFilter`, whose interface it keeps.

    Parameters
    ----------
    config : PerceptionConfig
        As for :class:`KalmanTargetFilter`, and ``target_imm_quiet_time``,
        ``target_imm_maneuver_time``.
    """

    def __init__(self, config: PerceptionConfig = DEFAULT_CONFIG) -> None:
        self.sigmas = (config.target_accel_sigma, config.target_maneuver_accel_sigma)
        self.sojourns = (config.target_imm_quiet_time, config.target_imm_maneuver_time)
        super().__init__(config)

    def reset(self) -> None:
        super().reset()
        self._xs = np.zeros((2, 6))
        self._Ps = np.zeros((2, 6, 6))
        self._mu = self._stationary()

    def _stationary(self) -> NDArray[np.float64]:
        """The chain's stationary mode probabilities, tau_j / sum tau: the start's."""
        return np.asarray(self.sojourns, dtype=np.float64) / sum(self.sojourns)

    @property
    def mode_probabilities(self) -> NDArray[np.float64]:
        """mu (2,): the probabilities of the quiet and the manoeuvring model at the last
        update."""
        return self._mu.copy()

    def _start(self, z: NDArray[np.float64], R: NDArray[np.float64]) -> None:
        super()._start(z, R)
        assert self._x is not None
        self._xs[:] = self._x
        self._Ps[:] = self._P
        self._mu = self._stationary()

    def _mixed_prediction(
        self, dt: float
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Each model's mixed start predicted ``dt`` (s) on: means (2, 6), covariances
        (2, 6, 6), and the predicted mode probabilities c (2,)."""
        Pi = mode_transition(dt, self.sojourns)
        c = self._mu @ Pi
        xs, Ps = np.empty_like(self._xs), np.empty_like(self._Ps)
        for j, sigma in enumerate(self.sigmas):
            # mu_i|j; a mode of no probability (c_j = 0: dt = 0 and mu_j underflowed) starts
            # from the mixture of all
            w = Pi[:, j] * self._mu / c[j] if c[j] > 0 else self._mu
            x0, P0 = mix(self._xs, self._Ps, w)
            xs[j], Ps[j] = predict(x0, P0, dt, sigma)
        return xs, Ps, c

    def _correct(
        self, z: NDArray[np.float64], R: NDArray[np.float64], dt: float
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        xs, Ps, c = self._mixed_prediction(dt)
        log_l = np.empty(len(self.sigmas))
        for j in range(len(self.sigmas)):
            y, S = z - _H @ xs[j], _H @ Ps[j] @ _H.T + R
            log_l[j] = gaussian_log_likelihood(y, S)
            self._xs[j], self._Ps[j] = update(xs[j], Ps[j], z, R)
        if np.isfinite(log_l).any():
            w = c * np.exp(log_l - np.max(log_l))
            self._mu = w / w.sum()
        else:
            self._mu = c
        # the innovation of the combined prediction, for the consistency checks
        x_prior, P_prior = mix(xs, Ps, c)
        self._x, self._P = mix(self._xs, self._Ps, self._mu)
        return z - _H @ x_prior, _H @ P_prior @ _H.T + R

    def _predicted(self, dt: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        xs, Ps, c = self._mixed_prediction(dt)
        return mix(xs, Ps, c)
