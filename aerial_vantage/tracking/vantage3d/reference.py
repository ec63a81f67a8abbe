"""Eq. 5.7 as printed, for one target: the reference :func:`~.times.t_dl` is tested against.

:func:`~.times.t_dl` takes the roots of A t² + 2 B t + C = 0 in the numerically stable pair
q / A, C / q with q = -(B + sign(B) sqrt(B² - A C)), which loses no digits when
B² >> |A C| (a target deep in D_L that barely moves relative to O_e); the textbook
(-B ± sqrt(B² - A C)) / A here reads like the thesis and agrees with it to ~1e-12 away from
that cancellation (``tests/tracking/vantage3d/test_reference.py``).
"""

from __future__ import annotations

import math

from aerial_vantage.numerics import TOL


def t_dl_reference(
    t_x: float, e: float, v_x: float, v_z: float, r: float, v_r: float, eta: float = 1.0
) -> float:
    """Eq. 5.7 for a target inside the danger zone (t_x² + e² < η² r²): the lowest positive
    root t of |(-t_x, e) + (v_x, v_z) t| = η (r - v_r t) with a non-negative radius, or inf
    when there is none (the zone never loses the target)."""
    a = v_x**2 + v_z**2 - (eta * v_r) ** 2
    b = -t_x * v_x + e * v_z + eta**2 * r * v_r
    c = t_x**2 + e**2 - (eta * r) ** 2
    if abs(a) <= TOL.speed**2:  # 2 b t + c = 0
        roots = [-c / (2.0 * b)] if b != 0.0 else []
    elif b * b - a * c < 0.0:
        roots = []
    else:
        sq = math.sqrt(b * b - a * c)
        roots = [(-b - sq) / a, (-b + sq) / a]
    ok = [t for t in roots if t > 0.0 and eta * (r - v_r * t) >= -TOL.length]
    return min(ok, default=math.inf)
