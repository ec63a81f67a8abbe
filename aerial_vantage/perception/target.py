"""The target estimate from the laser alone (thesis 3.1.2 and 3.8).

Section 3.1.2 extrapolates the target's heading from its recent positions: "the two previous
positions can be used together with the current position to fit a quadratic trajectory".
Section 3.8 handles missed detections by keeping the target "for a fixed number of steps
before declaring the target lost".

Symbols: x'(t) the target position, v'(t) its velocity, sigma the velocity uncertainty.

* Position: the centroid of this scan's target hits (the laser's segmentation,
  ``scan.target_mask``); the hits lie on the side of the target facing the sensor, so the
  centroid is biased towards the tracker by up to the target's radius.
* Velocity (section 3.1.2): with three detections, the derivative at the latest time of the
  quadratic through them; with two, the finite difference; with one, zero.
* Uncertainty: the velocity is linear in the positions, v' = sum_k w_k x'_k, with weights
  w_k fixed by the detection times. With independent position noise of standard deviation
  sigma_p per axis (``target_position_sigma``), the velocity's standard deviation per axis
  is ``sigma = sigma_p * sqrt(sum_k w_k^2)`` -- e.g. ``sqrt(6.5) sigma_p / dt`` for three
  evenly spaced detections, ``sqrt(2) sigma_p / dt`` for two; ``inf`` with one.
* Hold (section 3.8): after a miss the estimate keeps the last position and velocity and
  stays ``tracked`` for ``target_hold_steps`` missed updates; then the target is lost, the
  history is dropped and the velocity becomes unknown.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np
from numpy.polynomial import polynomial
from numpy.typing import NDArray

from aerial_vantage.perception.config import DEFAULT_CONFIG, PerceptionConfig
from aerial_vantage.perception.scene import TargetEstimate
from aerial_vantage.sensing.scan import RangeScan


def target_centroid(scan: RangeScan) -> NDArray[np.float64] | None:
    """Centroid (3,) of the scan's target hits (m), or None if the target was not hit."""
    idx = np.asarray(scan.target_mask, dtype=bool).ravel().nonzero()[0]
    h, w = scan.shape
    r = np.asarray(scan.ranges, dtype=np.float64).ravel().take(idx)
    finite = np.isfinite(r)
    if np.count_nonzero(finite) < idx.size:
        idx, r = idx[finite], r[finite]
    if idx.size == 0:
        return None
    d = np.asarray(scan.directions, dtype=np.float64).reshape(-1, 3).take(idx, axis=0)
    p = r[:, None] * d
    p += np.asarray(scan.origins, dtype=np.float64).take(idx % w, axis=0)
    # The mean as np.mean computes it (the sum down the rows, then one division), without
    # its overhead.
    x = np.add.reduce(p, axis=0)
    x /= idx.size
    return x


def velocity_weights(times: NDArray[np.float64]) -> NDArray[np.float64]:
    """Weights w_k with v'(t_latest) = sum_k w_k x'_k (section 3.1.2).

    The derivative at the latest time of the polynomial of degree ``min(n - 1, 2)``
    through the positions (least squares for n > 3) -- for three times the quadratic
    through them, for two the finite difference.

    Parameters
    ----------
    times : (n,) float64
        Strictly increasing detection times (s), n >= 1.

    Returns
    -------
    (n,) float64
        Weights (1/s); zeros for n = 1.
    """
    t = np.asarray(times, dtype=np.float64)
    if t.ndim != 1 or t.size == 0:
        raise ValueError(
            f"velocity_weights: times must be a non-empty (n,) array, got shape {t.shape}"
        )
    if np.any(np.diff(t) <= 0) or not np.all(np.isfinite(t)):
        raise ValueError("velocity_weights: times must be finite and strictly increasing")
    if t.size > 3:
        coef = polynomial.polyfit(t - t[-1], np.eye(t.size), 2)
        return coef[1]
    return _lagrange_weights([float(x) for x in t])


def _lagrange_weights(times: list[float]) -> NDArray[np.float64]:
    """:func:`velocity_weights` for n <= 3 times (finite, strictly increasing, not checked).

    The polynomial of degree n - 1 through the positions: its derivative at the latest time
    is sum_k L_k'(0) x'_k, with L_k the Lagrange basis on the nodes tau = t - t_latest
    (closed form; a linear solve costs far more for three points).
    """
    n = len(times)
    if n == 1:
        return np.zeros(1)
    t_latest = times[-1]
    if n == 2:
        g = 1.0 / (t_latest - times[0])
        return np.array([-g, g])
    a, b = times[0] - t_latest, times[1] - t_latest  # tau[2] = 0
    return np.array([-b / ((a - b) * a), -a / ((b - a) * b), -1.0 / a - 1.0 / b])


def quadratic_velocity(
    times: NDArray[np.float64], positions: NDArray[np.float64], position_sigma: float
) -> tuple[NDArray[np.float64], float]:
    """Velocity at the latest time from recent positions, and its uncertainty (section 3.1.2).

    Parameters
    ----------
    times : (n,) float64
        Strictly increasing times (s).
    positions : (n, 3) float64
        Positions x' (m).
    position_sigma : float
        Position noise sigma_p (m, per axis).

    Returns
    -------
    velocity : (3,) float64
        v' (m/s).
    sigma : float
        Standard deviation per axis (m/s): ``sigma_p * sqrt(sum w_k^2)``; ``inf`` for n = 1.
    """
    p = np.asarray(positions, dtype=np.float64)
    w = velocity_weights(times)
    if p.shape != (w.size, 3):
        raise ValueError(
            f"quadratic_velocity: positions must have shape ({w.size}, 3), got {p.shape}"
        )
    return _weighted_velocity(w, p, position_sigma)


def _weighted_velocity(
    w: NDArray[np.float64], positions: NDArray[np.float64], position_sigma: float
) -> tuple[NDArray[np.float64], float]:
    """:func:`quadratic_velocity` from the weights ``w`` (n,) of :func:`velocity_weights`
    and the positions (n, 3), not checked."""
    if w.size == 1:
        return np.zeros(3), float("inf")
    w2 = (w * w).tolist()
    return w @ positions, position_sigma * math.sqrt(sum(w2[1:], w2[0]))


class TargetTracker:
    """Stateful target estimator: centroid, quadratic-fit velocity, hold before loss.

    Parameters
    ----------
    config : PerceptionConfig
        ``target_hold_steps`` and ``target_position_sigma``.
    """

    def __init__(self, config: PerceptionConfig = DEFAULT_CONFIG) -> None:
        self.config = config
        self._history: deque[tuple[float, NDArray[np.float64]]] = deque(maxlen=3)
        self._last_seen: NDArray[np.float64] | None = None
        self._velocity = np.zeros(3)
        self._sigma = float("inf")
        self._missed = 0
        self._last_time: float | None = None

    def reset(self) -> None:
        """Forget the target (a new episode)."""
        self._history.clear()
        self._last_seen = None
        self._velocity = np.zeros(3)
        self._sigma = float("inf")
        self._missed = 0
        self._last_time = None

    def update(self, scan: RangeScan, time: float) -> TargetEstimate:
        """Fold in one scan taken at ``time`` (s, non-decreasing; a scan at the time of the
        previous one replaces its detection)."""
        time = float(time)
        if not math.isfinite(time):
            raise ValueError(f"TargetTracker.update: time must be finite, got {time!r}")
        if self._last_time is not None and time < self._last_time:
            raise ValueError(
                f"TargetTracker.update: time must not decrease, got {time} after {self._last_time}"
            )
        self._last_time = time
        x = target_centroid(scan)
        if x is not None:
            if self._history and self._history[-1][0] == time:
                # A second look at the same instant replaces the first.
                self._history.pop()
            self._history.append((time, x))
            self._last_seen = x
            self._missed = 0
            # quadratic_velocity on the history, whose times are finite and strictly
            # increasing by construction: no checks.
            self._velocity, self._sigma = _weighted_velocity(
                _lagrange_weights([h[0] for h in self._history]),
                np.array([h[1] for h in self._history]),
                self.config.target_position_sigma,
            )
            return TargetEstimate(
                True, True, x.copy(), self._velocity.copy(), self._sigma, 0, x.copy()
            )
        if self._last_seen is None:
            return TargetEstimate.unknown()
        self._missed += 1
        tracked = self._missed <= self.config.target_hold_steps
        if not tracked:
            # Lost: old positions would give a meaningless velocity on re-detection.
            self._history.clear()
            self._velocity = np.zeros(3)
            self._sigma = float("inf")
        last = self._last_seen.copy()
        return TargetEstimate(
            False, tracked, last, self._velocity.copy(), self._sigma, self._missed, last.copy()
        )
