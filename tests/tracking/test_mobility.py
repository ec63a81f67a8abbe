"""Section 3.8 low-level control: the differential-drive controller and the unicycle model."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from aerial_vantage.tracking.mobility import (
    diffdrive_command,
    free_run,
    guarded_speed,
    stopping_offset,
    unicycle_step,
    wrap_angle,
)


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


def test_max_forward_bounds_the_speed_and_leaves_the_turn():
    v_star = 1.0 * np.array([math.cos(0.4), math.sin(0.4)])
    free = diffdrive_command(v_star, 0.0, 1.2, 1.5, 0.1)
    speed, yaw = diffdrive_command(v_star, 0.0, 1.2, 1.5, 0.1, max_forward=0.2)
    assert speed == pytest.approx(0.2) and yaw == pytest.approx(free[1])
    assert diffdrive_command(v_star, 0.0, 1.2, 1.5, 0.1, max_forward=5.0) == free


def test_the_base_comes_to_rest_where_its_velocity_loop_takes_it():
    # Below a_max / gain = 1.6 m/s the loop decays with time constant 1 / gain: u / gain.
    np.testing.assert_allclose(stopping_offset([1.0, 0.0], 5.0, 8.0), [0.2, 0.0])
    # Above it, braking at a_max down to 1.6 m/s first: (4 - 2.56) / 16 + 1.6 / 5 = 0.41 m.
    np.testing.assert_allclose(stopping_offset([0.0, -2.0], 5.0, 8.0), [0.0, -0.41])
    # The point dynamics fly the command: at rest at once.
    np.testing.assert_array_equal(stopping_offset([1.0, 1.0], math.inf, 8.0), [0.0, 0.0])


def test_the_free_run_is_the_distance_to_the_first_point_in_the_swept_corridor():
    heading = math.pi / 2  # along +y
    # Straight ahead at 2 m: the disc of 0.6 m touches it after 1.4 m.
    assert free_run([[0.0, 2.0]], heading, 0.6) == pytest.approx(1.4)
    # 0.36 m beside the path at 2 m ahead: touched after 2 - sqrt(0.36 - 0.1296) = 1.52 m.
    assert free_run([[0.36, 2.0]], heading, 0.6) == pytest.approx(2.0 - math.sqrt(0.2304))
    # Beside the corridor, behind the centre, or not finite: never reached.
    assert free_run([[0.7, 1.0], [0.0, -0.3], [np.nan, 1.0]], heading, 0.6) == math.inf
    # Already within the disc ahead of the centre: no run at all.
    assert free_run([[0.1, 0.3]], heading, 0.6) == 0.0
    # Grazing the corridor's edge by less than ``graze``: not in it.
    assert free_run([[0.02, 0.599]], 0.0, 0.6) == 0.0
    assert free_run([[0.02, 0.599]], 0.0, 0.6, graze=0.01) == math.inf
    # From a start 0.5 m on along the path, 0.5 m less.
    assert free_run([[0.0, 2.0]], heading, 0.6, start=[0.0, 0.5]) == pytest.approx(0.9)


def test_the_guarded_speed_lets_the_base_come_to_rest_clear_of_the_points():
    # At 1 m/s along +x towards a point 2 m ahead: at rest 0.2 m on, 1.2 m left, over 0.1 s.
    v = guarded_speed([[2.0, 0.0]], 0.0, [1.0, 0.0], 0.6, 5.0, 8.0, 2.0, 0.1)
    assert v == pytest.approx(12.0)
    # Moving towards it so fast that even stopping now would not keep it clear: 0.
    assert guarded_speed([[1.0, 0.0]], 0.0, [2.0, 0.0], 0.6, 5.0, 8.0, 2.0, 0.1) == 0.0
    # Drifting sideways past the point (the velocity lags the heading): the rest point lies
    # beside the corridor's start and the point is reached sooner.
    drift = guarded_speed([[2.0, 0.5]], 0.0, [0.0, 1.0], 0.6, 5.0, 8.0, 2.0, 0.1)
    still = guarded_speed([[2.0, 0.5]], 0.0, [0.0, 0.0], 0.6, 5.0, 8.0, 2.0, 0.1)
    assert drift < still
    assert guarded_speed(np.zeros((0, 2)), 0.0, [1.0, 0.0], 0.6, 5.0, 8.0, 2.0, 0.1) == math.inf
    with pytest.raises(ValueError, match="positive"):
        guarded_speed([[2.0, 0.0]], 0.0, [1.0, 0.0], 0.6, 5.0, 8.0, 2.0, 0.0)
