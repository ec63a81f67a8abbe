"""The compiled sweep of :func:`~aerial_vantage.sensing.prism_caster.cast_prisms` (numba).

The caster's module docstring gives the geometry; this is its one pass: per (group, box) the
cutoff and the group's columns that may cross the footprint's circle, per (column, box) the
2-D slab test and the three runs of rows the rectangle covers, per (ray, box) the distance
and a scatter-min of its key. As NumPy array operations the same pass cost 0.66 ms per
sweep in ``urban_blocks`` episodes, mostly in laying out the few (ray, box) elements of each
pair; compiled, 0.18 ms (0.10 ms timed alone, its data in cache). The arithmetic is the
vectorised version's, operation for operation, so the scans (and the trajectories of the
bundled episodes) are the same bit for bit.
The geometry as the slab test states it, ray by ray and box by box, is
:func:`aerial_vantage.sensing.reference.slab_distances`; a property test ties the two.

Imported at the first sweep: numba and the cached machine code take about 0.3 s; the first
compilation on a machine about 1.6 s, cached then beside this file (or in numba's user cache
where the package is read-only).
"""

from __future__ import annotations

import math

import numba
import numpy as np

_ANGLE_MARGIN = 1e-9
"""Angular margin (rad) of the footprint's azimuth bound, far above the rounding of the
directions: a column within it is tested exactly."""
_KEY_STRIDE = 8.0
"""Spacing of the groups' search keys: group k's columns sort at 8 k + their azimuth relative
to its middle (within +-pi), so one sorted array holds every group's columns."""
_INF_BITS = int(np.array(np.inf).view(np.int64))
"""The bits of +inf as an int64 (zero mantissa)."""


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _search(a, x, right):
    """np.searchsorted(a, x, "right" if right else "left") for an increasing ``a`` and
    an x that is not NaN."""
    lo, hi = 0, a.size
    while lo < hi:
        mid = (lo + hi) >> 1
        if a[mid] < x or (right and a[mid] == x):
            lo = mid + 1
        else:
            hi = mid
    return lo


@numba.njit(cache=True, nogil=True, error_model="numpy")
def sweep(
    centre, axes, half, rbound, origins,
    row_slope, row_tables, col_cos, col_sin, col_key, group_mid, bounded, starts, widths,
    cutoff, bits, table, keys, geom,
):  # fmt: skip
    """:func:`~aerial_vantage.sensing.prism_caster.cast_prisms` on its boxes (centre, axes,
    half, rbound, already restricted to the near ones), the group origins and the fields of
    its :class:`~aerial_vantage.sensing.casters.SweepGrid` (``bounded``: ``half_width`` below
    90 deg), writing the key image ``keys`` (h*w,) int64 -- ``dist``'s bits, its distances
    at the end -- and ``geom`` (h*w,) int32 through ``table`` (2**bits,), the geom id of each
    box position (-1 past them). False, the images undefined, if an origin lies inside a
    box."""
    h, w = row_slope.size, col_cos.size
    mask = (1 << bits) - 1
    keep = ~mask
    keys[:] = _INF_BITS | mask
    for g in range(origins.shape[0]):
        ox, oy, oz = origins[g, 0], origins[g, 1], origins[g, 2]
        for b in range(centre.shape[0]):
            vx, vy = centre[b, 0] - ox, centre[b, 1] - oy
            d_h = np.hypot(vx, vy)
            if not np.hypot(d_h, centre[b, 2] - oz) - rbound[b] <= cutoff:
                continue
            hu, hv = half[b, 0], half[b, 1]
            if bounded:  # the group's columns that may cross the footprint's circle
                radius = np.hypot(hu, hv)
                off = np.arctan2(vy, vx) - group_mid[g]
                off = (off + math.pi) % (2.0 * math.pi) - math.pi
                if d_h <= radius:
                    spread = 4.0  # the origin above the footprint's circle
                else:
                    spread = np.arcsin(min(radius / d_h, 1.0)) + _ANGLE_MARGIN
                key = _KEY_STRIDE * g
                j0 = _search(col_key, max(off - spread, -4.0) + key, False)
                j1 = _search(col_key, min(off + spread, 4.0) + key, True)
            else:  # groups too wide to bound: every column of the group
                j0, j1 = starts[g], starts[g] + widths[g]
            ux, uy, wx, wy = axes[b, 0], axes[b, 1], axes[b, 2], axes[b, 3]
            dx, dy = ox - centre[b, 0], oy - centre[b, 1]
            p_u = dx * ux + dy * uy
            p_v = dx * wx + dy * wy
            z_a = centre[b, 2] - half[b, 2] - oz
            z_b = centre[b, 2] + half[b, 2] - oz
            for j in range(j0, j1):
                # The 2-D slab test in the box's frame. A column parallel to an axis
                # gives +-inf, or NaN on the boundary: a miss.
                cx, cy = col_cos[j], col_sin[j]
                i_u = 1.0 / (cx * ux + cy * uy)
                i_v = 1.0 / (cx * wx + cy * wy)
                a1, a2 = (-hu - p_u) * i_u, (hu - p_u) * i_u
                b1, b2 = (-hv - p_v) * i_v, (hv - p_v) * i_v
                if a1 != a1 or a2 != a2 or b1 != b1 or b2 != b2:
                    continue
                s_in = max(min(a1, a2), min(b1, b2))
                s_b = min(max(a1, a2), max(b1, b2))
                if not (s_in <= s_b and s_b > 0.0):
                    continue
                if s_in <= 0.0 and z_a <= 0.0 and z_b >= 0.0:
                    return False  # the origin inside the box
                s_a = s_in if s_in > 0.0 else 0.0
                # The corners' slopes z / s (s_a = 0, the origin over or under the
                # footprint: +-inf) split the rows that meet the rectangle into three
                # runs, by the face they enter: the bottom (slopes from z_a / s_b to
                # z_a / s_a; only if z_a > 0), the near side (z_a / s_a to z_b / s_a)
                # and the top (z_b / s_a to z_b / s_b; only if z_b < 0).
                k1 = _search(row_slope, z_a / s_a, False)
                k2 = _search(row_slope, z_b / s_a, True)
                k0 = _search(row_slope, z_a / s_b, False) if z_a > 0.0 else k1
                k3 = _search(row_slope, z_b / s_b, True) if z_b < 0.0 else k2
                # t = z_a / sin e, s_a / cos e, z_b / sin e: the tables 1 / sin e,
                # then 1 / cos e at h.
                for i0, i1, coef, at in ((k0, k1, z_a, 0), (k1, k2, s_a, h), (k2, k3, z_b, 0)):
                    for i in range(i0, i1):
                        t = coef * row_tables[at + i]
                        k = (np.float64(t).view(np.int64) & keep) | b
                        if k < keys[i * w + j]:
                            keys[i * w + j] = k
    for r in range(keys.size):
        geom[r] = table[keys[r] & mask]
        keys[r] &= keep  # t, or inf for a miss
    return True
