"""t_dl, which takes eq. 5.7's roots in the numerically stable form, against the textbook
roots of eq. 5.7 (aerial_vantage.tracking.vantage3d.reference)."""

from __future__ import annotations

import math

from hypothesis import assume, given, settings
from hypothesis import strategies as st

from aerial_vantage.tracking.vantage3d.reference import t_dl_reference
from aerial_vantage.tracking.vantage3d.times import t_dl

length = st.floats(-10.0, 10.0, allow_nan=False)
speed = st.floats(-5.0, 5.0, allow_nan=False)


@settings(max_examples=300, deadline=None)
@given(
    t_x=length,
    e=st.floats(0.0, 10.0),
    v_x=speed,
    v_z=speed,
    r=st.floats(1.0, 30.0),
    v_r=speed,
    eta=st.floats(0.5, 1.5),
)
def test_t_dl_is_the_lowest_positive_root_of_eq_5_7(t_x, e, v_x, v_z, r, v_r, eta):
    assume(t_x * t_x + e * e < 0.99 * (eta * r) ** 2)  # inside the zone: eq. 5.7 itself
    a = v_x**2 + v_z**2 - (eta * v_r) ** 2
    b = -t_x * v_x + e * v_z + eta**2 * r * v_r
    # away from a linear and a double root (B² = A C: a perturbation in the last bit makes
    # the two roots or none)
    assume(
        abs(a) > 1e-3 and b * b > 1e-6 and abs(b * b - a * (t_x**2 + e**2 - (eta * r) ** 2)) > 1e-6
    )
    cap = 1e3
    want = min(t_dl_reference(t_x, e, v_x, v_z, r, v_r, eta), cap)
    got = float(t_dl(t_x, e, v_x, v_z, r, v_r, eta, cap))
    assert math.isclose(got, want, rel_tol=1e-12, abs_tol=1e-12)
