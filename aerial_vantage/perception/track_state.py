"""One track's state (position, velocity and their covariance per axis) and what the tracks
(:mod:`.tracks`) and the detector's hidden target (:mod:`.detector`) compute on it: the
constant-velocity prediction with white acceleration, and the 6-dof distance and cost of two
states being one object."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True, eq=False)
class TrackState:
    """One track's state at a time: what :meth:`ObjectTracks.state` copies out, to be
    predicted on by itself (the hidden target as it was when another track was taken for
    it)."""

    position: NDArray[np.float64]
    """(3,) float64 (m)."""
    velocity: NDArray[np.float64]
    """(3,) float64 (m/s)."""
    covariance: NDArray[np.float64]
    """(2, 2) float64: the (position, velocity) covariance per axis."""
    time: float
    """(s)."""

    def predicted(self, time: float, accel_sigma: float) -> TrackState:
        """The state at ``time`` (s): constant velocity, white acceleration ``accel_sigma``
        (m/s^2), as the tracks predict."""
        dt = max(float(time) - self.time, 0.0)
        f, q = transition(dt, accel_sigma)
        return TrackState(
            self.position + dt * self.velocity, self.velocity, f @ self.covariance @ f.T + q,
            float(time),
        )  # fmt: skip


def motion_d2(a: TrackState, b: TrackState) -> float:
    """Squared Mahalanobis distance (6 dof) between two states (position, velocity) of one
    time, on the sum of their covariances: whether they can be one object."""
    s = a.covariance + b.covariance
    e = np.stack([a.position - b.position, a.velocity - b.velocity], axis=0)  # (2, 3)
    return float(np.einsum("ia,ij,ja->", e, np.linalg.inv(s), e))


def motion_cost(a: TrackState, b: TrackState) -> float:
    """Twice the negative log-likelihood (up to a constant) of two states of one time being
    one object: :func:`motion_d2` plus the log-determinant of the 6-dof covariance. Of two
    states, the one with the lower cost is the likelier to be ``b``'s object: a vaguer state
    fits a distant prediction more easily, and pays for it in the determinant (the tracks'
    assignment cost, d^2 + 3 ln S, in 6 dof)."""
    s = a.covariance + b.covariance
    return motion_d2(a, b) + 3.0 * float(np.log(np.linalg.det(s)))


def transition(dt: float, accel_sigma: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The constant-velocity model's (2, 2) transition F and process noise Q (white
    acceleration ``accel_sigma``) over ``dt`` (s), per axis."""
    f = np.array([[1.0, dt], [0.0, 1.0]])
    q = accel_sigma**2 * np.array([[dt**3 / 3.0, dt**2 / 2.0], [dt**2 / 2.0, dt]])
    return f, q
