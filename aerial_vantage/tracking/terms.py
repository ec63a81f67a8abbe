"""The typed terms a tracker gives of its own decision (beside the velocity).

What the recording, the episode's records and the tests read of a step, instead of a
string-keyed dict: :class:`TrackerTerms` holds the parts every built-in tracker may report,
each ``None`` when the tracker has no such part.

* :class:`PlaneTerms` — per occlusion plane of ``scene.planes`` (3-D trackers): the risk φ_i,
  the escape probability p_i, the weight w_i in v* = Σ w_i v_i* (eq. 3.20), the action v_i*;
* :class:`SurfaceTerms` — one escape surface (the range surface, the FoV band);
* :class:`GapTerms` — per gap edge of ``scene.planar.gaps`` (planar trackers, ch. 3);
* :class:`StealthTerms` — the stealth tracker's plan (ch. 4);
* :class:`ConstraintReport` — the request v* before the constraints of section 3.6 and which
  of them changed it;
* :class:`RecoveryTerms` — the local target recovery of section 3.6.3.

The recording (a layer above tracking) imports these classes and nothing else of tracking's
internals. A tracker that reports no terms gets ``TrackerTerms()``: NaN risk and SDE, no parts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True, eq=False)
class PlaneTerms:
    """Per occlusion plane terms of a 3-D tracker, aligned with ``scene.planes`` (n planes).

    Planes the tracker could not use (degenerate geometry) keep the values of :meth:`empty`.

    Attributes
    ----------
    risk : (n,) float64
        φ_i, the plane's risk (s for vantage: t_r.v or -t_esc; r / E for SDE).
    prob : (n,) float64
        p_i, the escape probability (section 5.4) or the SDE weight.
    weight : (n,) float64
        w_i of the action in v* = Σ w_i v_i* (eq. 3.20).
    action : (n, 3) float64
        v_i* (m/s).
    region : (n,) int8
        The target's region of the danger zone (D_N, D_L, ...), -1 for an unused plane.
    escape_mode : (n,) bool
        The conservative switch chose escape (t_esc) over vantage (t_r.v).
    t_rv, t_esc : (n,) float64 or None
        Vantage and escape times (s) where the tracker computes them (NaN for unused planes).
    """

    risk: NDArray[np.float64]
    prob: NDArray[np.float64]
    weight: NDArray[np.float64]
    action: NDArray[np.float64]
    region: NDArray[np.int8]
    escape_mode: NDArray[np.bool_]
    t_rv: NDArray[np.float64] | None = None
    t_esc: NDArray[np.float64] | None = None

    @classmethod
    def empty(cls, n: int) -> PlaneTerms:
        """Terms of n planes none of which was used: zeros, region -1."""
        return cls(
            risk=np.zeros(n),
            prob=np.zeros(n),
            weight=np.zeros(n),
            action=np.zeros((n, 3)),
            region=np.full(n, -1, dtype=np.int8),
            escape_mode=np.zeros(n, dtype=bool),
        )

    def __len__(self) -> int:
        return int(self.risk.shape[0])


@dataclass(frozen=True, eq=False)
class SurfaceTerms:
    """The terms of one escape surface: the range surface or the FoV band (sec. 5.3.2).

    Attributes
    ----------
    risk : float
        φ (s, the escape time t_esc for vantage; NaN when not computed).
    prob : float
        Escape probability p.
    weight : float
        Weight w in v* = Σ w_i v_i*.
    action : (3,) float64
        The surface's action v* (m/s).
    """

    risk: float = math.nan
    prob: float = 0.0
    weight: float = 0.0
    action: NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))


@dataclass(frozen=True, eq=False)
class GapTerms:
    """Per gap edge terms of a planar tracker (ch. 3), aligned with ``scene.planar.gaps``
    (g edges, plus one for the inner range limit where the tracker adds it).

    Attributes
    ----------
    kind : (g,) int8
        Gap kind of each edge (``GAP_*`` of the scene; the planar tracker's min-range kind).
    risk : (g,) float64
        φ_i of each edge.
    prob : (g,) float64
        p_i, the heading probability (eq. 3.21) or the SDE weight.
    action : (g, 2) float64
        v_i* (m/s).
    t_esc, mode, yaw : (g,) or None
        Escape time (s), the edge's mode (``EDGE_*``), the FoV edges' yaw actions.
    prob_segments : (g, 2, 2) float64 or None
        Fig. 3.16's heading-probability segments, for recordings.
    heading_pieces : (q, 2) float64 or None
        The elementary angular pieces of the heading distribution (rad).
    heading_mass : (q,) float64 or None
        Their probability mass.
    """

    kind: NDArray[np.int8]
    risk: NDArray[np.float64]
    prob: NDArray[np.float64]
    action: NDArray[np.float64]
    t_esc: NDArray[np.float64] | None = None
    mode: NDArray[np.int8] | None = None
    yaw: NDArray[np.float64] | None = None
    prob_segments: NDArray[np.float64] | None = None
    heading_pieces: NDArray[np.float64] | None = None
    heading_mass: NDArray[np.float64] | None = None


@dataclass(frozen=True, eq=False)
class StealthTerms:
    """The stealth tracker's plan (sec. 4.2), in world coordinates.

    Attributes
    ----------
    status : str
        ``STATUS_*`` of the stealth tracker.
    request : (2,) float64 or None
        v* of eq. 4.1 unconstrained (m/s): the chapter-3 tracker's request (None in recovery).
    lookout : float
        L (m); NaN when no plan was made (recovery).
    v_prime : (m, 2) float64 or None
        V′, the target's visibility polygon.
    edges : (g, 2, 2) float64 or None
        G′ from O_v to the far end.
    lookout_regions, feasible_region : list of (k, 2) float64
        Rings of the lookout regions and of 𝓛.
    feasible_pieces : list
        𝓛's pieces.
    in_lookout : bool
        The tracker stands in a lookout band.
    lookout_vertices : (j, 2) float64
        The O_v of every band it stands in.
    """

    status: str
    request: NDArray[np.float64] | None = None
    lookout: float = math.nan
    v_prime: NDArray[np.float64] | None = None
    edges: NDArray[np.float64] | None = None
    lookout_regions: list[NDArray[np.float64]] = field(default_factory=list)
    feasible_region: list[NDArray[np.float64]] = field(default_factory=list)
    feasible_pieces: list[Any] = field(default_factory=list)
    in_lookout: bool = False
    lookout_vertices: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 2)))


@dataclass(frozen=True, eq=False)
class ConstraintReport:
    """What the constraints of section 3.6 did to the request.

    Attributes
    ----------
    request : (3,) or (2,) float64
        The velocity asked for before the constraints (m/s).
    active : tuple of str
        The constraints that changed it (3-D: ``"speed"``, ``"clearance"``, ``"ground"``,
        ``"ceiling"``, ``"target"``, ``"mover"``; planar: the one ``STATUS_*`` other than
        ``"free"``); empty when the request was used as it was.
    """

    request: NDArray[np.float64]
    active: tuple[str, ...] = ()

    @property
    def constrained(self) -> bool:
        """True when a constraint changed the request."""
        return bool(self.active)


@dataclass(frozen=True, eq=False)
class RecoveryTerms:
    """The local target recovery of section 3.6.3 on a step the target is not tracked.

    Attributes
    ----------
    phase : str
        ``PHASE_*`` (3-D) or ``RECOVER_*`` (planar) of the recovery.
    step : int
        Control steps since the target was lost (-1 where the tracker does not count them).
    occlusion_point : (3,) float64 or None
        O, the point the swing turns about.
    predicted : (3,) float64 or None
        P̂ = P + v_T t while searching.
    """

    phase: str
    step: int = -1
    occlusion_point: NDArray[np.float64] | None = None
    predicted: NDArray[np.float64] | None = None


@dataclass(frozen=True, eq=False)
class TrackerTerms:
    """A tracker's explanation of one control step; every part is optional.

    Attributes
    ----------
    risk : float
        Total risk Φ = Σ p_i φ_i (NaN when not computed).
    sde : float
        Shortest distance (m) of the target to escape (NaN when not computed).
    planes : PlaneTerms or None
        3-D trackers' per-plane terms.
    range, fov : SurfaceTerms or None
        The range surface's and the FoV band's terms.
    components : (3,) float64 or None
        (v_r, v_n, v_p) of the dominant plane's action.
    dominant : int
        Index of the dominant plane in ``scene.planes``, -1 for none.
    sigma : float
        σ of the heading's zenith distribution (rad, section 5.4; NaN when not used).
    v_star : (3,) or (2,) float64 or None
        The combined action v* where it differs from the constraints' request.
    target_velocity : (2,) float64 or None
        The target velocity v′ the planar tracker used.
    gaps : GapTerms or None
        Planar trackers' per-gap-edge terms.
    stealth : StealthTerms or None
        The stealth tracker's plan.
    constraint : ConstraintReport or None
        What the constraints did.
    recovery : RecoveryTerms or None
        The recovery, on steps the target is not tracked.
    """

    risk: float = math.nan
    sde: float = math.nan
    planes: PlaneTerms | None = None
    range: SurfaceTerms | None = None
    fov: SurfaceTerms | None = None
    components: NDArray[np.float64] | None = None
    dominant: int = -1
    sigma: float = math.nan
    v_star: NDArray[np.float64] | None = None
    target_velocity: NDArray[np.float64] | None = None
    gaps: GapTerms | None = None
    stealth: StealthTerms | None = None
    constraint: ConstraintReport | None = None
    recovery: RecoveryTerms | None = None
