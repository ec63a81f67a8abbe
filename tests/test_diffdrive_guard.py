"""The differential-drive base's forward-speed guard (``[tracker] forward_guard``, this
project's, not the thesis'): driven at a wall at a glancing angle, the base stops short of it
with the guard and runs into it without.

No tracker is involved: the command is a fixed v*, whatever the laser sees, so what keeps the
base off the wall (and off the target) is the guard alone.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from test_behaviour_limited_fov import hall

from aerial_vantage.experiment.episode import EpisodeStepper
from aerial_vantage.tracking import TrackerOutput

FACE_Y = 12.0 - 0.15
"""The face of the hall's wall along y = 12 that the base is driven at (the default
thickness is 0.3 m)."""


def world(guard: bool, target_start=(3.0, 3.0)):
    """The hall of the limited-FoV tests (the base at (15, 6) facing +x, the 180 deg, 8 m laser
    of section 3.8), the target standing at ``target_start``."""
    w = hall(target_start, target_start, 0.5)
    return dataclasses.replace(w, tracker=dataclasses.replace(w.tracker, forward_guard=guard))


def drive(guard: bool, angle_deg: float, target_start=(3.0, 3.0)):
    """Command 1.5 m/s (the hall's speed bound) at ``angle_deg`` from +x for 10 s; the
    per-step records."""
    stepper = EpisodeStepper(
        world(guard, target_start), None, steps=100, mobility="diffdrive", planar=True
    )
    a = math.radians(angle_deg)
    v_star = 1.5 * np.array([math.cos(a), math.sin(a), 0.0])
    while not stepper.done:
        stepper.perceive()
        stepper.advance(TrackerOutput(v_star))
    return stepper.records


def drive_at_the_wall(guard: bool):
    """30 deg to the wall."""
    return drive(guard, 30.0)


def test_without_the_guard_the_base_drives_into_the_wall():
    records = drive_at_the_wall(guard=False)
    assert any(r.collision for r in records)


def test_the_guard_stops_the_base_short_of_the_wall():
    records = drive_at_the_wall(guard=True)
    assert not any(r.collision for r in records)
    gap = FACE_Y - max(r.tracker_pos[1] for r in records)
    # Clear of the wall by the guard's radius (0.55 m; the hull is 0.5 m), and not stopped
    # far off: the guard lets it drive on until its rest point is 0.55 m from the wall.
    assert gap == pytest.approx(0.55, abs=0.05)
    # It drove there at speed, and then stood still facing the wall at 30 deg.
    assert max(np.hypot(*r.tracker_vel[:2]) for r in records) > 1.4
    assert np.hypot(*records[-1].tracker_vel[:2]) < 0.05


def test_the_guard_holds_the_base_off_the_target_too():
    """The guard reads every return of the ring, whatever perception labels it: driven
    straight at the target standing 5 m ahead, the base stops short of it with the guard
    (its rest point 0.55 m from the near end of the target's fuselage, 0.45 m from the
    target's centre) and flies through it without (the helicopters never touch)."""
    ahead = (20.0, 6.0)

    def closest(records):
        return min(r.separation for r in records)

    assert closest(drive(False, 0.0, ahead)) < 0.2
    guarded = drive(True, 0.0, ahead)
    assert closest(guarded) == pytest.approx(0.55 + 0.45, abs=0.05)
    assert np.hypot(*guarded[-1].tracker_vel[:2]) < 0.05
