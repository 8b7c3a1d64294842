"""Frequency converter + motor + sheave against closed forms: ramps, lag, S-curve, limits."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from hoist_rig_sim.model import ParameterError, RigParameters, paper_down, paper_up
from hoist_rig_sim.plant import Drive, DriveOutput, DriveParameters, DriveState

RIG = RigParameters()
DT = 1e-3


def run(drive: Drive, setpoint: float, duration: float, *, dt: float = DT, command_age=0.0):
    steps = round(duration / dt)
    return [drive.step(dt, setpoint=setpoint, command_age=command_age) for _ in range(steps)]


def ideal_ramp_drive(**overrides) -> Drive:
    """Ramp generator only: no jerk limit, ideal motor, so the reference is the motor speed."""
    options = {'jerk_limit': 0.0, 'motor_time_constant': 0.0} | overrides
    return Drive(DriveParameters(**options), RIG, initial_length=2.0)


def test_ramp_time_to_speed_is_delta_over_acceleration_limit():
    drive = ideal_ramp_drive(acceleration_limit=80.0, deceleration_limit=40.0)
    outputs = run(drive, 100.0, 2.0)
    reference = np.array([out.motor_speed_reference for out in outputs])
    t = DT * np.arange(1, len(outputs) + 1)
    rising = t < 100.0 / 80.0 - 1e-9
    np.testing.assert_allclose(reference[rising], 80.0 * t[rising], rtol=1e-12)
    assert t[np.argmax(reference >= 100.0)] == pytest.approx(100.0 / 80.0, abs=1e-12)
    outputs = run(drive, 20.0, 3.0)
    reference = np.array([out.motor_speed_reference for out in outputs])
    assert DT * (np.argmax(reference <= 20.0) + 1) == pytest.approx(80.0 / 40.0, abs=1e-9)
    assert reference[-1] == 20.0


def test_motor_step_response_reaches_63_percent_at_one_time_constant():
    tau = 0.05
    drive = ideal_ramp_drive(acceleration_limit=1e6, motor_time_constant=tau)
    dt = 1e-5
    outputs = run(drive, 100.0, 3 * tau, dt=dt)
    speed = np.array([out.motor_speed for out in outputs])
    t = dt * np.arange(1, len(outputs) + 1)
    # The reference takes 1e-4 s to ramp up; the response is shifted by half of that.
    assert np.interp(tau + 0.5e-4, t, speed) / 100.0 == pytest.approx(
        1.0 - math.exp(-1.0), abs=1e-4
    )
    assert np.interp(2 * tau + 0.5e-4, t, speed) / 100.0 == pytest.approx(
        1.0 - math.exp(-2.0), abs=1e-4
    )


def test_jerk_limited_ramp_has_the_s_curve_shape():
    accel, jerk = 100.0, 1000.0
    drive = ideal_ramp_drive(acceleration_limit=accel, jerk_limit=jerk)
    outputs = run(drive, 100.0, 1.5)
    reference = np.array([out.motor_speed_reference for out in outputs])
    rope_acceleration = np.array([out.acceleration for out in outputs])
    motor_acceleration = rope_acceleration / drive.params.rope_per_motor_radian
    t = DT * np.arange(1, len(outputs) + 1)
    corner = accel / jerk  # end of the jerk phase: 0.1 s
    k = round(corner / DT) - 1
    assert reference[k] == pytest.approx(jerk * corner**2 / 2.0, rel=1e-9)
    assert motor_acceleration[k] == pytest.approx(accel, rel=1e-9)
    total = 100.0 / accel + accel / jerk  # 1.1 s
    assert t[np.argmax(reference >= 100.0 - 1e-9)] == pytest.approx(total, abs=DT)
    assert reference.max() <= 100.0 + 1e-9
    assert np.all(np.diff(reference) >= -1e-12)
    assert np.abs(motor_acceleration).max() <= accel * (1 + 1e-9)
    assert np.abs(np.diff(motor_acceleration)).max() <= jerk * DT * (1 + 1e-6)
    assert motor_acceleration[-1] == 0.0


def test_short_jerk_limited_ramp_is_a_triangle_in_acceleration():
    accel, jerk, delta = 100.0, 1000.0, 5.0
    drive = ideal_ramp_drive(acceleration_limit=accel, jerk_limit=jerk)
    dt = 1e-4
    outputs = run(drive, delta, 0.3, dt=dt)
    reference = np.array([out.motor_speed_reference for out in outputs])
    motor_acceleration = np.array([out.acceleration for out in outputs]) / (
        drive.params.rope_per_motor_radian
    )
    assert motor_acceleration.max() == pytest.approx(math.sqrt(jerk * delta), rel=1e-3)
    t = dt * np.arange(1, len(outputs) + 1)
    assert t[np.argmax(reference >= delta - 1e-9)] == pytest.approx(
        2 * math.sqrt(delta / jerk), abs=dt
    )


def test_length_is_the_integral_of_speed():
    drive = ideal_ramp_drive(acceleration_limit=80.0)  # 0.4 m/s^2 at the rope
    start = drive.output.length
    outputs = run(drive, 110.0, 110.0 / 80.0 + 1.0)  # ramp to 0.55 m/s, then 1 s cruise
    assert outputs[-1].speed == pytest.approx(0.55, rel=1e-12)
    expected = 0.55**2 / (2 * 0.4) + 0.55 * 1.0
    assert outputs[-1].length - start == pytest.approx(expected, abs=1e-9)

    drive = Drive(DriveParameters(), RIG, initial_length=2.0)  # jerk limit and motor lag
    outputs = [drive.output]
    for k in range(3000):
        setpoint = 120.0 * math.sin(2 * math.pi * k * DT / 1.5)
        outputs.append(drive.step(DT, setpoint=setpoint))
    speed = np.array([out.speed for out in outputs])
    length = np.array([out.length for out in outputs])
    trapezoid = np.concatenate([[0.0], np.cumsum((speed[1:] + speed[:-1]) / 2 * DT)])
    np.testing.assert_allclose(length - length[0], trapezoid, atol=1e-6)
    angle = np.array([out.sheave_angle for out in outputs])
    np.testing.assert_allclose(angle, (length - 2.0) / drive.params.sheave_radius, atol=1e-12)
    sheave_speed = np.array([out.sheave_speed for out in outputs])
    np.testing.assert_allclose(sheave_speed * drive.params.sheave_radius, speed, rtol=1e-12)


def test_one_long_step_equals_many_short_ones():
    coarse = Drive(DriveParameters(), RIG, initial_length=2.0)
    fine = Drive(DriveParameters(), RIG, initial_length=2.0)
    big = coarse.step(1.0, setpoint=100.0)
    small = run(fine, 100.0, 1.0)[-1]
    for name in ('length', 'speed', 'acceleration', 'jerk', 'motor_speed_reference'):
        assert getattr(big, name) == pytest.approx(getattr(small, name), rel=1e-9, abs=1e-9)


@pytest.mark.parametrize(('profile', 'start'), [(paper_down(RIG), 0.8), (paper_up(RIG), 4.8)])
def test_defaults_follow_the_papers_motion(profile, start):
    params = DriveParameters()
    drive = Drive(params, RIG, initial_length=start)
    steps = round((profile.duration + 1.0) / DT)
    outputs = [
        drive.step(DT, setpoint=params.motor_speed(profile.sample(k * DT).speed))
        for k in range(steps)
    ]
    speed = np.array([out.speed for out in outputs])
    acceleration = np.array([out.acceleration for out in outputs])
    assert np.abs(speed).max() == pytest.approx(0.55, rel=1e-3)
    assert np.abs(acceleration).max() == pytest.approx(0.4, rel=5e-3)
    assert outputs[-1].length == pytest.approx(profile.end_length, abs=1e-3)
    assert not any(out.state.is_fault for out in outputs)
    assert outputs[-1].state is DriveState.READY


def test_kinematics_are_continuous_for_the_rope_stepper():
    drive = Drive(DriveParameters(), RIG, initial_length=2.0)
    outputs = [drive.output]
    for setpoint in (100.0, -60.0, 0.0):
        outputs += run(drive, setpoint, 1.0)
    acceleration = np.array([out.acceleration for out in outputs])
    jerk = np.array([out.jerk for out in outputs])
    bound = np.maximum(np.abs(jerk[1:]), np.abs(jerk[:-1])) * DT
    # (+1e-9: at rest the lag's tail is cut below 1e-9 rad/s)
    assert np.all(np.abs(np.diff(acceleration)) <= bound * 1.001 + 1e-9)
    # with S-curve and motor lag even the jerk is continuous: it changes by <= J/tau * dt
    params = drive.params
    jerk_rate = params.jerk_limit * params.rope_per_motor_radian / params.motor_time_constant
    assert np.abs(np.diff(jerk)).max() <= jerk_rate * DT * 1.001


def test_lower_limit_switch_trips_latches_and_refuses_motion_into_it():
    params = DriveParameters()
    drive = Drive(params, RIG, initial_length=RIG.travel.max_length)
    switch = RIG.travel.max_length + params.limit_overtravel
    assert drive.limit_switch_lengths[1] == switch
    outputs = run(drive, 50.0, 2.0)
    trip = next(k for k, out in enumerate(outputs) if out.state.is_fault)
    assert outputs[trip - 1].length < switch
    tripped = outputs[trip]
    assert tripped.state is DriveState.FAULT_LIMIT_LOWER
    assert (tripped.length, tripped.speed, tripped.acceleration, tripped.motor_speed) == (
        switch,
        0.0,
        0.0,
        0.0,
    )
    still = outputs[-1]
    assert still.length == switch and still.speed == 0.0 and still.setpoint_refused
    assert still.state is DriveState.FAULT_LIMIT_LOWER

    away = run(drive, -50.0, 0.5)
    assert away[-1].speed < 0.0 and away[-1].length < switch
    assert away[-1].state is DriveState.FAULT_LIMIT_LOWER and not away[-1].setpoint_refused
    run(drive, 0.0, 1.0)
    drive.reset_fault()
    assert drive.state is DriveState.READY
    back = run(drive, 50.0, 0.5)
    assert back[-1].speed > 0.0 and back[-1].state is DriveState.RUNNING


def test_upper_limit_switch_mirrors_the_lower_one():
    params = DriveParameters()
    drive = Drive(params, RIG)  # starts at travel.min_length, car at the top
    outputs = run(drive, -50.0, 1.0)
    assert outputs[-1].state is DriveState.FAULT_LIMIT_UPPER
    assert outputs[-1].length == RIG.travel.min_length - params.limit_overtravel
    assert run(drive, -50.0, 0.2)[-1].setpoint_refused
    assert run(drive, 50.0, 0.5)[-1].speed > 0.0


def test_loss_of_reference_ramps_to_a_stop_and_recovers():
    drive = ideal_ramp_drive(deceleration_limit=50.0)
    run(drive, 100.0, 2.0)
    timeout = drive.params.reference_timeout
    assert run(drive, 100.0, 0.1, command_age=timeout)[-1].state is DriveState.RUNNING
    stopping = run(drive, 100.0, 3.0, command_age=timeout + 0.1)
    assert all(out.state is DriveState.STOPPING_NO_REFERENCE for out in stopping)
    reference = np.array([out.motor_speed_reference for out in stopping])
    assert DT * (np.argmax(reference <= 0.0) + 1) == pytest.approx(100.0 / 50.0, abs=1e-9)
    assert stopping[-1].speed == 0.0
    never = run(drive, 100.0, 0.1, command_age=math.inf)
    assert never[-1].state is DriveState.STOPPING_NO_REFERENCE
    resumed = run(drive, 30.0, 1.0, command_age=0.0)
    assert resumed[-1].state is DriveState.RUNNING
    assert resumed[-1].motor_speed_reference == 30.0


@pytest.mark.parametrize('setpoint', [math.nan, math.inf, -math.inf, 150.1, -1e9, '1.0', None])
def test_bad_setpoints_are_refused_before_the_model_moves(setpoint):
    drive = Drive(DriveParameters(), RIG)
    before = drive.output
    with pytest.raises(ParameterError) as caught:
        drive.validate_setpoint(setpoint)
    assert caught.value.name == 'setpoint'
    with pytest.raises(ParameterError) as caught:
        drive.step(DT, setpoint=setpoint)
    assert caught.value.name == 'setpoint'
    assert drive.output is before
    assert drive.validate_setpoint(-150) == -150.0


@pytest.mark.parametrize(
    ('keywords', 'name'),
    [
        ({'dt': 0.0}, 'dt'),
        ({'dt': math.nan}, 'dt'),
        ({'command_age': math.nan}, 'command_age'),
        ({'command_age': -1.0}, 'command_age'),
    ],
)
def test_bad_step_inputs_name_the_input(keywords, name):
    drive = Drive(DriveParameters(), RIG)
    arguments = {'dt': DT, 'setpoint': 1.0, 'command_age': 0.0} | keywords
    dt = arguments.pop('dt')
    with pytest.raises(ParameterError) as caught:
        drive.step(dt, **arguments)
    assert caught.value.name == name


def test_sheave_torque_is_rope_tension_times_radius():
    params = DriveParameters()
    drive = ideal_ramp_drive(acceleration_limit=80.0)
    rest = drive.output
    mass = RIG.car.mass + RIG.rope.linear_density * rest.length
    assert rest.sheave_torque == pytest.approx(mass * RIG.gravity * params.sheave_radius)
    moving = run(drive, 100.0, 0.5)[-1]
    assert moving.acceleration == pytest.approx(0.4)
    mass = RIG.car.mass + RIG.rope.linear_density * moving.length
    assert moving.sheave_torque == pytest.approx(
        mass * (RIG.gravity - 0.4) * params.sheave_radius, rel=1e-12
    )


def test_reset_returns_to_rest_with_faults_cleared():
    drive = Drive(DriveParameters(), RIG, initial_length=4.8)
    run(drive, 100.0, 1.0)
    assert drive.state.is_fault
    drive.reset(length=3.0)
    out = drive.output
    assert isinstance(out, DriveOutput)
    assert (out.length, out.speed, out.sheave_angle, out.state) == (
        3.0,
        0.0,
        0.0,
        DriveState.READY,
    )
    with pytest.raises(ParameterError) as caught:
        drive.reset(length=10.0)
    assert caught.value.name == 'initial_length'


def test_conversions_make_the_papers_speed_reachable():
    params = DriveParameters()
    assert params.rope_per_motor_radian == pytest.approx(0.005)
    assert params.motor_speed(0.55) == pytest.approx(110.0)
    assert params.rope_speed(params.max_motor_speed) > RIG.travel.max_speed
    assert params.rope_speed(params.acceleration_limit) > RIG.travel.max_acceleration
    assert params.rope_speed(params.jerk_limit) > RIG.travel.max_jerk


@pytest.mark.parametrize(
    ('field', 'value'),
    [
        ('gear_ratio', -1.0),
        ('sheave_radius', 0.0),
        ('acceleration_limit', math.nan),
        ('jerk_limit', -1.0),
        ('motor_time_constant', math.inf),
        ('reference_timeout', 0.0),
    ],
)
def test_parameters_are_validated_by_name(field, value):
    with pytest.raises(ParameterError) as caught:
        DriveParameters(**{field: value})
    assert caught.value.name == f'drive.{field}'
    assert f'drive.{field}' in str(caught.value)


def test_parameters_round_trip_through_flat_names():
    params = DriveParameters(gear_ratio=12.0)
    flat = params.to_flat()
    assert flat['drive.gear_ratio'] == 12.0
    assert set(flat) == set(DriveParameters.descriptions())
    changed = params.with_overrides({'drive.jerk_limit': 0.0, 'rope.diameter': 1.0})
    assert changed.jerk_limit == 0.0 and changed.gear_ratio == 12.0
    with pytest.raises(ParameterError) as caught:
        params.with_overrides({'drive.gear': 3.0})
    assert caught.value.name == 'drive.gear'


def test_the_plant_imports_no_ros():
    code = (
        'import sys, hoist_rig_sim.plant; print(any(m.startswith("rclpy") for m in sys.modules))'
    )
    result = subprocess.run(
        [sys.executable, '-c', code], capture_output=True, text=True, check=True
    )
    assert result.stdout.strip() == 'False'
