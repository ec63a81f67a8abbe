"""The 3-D vantage tracker of thesis chapter 5, one module per part of the chapter:

:mod:`.geometry`  an occlusion plane's risk parameters and regions (section 5.3.1)
:mod:`.times`     vantage and escape times, eqs. 5.2-5.10 (sections 3.3, 5.2, 5.3.1)
:mod:`.optimise`  each plane's action: Newton-Raphson (eq. 5.8), conservative switch (eq. 3.7)
:mod:`.surfaces`  the range (eq. 5.10) and FoV (eqs. 3.16-3.17) surfaces' actions
:mod:`.params`    its parameters and presets
:mod:`.tracker`   the combination (eq. 3.20, section 5.3.3) and the Tracker
:mod:`.reference` eq. 5.7 as printed, the check of :func:`.times.t_dl`
"""

from aerial_vantage.tracking.vantage3d.geometry import (
    REGION_L,
    REGION_N,
    REGION_NAMES,
    REGION_R,
    REGION_V,
    PlaneGeometry,
    plane_geometry,
    shortest_distance_to_escape,
    to_plane_frame,
    valid_planes,
)
from aerial_vantage.tracking.vantage3d.optimise import (
    PlaneActions,
    conservative_condition,
    conservative_directions,
    lateral_shift,
    newton_directions,
    plane_actions,
)
from aerial_vantage.tracking.vantage3d.params import (
    COMBINATIONS,
    COMBINED_SPEEDS,
    FULL_SPEED_HORIZON,
    PRESETS,
    VantageParams,
    check_params,
)
from aerial_vantage.tracking.vantage3d.surfaces import (
    FovAction,
    RangeAction,
    fov_action,
    fov_yaw_rate,
    range_action,
)
from aerial_vantage.tracking.vantage3d.times import (
    TIME_CAP,
    escape_time,
    omega_n,
    omega_p,
    rates,
    t_dl,
    t_dn,
    t_dr,
    t_esc_range,
    time_from_rate,
    vantage_time,
    vantage_time_and_gradient,
)
from aerial_vantage.tracking.vantage3d.tracker import VantageTracker, combination_weights

__all__ = [
    "COMBINATIONS",
    "COMBINED_SPEEDS",
    "FULL_SPEED_HORIZON",
    "PRESETS",
    "REGION_L",
    "REGION_N",
    "REGION_NAMES",
    "REGION_R",
    "REGION_V",
    "TIME_CAP",
    "FovAction",
    "PlaneActions",
    "PlaneGeometry",
    "RangeAction",
    "VantageParams",
    "VantageTracker",
    "check_params",
    "combination_weights",
    "conservative_condition",
    "conservative_directions",
    "escape_time",
    "fov_action",
    "fov_yaw_rate",
    "lateral_shift",
    "newton_directions",
    "omega_n",
    "omega_p",
    "plane_actions",
    "plane_geometry",
    "range_action",
    "rates",
    "shortest_distance_to_escape",
    "t_dl",
    "t_dn",
    "t_dr",
    "t_esc_range",
    "time_from_rate",
    "to_plane_frame",
    "valid_planes",
    "vantage_time",
    "vantage_time_and_gradient",
]
