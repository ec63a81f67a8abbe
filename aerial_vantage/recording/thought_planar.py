"""The recorder's drawing of what a planar tracker thought (ch. 3 and 4).

On the tracker's horizontal slice, in 3-D at its altitude and in the plan view: the
visibility polygon V, the gap edges by kind, the 2-D danger zones (fig. 3.7,
:mod:`.danger_zone_2d`), the heading-probability segments (fig. 3.16) and, for the stealth
tracker, V′, the lookout regions and the feasible region 𝓛 (sec. 4.2).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import rerun as rr
import shapely
from numpy.typing import NDArray

from aerial_vantage.perception.scene import GAP_OCCLUSION, GAP_RANGE, PlanarScene
from aerial_vantage.recording import paths as P
from aerial_vantage.recording import shapes
from aerial_vantage.recording.danger_zone_2d import danger_zone_2d
from aerial_vantage.recording.events import dominant_gap
from aerial_vantage.recording.sink_base import PROB_MIN, RecorderBase, _vec
from aerial_vantage.tracking.terms import StealthTerms, TrackerTerms


class PlanarThoughtLogging(RecorderBase):
    """The recorder's drawing of a planar (or stealth) tracker's terms."""

    # -------------------------------------------------------------- tracker's thoughts (planar)

    def _log_planar(self, planar: PlanarScene, terms: TrackerTerms, z: float) -> None:
        origin = np.asarray(planar.origin, dtype=np.float64)[:2]
        polygon = np.asarray(planar.polygon, dtype=np.float64).reshape(-1, 2)
        if polygon.shape[0] >= 3:
            ring = self._simplified(np.vstack([polygon, polygon[:1]]))
            self._both("visibility", [ring], z, [(230, 230, 230)], radius=0.05)
        gaps = planar.gaps
        kinds = np.asarray(gaps.kind, dtype=np.int64)
        if len(gaps):
            lines = self._gap_lines(planar)
            self._both(
                "gaps",
                lines,
                z,
                [P.GAP_COLORS.get(int(k), (200, 200, 200)) for k in kinds],
                radius=0.12,
            )
        else:
            self._clear_both("gaps")
        occl = np.flatnonzero(kinds == GAP_OCCLUSION)
        gap = terms.gaps
        prob = _vec(gap.prob, len(gaps)) if gap is not None else None
        dom = dominant_gap(terms, kinds)
        if prob is not None:
            occl = occl[(prob[occl] >= PROB_MIN) | (occl == dom)]
        if occl.shape[0] and polygon.shape[0] >= 3:
            zone = danger_zone_2d(polygon, origin, gaps.start[occl], gaps.end[occl], quad_segs=6)
            for name, parts in (("D_N", zone.d_n), ("D_R", zone.d_r)):
                geom = shapely.simplify(shapely.union_all(parts), self.detail.simplify)
                self._both(
                    f"danger_zone/{name}",
                    shapes.outlines(geom),
                    z,
                    [P.DANGER_COLORS[name][:3]],
                    radius=0.06,
                    fill=geom,
                    rgba=P.DANGER_COLORS[name],
                )
        else:
            self._clear_both("danger_zone")
        seg = gap.prob_segments if gap is not None else None
        if seg is not None and np.size(seg) and np.asarray(seg).shape[-2:] == (2, 2):
            seg = np.asarray(seg, dtype=np.float64).reshape(-1, 2, 2)
            kind_all = np.asarray(gap.kind if gap is not None else kinds, dtype=np.int64).reshape(
                -1
            )
            colors = [
                P.GAP_COLORS.get(int(kind_all[i]) if i < kind_all.shape[0] else 3, (200, 200, 200))
                for i in range(seg.shape[0])
            ]
            self._both("heading_probability", list(seg), z, colors, radius=0.2)
        else:
            self._clear_both("heading_probability")
        self._log_stealth(terms.stealth, z)

    def _log_stealth(self, stealth: StealthTerms | None, z: float) -> None:
        if stealth is None or (stealth.v_prime is None and not stealth.feasible_region):
            self._clear_both("stealth")
            return
        v_prime = stealth.v_prime
        if v_prime is not None and np.size(v_prime) >= 6:
            ring = self._simplified(np.asarray(v_prime, dtype=np.float64).reshape(-1, 2))
            self._both(
                "stealth/v_prime",
                [np.vstack([ring, ring[:1]])],
                z,
                [P.STEALTH_COLORS["v_prime"]],
                radius=0.08,
            )
        for regions, name in (
            (stealth.lookout_regions, "lookout"),
            (stealth.feasible_region, "feasible"),
        ):
            rings = [np.asarray(r, dtype=np.float64).reshape(-1, 2) for r in regions]
            rings = [self._simplified(np.vstack([r, r[:1]])) for r in rings if r.shape[0] >= 3]
            if rings:
                fill = (
                    shapely.union_all([shapes.ring_polygon(r) for r in rings])
                    if name == "feasible"
                    else None
                )
                color = P.STEALTH_COLORS[name]
                self._both(
                    f"stealth/{name}", rings, z, [color], radius=0.06, fill=fill, rgba=(*color, 90)
                )
            else:
                self._clear_both(f"stealth/{name}")
        edges = stealth.edges
        if edges is not None and np.size(edges):
            self._both(
                "stealth/stealth_edges",
                list(np.asarray(edges, dtype=np.float64).reshape(-1, 2, 2)),
                z,
                [P.STEALTH_COLORS["stealth_edges"]],
                radius=0.12,
            )
        else:
            self._clear_both("stealth/stealth_edges")

    def _simplified(self, line: NDArray[np.float64]) -> NDArray[np.float64]:
        """``line`` (k, 2) simplified to the detail's tolerance."""
        if self.detail.simplify <= 0 or line.shape[0] < 4:
            return line
        return np.asarray(shapely.simplify(shapely.LineString(line), self.detail.simplify).coords)[
            :, :2
        ]

    def _gap_lines(self, planar: PlanarScene) -> list[NDArray[np.float64]]:
        """Each gap edge as a polyline: segments for occlusion and FoV gaps, the arc at D_max
        for range gaps (as the planar trackers see them)."""
        gaps = planar.gaps
        lines = [
            np.stack([gaps.start[i], gaps.end[i]]).astype(np.float64) for i in range(len(gaps))
        ]
        range_gaps = np.flatnonzero(np.asarray(gaps.kind) == GAP_RANGE)
        if range_gaps.size:
            from aerial_vantage.perception.planar import range_arc

            for i in range_gaps:
                geom = range_arc(planar, int(i))
                if isinstance(geom, shapely.LineString):
                    lines[i] = np.asarray(geom.coords, dtype=np.float64)[:, :2]
        return lines

    def _both(
        self,
        name: str,
        lines: list[NDArray[np.float64]],
        z: float,
        colors: list,
        *,
        radius: float,
        fill: Any = None,
        rgba: tuple | None = None,
    ) -> None:
        """Log flat polylines (and an optional translucent fill) at altitude z in 3-D and at
        z = 0 in the plan view, under ``world/planar/<name>`` and ``top/planar/<name>``."""
        v, t = shapes.triangulate(fill) if fill is not None else (None, None)
        for root, height in ((P.PLANAR, z), (P.TOP_PLANAR, 0.0)):
            path = f"{root}/{name}"
            if not lines:
                self._clear(path)
                continue
            self._log(
                path,
                rr.LineStrips3D,
                strips=[shapes.lift(ln, height) for ln in lines],
                colors=colors,
                radii=radius,
            )
            if t is not None and v is not None:
                if t.shape[0]:
                    self._log(
                        f"{path}/fill",
                        rr.Mesh3D,
                        vertex_positions=shapes.lift(v, height),
                        triangle_indices=t,
                        albedo_factor=rgba,
                    )
                else:
                    self._clear(f"{path}/fill")

    def _clear_both(self, name: str) -> None:
        self._clear(f"{P.PLANAR}/{name}")
        self._clear(f"{P.TOP_PLANAR}/{name}")
