"""One geometry toolbox for the whole package: vector helpers over the last axis, and every
numerical tolerance in one object (after trimesh's ``tol``).

The helpers are vectorised over leading axes; their arithmetic is NumPy's own (``dot`` sums
as ``einsum("...j,...j->...")`` does), so code that moves onto them computes the same bits.

Tolerances are grouped by what they measure; a module that needs another one adds a field
here with its unit and why, rather than a literal epsilon of its own.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray


@dataclass(frozen=True)
class Tolerances:
    """Numerical tolerances, in one place."""

    length: float = 1e-9
    """Lengths (m) below this count as zero: coincident points, zero distances."""
    speed: float = 1e-9
    """Speeds (m/s) below this count as zero: no motion, undefined directions."""
    angle: float = 1e-12
    """Angles (rad) below this count as zero."""
    turn: float = 1e-12
    """|a x b| / (|a| |b|) below this counts as collinear (dimensionless)."""
    area: float = 1e-9
    """Polygons with a smaller area are empty (m^2)."""
    full_turn: float = 1e-9
    """A field of view (rad) within this of 2π is omnidirectional: it has no FoV edges."""
    singular: float = 1e-12
    """det(H) / (h11 h22) below this counts as singular (dimensionless): a 2x2 Hessian that
    is not safely positive definite takes a gradient step instead of a Newton step."""
    tiny: float = 1e-300
    """A positive floor for divisors that may be any positive size or exactly 0 (gradient
    norms, partition functions, lengths in m or m^2): it replaces only a zero (every other
    quotient stays exact), so that 0 / 0 gives 0, not NaN."""
    cap_inside: float = 1e-9
    """The boundary of the conservative cap (cos, dimensionless) is taken this far inside it,
    so that the chosen direction satisfies the condition after rounding."""
    unit_frame: float = 2e-3
    """| |u|^2 - 1 | below this counts a plane's frame vector as unit (dimensionless;
    perception's frames are unit to rounding, far below this)."""
    fraction: float = 1e-12
    """A fraction along a segment (dimensionless) within this of [0, 1] lies on it."""
    rounding: float = 1e-12
    """Absolute differences below this are rounding, in the quantity's SI unit: a velocity
    (m/s) that the constraints left as requested, tied linearised risks (s)."""
    cover: float = 1e-7
    """Slack (m) of planar region tests whose points lie on the boundary by construction: a
    straight move to a vertex of L, the tracker standing on the edge of a lookout region."""
    vertical: float = 1e-9
    """|n_z| of a unit plane normal below this: the plane is vertical, a vertical line never
    meets it (dimensionless)."""
    pull_inside: float = 1e-6
    """A target estimate outside the tracker's visibility polygon is pulled inside by this
    fraction of its ray (dimensionless; stealth tracker)."""
    unit_warm_start: float = 1e-6
    """| |u| - 1 | below this counts a stored warm-start direction as unit (dimensionless)."""

    # perception and sensing
    seam: float = 1e-6
    """A field of view (rad) within this of 2 pi may close the circle: the azimuth columns of
    a scan wrap around if the step from the last back to the first is one column step."""
    full_circle: float = 1e-9
    """A field of view (rad) within this of 2 pi is omnidirectional: it has no FoV limits."""
    unit_direction: float = 2e-6
    """Largest | |d|^2 - 1 | (dimensionless) of a scan's unit ray direction d: directions
    rounded to float32 still pass, a wrong length never does."""
    parallel: float = 1e-9
    """Two lines with directions u, v whose |u|^2 |v|^2 - (u.v)^2 (= |u x v|^2) is at most
    this fraction of |u|^2 |v|^2 (sin^2 of their angle, dimensionless) are parallel: no
    closest points."""
    ray_sum: float = 1e-12
    """Floor of |d_n + d_f| (dimensionless), the sum of two neighbouring unit rays normalised
    to the half-pixel ray between them; only opposite rays come near it."""
    edge_offset: float = 1e-6
    """Smallest distance (m) from the sensor to the line of an obstacle edge B_e: the plane
    frame's r_hat needs a foot of the perpendicular away from the sensor."""
    plane_normal: float = 1e-9
    """|e_0 x e_1| (twice the area of the triangle of the sensor and B_e, from its ends) must
    be at least this fraction (dimensionless) of r |B_e| (the same area from the edge's
    distance and length): below it cancellation has lost the normal of G."""
    grid_steps: float = 1e-9
    """Fraction of a step (dimensionless) added before a laser's field of view or elevation
    span is floored to whole grid steps: a span of a whole number of steps, rounded below it
    in binary, keeps its last ray."""
    cone: float = 1e-9
    """Margin (rad, and relative on a sphere's radius) by which the cone of directions to a
    moving body's bounding sphere is widened: the laser's sector bound stays conservative
    under rounding."""
    inside_sphere: float = 1e-12
    """Distance (m) beyond a bounding sphere's radius (widened by ``cone``) within which the
    sensor counts as inside it: every direction may then meet the body."""
    reach: float = 1e-12
    """Relative margin (dimensionless) of the horizontal reach t cos(e) of a ray to the
    ground: a hit the bound puts inside the ground plane's extent is inside it also after
    rounding."""


TOL = Tolerances()
"""The package's tolerances."""


def all_finite(v: NDArray[np.float64]) -> bool:
    """np.isfinite(v).all(), cheaper on small arrays (a short vector is checked as floats)."""
    if v.ndim == 1 and v.size <= 8:
        return all(map(math.isfinite, v.tolist()))
    return np.count_nonzero(np.isfinite(v)) == v.size


def as_float(x: ArrayLike) -> NDArray[np.float64]:
    """``x`` as a float64 array (``x`` itself when it already is one)."""
    if type(x) is np.ndarray and x.dtype == np.float64:  # the common case, without asarray's cost
        return x
    return np.asarray(x, dtype=np.float64)


def dot(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Dot products over the last axis, broadcast over the leading ones: (..., k) x (..., k)
    -> (...).

    Rows (n, k) of equal shape take einsum's two-axis subscripts, which sum the same way and
    parse faster (6.8 against 7.7 us for n = 20, 2026-12; the trackers call this ~30 times a
    step)."""
    if a.ndim == 2 and a.shape == b.shape:
        return np.einsum("ij,ij->i", a, b)
    return np.einsum("...j,...j->...", a, b)


def norm(v: NDArray[np.float64]) -> NDArray[np.float64]:
    """Euclidean norms over the last axis: (..., k) -> (...)."""
    return np.sqrt(dot(v, v))


def unit(v: NDArray[np.float64], fallback: Any = None) -> NDArray[np.float64]:
    """Rows of ``v`` (..., k) scaled to unit length. Rows shorter than ``TOL.length`` become
    ``fallback`` (a row, an array of v's shape, or a function returning one, called only when
    some row needs it); without a fallback they stay as they are divided by ``TOL.length``."""
    n = norm(v)[..., None]
    u = v / np.maximum(n, TOL.length)
    if fallback is None:
        return u
    long = n > TOL.length
    if np.count_nonzero(long) == long.size:
        return u
    return np.where(long, u, fallback() if callable(fallback) else fallback)


def cross(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Cross products of 3-vectors over the last axis: (..., 3) x (..., 3) -> (..., 3).

    np.cross's products and differences component by component (so its bits), without its
    axis handling, which made it 4x slower on the trackers' (n, 3) batches (66 against
    16 us for n = 5, 2026-12)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    np.subtract(a1 * b2, a2 * b1, out=out[..., 0])
    np.subtract(a2 * b0, a0 * b2, out=out[..., 1])
    np.subtract(a0 * b1, a1 * b0, out=out[..., 2])
    return out


def cross2(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """z-component of the 2-D cross product a_x b_y - a_y b_x over the last axis:
    (..., 2) x (..., 2) -> (...)."""
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
