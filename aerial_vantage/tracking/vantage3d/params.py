"""The 3-D vantage tracker's parameters and presets (:class:`VantageParams`, :data:`PRESETS`):
every rule of chapter 5 the tracker follows, and every rule this project adds, as a named,
documented parameter.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from aerial_vantage.errors import UserError
from aerial_vantage.tracking.constraints import EMERGENCY_NONNEGATIVE, EmergencyParams
from aerial_vantage.tracking.registry import TrackerContext


@dataclass(frozen=True)
class VantageParams(EmergencyParams):
    """Parameters of the 3-D vantage tracker (plus the shared emergency parameters)."""

    preset: str = "default"
    """``"default"``, or ``"thesis"``: the thesis' rules where this project adds its own
    (:data:`PRESETS`) -- eq. 3.20's weights (``combination = "probability"``), no lateral
    shift (``lateral_zone = 0``), the plane actions at full speed V (``horizon`` ->
    :data:`FULL_SPEED_HORIZON`), D_min the sensor's minimum range (``standoff``), v* as the
    combination gives it (``combined_speed = "norm"``, ``fov_constraint = false``,
    ``range_constraint = false``), no band recovery (``fov_margin = 0``), no target
    clearance (``target_clearance = 0``) and movers' returns kept off as they stand
    (``mover_clearance = 0``); any parameter given beside it still applies over the
    preset."""
    sigma: float = 0.35
    """Floor σ_min (rad) of the heading's zenith standard deviation (section 5.4)."""
    heading_accel: float = 0.0
    """a_h (m/s^2), or 0 for none: the heading distribution is that of the target's velocity
    over the horizon τ, not now: its uncertainty ``velocity_sigma`` is widened to
    ``hypot(velocity_sigma, a_h τ)`` (an acceleration a_h held for τ changes the velocity by
    a_h τ) before σ = max(σ_min, atan2(., |v'|)). This project's addition, not the thesis'
    (sec. 5.4 takes the estimate's own uncertainty): a confident estimator (the Kalman
    filter's) would otherwise claim the heading of the next τ seconds to within σ_min."""
    azimuth: str = "uniform"
    """Azimuth model of the heading: ``"uniform"`` (eq. 5.12) or ``"gaussian"``."""
    delta: float = 1.0
    """Gap-zone half-width δ (m), eq. 3.21."""
    lateral_zone: float = 2.0
    """Band (m) inside each lateral edge O_e where a target over G near its end is answered by
    shifting G from under it along p̂ (see :func:`lateral_shift`); 0 disables the shift."""
    lateral_margin: float = 1.0
    """Distance (m) by which the lateral shift carries O_e past the target."""
    eta: float = 1.0
    """η = V'/V assumed for the danger zone (D_safe = η r), section 3.3."""
    horizon: float = 2.0
    """τ (s): a plane's action is the least speed that pushes the target out of D within τ."""
    range_horizon: float = 2.0
    """τ (s) in which the range surface's action closes the distance to the stand-off."""
    standoff: float = 6.0
    """D_min (m): the inner range limit the range surface keeps the target beyond."""
    combination: str = "urgency"
    """How the surfaces' actions are combined: ``"probability"``, v* = Σ p_i v_i* (eq. 3.20),
    or ``"urgency"``, weights p_i |v_i*| normalised (the magnitude of an action weighs it,
    section 3.4.1 after eq. 3.8), so surfaces that ask for no action do not dilute the rest."""
    fov_view: str = "target"
    """Where the FoV surfaces' escape probability is taken from: ``"target"``, the headings
    whose ray from the target meets the band's cones within D_max (sec. 3.5.1: "identical
    for ... FoV and range edges"), or ``"tracker"``, the headings steeper than the band as if
    the target were at the sensor (this project's earlier approximation, kept for ablation;
    it gives a target beside a band limit no more weight than one in the band's middle)."""
    combined_speed: str = "weighted"
    """The speed of v*: ``"norm"``, |Σ w_i v_i*| (the combination as it falls), or
    ``"weighted"``, Σ w_i |v_i*| along the direction of Σ w_i v_i* -- each surface's
    requested speed weighs in the speed as its action does in the direction, so actions that
    pull apart do not cancel the speed they each ask for. This project's addition."""
    fov_constraint: bool = True
    """Keep v*'s component along ê inside the interval of velocities under which the target
    stays in the elevation band for ``fov_horizon`` (:meth:`FovAction.constrain`): the FoV
    surface's action as a constraint on the combined action (the feasible set of sec. 3.6)
    rather than one more term averaged into it, which lets other terms' motion along ê push
    the target out of the band while the FoV term asks for none. This project's addition."""
    range_constraint: bool = True
    """With the target beyond the stand-off D_min, keep v*'s component along r̂_T at least
    the target's radial speed v'_r (:meth:`RangeAction.constrain`): the range surface's
    escape time (eq. 5.10) then does not fall, whatever the other terms ask -- without it a
    combination of actions pulling apart lets the tracker fall behind a target nearly as
    fast as itself, and never catch up. Inside D_min nothing is held (holding v_r <= v'_r
    there kept the tracker from the moves that look around a corner). This project's
    addition."""
    fov_horizon: float = 3.0
    """τ (s): the elevation FoV action keeps the target from leaving the band within τ."""
    fov_whole_target: bool = True
    """The elevation FoV surfaces (risk, action and ``fov_constraint``) keep the whole
    target in the band, not only its centre: each limit is moved inwards by the target's
    angular radius asin(a / L), a the radius perception assumes (``scene.target_radius``)
    and L its distance. A target astride a limit is seen only in part -- the hits inside the
    band, whose centroid lies inside it while the centre does not -- so a band kept for the
    estimate's centre holds the true centre outside (measured: a tracker 2.8 m above a
    target estimated at -59.5 deg, truly at -72 deg, for 7 s). The thesis' surfaces are for a
    point target. This project's addition."""
    newton_steps: int = 3
    """Newton-Raphson steps per control step for D_L planes (eq. 5.8)."""
    newton_min_prob: float = 1e-3
    """Escape probability below which a plane's D_L direction is not refined by Newton steps
    (its action weighs at most this much in v*)."""
    match_radius: float = 2.0
    """Distance (m) within which B_e midpoints match a previous step's plane (warm start)."""
    time_cap: float = 100.0
    """Bound (s) on all vantage and escape times."""
    yaw_gain: float = 1.5
    """Gain (1/s) of the yaw rate towards the target for a limited FoV (eqs. 3.16-3.17)."""


def check_params(
    name: str, params: Any, positive: tuple[str, ...] = (), nonnegative: tuple[str, ...] = ()
) -> None:
    """Raise UserError naming the tracker and key for out-of-range parameters: ``positive``
    and ``nonnegative`` ones, then the shared emergency parameters (``EMERGENCY_NONNEGATIVE``
    and the altitude band)."""
    nonnegative = (*nonnegative, *(k for k in EMERGENCY_NONNEGATIVE if k not in nonnegative))
    for key in positive:
        if not getattr(params, key) > 0:
            raise UserError(
                f"tracker {name!r}: parameter {key!r} must be > 0, got {getattr(params, key)!r}"
            )
    for key in nonnegative:
        if not getattr(params, key) >= 0:
            raise UserError(
                f"tracker {name!r}: parameter {key!r} must be >= 0, got {getattr(params, key)!r}"
            )
    if not params.ground_clearance < params.ceiling:
        raise UserError(f"tracker {name!r}: parameter 'ground_clearance' must be below 'ceiling'")


COMBINATIONS = ("urgency", "probability")
COMBINED_SPEEDS = ("weighted", "norm")

FULL_SPEED_HORIZON = 1e-3
"""τ (s) of the thesis preset's plane actions: the least speed that pushes the target out
of D within 1 ms exceeds any speed bound, so the action moves at V, as the thesis' does
(sec. 5.3.1; :mod:`~aerial_vantage.tracking.vantage3d.optimise`)."""

SENSOR_MIN_RANGE = "sensor_min_range"
"""Placeholder of :data:`PRESETS` for the tracker's own sensor D_min
(:attr:`TrackerContext.min_range`)."""

PRESETS: dict[str, dict[str, Any]] = {
    "default": {},
    "thesis": {
        "combination": "probability",
        "lateral_zone": 0.0,
        "horizon": FULL_SPEED_HORIZON,
        "standoff": SENSOR_MIN_RANGE,
        "combined_speed": "norm",
        "fov_constraint": False,
        "range_constraint": False,
        "fov_margin": 0.0,
        "fov_whole_target": False,
        "target_clearance": 0.0,
        "mover_clearance": 0.0,
    },
}
"""The parameter values each ``preset`` stands for (under the parameters given with it)."""


def preset_params(name: str, params: dict[str, Any], context: TrackerContext) -> dict[str, Any]:
    """``params`` with its ``preset`` expanded: the preset's values (:data:`PRESETS`), then
    every parameter given, the preset's name kept for the record."""
    preset = params.get("preset", "default")
    if preset not in PRESETS:
        raise UserError(
            f"tracker {name!r}: parameter 'preset' must be one of {', '.join(PRESETS)}, "
            f"got {preset!r}"
        )
    values = {
        key: context.min_range if value == SENSOR_MIN_RANGE else value
        for key, value in PRESETS[preset].items()
    }
    return {**values, **params}
