"""The recorder's drawing of what a 3-D tracker thought (sec. 5.2, fig. 5.3).

v*; the danger zone D of the dominant plane in its four parts D_N, D_L, D_R, D_V
(:mod:`.danger_zone`; at full detail those of the most likely planes too); the dominant
obstacle edge B_e; the dominant plane's components v_r r̂, v_n n̂, v_p p̂; at full detail
every plane's p_i v_i*.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import rerun as rr
from numpy.typing import NDArray

from aerial_vantage.perception.scene import OcclusionPlanes
from aerial_vantage.recording import paths as P
from aerial_vantage.recording.danger_zone import danger_zone_3d
from aerial_vantage.recording.events import dominant_index
from aerial_vantage.recording.sink_base import (
    ARROW_SECONDS,
    PROB_MIN,
    ZONES_MAX,
    RecorderBase,
    _vec,
)
from aerial_vantage.records import StepRecord
from aerial_vantage.tracking.terms import TrackerTerms


def _vectors(value: Any, n: int, d: int = 3) -> NDArray[np.float64] | None:
    """``value`` as (n, d) floats, or None."""
    if value is None:
        return None
    a = np.asarray(value, dtype=np.float64)
    return a.reshape(n, d) if a.size == n * d and n > 0 else None


class Thought3DLogging(RecorderBase):
    """The recorder's drawing of a 3-D tracker's terms."""

    # -------------------------------------------------------------- tracker's thoughts (3-D)

    def _log_thought(
        self, record: StepRecord, planes: OcclusionPlanes, terms: TrackerTerms
    ) -> None:
        n = len(planes)
        dom = dominant_index(terms, n)
        x = np.asarray(record.tracker_pos, dtype=np.float64)
        request = terms.constraint.request if terms.constraint is not None else None
        v_star = _vec(terms.v_star if terms.v_star is not None else request, 3)
        if v_star is not None and np.all(np.isfinite(v_star)):
            self._log(
                P.V_STAR,
                rr.Arrows3D,
                origins=[x],
                vectors=[v_star * ARROW_SECONDS],
                colors=[P.COLOR_V_STAR],
                radii=0.06,
                labels=["v*"],
            )
        else:
            self._clear(P.V_STAR)
        if dom < 0:
            for path in (P.DANGER_ZONE, P.DOMINANT_EDGE, P.COMPONENTS, P.PLANE_ACTIONS):
                self._clear(path)
            return
        prob = _vec(terms.planes.prob, n) if terms.planes is not None else None
        if self.detail.all_zones and prob is not None:
            likely = np.argsort(-np.nan_to_num(prob, nan=0.0))[:ZONES_MAX]
            sel = np.union1d(likely[prob[likely] >= PROB_MIN], [dom]).astype(np.int64)
        else:
            sel = np.array([dom])
        zone = danger_zone_3d(
            planes.origin,
            planes.edge_start[sel],
            planes.edge_end[sel],
            planes.far_start[sel],
            planes.far_end[sel],
            planes.n_hat[sel],
            segments=self.detail.segments,
        )
        for name, mesh in zone.parts().items():
            path = f"{P.DANGER_ZONE}/{name}"
            if len(mesh) == 0:
                self._clear(path)
                continue
            rgba = P.DANGER_COLORS[name]
            self._log(
                path,
                rr.Mesh3D,
                vertex_positions=mesh.vertices,
                triangle_indices=mesh.triangles,
                albedo_factor=rgba,
            )
            self._log(
                f"{path}/wire", rr.LineStrips3D, strips=mesh.wire, colors=[rgba[:3]], radii=0.03
            )
        kind_color = P.PLANE_COLORS.get(int(planes.kind[dom]), (200, 200, 200))
        self._log(
            P.DOMINANT_EDGE,
            rr.LineStrips3D,
            strips=[np.stack([planes.edge_start[dom], planes.edge_end[dom]])],
            colors=[kind_color],
            radii=0.3,
            labels=["dominant B_e"],
        )
        comp = _vec(terms.components, 3)
        if comp is not None and np.all(np.isfinite(comp)):
            axes = np.stack([planes.r_hat[dom], planes.n_hat[dom], planes.p_hat[dom]])
            vectors = comp[:, None] * axes * ARROW_SECONDS
            names = ("v_r", "v_n", "v_p")
            self._log(
                P.COMPONENTS,
                rr.Arrows3D,
                origins=np.repeat(x[None], 3, axis=0),
                vectors=vectors,
                colors=[P.COMPONENT_COLORS[k] for k in names],
                radii=0.05,
                labels=[f"{k} = {c:+.2f} m/s" for k, c in zip(names, comp, strict=True)],
            )
        else:
            self._clear(P.COMPONENTS)
        actions = _vectors(terms.planes.action, n) if terms.planes is not None else None
        if self.detail.plane_actions and actions is not None and prob is not None:
            mid = 0.5 * (planes.edge_start + planes.edge_end)
            colors = [P.PLANE_COLORS.get(int(k), (200, 200, 200)) for k in planes.kind]
            self._log(
                P.PLANE_ACTIONS,
                rr.Arrows3D,
                origins=mid,
                vectors=prob[:, None] * actions * ARROW_SECONDS,
                colors=colors,
                radii=0.05,
            )
