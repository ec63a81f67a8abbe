"""Own-pose noise: the position the tracker is told, against the one it flies.

The laser casts from the true pose, so the scene seen and the pose believed disagree as on a
real vehicle. The error of control step k, per axis (``[tracker] odometry_sigma`` σ,
``odometry_drift`` δ, control period Δt)::

    b_0 = 0,    b_k = b_{k-1} + δ √Δt ξ_k       (random walk: std δ √t after t seconds)
    e_k = b_k + σ η_k                            (white noise on top)

with ξ_k, η_k independent standard normal 3-vectors. Its generator is the fourth child of the
simulation's seed (``SeedSequence(seed, spawn_key=(3,))``): the laser, target and movers keep
their streams, and with σ = δ = 0 nothing is drawn and the told position is the true one, bit
for bit.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from aerial_vantage.config import TrackerConfig

SEED_CHILD = 3
"""Position of the odometry's stream among the children of the simulation's seed."""


class OdometryNoise:
    """The error model of the module docstring, one control step per :meth:`told`.

    Parameters
    ----------
    sigma : float
        White noise σ (m) per axis.
    drift : float
        Random-walk rate δ (m/s): std δ √t (m) per axis after t seconds.
    dt : float
        Control period Δt (s).
    rng : numpy.random.Generator
        The noise's generator.
    """

    def __init__(self, sigma: float, drift: float, dt: float, rng: np.random.Generator) -> None:
        if sigma < 0 or drift < 0 or dt <= 0:
            raise ValueError(
                f"OdometryNoise: need sigma, drift >= 0, dt > 0; got {sigma, drift, dt}"
            )
        self.sigma, self.drift, self.dt = float(sigma), float(drift), float(dt)
        self.rng = rng
        self.bias = np.zeros(3)
        """b_k (m): the drift so far."""

    @classmethod
    def for_episode(cls, tracker: TrackerConfig, dt: float, seed: int) -> OdometryNoise:
        """The noise of ``tracker``'s ``odometry_sigma`` / ``odometry_drift``, seeded from the
        simulation's ``seed`` (child :data:`SEED_CHILD`)."""
        rng = np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(SEED_CHILD,)))
        return cls(tracker.odometry_sigma, tracker.odometry_drift, dt, rng)

    @property
    def active(self) -> bool:
        return self.sigma > 0 or self.drift > 0

    def told(self, position: NDArray[np.float64]) -> NDArray[np.float64]:
        """The position (3,) (m) the tracker is told this control step for the true
        ``position``: the true one itself when there is no noise."""
        if not self.active:
            return position
        if self.drift > 0:
            self.bias = self.bias + self.drift * math.sqrt(self.dt) * self.rng.standard_normal(3)
        error = self.bias
        if self.sigma > 0:
            error = error + self.sigma * self.rng.standard_normal(3)
        return np.asarray(position, dtype=np.float64) + error
