"""Episode events for the recording's text log and timeline markers.

An event is a change worth jumping to when reviewing an episode:

* ``target_lost`` / ``target_regained`` — ground-truth line of sight (the visible ->
  not-visible transitions are exactly the episode metric ``times_lost``);
* ``recovery_started`` / ``recovery_ended`` — the tracker's mode enters / leaves
  ``"recover"`` (local target recovery, sec. 3.6.3);
* ``collision`` — a contact onset of the tracker;
* ``dominant_plane`` — the occlusion plane with the highest escape probability (the
  ``dominant`` term of the 3-D trackers) is a different obstacle edge B_e than in the
  previous step, or the first one; for planar trackers the same for the dominant gap edge
  (highest gap probability), identified by its obstacle vertex O_v. An edge that was dominant
  within the last :data:`RECENT_STEPS` steps is not new: two edges of nearly equal
  probability that take turns do not flood the log.

Planes are re-extracted from every scan, so indices mean nothing across steps; a plane is
"the same" as before when its B_e lies on the previous B_e's line (see
:func:`same_obstacle_edge`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from aerial_vantage.perception.scene import GAP_OCCLUSION, PLANE_KIND_NAMES, LocalScene
from aerial_vantage.records import StepRecord
from aerial_vantage.tracking.terms import TrackerTerms

TARGET_LOST = "target_lost"
TARGET_REGAINED = "target_regained"
RECOVERY_STARTED = "recovery_started"
RECOVERY_ENDED = "recovery_ended"
COLLISION = "collision"
DOMINANT_PLANE = "dominant_plane"
EVENT_KINDS = (
    TARGET_LOST,
    TARGET_REGAINED,
    RECOVERY_STARTED,
    RECOVERY_ENDED,
    COLLISION,
    DOMINANT_PLANE,
)
"""Every event kind, in the order of their lanes on the events plot."""

EDGE_LINE_TOL = 1.0
"""Largest distance (m) of the new B_e's midpoint from the previous B_e's line, and of the
new O_v from the previous one (planar), for the same edge."""
RECENT_STEPS = 20
"""Steps for which a dominant edge is remembered (not reported again when it returns)."""
EDGE_ANGLE_TOL = np.deg2rad(20.0)
"""Largest angle (rad) between the previous and the new B_e, and between their n̂, for the
same edge."""


@dataclass(frozen=True)
class Event:
    """One event of an episode."""

    step: int
    time: float
    """Simulation time (s)."""
    kind: str
    """One of :data:`EVENT_KINDS`."""
    text: str
    """One line for people."""
    level: str = "INFO"
    """Text-log level: ``"INFO"``, ``"WARN"`` or ``"ERROR"``."""


@dataclass(frozen=True, eq=False)
class EdgeIdentity:
    """What identifies an obstacle edge across steps: its ends and the plane normal."""

    start: NDArray[np.float64]
    """(3,) or (2,) float64, m."""
    end: NDArray[np.float64]
    """(3,) or (2,) float64, m (equal to ``start`` for a planar O_v)."""
    normal: NDArray[np.float64] | None = None
    """(3,) float64 n̂, or None (planar)."""


def same_obstacle_edge(
    a: EdgeIdentity,
    b: EdgeIdentity,
    line_tol: float = EDGE_LINE_TOL,
    angle_tol: float = EDGE_ANGLE_TOL,
) -> bool:
    """True if ``b`` is the edge ``a`` seen again.

    Edges of nonzero length are the same when b's midpoint lies within ``line_tol`` of a's
    line, the two directions differ by at most ``angle_tol`` (either sense) and so do their
    normals (when both have one). Points (planar O_v) are the same within ``line_tol``.
    """
    a0, a1 = np.asarray(a.start, dtype=np.float64), np.asarray(a.end, dtype=np.float64)
    b0, b1 = np.asarray(b.start, dtype=np.float64), np.asarray(b.end, dtype=np.float64)
    if a0.shape != b0.shape:
        raise ValueError(f"edges of different dimension: {a0.shape} and {b0.shape}")
    da, db = a1 - a0, b1 - b0
    la, lb = float(np.linalg.norm(da)), float(np.linalg.norm(db))
    if la < 1e-9 or lb < 1e-9:
        return float(np.linalg.norm(0.5 * (b0 + b1) - 0.5 * (a0 + a1))) <= line_tol
    ua, ub = da / la, db / lb
    if abs(float(ua @ ub)) < np.cos(angle_tol):
        return False
    off = 0.5 * (b0 + b1) - a0
    if float(np.linalg.norm(off - (off @ ua) * ua)) > line_tol:
        return False
    if a.normal is not None and b.normal is not None:
        return float(np.asarray(a.normal) @ np.asarray(b.normal)) >= np.cos(angle_tol)
    return True


def dominant_index(terms: TrackerTerms, n: int) -> int:
    """The dominant plane of a 3-D tracker's terms: ``dominant`` if valid, else -1."""
    k = terms.dominant
    return k if 0 <= k < n else -1


def dominant_gap(terms: TrackerTerms, kinds: ArrayLike) -> int:
    """The dominant occlusion gap of a planar tracker: the argmax of the gaps' ``prob`` over
    the occlusion gaps, or -1."""
    if terms.gaps is None:
        return -1
    kinds = np.asarray(kinds).reshape(-1)
    prob = np.asarray(terms.gaps.prob, dtype=np.float64).reshape(-1)[: kinds.shape[0]]
    if prob.shape[0] != kinds.shape[0]:
        return -1
    occl = np.flatnonzero(kinds == GAP_OCCLUSION)
    if occl.shape[0] == 0:
        return -1
    best = occl[int(np.argmax(np.nan_to_num(prob[occl], nan=0.0)))]
    return int(best) if prob[best] > 0 else -1


class EventDetector:
    """Turns the per-step stream into :class:`Event` s (state kept between steps)."""

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        """Forget the previous step."""
        self._visible: bool | None = None
        self._mode: str | None = None
        self._recent: list[tuple[int, EdgeIdentity]] = []

    def update(
        self,
        record: StepRecord,
        scene: LocalScene | None = None,
        terms: TrackerTerms | None = None,
    ) -> list[Event]:
        """Events of this step, in the order of :data:`EVENT_KINDS`."""
        out: list[Event] = []
        k, t = record.step, record.time

        def add(kind: str, text: str, level: str = "INFO") -> None:
            out.append(Event(k, t, kind, f"step {k} ({t:.1f} s): {text}", level))

        if self._visible is not None and record.visible != self._visible:
            if record.visible:
                add(TARGET_REGAINED, "target regained (line of sight clear)", "INFO")
            else:
                add(TARGET_LOST, "target lost (line of sight blocked, out of range or FoV)", "WARN")
        if self._mode is not None and record.mode != self._mode:
            if record.mode == "recover":
                add(RECOVERY_STARTED, f"recovery started (was {self._mode})", "WARN")
            elif self._mode == "recover":
                add(RECOVERY_ENDED, f"recovery ended, now {record.mode}", "INFO")
        if record.collision:
            pos = ", ".join(f"{c:.1f}" for c in record.tracker_pos)
            add(COLLISION, f"collision of the tracker at ({pos})", "ERROR")
        edge, label = self._dominant(scene, terms if terms is not None else TrackerTerms())
        self._recent = [(s, e) for s, e in self._recent if k - s <= RECENT_STEPS]
        if edge is not None:
            known = [j for j, (_, e) in enumerate(self._recent) if same_obstacle_edge(e, edge)]
            if not known:
                add(DOMINANT_PLANE, label, "INFO")
            self._recent = [r for j, r in enumerate(self._recent) if j not in known] + [(k, edge)]
        self._visible = record.visible
        self._mode = record.mode
        return out

    @staticmethod
    def _dominant(scene: LocalScene | None, terms: TrackerTerms) -> tuple[EdgeIdentity | None, str]:
        if scene is None:
            return None, ""
        if scene.planar is not None and terms.gaps is not None:
            gaps = scene.planar.gaps
            g = dominant_gap(terms, gaps.kind)
            if g < 0:
                return None, ""
            o_v = np.asarray(gaps.start[g], dtype=np.float64)
            p = float(np.asarray(terms.gaps.prob, dtype=np.float64)[g])
            return EdgeIdentity(
                o_v, o_v
            ), f"new dominant gap edge at O_v ({o_v[0]:.1f}, {o_v[1]:.1f}), p = {p:.2f}"
        planes = scene.planes
        i = dominant_index(terms, len(planes))
        if i < 0:
            return None, ""
        a, b = planes.edge_start[i], planes.edge_end[i]
        mid = 0.5 * (a + b)
        kind = PLANE_KIND_NAMES.get(int(planes.kind[i]), "?")
        plane = terms.planes
        shown = (
            f", p = {plane.prob[i]:.2f}" if plane is not None and len(plane) == len(planes) else ""
        )
        text = (
            f"new dominant plane: {kind} B_e at ({mid[0]:.1f}, {mid[1]:.1f}, {mid[2]:.1f}){shown}"
        )
        return EdgeIdentity(a.copy(), b.copy(), planes.n_hat[i].copy()), text
