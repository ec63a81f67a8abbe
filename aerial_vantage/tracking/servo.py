"""Visual servo baseline: fly towards the target estimate, keeping a stand-off distance.

The classic baseline of the thesis (sections 3.4.3 and 5.5.2): it ignores occlusions and
just pursues the target estimate, holding a stand-off distance. For fair comparisons it
shares the emergency actions of the other 3-D trackers (section 3.7.1): the constraints of
:mod:`~aerial_vantage.tracking.constraints` (speed bound, clearance eq. 3.24, ground,
ceiling) and the local target recovery of :mod:`~aerial_vantage.tracking.recovery`
(section 3.6.3), whose escape plane is the plane whose obstacle edge is nearest the target.

Symbols: q target estimate, x tracker position, standoff (m), gain (1/s), V speed bound.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from aerial_vantage.numerics import TOL
from aerial_vantage.perception.scene import LocalScene
from aerial_vantage.tracking.base import MODE_IDLE, MODE_RECOVER, MODE_TRACK, TrackerOutput
from aerial_vantage.tracking.constraints import EmergencyParams, constrain_for
from aerial_vantage.tracking.recovery import PHASE_UNKNOWN, TargetRecovery, nearest_edge_plane
from aerial_vantage.tracking.registry import TrackerContext, build_params
from aerial_vantage.tracking.terms import TrackerTerms
from aerial_vantage.tracking.vantage3d import (
    check_params,
    fov_yaw_rate,
    shortest_distance_to_escape,
)


@dataclass(frozen=True)
class ServoParams(EmergencyParams):
    """Parameters of the servo tracker (plus the shared emergency parameters)."""

    standoff: float = 6.0
    """Distance (m) kept from the target estimate."""
    gain: float = 1.0
    """Proportional gain (1/s) on the distance error."""


class ServoTracker:
    """Pursue the target estimate at up to the speed bound, stopping at the stand-off."""

    name: ClassVar[str] = "servo"
    planar: ClassVar[bool] = False

    def __init__(self, context: TrackerContext, params: ServoParams = ServoParams()) -> None:
        self.context = context
        self.params = params
        self.recovery = TargetRecovery(
            context.max_speed,
            params.recovery_steps,
            search_time=params.search_time,
            elevation_limits=(context.elevation_min, context.elevation_max),
            fov_margin=params.fov_margin,
        )

    @classmethod
    def from_params(cls, context: TrackerContext, params: dict[str, Any]) -> ServoTracker:
        p = build_params(ServoParams, cls.name, params)
        check_params(
            cls.name,
            p,
            positive=("gain",),
            nonnegative=("standoff",),
        )
        return cls(context, p)

    def reset(self) -> None:
        """Forget the recovery memory (the servo law itself keeps no state)."""
        self.recovery.reset()

    def act(self, scene: LocalScene, dt: float) -> TrackerOutput:
        """Servo towards the target when tracked, recovery otherwise; then the constraints."""
        ctx = self.context
        yaw = fov_yaw_rate(scene, ctx.fov, 1.5)
        q = np.asarray(scene.target.position, dtype=np.float64)
        recovery, sde = None, float("nan")
        if scene.target.tracked and np.all(np.isfinite(q)):
            self.recovery.observe(scene, nearest_edge_plane(scene.planes, q))
            offset = q - scene.tracker.position
            dist = float(np.linalg.norm(offset))
            speed = min(ctx.max_speed, self.params.gain * max(dist - self.params.standoff, 0.0))
            v = offset / dist * speed if dist > TOL.length else np.zeros(3)
            mode = MODE_TRACK
            sde = shortest_distance_to_escape(
                scene.planes, scene.tracker.position, q, scene.max_range
            )
        else:
            rec = self.recovery.act(scene, dt)
            v, recovery = rec.velocity, rec.terms
            mode = MODE_IDLE if rec.phase == PHASE_UNKNOWN else MODE_RECOVER
        out = constrain_for(v, scene, ctx, self.params, dt)
        terms = TrackerTerms(sde=sde, constraint=out.report(), recovery=recovery)
        return TrackerOutput(out.velocity, yaw, mode, terms=terms)
