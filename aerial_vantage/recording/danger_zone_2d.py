"""The 2-D danger zone D drawn in recordings (thesis sec. 3.3, fig. 3.7).

For an occlusion gap edge G from O_v to its far end: D = V ∩ {dist(q, G) < r} exactly
(shapely), split into D_N (nearest point of G inside the edge) and D_R (nearest point O_v);
r = |O_v - x| (D_safe with η = 1). The 3-D zone and the symbols are in :mod:`.danger_zone`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray

from aerial_vantage.recording.danger_zone import unit_and_length


@dataclass(frozen=True, eq=False)
class DangerZone2D:
    """D of g occlusion gap edges, split as in fig. 3.7.

    Attributes
    ----------
    d_n, d_r : (g,) object arrays of shapely geometries
        D_N (nearest point of G inside the edge) and D_R (nearest point O_v); empty
        geometries where D is empty.
    radius : (g,) float64
        r = |O_v - x| (m).
    """

    d_n: NDArray[np.object_]
    d_r: NDArray[np.object_]
    radius: NDArray[np.float64]


def danger_zone_2d(
    visibility: ArrayLike, origin: ArrayLike, start: ArrayLike, end: ArrayLike, quad_segs: int = 16
) -> DangerZone2D:
    """D = V ∩ {q : dist(q, G) < r} (eq. 3.2, η = 1) of each occlusion gap G = start -> end.

    Parameters
    ----------
    visibility : (k, 2) float64
        The visibility polygon V (m), k >= 3.
    origin : (2,) float64
        Tracker position x (m).
    start, end : (g, 2) float64
        G: from its obstacle vertex O_v to its far end (m).
    quad_segs : int
        Segments per quarter circle of the buffer.

    Returns
    -------
    DangerZone2D
    """
    v = np.asarray(visibility, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 2 or v.shape[0] < 3:
        raise ValueError(f"visibility must have shape (k >= 3, 2), got {v.shape}")
    x = np.asarray(origin, dtype=np.float64).reshape(-1)[:2]
    s, e = np.asarray(start, dtype=np.float64), np.asarray(end, dtype=np.float64)
    if s.ndim != 2 or s.shape[1] != 2 or s.shape != e.shape:
        raise ValueError(
            f"start and end must have the same shape (g, 2), got {s.shape} and {e.shape}"
        )
    g = s.shape[0]
    r = np.linalg.norm(s - x, axis=1)
    if g == 0:
        empty = np.zeros(0, dtype=object)
        return DangerZone2D(empty, empty, r)
    poly = shapely.make_valid(shapely.Polygon(v))
    u, length = unit_and_length(e - s)
    normal = np.stack([-u[:, 1], u[:, 0]], axis=1)
    # Strips across G pick the nearest-feature cells: (q - O_v)·u < 0 for D_R and
    # 0 <= (q - O_v)·u <= |G| for D_N, wide enough to hold the whole buffer.
    half = r + length + 1.0
    back = _strip(s, u, normal, -half, np.zeros(g), half)
    middle = _strip(s, u, normal, np.zeros(g), length, half)
    zone = shapely.intersection(
        poly, shapely.buffer(shapely.linestrings(np.stack([s, e], axis=1)), r, quad_segs=quad_segs)
    )
    d_r = shapely.intersection(zone, back)
    d_n = shapely.intersection(zone, middle)
    return DangerZone2D(np.asarray(d_n, dtype=object), np.asarray(d_r, dtype=object), r)


def _strip(
    s: NDArray[np.float64],
    u: NDArray[np.float64],
    normal: NDArray[np.float64],
    a0: NDArray[np.float64],
    a1: NDArray[np.float64],
    half: NDArray[np.float64],
) -> NDArray[np.object_]:
    """Rectangles {s + a u + b normal : a0 <= a <= a1, |b| <= half} as shapely polygons."""
    a = np.stack([a0, a1, a1, a0], axis=1)[:, :, None]
    b = (np.array([-1.0, -1.0, 1.0, 1.0])[None, :] * half[:, None])[:, :, None]
    return shapely.polygons(s[:, None, :] + a * u[:, None, :] + b * normal[:, None, :])
