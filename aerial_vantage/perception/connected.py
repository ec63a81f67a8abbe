"""The range-only detector's step 1: connected returns (sec. 3.8, fig. 3.27b, in 3-D).

The segmentation of sec. 3.8 ("data points into clusters ... one of the clusters is the
target") on the range image: two neighbouring rays (left/right, up/down; the azimuth wraps
for a 360 deg laser) belong together when both return and their ranges differ by at most
``d_link = link_abs + link_rel * max(r, r')``. :func:`connected_returns` labels the
components; :class:`DetectorConfig` holds the parameters of the whole segmentation (this
step and the candidate tests of :mod:`.candidates`). The detector as a whole is described in
:mod:`.detector`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from aerial_vantage.sensing.scan import RangeScan


@dataclass(frozen=True)
class DetectorConfig:
    """Parameters of :func:`detect_clusters` (lengths in m)."""

    link_abs: float = 0.3
    """Constant part of the neighbour link distance d_link (m)."""
    link_rel: float = 0.06
    """Range-proportional part of d_link (per m of range): about three times the 1 deg
    spacing, so a surface seen obliquely still holds together."""
    min_rays: int = 2
    """Fewest returns of a candidate."""
    min_extent: float = 0.1
    """Smallest bounding-box diagonal of a candidate (m)."""
    min_side: float = 0.6
    """The target's smallest side (m; the helicopter stands 0.62 m from skids to rotor).
    Where the grid's spacing at a return's range exceeds it in both directions, the whole
    target may fall between rows and columns but one, and a lone return there is a
    candidate, ``min_rays`` and ``min_extent`` notwithstanding (a 1 deg laser: beyond
    34 m)."""
    max_extent: float = 3.0
    """Largest bounding-box diagonal of a candidate (m): the helicopter is 1.9 m long with a
    1.5 m rotor."""
    fine_link_rel: float = 0.02
    """link_rel of a second pass over the rays of the components too large for a target
    (per m of range): a target within d_link of a wall or roof behind it joins that
    surface's component, and separates from it at this finer link (``link_rel`` or more, and
    ``fine_link_abs`` at ``link_abs`` or more: no second pass)."""
    fine_link_abs: float = 0.15
    """link_abs of that second pass (m): half the first pass's, so that a target hovering
    0.15-0.3 m in front of a wall (an evasive target hiding against it) stands apart from it
    too; the wall seen obliquely falls into patches, which the border test leaves out."""
    min_slice_width: float = 0.3
    """The least width (m) of the target where a scan of one row cuts it and sees it whole
    (:mod:`~.slices`): its fuselage, 0.44 m wide nose-on, cut up to 0.14 m off its centre.
    A track seen narrower is never taken for the hidden target."""
    max_slice_width: float = 2.5
    """Largest bounding-box diagonal of a candidate in a scan of one row (m): a level ring
    cuts the helicopter along one chord, never longer than its bounding box's diagonal
    (1.78 m from the rotor's tip to the tail fin, 1.5 m across the rotor, 0.62 m high:
    2.3 m level, 2.4 m whatever its attitude; 0.1 m more for the laser's range noise).
    The ring has no rows to merge a target's fragments across, which ``max_extent``'s
    slack is for, while a wall's piece seen in it, as wide as the gap it is seen through,
    is often wider. ``max_extent`` still bounds it."""
    max_height: float = 1.5
    """Largest vertical side of a candidate's bounding box (m): the helicopter stands 0.62 m
    from skids to rotor level, but banks hard when it manoeuvres (the evasive target's tilt
    reaches 53 deg in 5 % of the steps of an episode, 86 deg at most), its 1.5 m rotor then
    standing 1.2 m and more; a person, a lamp post or a box of a crowd stands taller."""
    ground_z: float = 0.0
    """Height of the ground (m, world frame)."""
    ground_clearance: float = 0.3
    """A candidate's lowest point must be this far above the ground (m)."""
    max_occluded_border: float = 0.25
    """Largest fraction of a candidate's border pairs where the outside ray is nearer."""
    merge_gap: float = 0.5
    """Small components whose bounding boxes come this close (m) are one object's fragments."""
    surface_offset: float = 0.1
    """The search against a surface (:func:`~.against_surface.detect_against_surface`): a return
    this far (m) in front of the plane of the surface around the gate is the object's, not
    the surface's."""
    surface_inlier: float = 0.05
    """Largest distance (m) of a return of that plane from it: a wall's returns, with the
    laser's noise."""
    surface_touch: float = 1.0
    """The search also runs when a ray within two rows or columns of the candidate in the
    gate returns within this distance (m) of its ranges: something just behind or beside it
    in depth -- a surface, or the rest of a target whose fragment alone stood apart."""
    surface_max_radius: float = 5.0
    """The search runs only while the ball it searches (the gate and the target's half
    extent) is no larger than this (m): a few metres of a wall or a roof are one plane."""

    def __post_init__(self) -> None:
        names = (
            "link_abs",
            "link_rel",
            "fine_link_rel",
            "fine_link_abs",
            "min_extent",
            "min_side",
            "max_extent",
            "min_slice_width",
            "max_slice_width",
            "max_height",
            "ground_clearance",
            "merge_gap",
            "surface_offset",
            "surface_inlier",
            "surface_touch",
            "surface_max_radius",
        )
        for name in names:
            if not getattr(self, name) >= 0:
                raise ValueError(f"DetectorConfig.{name} must be >= 0, got {getattr(self, name)}")
        if self.min_extent > self.max_extent:
            raise ValueError("DetectorConfig.min_extent must not exceed max_extent")
        if self.min_rays < 1 or not 0 <= self.max_occluded_border <= 1:
            raise ValueError("DetectorConfig: min_rays >= 1, max_occluded_border in [0, 1]")


def connected_returns(scan: RangeScan, config: DetectorConfig) -> tuple[NDArray[np.int32], int]:
    """Step 1: the components of the range image's link graph.

    Two neighbouring rays are linked when both return and their ranges differ by at most
    ``link_abs + link_rel * max(r, r')``: the step between two returns of one surface grows
    with range (and with the obliquity of the surface), a step from an object to what lies
    behind it does not.

    Returns
    -------
    labels : (h, w) int32
        Component of each ray, in 1..n; 0 for a ray without a return.
    n : int
        Largest label (components joined across the seam leave their larger labels unused).

    The link graph's components are labelled in one compiled raster pass
    (:func:`~.link_kernel.link_labels`; :func:`~aerial_vantage.perception.reference.
    link_labels` is the same labelling by ``scipy.ndimage.label``). The seam of a 360 deg
    laser (last column to first) is joined afterwards on the labels.
    """
    from aerial_vantage.perception.link_kernel import link_labels  # numba, loaded on use

    h, w = scan.shape
    r = np.ascontiguousarray(scan.ranges, dtype=np.float64)
    a, b = config.link_abs, config.link_rel
    labels, n = link_labels(r, a, b)
    if w > 2 and _wraps(scan):
        seam = linked(r[:, -1], r[:, 0], a, b)
        pairs = {(int(u), int(v)) for u, v in zip(labels[seam, -1], labels[seam, 0], strict=True)}
        pairs = {p for p in pairs if p[0] != p[1]}
        if pairs:  # a few dozen at most (one per row): a union-find over them
            root = np.arange(n + 1, dtype=np.int32)

            def find(x: int) -> int:
                while root[x] != x:
                    x = int(root[x])
                return x

            for u, v in pairs:
                ru, rv = find(u), find(v)
                root[max(ru, rv)] = min(ru, rv)
            for x in range(n + 1):
                root[x] = find(x)
            labels = root[labels]  # labels with gaps (the merged ones' numbers unused)
    return labels, int(n)


def linked(
    r0: NDArray[np.float64], r1: NDArray[np.float64], link_abs: float, link_rel: float
) -> NDArray[np.bool_]:
    """Whether the rays of ranges ``r0`` and ``r1`` (same shape; inf or NaN: no return) are
    linked: both return and ``|r0 - r1| <= link_abs + link_rel * max(r0, r1)``."""
    with np.errstate(invalid="ignore"):
        d = np.abs(r0 - r1)  # finite exactly when both rays return
        return (d <= link_abs + link_rel * np.fmax(r0, r1)) & np.isfinite(d)


def _wraps(scan: RangeScan) -> bool:
    """Whether the first and last columns are neighbours (a 360 deg laser)."""
    return bool(scan.fov >= 2 * np.pi - 1e-9)
