"""The Tracker interface shared by every tracker (3-D, planar, stealth, baselines).

A tracker reads only the :class:`~aerial_vantage.perception.scene.LocalScene` and returns a
:class:`TrackerOutput`: the commanded velocity plus an explicit breakdown of how it was
chosen, typed (:class:`~aerial_vantage.tracking.terms.TrackerTerms`: per escape surface risk,
probability and action, the constraints, the recovery), so recordings and tests can see what
the tracker thought. Trackers never receive ground truth.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from aerial_vantage.perception.scene import LocalScene
from aerial_vantage.tracking.terms import TrackerTerms

MODE_TRACK = "track"
MODE_RECOVER = "recover"
MODE_IDLE = "idle"


@dataclass(frozen=True, eq=False)
class TrackerOutput:
    """One control decision.

    Attributes
    ----------
    velocity : (3,) float64
        Commanded velocity (m/s, world frame), within the speed bound.
    yaw_rate : float
        Commanded yaw rate (rad/s) for sensors with a limited FoV (eqs. 3.16-3.17).
    mode : str
        ``"track"``, ``"recover"`` (local target recovery, section 3.6.3) or ``"idle"``.
    diagnostics : dict
        A custom tracker's own extra values, free-form; the package neither writes nor reads
        them (the built-in trackers report through ``terms``).
    terms : TrackerTerms
        The tracker's explanation of the step: total risk Φ and SDE (into the episode's
        records), per-plane / per-gap terms, surfaces, constraints, recovery (into the
        recording). ``TrackerTerms()`` (NaN risk and SDE, no parts) when not given.
    """

    velocity: NDArray[np.float64]
    yaw_rate: float = 0.0
    mode: str = MODE_TRACK
    diagnostics: dict[str, Any] = field(default_factory=dict)
    terms: TrackerTerms = field(default_factory=TrackerTerms)


@runtime_checkable
class Tracker(Protocol):
    """What the episode runner needs from a tracker."""

    name: ClassVar[str]
    planar: ClassVar[bool]
    """True for trackers that read ``scene.planar`` (the runner then asks perception for it
    and keeps both robots at the world's planar altitude)."""

    def reset(self) -> None:
        """Forget all per-episode state (warm starts, recovery mode)."""

    def act(self, scene: LocalScene, dt: float) -> TrackerOutput:
        """Choose the velocity for the next control period ``dt`` (s)."""
