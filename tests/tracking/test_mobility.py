"""Section 3.8 low-level control: the differential-drive controller and the unicycle model."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from aerial_vantage.tracking.mobility import diffdrive_command, unicycle_step, wrap_angle


def test_wrap_angle():
    np.testing.assert_allclose(
        wrap_angle([0.0, math.pi, -math.pi, 3 * math.pi, 7.0]),
        [0, math.pi, math.pi, math.pi, 7.0 - 2 * math.pi],
    )
    assert isinstance(wrap_angle(1.0), float)


def test_straight_ahead_drives_at_the_commanded_speed():
    speed, yaw = diffdrive_command([0.8, 0.0], 0.0, 1.2, 1.0, 0.1)
    assert speed == pytest.approx(0.8) and yaw == pytest.approx(0.0)
    speed, _ = diffdrive_command([5.0, 0.0], 0.0, 1.2, 1.0, 0.1)
    assert speed == pytest.approx(1.2)


def test_sideways_request_turns_without_driving():
    # alpha = 90 deg: v = |v*| cos(alpha) = 0; the dead-beat turn (pi/2)/dt saturates at 1 rad/s.
    speed, yaw = diffdrive_command([0.0, 1.2], 0.0, 1.2, 1.0, 0.1)
    assert speed == pytest.approx(0.0, abs=1e-12) and yaw == pytest.approx(1.0)


def test_small_heading_error_is_turned_in_one_step():
    # alpha = 0.05 rad, full speed asked: omega = alpha / dt = 0.5 rad/s; v = V cos(alpha).
    v_star = 1.2 * np.array([math.cos(0.05), math.sin(0.05)])
    speed, yaw = diffdrive_command(v_star, 0.0, 1.2, 1.0, 0.1)
    assert yaw == pytest.approx(0.5)
    assert speed == pytest.approx(1.2 * math.cos(0.05))


def test_fov_request_blends_in_when_standing_still():
    # v* = 0: omega = omega_R (turn on the spot to guard the FoV, fig. 3.30).
    assert diffdrive_command([0.0, 0.0], 0.3, 1.2, 1.0, 0.1, fov_yaw_rate=0.4) == (
        0.0,
        pytest.approx(0.4),
    )
    # Half speed asked straight ahead: omega = 0.5 * 0 + 0.5 * omega_R.
    _, yaw = diffdrive_command([0.6, 0.0], 0.0, 1.2, 1.0, 0.1, fov_yaw_rate=0.4)
    assert yaw == pytest.approx(0.2)


def test_reverse_only_when_allowed():
    speed, _ = diffdrive_command([-1.0, 0.0], 0.0, 1.2, 1.0, 0.1)
    assert speed == 0.0
    speed, yaw = diffdrive_command([-1.0, 0.0], 0.0, 1.2, 1.0, 0.1, allow_reverse=True)
    assert speed == pytest.approx(-1.0) and yaw == pytest.approx(0.0)


def test_batched_commands():
    v = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]])
    speed, yaw = diffdrive_command(v, np.zeros(3), 1.2, 1.0, 0.1)
    assert speed.shape == (3,) and yaw.shape == (3,)
    np.testing.assert_allclose(speed, [1.0, 0.0, 0.0], atol=1e-12)


def test_bad_arguments():
    with pytest.raises(ValueError):
        diffdrive_command([1.0, 0.0, 0.0], 0.0, 1.0, 1.0, 0.1)
    with pytest.raises(ValueError):
        diffdrive_command([1.0, 0.0], 0.0, 0.0, 1.0, 0.1)
    with pytest.raises(ValueError):
        unicycle_step([0.0, 0.0, 0.0], 0.0, 1.0, 0.0, 0.1)


def test_unicycle_straight_and_quarter_circle():
    p, h = unicycle_step([1.0, 2.0], 0.0, 2.0, 0.0, 0.5)
    np.testing.assert_allclose(p, [2.0, 2.0])
    assert h == 0.0
    # v = pi/2, omega = pi/2 over 1 s: a quarter of the unit circle from (0, 0) to (1, 1).
    p, h = unicycle_step([0.0, 0.0], 0.0, math.pi / 2, math.pi / 2, 1.0)
    np.testing.assert_allclose(p, [1.0, 1.0], atol=1e-12)
    assert h == pytest.approx(math.pi / 2)


@settings(max_examples=60, deadline=None)
@given(
    v=st.floats(-2, 2), w=st.floats(-3, 3), h=st.floats(-math.pi, math.pi), dt=st.floats(0.01, 1.0)
)
def test_unicycle_steps_compose_exactly(v, w, h, dt):
    """Constant (v, ω) over 2Δt equals two steps of Δt (the arc is integrated exactly)."""
    p1, h1 = unicycle_step([0.3, -0.2], h, v, w, dt)
    p2, h2 = unicycle_step(p1, h1, v, w, dt)
    p, hh = unicycle_step([0.3, -0.2], h, v, w, 2 * dt)
    np.testing.assert_allclose(p2, p, atol=1e-9)
    assert math.cos(h2 - hh) == pytest.approx(1.0)


@settings(max_examples=60, deadline=None)
@given(
    vx=st.floats(-5, 5),
    vy=st.floats(-5, 5),
    h=st.floats(-10, 10),
    fov=st.floats(-5, 5),
    reverse=st.booleans(),
)
def test_commands_are_bounded(vx, vy, h, fov, reverse):
    speed, yaw = diffdrive_command(
        [vx, vy], h, 1.2, 0.8, 0.1, fov_yaw_rate=fov, allow_reverse=reverse
    )
    assert abs(speed) <= 1.2 + 1e-12 and abs(yaw) <= 0.8 + 1e-12
    if not reverse:
        assert speed >= 0


def test_closed_loop_aligns_with_v_star():
    # Following a fixed v* at 60 deg, the base turns onto it and then drives along it.
    v_star = 1.0 * np.array([math.cos(1.0), math.sin(1.0)])
    p, h = np.zeros(2), 0.0
    for _ in range(30):
        speed, yaw = diffdrive_command(v_star, h, 1.2, 1.5, 0.1)
        p, h = unicycle_step(p, h, speed, yaw, 0.1)
    assert h == pytest.approx(1.0, abs=1e-6)
    speed, _ = diffdrive_command(v_star, h, 1.2, 1.5, 0.1)
    assert speed == pytest.approx(1.0, abs=1e-6)


def test_the_turn_starts_from_the_heading_setpoint():
    # The yaw loop already steers to v*'s direction (0.3 rad) and the body lags at 0: no
    # further turn is asked for; the forward speed still follows the measured heading.
    v_star = 0.8 * np.array([math.cos(0.3), math.sin(0.3)])
    speed, yaw = diffdrive_command(v_star, 0.0, 1.2, 1.5, 0.1, heading_setpoint=0.3)
    assert yaw == pytest.approx(0.0, abs=1e-12)
    assert speed == pytest.approx(0.8 * math.cos(0.3))
    assert diffdrive_command(v_star, 0.0, 1.2, 1.5, 0.1, heading_setpoint=0.0) == (
        diffdrive_command(v_star, 0.0, 1.2, 1.5, 0.1)
    )


def _overshoot(use_setpoint: bool) -> float:
    """Largest heading overshoot (rad) past v*'s direction (1 rad) of a base whose heading
    follows its yaw set-point with a first-order lag of 0.3 s."""
    v_star = np.array([math.cos(1.0), math.sin(1.0)])
    heading = setpoint = 0.0
    worst = 0.0
    for _ in range(100):
        _, yaw = diffdrive_command(
            v_star, heading, 1.2, 1.5, 0.1, heading_setpoint=setpoint if use_setpoint else None
        )
        setpoint += yaw * 0.1
        for _ in range(10):  # the yaw loop, 10 ms sub-steps
            heading += (setpoint - heading) * 0.01 / 0.3
        worst = max(worst, heading - 1.0)
    return worst


def test_a_lagging_heading_does_not_wind_the_setpoint_up():
    # Turning from the measured heading asks again for the turn still under way: the
    # set-point runs ahead and the heading overshoots; from the set-point it does not.
    assert _overshoot(use_setpoint=False) > 0.1  # 0.14 rad
    assert _overshoot(use_setpoint=True) < 1e-9
