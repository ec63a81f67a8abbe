"""What an episode leaves behind, step by step: the record both the experiment (metrics,
results) and the recording read, so that neither imports the other for it.

Per step (:class:`StepRecord`, the trajectory CSV): ground truth (positions, velocities,
``visible``, ``los``, ``exposure_depth``, ``separation``, ``near_miss``, ``loss_reason``,
``collision``) beside what the tracker saw and did (``detected``, ``tracked``, ``command``,
``mode``, ``risk``, ``sde``, ``n_planes``) and the stage times. The episode metrics computed
from them are in :mod:`aerial_vantage.experiment.metrics`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

DETECTION_MISSES = ("few_returns", "no_candidate", "not_taken")
"""Why the range-only detector missed a target the geom labels see
(:attr:`StepRecord.detection_miss`): ``"few_returns"``, fewer of the target's returns than
a candidate needs (``DetectorConfig.min_rays``) and none of them a candidate; ``"no_candidate"``,
enough of them but no candidate on the target (seen in part past a nearer edge, joined to a
surface, outside the size gates); ``"not_taken"``, a candidate on the target (half of its
returns or more) that the association did not hand on."""

VECTOR_FIELDS = ("tracker_pos", "tracker_vel", "target_pos", "target_vel", "command")


@dataclass(frozen=True)
class StepRecord:
    """What happened in one control step (ground truth and the tracker's view)."""

    step: int
    time: float
    """Simulation time at the start of the step (s)."""
    tracker_pos: tuple[float, float, float]
    tracker_vel: tuple[float, float, float]
    target_pos: tuple[float, float, float]
    target_vel: tuple[float, float, float]
    command: tuple[float, float, float]
    """The tracker's commanded velocity (m/s)."""
    visible: bool
    """Ground truth: target in line of sight, range and FoV at the start of the step."""
    detected: bool
    """Perception found the target in this step's scan (the detector's labels: the geom
    labels with the oracle, see ``[sensor] detector``)."""
    tracked: bool
    """The tracker's estimate still holds the target (detected or within the hold)."""
    collision: bool
    """A contact onset of the tracker during the step."""
    los: bool
    """Ground truth, raw: the target has a clear line of sight to the tracker within range."""
    exposure_depth: float
    """Ground truth: depth (m) of the tracker inside the target's true visibility region on
    the planar slice (0 if hidden; NaN for a world without ``[planar]``)."""
    exposed: bool
    """The stealth metric: ``los`` and ``exposure_depth`` deeper than the episode's slack."""
    mode: str
    risk: float
    """Total risk Φ reported by the tracker (NaN if it has none)."""
    sde: float
    """Shortest distance to escape reported by the tracker (NaN if none)."""
    n_planes: int
    """Occluders the tracker planned against: the scene's occlusion planes, or for a planar
    tracker the occlusion gaps of its planar slice."""
    sense_ms: float
    """The laser's time for this step's scan (ms): ray directions, casts and sensor model
    (:attr:`~aerial_vantage.sensing.laser.Laser.sense_seconds`), not the physics."""
    perceive_ms: float
    """Perception: RangeScan -> LocalScene (ms)."""
    plan_ms: float
    """The tracker's ``act`` (ms)."""
    separation: float = math.nan
    """Ground truth: distance (m) between the tracker's and the target's centres."""
    near_miss: bool = False
    """Ground truth: ``separation`` below the safety separation (tracker radius + the
    target's collision radius + the world's ``safety_margin``)."""
    loss_reason: str = ""
    """Ground truth: ``""`` when ``visible``, else why not: ``"range"``, ``"fov"`` (field of
    view or elevation band) or ``"blocked"`` (line of sight), the first that fails."""
    oracle_detected: bool = False
    """Ground truth: the scan's geom labels put a return on the target (what the oracle
    detector finds)."""
    detection_on_target: bool = False
    """Ground truth: ``detected``, and half of the detection's returns or more hit the
    target's geoms (False when nothing was detected)."""
    mover_collision: bool = False
    """A contact onset of the tracker with a moving obstacle during the step (one of the
    ``collision`` onsets, or with a mover while already touching something else)."""
    detection_miss: str = ""
    """Ground truth: why the detector missed the target the geom labels see in this scan
    (``oracle_detected`` and not ``detection_on_target``), one of :data:`DETECTION_MISSES`;
    ``""`` otherwise, and always with the oracle."""
    detection_on_mover: bool = False
    """Ground truth: ``detected``, and half of the detection's returns or more hit a moving
    obstacle's geoms (always False with the oracle)."""

    @property
    def step_ms(self) -> float:
        """Sensing + perception + planning (ms)."""
        return self.sense_ms + self.perceive_ms + self.plan_ms
