"""A constant-velocity Kalman filter of the target from the laser alone.

This is this project's estimator, not the thesis': the thesis (sec. 3.1.2) fits a quadratic
through the last three target positions, which :mod:`~aerial_vantage.perception.target`
keeps as the default (``PerceptionConfig.target_filter = "centroid"``). Here, with
``target_filter = "kalman"``, the same scan rays feed a textbook linear Kalman filter
(Bar-Shalom, Li & Kirubarajan, *Estimation with Applications to Tracking and Navigation*,
2001, sec. 6.3: the discrete white-noise acceleration model).

Its measurement, noise and motion models are also those of the IMM of
:mod:`~aerial_vantage.perception.target_imm` (``target_filter = "imm"``).

Symbols: state x = (x', v') (6,) -- the target position (m) and velocity (m/s), world frame;
P (6, 6) its covariance; F the motion model over dt; Q the process noise; z (3,) the measured
position; H = [I 0] the measurement matrix; R (3, 3) the measurement noise; K the gain.

* Measurement (:func:`corrected_centroid`): the centroid c of the scan's target hits, pushed
  away from the sensor along the line of sight u = (c - o) / |c - o| by the depth offset
  ``b = target_depth_fraction * target_radius``: ``z = c + b u``. The hits lie on the
  target's near side; for a sphere of radius a sampled by parallel rays uniformly over its
  silhouette, the hits' mean depth in front of the centre is ``a E[sqrt(1 - rho^2)] = 2a/3``
  (rho^2 uniform on [0, 1]), hence the default fraction 2/3.
* Measurement noise (:func:`measurement_noise`): along the line of sight, the range noise
  and the hits' depth spread on the sphere (variance a^2/18) averaged over the n hits; across
  it, where on the silhouette (a disc, variance a^2/4 per axis) and the ray grid (spacing
  r delta, variance (r delta)^2/12) the n hits fell; plus a floor
  ``target_position_sigma^2`` on every axis for what the sphere does not model (the rotor).
* Prediction (:func:`predict`): ``x <- F x``, ``P <- F P F^T + Q`` with
  ``F = [[I, dt I], [0, I]]`` and the piecewise-constant white acceleration of standard
  deviation sigma_a (``target_accel_sigma``, m/s^2):
  ``Q = sigma_a^2 [[dt^4/4 I, dt^3/2 I], [dt^3/2 I, dt^2 I]]`` (eq. 6.3.2-4 of the book).
* Manoeuvres (optional, ``target_maneuver_accel_sigma`` > 0): if the normalised innovation
  squared ``y^T S^-1 y`` of the prediction exceeds ``target_maneuver_nis`` (a chi-square
  quantile), the step is predicted again with sigma_a = ``target_maneuver_accel_sigma``
  (the adjustable level of process noise, sec. 11.2 of the book).
* Update (:func:`update`): innovation ``y = z - H x``, ``S = H P H^T + R``,
  ``K = P H^T S^-1``, ``x <- x + K y``, ``P <- (I - K H) P (I - K H)^T + K R K^T`` (the
  Joseph form, symmetric and positive semi-definite whatever the rounding).
* Time: the sweep casts its columns over the control period, so the measurement is taken at
  the mean cast time of the target hits (``RangeScan.times``; at the scan's time instead if
  that mean is not after the last update, or is after the scan's time), and the estimate
  handed on is predicted from there to the scan's time.
* Missed scans: the estimate is the prediction from the last update to the current time,
  but no further than ``target_predict_horizon`` (s) past it; the target is lost after
  ``target_hold_steps`` missed scans (as for the centroid estimator, sec. 3.8), and the filter
  starts afresh on the next detection.
* Start: on the first detection (or the first after a loss), x' = z, v' = 0 with covariance
  ``blockdiag(R, target_initial_speed_sigma^2 I)``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from aerial_vantage.perception.config import DEFAULT_CONFIG, PerceptionConfig
from aerial_vantage.perception.scene import TargetEstimate
from aerial_vantage.sensing.scan import RangeScan

_I3 = np.eye(3)
_H = np.hstack([_I3, np.zeros((3, 3))])
"""H = [I 0]: the filter measures the position."""

SPHERE_DEPTH_FRACTION = 2.0 / 3.0
"""Mean depth of the hits on a sphere's visible side in front of its centre, over its radius
(parallel rays, uniform over the silhouette)."""


def motion_model(dt: float) -> NDArray[np.float64]:
    """F (6, 6): constant velocity over ``dt`` (s), ``x' <- x' + dt v'``."""
    F = np.eye(6)
    F[:3, 3:] = dt * _I3
    return F


def process_noise(dt: float, accel_sigma: float) -> NDArray[np.float64]:
    """Q (6, 6) of a piecewise-constant white acceleration of standard deviation
    ``accel_sigma`` (m/s^2) over ``dt`` (s): ``sigma_a^2 G G^T`` with
    ``G = (dt^2/2 I, dt I)``."""
    G = np.vstack([0.5 * dt * dt * _I3, dt * _I3])
    return accel_sigma * accel_sigma * (G @ G.T)


def predict(
    x: NDArray[np.float64], P: NDArray[np.float64], dt: float, accel_sigma: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The prediction step: ``F x`` (6,) and ``F P F^T + Q`` (6, 6) over ``dt`` >= 0 (s)."""
    F = motion_model(dt)
    return F @ x, F @ P @ F.T + process_noise(dt, accel_sigma)


def update(
    x: NDArray[np.float64],
    P: NDArray[np.float64],
    z: NDArray[np.float64],
    R: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The measurement update with position ``z`` (3,) of covariance ``R`` (3, 3): the
    posterior mean (6,) and covariance (6, 6), in Joseph form."""
    y = z - _H @ x
    S = _H @ P @ _H.T + R
    K = np.linalg.solve(S, _H @ P).T  # P H^T S^-1, S and P symmetric
    IKH = np.eye(6) - K @ _H
    P_new = IKH @ P @ IKH.T + K @ R @ K.T
    return x + K @ y, 0.5 * (P_new + P_new.T)


def corrected_centroid(
    points: NDArray[np.float64], origins: NDArray[np.float64], depth_offset: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The centroid of the target hits pushed ``depth_offset`` (m) away from the sensor.

    Parameters
    ----------
    points : (n, 3) float64
        The target hits (m), n >= 1.
    origins : (n, 3) float64
        The sensor position each was seen from (m).
    depth_offset : float
        b (m): how far the target's centre lies behind the hits' centroid.

    Returns
    -------
    z : (3,) float64
        ``c + b u``.
    u : (3,) float64
        The line of sight u, unit, from the mean origin to the centroid c.
    """
    c = points.mean(axis=0)
    los = c - origins.mean(axis=0)
    dist = float(np.linalg.norm(los))
    if not dist > 0:
        return c, np.array([1.0, 0.0, 0.0])
    u = los / dist
    return c + depth_offset * u, u


def measurement_noise(
    u: NDArray[np.float64],
    n: int,
    distance: float,
    pixel: float,
    config: PerceptionConfig,
) -> NDArray[np.float64]:
    """R (3, 3) of :func:`corrected_centroid` from ``n`` >= 1 hits at ``distance`` (m) along
    the unit line of sight ``u`` (3,), on a ray grid of step ``pixel`` (rad).

    ``R = s0^2 I + (sigma_b^2 + (sigma_r^2 + a^2/18)/n) u u^T
    + (a^2/4 + (r delta)^2/12)/n (I - u u^T)``, with s0 = ``target_position_sigma``,
    sigma_b = ``target_depth_sigma``, sigma_r = ``range_noise_sigma``, a = ``target_radius``,
    r = ``distance``, delta = ``pixel``.
    """
    a, s0 = config.target_radius, config.target_position_sigma
    along = config.target_depth_sigma**2 + (config.range_noise_sigma**2 + a * a / 18.0) / n
    across = (a * a / 4.0 + (distance * pixel) ** 2 / 12.0) / n
    uu = np.outer(u, u)
    return s0 * s0 * _I3 + along * uu + across * (_I3 - uu)


def target_hits(
    scan: RangeScan,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """The scan's target hits (n, 3) and the sensor positions they were cast from (n, 3),
    (m), and their cast times (n,) (s); n = 0 if the target was not hit (finite ranges
    only)."""
    h, w = scan.shape
    idx = np.asarray(scan.target_mask, dtype=bool).ravel().nonzero()[0]
    r = np.asarray(scan.ranges, dtype=np.float64).ravel()[idx]
    keep = np.isfinite(r)
    idx, r = idx[keep], r[keep]
    d = np.asarray(scan.directions, dtype=np.float64).reshape(-1, 3)[idx]
    if not w:
        return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0)
    o = np.asarray(scan.origins, dtype=np.float64)[idx % w]
    return o + r[:, None] * d, o, np.asarray(scan.times, dtype=np.float64)[idx % w]


def _pixel(scan: RangeScan) -> float:
    """The scan's angular grid step (rad), by the rule of ``pipeline.pixel_angle`` (not
    imported from there: the pipeline imports this module)."""
    steps = [
        float(a[-1] - a[0]) / (len(a) - 1) for a in (scan.elevations, scan.azimuths) if len(a) > 1
    ]
    return max(steps) if steps else math.radians(1.0)


class KalmanTargetFilter:
    """Stateful target estimator: a constant-velocity Kalman filter on the bias-corrected
    centroid of the target hits (the module docstring gives the equations).

    The same interface as :class:`~aerial_vantage.perception.target.TargetTracker`.

    Parameters
    ----------
    config : PerceptionConfig
        ``target_accel_sigma``, ``target_predict_horizon``, ``target_hold_steps``,
        ``target_radius``, ``target_depth_fraction``, ``target_position_sigma``,
        ``range_noise_sigma``, ``target_initial_speed_sigma``.
    """

    def __init__(self, config: PerceptionConfig = DEFAULT_CONFIG) -> None:
        self.config = config
        self.reset()

    def reset(self) -> None:
        """Forget the target (a new episode)."""
        self._x: NDArray[np.float64] | None = None
        self._P = np.zeros((6, 6))
        self._t_update = 0.0
        self._missed = 0
        self._last_time: float | None = None
        self._innovation: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None

    @property
    def innovation(self) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
        """The last update's innovation y = z - H x (3,) (m) and its covariance
        S = H P H^T + R (3, 3) (m^2), or None if the last scan brought no update to an
        existing track. For a consistent filter the normalised innovation squared
        ``y^T S^-1 y`` averages 3 (a chi-square with 3 degrees of freedom)."""
        if self._innovation is None:
            return None
        return self._innovation[0].copy(), self._innovation[1].copy()

    @property
    def state(self) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
        """The posterior (x (6,), P (6, 6)) of the last update, or None before the first."""
        return None if self._x is None else (self._x.copy(), self._P.copy())

    def update(self, scan: RangeScan, time: float) -> TargetEstimate:
        """Fold in one scan taken at ``time`` (s, non-decreasing)."""
        time = float(time)
        if not math.isfinite(time):
            raise ValueError(f"KalmanTargetFilter.update: time must be finite, got {time!r}")
        if self._last_time is not None and time < self._last_time:
            raise ValueError(
                f"KalmanTargetFilter.update: time must not decrease, got {time} after "
                f"{self._last_time}"
            )
        self._last_time = time
        config = self.config
        points, origins, times = target_hits(scan)
        self._innovation = None
        if len(points):
            t_z = float(times.mean())
            if not (self._x is None or self._t_update < t_z) or not t_z <= time:
                t_z = time
            z, u = corrected_centroid(
                points, origins, config.target_depth_fraction * config.target_radius
            )
            distance = float(np.linalg.norm(points.mean(axis=0) - origins.mean(axis=0)))
            R = measurement_noise(u, len(points), distance, _pixel(scan), config)
            if self._x is None:
                self._start(z, R)
            else:
                self._innovation = self._correct(z, R, t_z - self._t_update)
            self._t_update, self._missed = t_z, 0
            x, P = self._predicted(time - t_z)
            return self._estimate(True, True, x, P, 0)
        if self._x is None:
            return TargetEstimate.unknown()
        self._missed += 1
        tracked = self._missed <= config.target_hold_steps
        x, P = self._predicted(min(time - self._t_update, config.target_predict_horizon))
        estimate = self._estimate(False, tracked, x, P, self._missed)
        if not tracked:
            # Lost: the next detection starts a new track.
            self._x = None
            return TargetEstimate(
                False,
                False,
                estimate.position,
                np.zeros(3),
                float("inf"),
                self._missed,
                estimate.last_seen_position,
            )
        return estimate

    def _start(self, z: NDArray[np.float64], R: NDArray[np.float64]) -> None:
        """Start a track on the measurement ``z`` (3,) of covariance ``R`` (3, 3): x' = z,
        v' = 0, P = blockdiag(R, target_initial_speed_sigma^2 I)."""
        P = np.zeros((6, 6))
        P[:3, :3] = R
        P[3:, 3:] = self.config.target_initial_speed_sigma**2 * _I3
        self._x, self._P = np.concatenate([z, np.zeros(3)]), P

    def _correct(
        self, z: NDArray[np.float64], R: NDArray[np.float64], dt: float
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Predict the track ``dt`` (s) on and update it with ``z`` (3,) of covariance ``R``
        (3, 3), the manoeuvre's process noise if the innovation calls for it; the innovation
        y (3,) and its covariance S (3, 3)."""
        assert self._x is not None
        config = self.config
        x, P = predict(self._x, self._P, dt, config.target_accel_sigma)
        y, S = z - _H @ x, _H @ P @ _H.T + R
        if (
            config.target_maneuver_accel_sigma > 0
            and float(y @ np.linalg.solve(S, y)) > config.target_maneuver_nis
        ):
            # A manoeuvre: the same prediction with its larger process noise.
            x, P = predict(self._x, self._P, dt, config.target_maneuver_accel_sigma)
            S = _H @ P @ _H.T + R
        self._x, self._P = update(x, P, z, R)
        return y, S

    def _predicted(self, dt: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The track predicted ``dt`` (s) past its last update: mean (6,), covariance (6, 6)."""
        assert self._x is not None
        return predict(self._x, self._P, dt, self.config.target_accel_sigma)

    def _estimate(
        self,
        detected: bool,
        tracked: bool,
        x: NDArray[np.float64],
        P: NDArray[np.float64],
        missed: int,
    ) -> TargetEstimate:
        assert self._x is not None
        # The scalar per-axis velocity sigma of TargetEstimate: the RMS of the three axes.
        sigma = math.sqrt(max(float(np.trace(P[3:, 3:])) / 3.0, 0.0))
        return TargetEstimate(
            detected,
            tracked,
            x[:3].copy(),
            x[3:].copy(),
            sigma,
            missed,
            self._x[:3].copy(),
            covariance=P.copy(),
        )
