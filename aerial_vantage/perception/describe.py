"""A JSON-ready summary of a LocalScene, for ``aerial-vantage inspect`` and recordings.

Thesis notation (section 5.1.2, fig. 5.1): B_e the obstacle edge, O_v its end points (the
occlusion vertices), O_e the lateral occlusion edges towards ``far_start`` / ``far_end``,
(r_hat, p_hat, n_hat) the plane frame with n_hat towards the visible side.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from aerial_vantage.perception.scene import GAP_KIND_NAMES, PLANE_KIND_NAMES, LocalScene


def _num(x: float | np.floating) -> float | None:
    """A float, or None where JSON has no number (NaN, inf)."""
    x = float(x)
    return x if math.isfinite(x) else None


def _vec(v: np.ndarray) -> list[float | None] | None:
    """A list of floats, or None when the whole vector is unknown (all NaN)."""
    a = np.asarray(v, dtype=np.float64).ravel()
    if a.size and np.all(np.isnan(a)):
        return None
    return [_num(x) for x in a]


def describe_scene(scene: LocalScene) -> dict[str, Any]:
    """Summarise ``scene`` as plain JSON types (no NaN or inf: those become ``None``).

    Keys
    ----
    ``tracker``
        ``position`` [x, y, z] (m), ``velocity`` (m/s), ``heading`` (rad), ``time`` (s).
    ``max_range``
        D_max (m).
    ``planes``
        One dict per occlusion plane: ``kind`` ("vertical", "horizontal", "oblique"),
        ``support`` (scan points), ``edge_start`` / ``edge_end`` (the ends of B_e, m),
        ``occlusion_vertices`` ([O_v, O_v], the same two points), ``length`` (|B_e|, m),
        ``distance`` (r: from the sensor to B_e's line, m), ``r_hat``, ``n_hat``, ``p_hat``
        (unit vectors), ``far_start`` / ``far_end`` (ends of the range edge O_r, m).
    ``plane_counts``
        {"vertical": n, "horizontal": n, "oblique": n}.
    ``origin``
        The sensor position the planes were seen from (m).
    ``range_surface``
        ``coverage`` (fraction of rays without return), ``n_directions`` (kept no-return
        directions), ``max_range`` (m), ``fov`` (rad), ``fov_bounds`` ([right, left] world
        azimuths in rad, or None for 360 deg).
    ``obstacle_points``
        Number of downsampled obstacle points.
    ``target``
        ``detected``, ``tracked`` (bool), ``position``, ``velocity``, ``last_seen_position``
        ([x, y, z] or None when unknown), ``velocity_sigma`` (m/s or None when unknown),
        ``steps_since_seen`` (int, None if never seen).
    ``planar``
        None, or ``origin`` [x, y], ``heading``, ``n_vertices``, ``area`` (m^2, of the
        visibility polygon), ``gaps`` (list of {``kind`` ("occlusion", "range", "fov"),
        ``start``, ``end``, ``side``}), ``obstacle_vertices`` (list of [x, y]),
        ``n_obstacle_points``.
    """
    pl = scene.planes
    planes = []
    for i in range(len(pl)):
        a, b = pl.edge_start[i], pl.edge_end[i]
        foot = a + np.dot(pl.origin - a, pl.p_hat[i]) * pl.p_hat[i]
        planes.append(
            {
                "kind": PLANE_KIND_NAMES[int(pl.kind[i])],
                "support": int(pl.support[i]),
                "edge_start": _vec(a),
                "edge_end": _vec(b),
                "occlusion_vertices": [_vec(a), _vec(b)],
                "length": _num(np.linalg.norm(b - a)),
                "distance": _num(np.linalg.norm(foot - pl.origin)),
                "r_hat": _vec(pl.r_hat[i]),
                "n_hat": _vec(pl.n_hat[i]),
                "p_hat": _vec(pl.p_hat[i]),
                "far_start": _vec(pl.far_start[i]),
                "far_end": _vec(pl.far_end[i]),
            }
        )
    counts = {name: int(np.sum(pl.kind == code)) for code, name in PLANE_KIND_NAMES.items()}
    rs = scene.range_surface
    fov_bounds = None if np.all(np.isnan(rs.fov_bounds)) else _vec(rs.fov_bounds)
    t = scene.target
    never = not np.all(np.isfinite(t.last_seen_position))
    out: dict[str, Any] = {
        "tracker": {
            "position": _vec(scene.tracker.position),
            "velocity": _vec(scene.tracker.velocity),
            "heading": _num(scene.tracker.heading),
            "time": _num(scene.tracker.time),
        },
        "max_range": _num(scene.max_range),
        "origin": _vec(pl.origin),
        "planes": planes,
        "plane_counts": counts,
        "range_surface": {
            "coverage": _num(rs.coverage),
            "n_directions": int(rs.directions.shape[0]),
            "max_range": _num(rs.max_range),
            "fov": _num(rs.fov),
            "fov_bounds": fov_bounds,
        },
        "obstacle_points": int(np.asarray(scene.obstacle_points).shape[0]),
        "target": {
            "detected": bool(t.detected),
            "tracked": bool(t.tracked),
            "position": _vec(t.position),
            "velocity": _vec(t.velocity) if math.isfinite(t.velocity_sigma) else None,
            "velocity_sigma": _num(t.velocity_sigma),
            "steps_since_seen": None if never else int(t.steps_since_seen),
            "last_seen_position": _vec(t.last_seen_position),
        },
        "planar": None,
    }
    ps = scene.planar
    if ps is not None:
        p = ps.polygon
        area = (
            0.5 * float(np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1]))
            if len(p)
            else 0.0
        )
        g = ps.gaps
        out["planar"] = {
            "origin": _vec(ps.origin),
            "heading": _num(ps.heading),
            "n_vertices": int(p.shape[0]),
            "area": _num(area),
            "gaps": [
                {
                    "kind": GAP_KIND_NAMES[int(g.kind[i])],
                    "start": _vec(g.start[i]),
                    "end": _vec(g.end[i]),
                    "side": int(g.side[i]),
                }
                for i in range(len(g))
            ],
            "obstacle_vertices": [_vec(v) for v in ps.obstacle_vertices],
            "n_obstacle_points": int(ps.obstacle_points.shape[0]),
        }
    return out
