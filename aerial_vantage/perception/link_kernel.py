"""The compiled labelling of :func:`~aerial_vantage.perception.connected.connected_returns`
(numba).

One raster pass over the range image: each ray that returns is joined (union-find, the
smaller flat index the root) to its left and upper neighbour when the two are linked; a
second pass numbers the components in the raster order of their first ray. That is the
numbering of ``scipy.ndimage.label`` on the image of rays and links interleaved, whose
first pixel of a component is always a ray (a link's left or upper ray precedes it), so the
labels are the same array: :func:`aerial_vantage.perception.reference.link_labels` is that
labelling, and a property test ties the two. On the bench's scans (32,760 rays) the
interleaved image and its ``ndimage.label`` cost 0.55 ms of the detector's 1.44 ms a scan;
on one of them, this pass takes 0.19 ms against the reference's 0.59 ms. The link test is
:func:`~aerial_vantage.perception.connected.linked`'s, written out per ray pair.

Imported at the first detection: numba and the cached machine code take about 0.3 s (less
when the laser's kernel has loaded numba already), the first compilation on a machine about
a second, cached then beside this file (or in numba's user cache where the package is
read-only).
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def _root(parent, k):
    """The root of ray ``k`` in the forest ``parent``, halving the path on the way."""
    while parent[k] != k:
        parent[k] = parent[parent[k]]
        k = parent[k]
    return k


@numba.njit(cache=True, nogil=True)
def _join(parent, u, v):
    """Join the trees of rays ``u`` and ``v``, the smaller root the root of both."""
    ru, rv = _root(parent, u), _root(parent, v)
    if ru < rv:
        parent[rv] = ru
    elif rv < ru:
        parent[ru] = rv


@numba.njit(cache=True, nogil=True, error_model="numpy")
def link_labels(r, link_abs, link_rel):
    """Labels (h, w) int32 of the components of the range image ``r`` (h, w) float64 (inf
    or NaN: no return), 1..n in the raster order of each component's first ray, 0 for a ray
    without a return, and n: two neighbouring rays (left/right, up/down; no seam) are linked
    when both return and ``|r - r'| <= link_abs + link_rel * max(r, r')``."""
    h, w = r.shape
    parent = np.empty(h * w, np.int64)
    for i in range(h):
        for j in range(w):
            k = i * w + j
            x = r[i, j]
            if not np.isfinite(x):
                parent[k] = -1
                continue
            parent[k] = k
            if j > 0:
                y = r[i, j - 1]
                if np.isfinite(y) and abs(y - x) <= link_abs + link_rel * max(y, x):
                    parent[k] = _root(parent, k - 1)  # k is a tree of its own yet
            if i > 0:
                y = r[i - 1, j]
                if np.isfinite(y) and abs(y - x) <= link_abs + link_rel * max(y, x):
                    _join(parent, k, k - w)
    labels = np.zeros(h * w, np.int32)
    n = 0
    for k in range(h * w):
        if parent[k] < 0:
            continue
        root = _root(parent, k)
        if root == k:  # the component's first ray in raster order
            n += 1
            labels[k] = n
        else:
            labels[k] = labels[root]
    return labels.reshape(h, w), n
