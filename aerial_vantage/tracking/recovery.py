"""Local target recovery (thesis section 3.6.3, fig. 3.21), shared by every 3-D tracker.

While the target is tracked, the tracker remembers the plane it was most likely to escape
through (the tracker's dominant plane) and where the target was. Once the target is lost
(``scene.target.tracked`` is False) it runs the two-step strategy of section 3.6.3:

1. for a fixed number of steps, the recovery velocity of section 3.6.3,
   v = (r r̂ + r' n̂) / sqrt(r^2 + r'^2) V, towards the occlusion point O of the escape plane
   (a small r' means swinging does not help, so the tracker heads for O and the edge;
   a large r' means swinging about O uncovers the target);
2. then straight to the last seen position P, stopping there (the search ends: section
   3.6.3 stops the algorithm when the target is not found at P);
3. with ``search_time`` > 0 (this project's addition, not the thesis'), a search at P
   instead of stopping, for ``search_time`` seconds: the target is most likely where it would
   be had it kept its last estimated velocity v_T, capped at V (the thesis' V' <= V),
   P_hat(t) = P + v_T t for the t seconds since the loss; the occlusion plane now seen whose
   obstacle edge is nearest to P_hat hides it, and the recovery velocity of step 1 towards
   that plane's occlusion point, with r' = |O P_hat|, looks behind it (section 3.6.3's
   "eliminate the gap", applied to the gap the prediction points at). With no plane in sight
   the tracker flies towards P_hat. It then returns to P and hovers.

Before these, on every lost step (``fov_margin`` > 0 and an elevation band given; this
project's addition, not the thesis'): when the target's dead-reckoned position
P_hat = P + v_T min(t, t_dr), t_dr the swing's duration, lies outside the scanned
elevation band shrunk by ``fov_margin``, the target has left through a FoV surface rather
than behind a plane -- a gap no swing about an occlusion point uncovers. The tracker then
moves at V perpendicular to its line of sight to P_hat, in its vertical plane (along ∓ê of
the FoV action, :func:`band_recovery_velocity`), which turns the band's limit back past
P_hat: the FoV surface's "eliminate the gap" (sections 3.4.2, 3.6.3).

When the target is seen again the tracker returns to tracking. In 3-D the occlusion point O
is the point of the escape plane's obstacle edge B_e nearest to P (for a vertical corner
that is the occlusion vertex O_v).

Symbols
-------
O      occlusion point of the escape plane (nearest point of B_e to P), world frame
P      last seen position of the target
v_T    the target's last estimated velocity, its speed capped at V
P_hat  P + v_T t, the target's dead-reckoned position t seconds after the loss
r, r̂   distance and unit direction from the tracker to O
r'     distance O P
n̂      the escape plane's normal (towards the side that was visible): moving along it
       swings the plane about B_e and uncovers the region the target escaped into
V      speed bound

Symbols of this module: :func:`nearest_edge_plane`, :func:`recovery_velocity`,
:class:`TargetRecovery`, :class:`RecoveryAction`, and the phase names.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from aerial_vantage.numerics import TOL, all_finite, dot
from aerial_vantage.perception.scene import LocalScene, OcclusionPlanes
from aerial_vantage.tracking.terms import RecoveryTerms

PHASE_TRACK = "track"
PHASE_SWING = "swing"
"""Step 1: recovery velocity towards the escape plane's occlusion point."""
PHASE_LAST_SEEN = "last_seen"
"""Step 2: fly to the last seen position."""
PHASE_SEARCH = "search"
"""Step 3 (``search_time`` > 0): look behind the gap nearest to the dead-reckoned target."""
PHASE_BAND = "band"
"""Before the others: bring the dead-reckoned target back inside the elevation band."""
PHASE_STOPPED = "stopped"
"""At the last seen position without a target: hover (the search is over)."""
PHASE_UNKNOWN = "unknown"
"""Never seen: nothing to recover."""


def _edge_points(planes: OcclusionPlanes, point: NDArray[np.float64]) -> tuple[NDArray, NDArray]:
    """Nearest point of each plane's B_e segment to ``point``: (n, 3) points, (n,) distances."""
    a, b = planes.edge_start, planes.edge_end
    ab = b - a
    s = dot(point - a, ab) / np.maximum(dot(ab, ab), TOL.length**2)
    foot = a + np.clip(s, 0.0, 1.0)[:, None] * ab
    return foot, np.linalg.norm(point - foot, axis=1)


def nearest_edge_plane(planes: OcclusionPlanes, point: ArrayLike) -> int:
    """Index of the plane whose obstacle edge B_e is nearest to ``point`` (-1 if none).

    Used as the escape plane by trackers that do not rank planes themselves (servo).
    """
    q = np.asarray(point, dtype=np.float64)
    if len(planes) == 0 or q.shape != (3,) or not np.all(np.isfinite(q)):
        return -1
    _, dist = _edge_points(planes, q)
    dist = np.where(np.isfinite(dist), dist, np.inf)
    return int(np.argmin(dist)) if np.any(np.isfinite(dist)) else -1


def recovery_velocity(
    position: ArrayLike,
    occlusion_point: ArrayLike,
    normal: ArrayLike,
    r_prime: float,
    max_speed: float,
) -> NDArray[np.float64]:
    """The recovery velocity of section 3.6.3: v = (r r̂ + r' n̂) / sqrt(r^2 + r'^2) V.

    Parameters
    ----------
    position : (3,) float64
        Tracker position x (m).
    occlusion_point : (3,) float64
        O (m); r = |O - x|, r̂ = (O - x) / r.
    normal : (3,) float64
        n̂, the escape plane's unit normal towards its formerly visible side.
    r_prime : float
        r' = |O P| (m), >= 0.
    max_speed : float
        V (m/s).

    Returns
    -------
    (3,) float64
        Velocity of norm at most V (zero when x = O and r' = 0).
    """
    x = np.asarray(position, dtype=np.float64)
    o = np.asarray(occlusion_point, dtype=np.float64)
    n_hat = np.asarray(normal, dtype=np.float64)
    if x.shape != (3,) or o.shape != (3,) or n_hat.shape != (3,):
        raise ValueError("position, occlusion_point and normal must have shape (3,)")
    to_o = o - x
    r = float(np.linalg.norm(to_o))
    r_hat = to_o / r if r > TOL.length else np.zeros(3)
    rp = max(float(r_prime), 0.0)
    v = r * r_hat + rp * n_hat  # r r̂ + r' n̂
    norm = float(np.linalg.norm(v))
    return v / norm * max_speed if norm > TOL.length else np.zeros(3)


def band_recovery_velocity(
    position: ArrayLike,
    predicted: ArrayLike,
    elevation_min: float,
    elevation_max: float,
    margin: float,
    max_speed: float,
) -> NDArray[np.float64] | None:
    """The velocity that brings ``predicted`` back inside the elevation band, or None.

    With L the line of sight from the tracker x to P_hat, ε its elevation and
    ê = (ρ ẑ - r_z ĥ) / L its upward normal in the vertical plane (as in
    :func:`~aerial_vantage.tracking.vantage3d.surfaces.fov_action`, where moving along ê
    lowers ε): below ε_min + margin the tracker moves along -ê at V (down and away), above
    ε_max - margin along +ê (up and towards). Inside the shrunk band there is nothing to
    do (None), as there is for a limit at or beyond ±π/2.

    Parameters
    ----------
    position, predicted : (3,) float64
        Tracker x and the target's dead-reckoned position P_hat (m).
    elevation_min, elevation_max : float
        The scanned band (rad).
    margin : float
        How far inside the band (rad) P_hat has to be brought.
    max_speed : float
        V (m/s).
    """
    rel = np.asarray(predicted, dtype=np.float64) - np.asarray(position, dtype=np.float64)
    rx, ry, rz = rel.tolist()
    rho = float(np.hypot(rx, ry))
    length = float(np.hypot(rho, rz))
    if not np.isfinite(length) or length <= TOL.length:
        return None
    elevation = float(np.arctan2(rz, rho))
    if elevation_min > -np.pi / 2 and elevation < elevation_min + margin:
        sign = -1.0
    elif elevation_max < np.pi / 2 and elevation > elevation_max - margin:
        sign = 1.0
    else:
        return None
    h_hat = np.array([rx / rho, ry / rho, 0.0]) if rho > TOL.length else np.zeros(3)
    e_hat = (rho * np.array([0.0, 0.0, 1.0]) - rz * h_hat) / length
    return sign * max_speed * e_hat


@dataclass(frozen=True, eq=False)
class RecoveryAction:
    """One recovery decision: the velocity (3,) m/s and its terms (the phase among them)."""

    velocity: NDArray[np.float64]
    terms: RecoveryTerms

    @property
    def phase(self) -> str:
        """``PHASE_*`` of this step."""
        return self.terms.phase


class TargetRecovery:
    """The memory and the two-step recovery strategy of section 3.6.3.

    Parameters
    ----------
    max_speed : float
        V (m/s).
    steps : int
        Number of control steps of step 1 (swing towards O).
    arrive_radius : float
        Distance (m) at which the last seen position counts as reached.
    search_time : float
        Seconds of step 3 (the search) once P is reached; 0 hovers at P (section 3.6.3).
    elevation_limits : (float, float), optional
        The sensor's scanned elevation band (rad), for the band recovery.
    fov_margin : float
        How far inside the band (rad) the band recovery brings P_hat; 0 turns it off.
    """

    def __init__(
        self,
        max_speed: float,
        steps: int,
        arrive_radius: float = 0.5,
        search_time: float = 0.0,
        elevation_limits: tuple[float, float] | None = None,
        fov_margin: float = 0.0,
    ) -> None:
        self.max_speed = float(max_speed)
        self.steps = int(steps)
        self.arrive_radius = float(arrive_radius)
        self.search_time = float(search_time)
        self.elevation_limits = elevation_limits
        self.fov_margin = float(fov_margin)
        self.reset()

    def reset(self) -> None:
        """Forget the escape plane, the last seen position and the step count."""
        self.occlusion_point: NDArray[np.float64] | None = None
        self.normal: NDArray[np.float64] | None = None
        self.last_seen: NDArray[np.float64] | None = None
        self.last_velocity = np.zeros(3)
        self.lost_steps = 0
        self.lost_time = 0.0
        self.search_started: float | None = None

    def observe(self, scene: LocalScene, dominant: int) -> None:
        """Remember the escape plane ``dominant`` (index into ``scene.planes``, -1 = none).

        Called by the tracker on every step in which the target is tracked.
        """
        self.lost_steps = 0
        self.lost_time = 0.0
        self.search_started = None
        q = np.asarray(scene.target.position, dtype=np.float64)
        if not all_finite(q):
            return
        self.last_seen = q.copy()
        v = np.asarray(scene.target.velocity, dtype=np.float64)
        if v.shape == (3,) and all_finite(v):
            speed = float(np.linalg.norm(v))
            self.last_velocity = v * min(1.0, self.max_speed / speed) if speed > 0 else v.copy()
        else:
            self.last_velocity = np.zeros(3)
        planes = scene.planes
        if 0 <= dominant < len(planes):
            a, b = planes.edge_start[dominant], planes.edge_end[dominant]
            ab = b - a
            s = min(max(float((q - a) @ ab) / max(float(ab @ ab), TOL.length**2), 0.0), 1.0)
            foot = a + s * ab
            normal = planes.n_hat[dominant]
            if all_finite(foot) and all_finite(normal):
                self.occlusion_point = foot
                self.normal = normal / max(float(np.linalg.norm(normal)), TOL.length)
                return
        self.occlusion_point = None
        self.normal = None

    def act(self, scene: LocalScene, dt: float) -> RecoveryAction:
        """The recovery velocity for this step (call only while the target is not tracked)."""
        x = np.asarray(scene.tracker.position, dtype=np.float64)
        seen = np.asarray(scene.target.last_seen_position, dtype=np.float64)
        p = (
            self.last_seen
            if self.last_seen is not None
            else (seen if np.all(np.isfinite(seen)) else None)
        )
        step = self.lost_steps
        self.lost_steps += 1
        lost_time = self.lost_time
        self.lost_time += dt
        if p is None:
            return RecoveryAction(np.zeros(3), RecoveryTerms(PHASE_UNKNOWN, step))
        if self.elevation_limits is not None and self.fov_margin > 0:
            # dead-reckoned over at most the swing's duration
            predicted = p + self.last_velocity * min(lost_time, self.steps * dt)
            v_band = band_recovery_velocity(
                x, predicted, *self.elevation_limits, self.fov_margin, self.max_speed
            )
            if v_band is not None:
                return RecoveryAction(
                    v_band, RecoveryTerms(PHASE_BAND, step, predicted=predicted.copy())
                )
        if self.occlusion_point is not None and self.normal is not None and step < self.steps:
            r_prime = float(np.linalg.norm(p - self.occlusion_point))
            v = recovery_velocity(x, self.occlusion_point, self.normal, r_prime, self.max_speed)
            return RecoveryAction(
                v, RecoveryTerms(PHASE_SWING, step, occlusion_point=self.occlusion_point.copy())
            )
        to_p = p - x
        dist = float(np.linalg.norm(to_p))
        if self.search_time > 0 and (self.search_started is not None or dist <= self.arrive_radius):
            if self.search_started is None:
                self.search_started = lost_time
            if lost_time - self.search_started < self.search_time:
                return self._search(scene, x, p, lost_time, dt, step)
        if dist <= self.arrive_radius:  # (after the search) back at P: hover
            return RecoveryAction(np.zeros(3), RecoveryTerms(PHASE_STOPPED, step))
        # arrive at P instead of overshooting it
        speed = min(self.max_speed, dist / max(dt, TOL.length))
        return RecoveryAction(to_p / dist * speed, RecoveryTerms(PHASE_LAST_SEEN, step))

    def _search(
        self,
        scene: LocalScene,
        x: NDArray[np.float64],
        p: NDArray[np.float64],
        lost_time: float,
        dt: float,
        step: int,
    ) -> RecoveryAction:
        """Step 3: the recovery velocity towards the plane nearest to P_hat = P + v_T t."""
        predicted = p + self.last_velocity * lost_time
        k = nearest_edge_plane(scene.planes, predicted)
        info = RecoveryTerms(PHASE_SEARCH, step, predicted=predicted.copy())
        if k >= 0:
            foot = _edge_points(scene.planes, predicted)[0][k]  # O of that plane
            normal = scene.planes.n_hat[k]
            n_len = float(np.linalg.norm(normal))
            if all_finite(foot) and n_len > TOL.length:
                r_prime = float(np.linalg.norm(predicted - foot))
                v = recovery_velocity(x, foot, normal / n_len, r_prime, self.max_speed)
                return RecoveryAction(v, replace(info, occlusion_point=foot))
        to_q = predicted - x
        dist = float(np.linalg.norm(to_q))
        if dist <= self.arrive_radius:
            return RecoveryAction(np.zeros(3), info)
        speed = min(self.max_speed, dist / max(dt, TOL.length))
        return RecoveryAction(to_q / dist * speed, info)
