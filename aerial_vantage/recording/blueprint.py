"""The default rerun blueprint sent with every recording.

Left: the city in 3-D (both helicopters, trails, laser points, occlusion planes, what the
tracker thought) above the state lanes (target visible / lost, tracker mode). Right: the plan
view, the time series (visible with the event markers, risk Φ, SDE, altitude, speed) and
the text log of events.

The plan view is a 3-D view of the flat ``top/`` entities seen from straight above: rerun's
2-D views draw y downwards and ignore view coordinates (rerun issue #1387), which would
mirror the map; a 3-D view keeps x east, y north and true coordinates on hover.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import rerun.blueprint as rrb

from aerial_vantage.recording import paths as P


@dataclass(frozen=True)
class SceneBounds:
    """Where to point the cameras: the horizontal extent of the city and the start points."""

    center: tuple[float, float]
    """(x, y) of the middle (m)."""
    half_extent: float
    """Half the side of a square holding everything (m)."""
    height: float = 20.0
    """Height of the tallest building (m)."""

    @staticmethod
    def from_points(xy: np.ndarray, height: float = 20.0, margin: float = 10.0) -> SceneBounds:
        """Bounds of the (m, 2) points ``xy`` plus ``margin`` (m)."""
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        if xy.shape[0] == 0:
            return SceneBounds((0.0, 0.0), margin, height)
        lo, hi = xy.min(axis=0), xy.max(axis=0)
        c = 0.5 * (lo + hi)
        return SceneBounds(
            (float(c[0]), float(c[1])), float(0.5 * np.max(hi - lo) + margin), float(height)
        )


def _series(name: str, origin: str, contents: list[str] | None = None) -> rrb.TimeSeriesView:
    return rrb.TimeSeriesView(
        name=name,
        origin=origin,
        contents=contents or ["$origin/**"],
        plot_legend=rrb.PlotLegend(visible=True),
    )


def default_blueprint(bounds: SceneBounds | None = None, *, planar: bool = False) -> rrb.Blueprint:
    """The blueprint of a recording.

    Parameters
    ----------
    bounds : SceneBounds, optional
        Where the 3-D and plan cameras look (default: the scene bounds rerun computes).
    planar : bool
        A planar tracker's run: the 3-D view looks more from above, where the slice lies.
    """
    b = bounds or SceneBounds((0.0, 0.0), 60.0)
    cx, cy = b.center
    s = b.half_extent
    look = [cx, cy, 0.3 * b.height]
    elev = 1.6 if planar else 0.9
    city = rrb.Spatial3DView(
        name="city (3-D)",
        origin=P.WORLD,
        eye_controls=rrb.EyeControls3D(
            position=[cx - 1.1 * s, cy - 1.3 * s, elev * s + b.height],
            look_target=look,
            eye_up=[0.0, 0.0, 1.0],
        ),
    )
    plan = rrb.Spatial3DView(
        name="plan view (top)",
        origin=P.TOP,
        # Straight down, screen up = +y (north); orbiting is about +y from here.
        eye_controls=rrb.EyeControls3D(
            position=[cx, cy, 2.2 * s + 10.0], look_target=[cx, cy, 0.0], eye_up=[0.0, 1.0, 0.0]
        ),
        line_grid=rrb.LineGrid3D(visible=False),
    )
    states = rrb.StateTimelineView(name="target / tracker mode", origin=P.STATES)
    visible = [f"/{P.VISIBLE}", f"/{P.DETECTED}", f"/{P.EVENTS}/**"]
    # the stealth metric (chapter 4) is defined on the planar slice
    stealth = [_series("exposure depth (m)", P.EXPOSURE_DEPTH)] if planar else []
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(city, states, row_shares=[7, 1]),
            rrb.Vertical(
                plan,
                _series("visible + events", "/", visible + ([f"/{P.EXPOSED}"] if planar else [])),
                _series("risk Φ (s)", P.RISK),
                _series("SDE (m)", P.SDE),
                *stealth,
                _series("altitude (m)", "metrics/altitude"),
                _series("speed (m/s)", "metrics/speed"),
                rrb.TextLogView(name="events", origin=P.LOG),
                row_shares=[5, 2, 2, 2, *([2] * len(stealth)), 2, 2, 3],
            ),
            column_shares=[3, 2],
        ),
        rrb.TimePanel(timeline="step", state="expanded"),
        collapse_panels=True,
    )
