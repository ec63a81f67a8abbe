"""Reference version of the laser's fast kernel (the compiled prism sweep,
:mod:`~aerial_vantage.sensing.prism_kernel`), written as the geometry states it.

A ray o + t d meets an upright box -- centre c, horizontal axes u, v (its yaw), half sizes
(h_u, h_v, h_z) -- where it is inside all three slabs of the box's frame. With p = o - c and
the ray in that frame, p' = (p.u, p.v, p_z), d' = (d.u, d.v, d_z), slab k is crossed at

    t_k = (-h_k - p'_k) / d'_k  and  (h_k - p'_k) / d'_k,

t_in = max_k min(t_k), t_out = min_k max(t_k), and the ray hits at t_in when
t_in <= t_out and t_in > 0 (a slab parallel to the ray gives +-inf, or NaN on its boundary,
which the max and min skip). As ``mj_multiRay``, a box whose bounding sphere lies wholly
beyond the cutoff is not cast; the ground z = 0 is met at t = -o_z / d_z for d_z < 0.

A property test (``tests/sensing/test_prism_backend.py``) checks that the laser with the
prism backend reports these distances and geoms. For reading and testing only.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from aerial_vantage.sensing.prism_caster import PrismBoxes


def slab_distances(
    boxes: PrismBoxes,
    origins: NDArray[np.float64],
    directions: NDArray[np.float64],
    cutoff: float,
) -> NDArray[np.float64]:
    """Each ray's distance to the ground and to each box by the slab test of the module.

    Parameters
    ----------
    boxes : PrismBoxes
        m upright boxes.
    origins, directions : (n, 3) float64
        Ray origins (m) and unit directions.
    cutoff : float
        Boxes whose bounding sphere lies farther than this from the origin are not cast (m).

    Returns
    -------
    (n, 1 + m) float64
        Column 0 the ground (geom 0), column k the box of geom k (geom ids 1..m); inf for a
        miss.
    """
    n = directions.shape[0]
    out = np.full((n, 1 + len(boxes)), np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        down = directions[:, 2] < 0
        out[down, 0] = -origins[down, 2] / directions[down, 2]
        for b in range(len(boxes)):
            p = origins - boxes.centre[b]
            ux, uy, vx, vy = boxes.axes[b]
            frame = np.array([[ux, uy, 0.0], [vx, vy, 0.0], [0.0, 0.0, 1.0]])
            p_box, d_box = p @ frame.T, directions @ frame.T
            t1 = (-boxes.half[b] - p_box) / d_box
            t2 = (boxes.half[b] - p_box) / d_box
            t_in = np.nanmax(np.minimum(t1, t2), axis=1)
            t_out = np.nanmin(np.maximum(t1, t2), axis=1)
            culled = np.linalg.norm(p, axis=1) - boxes.rbound[b] > cutoff
            hit = (t_in <= t_out) & (t_in > 0) & ~culled
            out[hit, boxes.geom[b]] = t_in[hit]
    return out
