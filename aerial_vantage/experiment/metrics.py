"""Episode metrics from the per-step records (:class:`~aerial_vantage.records.StepRecord`).

Episode metrics (all from ground truth, never shown to a tracker):

* ``steps`` — control steps run;
* ``visible_steps`` / ``visible_fraction`` — steps with the target in true line of sight;
* ``times_lost`` — visible -> not-visible transitions;
* ``loss_lengths`` — length (steps) of each not-visible run that followed a visible step;
* ``first_loss_step`` — step of the first such transition (None if never lost);
* ``collisions`` — contact onsets between the tracker and anything it can touch (buildings,
  walls, ground, moving obstacles; the helicopters never touch each other);
* ``mover_collisions`` — the contact onsets with moving obstacles (``[[movers]]``), counted
  apart (0 in a world without movers);
* ``near_misses`` — onsets of ``near_miss``: steps at which the tracker came closer to the
  target than the safety separation (tracker radius + the target's collision radius + the
  world's ``safety_margin``) after a step that was not one (step 0 counts if it is one);
* ``min_separation`` / ``mean_separation`` — smallest / mean centre distance (m) between
  tracker and target over the steps (NaN for an empty episode);
* ``lost_range_steps`` / ``lost_fov_steps`` / ``lost_blocked_steps`` — not-visible steps by
  their ``loss_reason``: beyond the laser's range, outside its horizontal field of view or
  elevation band, line of sight blocked by static geometry. They sum to ``steps -
  visible_steps``;
* ``reacquire_s`` — for each loss (visible -> not-visible) that was recovered, the time (s)
  until the target was visible again;
* ``unrecovered_losses`` — losses still not recovered when the episode ended (censored: they
  have no ``reacquire_s``);
* ``longest_loss_s`` — the longest not-visible run (s) after a visible step, censored runs
  included (up to the end of the last step); 0.0 if never lost;
* ``max_tracker_altitude`` — highest tracker z (m);
* ``step_ms_median`` — median wall time (ms) of sensing + perception + planning per step;
* ``los_steps`` — steps in which the target had a clear line of sight to the tracker
  within its range D_max (the same as the tracker's): the raw, symmetric exposure. With the
  target's omnidirectional view it equals ``visible_steps`` up to the tracker's FoV, so
  every step that tracks the target also "exposes" the tracker;
* ``exposed_steps`` — the stealth metric of chapter 4: steps in which the tracker lay in the
  target's true visibility region (line of sight from the target, range D_max, the true
  obstacle footprints at the planar altitude) *deeper* than the slack ``exposure_slack``,
  i.e. it could not have left the target's sight within Δt (L = V Δt). The thesis
  resolves the symmetric dilemma this way (chapter 4, "Stealth in Tracking": "we assume that
  the tracker can operate safely near the boundary of the target's visibility region and
  quickly run outside if it detects risk of exposure. This provides the tracker the 'slack'
  needed to achieve its dual objectives"). Always <= ``los_steps``. On a world without
  ``[planar]`` there is no depth, and every line-of-sight step counts;
* ``exposure_slack`` — that slack (m): the stealth tracker's lookout distance L, and for
  every other tracker the stealth tracker's default L = V Δt (sec. 4.1.2, Δt =
  ``DEFAULT_LOOKOUT_TIME`` = 0.5 s), so the metric compares across trackers; or one common
  slack for every tracker, given to ``run_episode(exposure_slack=...)``;
* ``detection_recall`` — of the steps whose scan put a return on the target by the geom
  labels (``oracle_detected``), the fraction in which perception detected the target
  (``detection_on_target``); NaN without such a step. 1.0 with ``[sensor] detector =
  "oracle"``;
* ``detection_precision`` — of the steps with a detection, the fraction whose detection lay
  on the target (half of its returns or more); NaN without a detection;
* ``false_track_steps`` — steps whose detection lay on something else;
* ``wrong_object_s`` — time (s) the target estimate spent on a wrong object: tracked steps
  whose latest detection was off the target (the hold after it included);
* ``longest_lock_s`` — the longest of those stretches without a break (s): a lock on a wrong
  object, where ``wrong_object_s`` also sums the single scans off the target;
* ``longest_mover_lock_s`` — the longest stretch (s) whose latest detection lay on a moving
  obstacle (``detection_on_mover``): issue 27's lock on a mover;
* ``missed_few_returns_steps``, ``missed_no_candidate_steps``, ``missed_not_taken_steps``
  — the steps the recall misses, by why (``detection_miss``,
  :data:`~aerial_vantage.records.DETECTION_MISSES`): too few of the target's returns for a
  candidate; enough, but no candidate on the target; a candidate on it that was not handed
  on. They sum to the oracle's steps the recall misses; 0 with the oracle.

Per step (:class:`StepRecord`, the trajectory CSV): ``los``, ``exposure_depth`` (m, NaN
without ``[planar]``), ``exposed``, ``separation`` (m), ``near_miss`` and ``loss_reason``
(``""`` when visible, else ``"range"``, ``"fov"`` or ``"blocked"``), ``oracle_detected``,
``detection_on_target``, ``detection_on_mover`` and ``detection_miss``.

Times (``reacquire_s``, ``longest_loss_s``) are differences of the records' ``time``; a
censored run ends one control period ``dt`` after its last record's time (``dt`` given, or
the records' median time step).
"""

from __future__ import annotations

import math
from dataclasses import asdict, fields
from typing import Any

import numpy as np

from aerial_vantage.records import DETECTION_MISSES, VECTOR_FIELDS, StepRecord


def is_exposed(los: bool, depth: float, slack: float) -> bool:
    """The stealth metric of one step (module docstring): line of sight, and deeper than
    ``slack`` (m) inside the target's true visibility region; a NaN depth (no ``[planar]``)
    counts every line of sight."""
    return bool(los) and (math.isnan(depth) or depth > slack)


def loss_runs(visible: np.ndarray) -> tuple[int, list[int], int | None]:
    """(times_lost, loss_lengths, first_loss_step) of a boolean visibility series."""
    v = np.asarray(visible, dtype=bool)
    lost_at = np.flatnonzero(v[:-1] & ~v[1:]) + 1
    lengths = []
    for s in lost_at:
        regained = np.flatnonzero(v[s:])
        lengths.append(int(regained[0]) if regained.size else int(v.size - s))
    first = int(lost_at[0]) if lost_at.size else None
    return int(lost_at.size), lengths, first


def onsets(flags: np.ndarray) -> int:
    """Steps at which a boolean series becomes true (a true first step counts)."""
    f = np.asarray(flags, dtype=bool)
    return int(np.count_nonzero(f[1:] & ~f[:-1]) + (1 if f.size and f[0] else 0))


def loss_times(visible: np.ndarray, time: np.ndarray, dt: float) -> tuple[list[float], int, float]:
    """(reacquire_s, unrecovered_losses, longest_loss_s) of a boolean visibility series
    ``visible`` (n,) with the step start times ``time`` (n,) float (s) and the control period
    ``dt`` (s), which ends a run still open at the last step."""
    v = np.asarray(visible, dtype=bool)
    t = np.asarray(time, dtype=np.float64)
    _, lengths, _ = loss_runs(v) if v.size else (0, [], None)
    lost_at = np.flatnonzero(v[:-1] & ~v[1:]) + 1
    reacquire, censored, longest = [], 0, 0.0
    for s, length in zip(lost_at.tolist(), lengths, strict=True):
        end = s + length
        if end < v.size:
            duration = float(t[end] - t[s])
            reacquire.append(duration)
        else:
            duration = float(t[-1] + dt - t[s])
            censored += 1
        longest = max(longest, duration)
    return reacquire, censored, longest


def episode_metrics(
    records: list[StepRecord], exposure_slack: float | None = None, dt: float | None = None
) -> dict[str, Any]:
    """The episode metrics of the module docstring from the step records.

    ``exposure_slack`` (m) is the slack the records' ``exposed`` were judged with; it is
    reported beside ``exposed_steps`` (None if unknown). ``dt`` (s) is the control period
    (default: the median difference of the records' times, 0.0 for a single record).
    """
    n = len(records)
    visible = np.array([r.visible for r in records], dtype=bool)
    times_lost, lengths, first = loss_runs(visible) if n else (0, [], None)
    z = [r.tracker_pos[2] for r in records]
    ms = [r.step_ms for r in records]
    time = np.array([r.time for r in records], dtype=np.float64)
    if dt is None:
        dt = float(np.median(np.diff(time))) if n > 1 else 0.0
    reacquire, censored, longest = loss_times(visible, time, dt)
    sep = np.array([r.separation for r in records], dtype=np.float64)
    reasons = [r.loss_reason for r in records]
    return {
        "steps": n,
        "visible_steps": int(visible.sum()),
        "visible_fraction": float(visible.mean()) if n else 0.0,
        "times_lost": times_lost,
        "loss_lengths": lengths,
        "first_loss_step": first,
        "collisions": int(sum(r.collision for r in records)),
        "mover_collisions": int(sum(r.mover_collision for r in records)),
        "near_misses": onsets(np.array([r.near_miss for r in records], dtype=bool)),
        "min_separation": float(sep.min()) if n else float("nan"),
        "mean_separation": float(sep.mean()) if n else float("nan"),
        "lost_blocked_steps": reasons.count("blocked"),
        "lost_range_steps": reasons.count("range"),
        "lost_fov_steps": reasons.count("fov"),
        "reacquire_s": reacquire,
        "unrecovered_losses": censored,
        "longest_loss_s": longest,
        "max_tracker_altitude": float(max(z)) if n else float("nan"),
        "step_ms_median": float(np.median(ms)) if n else float("nan"),
        "los_steps": int(sum(r.los for r in records)),
        "exposed_steps": int(sum(r.exposed for r in records)),
        "exposure_slack": None if exposure_slack is None else float(exposure_slack),
        **detection_metrics(records, dt),
    }


def detection_metrics(records: list[StepRecord], dt: float) -> dict[str, Any]:
    """The detection metrics of the module docstring from the step records (``dt`` (s), the
    control period)."""
    seen = np.array([r.oracle_detected for r in records], dtype=bool)
    detected = np.array([r.detected for r in records], dtype=bool)
    right = np.array([r.detection_on_target for r in records], dtype=bool)
    # The estimate rests on a wrong object from a detection off the target until the next
    # detection, as long as it is tracked; a step not tracked ends a stretch.
    wrong = on_mover = False
    on_wrong, run, mover_run, longest, longest_mover = 0, 0, 0, 0, 0
    for r in records:
        if r.detected:
            wrong, on_mover = not r.detection_on_target, r.detection_on_mover
        run = run + 1 if wrong and r.tracked else 0
        mover_run = mover_run + 1 if wrong and on_mover and r.tracked else 0
        on_wrong += bool(run)
        longest, longest_mover = max(longest, run), max(longest_mover, mover_run)
    n_seen, n_detected = int(seen.sum()), int(detected.sum())
    return {
        "detection_recall": float((seen & right).sum() / n_seen) if n_seen else float("nan"),
        "detection_precision": float(right.sum() / n_detected) if n_detected else float("nan"),
        "false_track_steps": int((detected & ~right).sum()),
        "wrong_object_s": float(on_wrong * dt),
        "longest_lock_s": float(longest * dt),
        "longest_mover_lock_s": float(longest_mover * dt),
        **{
            f"missed_{why}_steps": sum(r.detection_miss == why for r in records)
            for why in DETECTION_MISSES
        },
    }


def record_columns() -> list[str]:
    """CSV column names of a trajectory (vectors split into _x, _y, _z)."""
    cols = []
    for f in fields(StepRecord):
        if f.name in VECTOR_FIELDS:
            cols += [f"{f.name}_{a}" for a in "xyz"]
        else:
            cols.append(f.name)
    return cols + ["step_ms"]


def record_row(record: StepRecord) -> list[Any]:
    """One CSV row matching :func:`record_columns`."""
    row: list[Any] = []
    for key, value in asdict(record).items():
        if key in VECTOR_FIELDS:
            row += [float(x) for x in value]
        elif isinstance(value, bool):
            row.append(int(value))
        else:
            row.append(value)
    return row + [record.step_ms]
