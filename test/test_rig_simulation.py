"""RigSimulation composes drive, exciter, rope model and accelerometer, one sample at a time."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hoist_rig_sim.model import (
    ModelDivergenceError,
    ParameterError,
    RigParameters,
    RopeInputs,
    RopeModel,
    simulate,
)
from hoist_rig_sim.plant import (
    DRIVE_STATES,
    Accelerometer,
    AccelerometerParameters,
    Drive,
    DriveState,
    Exciter,
    ExciterParameters,
)
from hoist_rig_sim.rig import CommandDerivativeEstimator, RigConfig, RigSample, RigSimulation

FIELDS = (
    'length',
    'speed',
    'acceleration',
    'excitation',
    'excitation_velocity',
    'excitation_acceleration',
)
NOISE_FREE = AccelerometerParameters(noise_density=0.0, precision=0.0, anti_alias_cutoff=0.0)


def run(rig: RigSimulation, setpoints: list[float], commands: list[float]) -> list[RigSample]:
    return [
        rig.step_sample(motor_setpoint=s, exciter_command=c, command_age=0.0)
        for s, c in zip(setpoints, commands, strict=True)
    ]


def lowering_then_braking(count: int) -> list[float]:
    """Motor setpoints (rad/s): lower the car for the first half, then stop."""
    return [60.0 if k < count // 2 else 0.0 for k in range(count)]


def sine_commands(count: int, rate: float, amplitude: float = 5e-4) -> list[float]:
    return [amplitude * math.sin(2.0 * math.pi * 4.0 * (k + 1) / rate) for k in range(count)]


class RecordedMotion:
    """A prescribed motion that replays the rig's l, v, a at its sample times."""

    def __init__(self, rows: np.ndarray, rate: float) -> None:
        self.rows = rows
        self.rate = rate

    def at(self, t: np.ndarray) -> np.ndarray:
        index = np.rint(np.asarray(t) * self.rate).astype(int)
        assert np.allclose(index / self.rate, t, atol=1e-12)
        return self.rows[index]

    def sample_many(self, t: np.ndarray) -> tuple[np.ndarray, ...]:
        rows = self.at(t)
        return rows[:, 0], rows[:, 1], rows[:, 2], np.zeros(len(rows))


class RecordedExcitation(RecordedMotion):
    """A prescribed excitation that replays the rig's e, e', e'' at its sample times."""

    def sample_many(self, t: np.ndarray) -> tuple[np.ndarray, ...]:
        rows = self.at(t)
        return rows[:, 3], rows[:, 4], rows[:, 5]


def input_rows(config: RigConfig, samples: list[RigSample]) -> np.ndarray:
    """[l, v, a, e, e', e''] at t = 0 (at rest) and at the end of every sample."""
    first = [config.start_length, 0.0, 0.0, 0.0, 0.0, 0.0]
    rest = [
        [
            s.length,
            s.speed,
            s.acceleration,
            s.excitation,
            s.excitation_velocity,
            s.excitation_acceleration,
        ]
        for s in samples
    ]
    return np.array([first, *rest])


def test_samples_are_spaced_exactly_one_sensor_period_from_zero() -> None:
    sensor = AccelerometerParameters(rate=400.0, anti_alias_cutoff=100.0)
    rig = RigSimulation(RigConfig(accelerometer=sensor))
    samples = run(rig, [0.0] * 5, [0.0] * 5)
    assert rig.sample_period == 1.0 / 400.0
    assert [s.number for s in samples] == [1, 2, 3, 4, 5]
    assert [s.time for s in samples] == [k / 400.0 for k in range(1, 6)]
    assert rig.index == 5
    assert rig.time == 5 / 400.0


def test_rope_path_equals_simulate_fixed_for_the_recorded_inputs() -> None:
    """The rope part is the offline 'fixed' method fed with the drive's and exciter's outputs."""
    config = RigConfig(accelerometer=NOISE_FREE, initial_amplitude=2e-3)
    rig = RigSimulation(config)
    count = 600
    rate = config.accelerometer.rate
    samples = run(rig, lowering_then_braking(count), sine_commands(count, rate))
    rows = input_rows(config, samples)
    result = simulate(
        config.rig,
        RecordedMotion(rows, rate),  # type: ignore[arg-type]
        RecordedExcitation(rows, rate),  # type: ignore[arg-type]
        duration=count / rate,
        rate=rate,
        initial_amplitude=config.initial_amplitude,
    )
    assert max(s.speed for s in samples) > 0.1  # the drive did move the rope
    np.testing.assert_allclose(result.l[1:], [s.length for s in samples], rtol=0, atol=0)
    scale = float(np.max(np.abs(result.accel_sensor)))
    assert scale > 1e-3  # the rope does move
    np.testing.assert_allclose(
        [s.transverse_acceleration for s in samples],
        result.accel_sensor[1:],
        rtol=0,
        atol=1e-12 * scale,
    )
    snapshot = rig.rope_snapshot()
    assert snapshot.sensor_displacement == pytest.approx(result.y_sensor[-1], abs=1e-15)
    np.testing.assert_array_equal(snapshot.q, result.q[-1])
    np.testing.assert_array_equal(snapshot.q_dot, result.q_dot[-1])
    assert snapshot.energy == pytest.approx(result.energy[-1], rel=1e-12)


def test_rope_path_equals_rope_model_step_and_material_acceleration() -> None:
    """Each sample is one RopeModel.step from the previous inputs to the new ones.

    The sensor reads the material acceleration at l - sensor.distance_above_car at its end.
    """
    config = RigConfig(
        rig=RigParameters.from_flat({'model.modes': 6}),
        accelerometer=NOISE_FREE,
        initial_amplitude=1e-3,
    )
    rig = RigSimulation(config)
    samples = run(rig, lowering_then_braking(300), sine_commands(300, 1000.0))
    model = RopeModel(config.rig)
    state = model.initial_state(length=config.start_length, amplitude=1e-3)
    rows = input_rows(config, samples)
    inputs = [RopeInputs(**dict(zip(FIELDS, row, strict=True))) for row in rows]
    for k, sample in enumerate(samples):
        state = model.step(state, 1e-3, inputs[k], inputs[k + 1])
        x_sensor = model.sensor_position(sample.length)
        expected = model.material_acceleration(state, inputs[k + 1], x_sensor)
        assert sample.transverse_acceleration == pytest.approx(expected, rel=1e-12, abs=1e-14)
    y_sensor = model.displacement(state, inputs[-1], model.sensor_position(samples[-1].length))
    assert rig.rope_snapshot().sensor_displacement == pytest.approx(y_sensor, rel=1e-12)
    np.testing.assert_array_equal(rig.rope_snapshot().q, state.q)


def test_noise_free_sensor_reads_the_specific_force_of_the_rope() -> None:
    rig = RigSimulation(RigConfig(accelerometer=NOISE_FREE))
    samples = run(rig, lowering_then_braking(200), sine_commands(200, 1000.0))
    g = rig.config.rig.gravity
    assert samples[0].measured[0] == pytest.approx(-g, abs=1e-3)  # at rest: -g along x
    for sample in samples:
        assert sample.measured == sample.specific_force
        assert sample.specific_force == (
            sample.acceleration - g,
            sample.transverse_acceleration,
            0.0,
        )
    assert max(s.acceleration for s in samples) > 0.1  # the drive accelerated


def test_noisy_sensor_repeats_its_stream_from_the_seed_and_after_reset() -> None:
    config = RigConfig(seed=7)
    first = run(RigSimulation(config), [30.0] * 50, [1e-4] * 50)
    rig = RigSimulation(config)
    second = run(rig, [30.0] * 50, [1e-4] * 50)
    assert [s.measured for s in first] == [s.measured for s in second]
    assert first[10].measured[1] != first[10].specific_force[1]  # noise is on
    rig.reset()
    assert rig.index == 0
    assert rig.last_sample is None
    assert run(rig, [30.0] * 50, [1e-4] * 50) == first
    other = run(RigSimulation(RigConfig(seed=8)), [30.0] * 50, [1e-4] * 50)
    assert other[10].measured != first[10].measured


def test_sheave_joint_follows_the_contract_convention() -> None:
    config = RigConfig(initial_length=2.0)
    rig = RigSimulation(config)
    sample = run(rig, [80.0] * 400, [0.0] * 400)[-1]
    radius = config.drive.sheave_radius
    assert sample.sheave_angle == pytest.approx((sample.length - 0.8) / radius, rel=1e-12)
    assert sample.sheave_speed == pytest.approx(sample.speed / radius, rel=1e-12)
    assert sample.sheave_speed > 0.0


def test_divergence_faults_the_rig_keeps_the_last_good_state_and_reset_recovers() -> None:
    config = RigConfig(
        exciter=ExciterParameters(ideal=True, stroke_limit=1.0), accelerometer=NOISE_FREE
    )
    rig = RigSimulation(config)
    good = run(rig, [40.0] * 20, [1e-4] * 20)[-1]
    q_good = rig.rope_snapshot().q
    with pytest.raises(ModelDivergenceError, match='diverged'):
        rig.step_sample(motor_setpoint=40.0, exciter_command=0.95, command_age=0.0)
    assert rig.fault is not None and 't = 0.021' in rig.fault
    assert rig.last_sample == good
    assert rig.index == 20
    assert rig.rope_snapshot().q == q_good
    with pytest.raises(ModelDivergenceError, match='FAULT'):
        rig.step_sample(motor_setpoint=40.0, exciter_command=0.0, command_age=0.0)
    rig.reset()
    assert rig.fault is None
    sample = rig.step_sample(motor_setpoint=0.0, exciter_command=0.0, command_age=0.0)
    assert sample.number == 1
    assert all(math.isfinite(x) for x in sample.measured)


def test_divergence_brakes_the_drive_where_it_stands() -> None:
    config = RigConfig(exciter=ExciterParameters(ideal=True, stroke_limit=1.0))
    rig = RigSimulation(config)
    run(rig, [100.0] * 300, [0.0] * 300)
    with pytest.raises(ModelDivergenceError):
        rig.step_sample(motor_setpoint=100.0, exciter_command=0.95, command_age=0.0)
    rig_length = rig.last_sample.length  # type: ignore[union-attr]
    drive = rig._drive.output
    assert drive.speed == 0.0
    assert drive.length == pytest.approx(rig_length, abs=1e-3)


def test_limit_switch_latches_a_fault_that_only_reset_clears() -> None:
    rig = RigSimulation(RigConfig())
    samples = run(rig, [-50.0] * 800, [0.0] * 800)  # raising the car from the top
    assert samples[-1].drive_state is DriveState.FAULT_LIMIT_UPPER
    upper, _ = rig._drive.limit_switch_lengths
    assert samples[-1].length == upper
    assert samples[-1].speed == 0.0
    refused = rig.step_sample(motor_setpoint=-10.0, exciter_command=0.0, command_age=0.0)
    assert refused.setpoint_refused
    rig.reset()
    assert rig.drive_state is DriveState.READY
    assert run(rig, [0.0], [0.0])[0].length == 0.8


def test_stale_commands_stop_the_drive_with_a_warning_state() -> None:
    rig = RigSimulation(RigConfig(initial_length=2.0))
    run(rig, [80.0] * 500, [0.0] * 500)
    timeout = rig.config.drive.reference_timeout
    stale = [
        rig.step_sample(motor_setpoint=80.0, exciter_command=0.0, command_age=timeout + 0.1)
        for _ in range(2000)
    ]
    assert stale[0].drive_state is DriveState.STOPPING_NO_REFERENCE
    assert stale[-1].speed == 0.0
    never = rig.step_sample(motor_setpoint=80.0, exciter_command=0.0, command_age=math.inf)
    assert never.drive_state is DriveState.STOPPING_NO_REFERENCE


def test_ideal_exciter_follows_the_command_with_estimated_derivatives() -> None:
    config = RigConfig(exciter=ExciterParameters(ideal=True), derivative_cutoff=20.0)
    rig = RigSimulation(config)
    rate, slope = 1000.0, 2e-3  # a ramp u = slope t (m/s)
    samples = run(rig, [0.0] * 500, [slope * (k + 1) / rate for k in range(500)])
    assert [s.excitation for s in samples] == [s.exciter_command for s in samples]
    assert samples[-1].excitation_velocity == pytest.approx(slope, rel=1e-6)
    assert samples[-1].excitation_acceleration == pytest.approx(0.0, abs=1e-6)


def test_invalid_inputs_are_refused_before_the_model_sees_them() -> None:
    rig = RigSimulation(RigConfig())
    stroke = rig.config.exciter.stroke_limit
    for bad in (math.nan, math.inf, -math.inf, 1.01 * stroke, True, 'x'):
        with pytest.raises(ParameterError) as error:
            rig.validate_exciter_command(bad)
        assert error.value.name == 'exciter_command'
    limit = rig.config.drive.max_motor_speed
    for bad in (math.nan, math.inf, 1.01 * limit):
        with pytest.raises(ParameterError):
            rig.validate_motor_setpoint(bad)
    assert rig.validate_exciter_command(-stroke) == -stroke
    with pytest.raises(ParameterError):
        rig.step_sample(motor_setpoint=0.0, exciter_command=math.nan, command_age=0.0)
    assert rig.index == 0


def test_config_from_flat_reads_the_node_parameter_names() -> None:
    config = RigConfig.from_flat(
        {
            'rope.youngs_modulus': 1e11,
            'model.modes': 6,  # at most 6 at 500 Hz (model.resolution)
            'drive.gear_ratio': 12.0,
            'exciter.ideal': True,
            'accelerometer.rate': 500.0,
            'accelerometer.anti_alias_cutoff': 125.0,
            'initial_length': 0.0,
            'seed': -1,
            'ideal_exciter.derivative_cutoff': 5.0,
        }
    )
    assert config.rig.rope.youngs_modulus == 1e11
    assert config.rig.model.modes == 6
    assert config.drive.gear_ratio == 12.0
    assert config.exciter.ideal
    assert config.accelerometer.rate == 500.0
    assert config.initial_length is None and config.start_length == 0.8
    assert config.seed is None
    assert config.derivative_cutoff == 5.0
    with pytest.raises(ParameterError) as error:
        RigConfig.from_flat({'initial_length': 7.0})
    assert error.value.name == 'initial_length'
    with pytest.raises(ParameterError) as error:
        RigConfig.from_flat({'drive.no_such': 1.0})
    assert error.value.name == 'drive.no_such'
    with pytest.raises(ParameterError):
        RigConfig.from_flat({'rope.linear_density': -1.0})


def test_rope_snapshot_reports_energy_tension_modes_and_frequencies() -> None:
    config = RigConfig(initial_amplitude=1e-3, initial_length=2.0)
    rig = RigSimulation(config)
    before = rig.rope_snapshot()
    model = RopeModel(config.rig)
    state = model.initial_state(length=2.0, amplitude=1e-3)
    inputs = RopeInputs(length=2.0)
    assert before.energy == pytest.approx(model.energy(state, inputs), rel=1e-12)
    assert before.top_tension_change == pytest.approx(
        model.top_tension_change(state, inputs), rel=1e-12
    )
    np.testing.assert_allclose(before.natural_frequencies, model.natural_frequencies(2.0))
    assert before.q[0] == pytest.approx(1e-3 / math.sqrt(2.0))
    assert len(before.q) == len(before.q_dot) == config.rig.model.modes
    moved = run(rig, [80.0] * 300, [0.0] * 300)[-1]
    after = rig.rope_snapshot()
    assert moved.length > 2.01
    np.testing.assert_allclose(after.natural_frequencies, model.natural_frequencies(moved.length))
    assert after.natural_frequencies[0] < before.natural_frequencies[0]  # a longer rope


def test_a_block_gives_the_same_samples_as_step_sample_one_by_one() -> None:
    """step_block with held commands is step_sample repeated, noise stream included."""
    config = RigConfig(
        initial_length=2.0,
        seed=5,
        accelerometer=AccelerometerParameters(
            bias_mean=0.02, dynamic_bias_stddev=0.01, dynamic_bias_correlation_time=0.5
        ),
    )
    one_by_one, blocked = RigSimulation(config), RigSimulation(config)
    held = {'motor_setpoint': 70.0, 'exciter_command': 3e-4, 'command_age': 0.0}
    count = 5000  # more than one block of the sensor's pre-drawn normal variates
    expected = [one_by_one.step_sample(**held) for _ in range(count)]
    first = blocked.step_block(1234, **held)
    rest = blocked.step_block(count - 1234, **held)
    assert (first.done, rest.done, first.fault, rest.fault) == (1234, count - 1234, None, None)
    samples = [first.sample(k) for k in range(first.done)]
    samples += [rest.sample(k) for k in range(rest.done)]
    assert samples == expected
    np.testing.assert_array_equal(rest.number, np.arange(1235, count + 1))
    np.testing.assert_array_equal(rest.measured[-1], expected[-1].measured)
    assert [DRIVE_STATES[code] for code in rest.drive_state[-3:]] == [DriveState.RUNNING] * 3
    assert blocked.index == count and blocked.last_sample == expected[-1]
    np.testing.assert_array_equal(blocked.rope_snapshot().q, one_by_one.rope_snapshot().q)
    assert one_by_one.step_sample(**held) == blocked.step_sample(**held)


def test_a_block_stops_at_a_divergence_with_the_samples_before_it() -> None:
    config = RigConfig(
        exciter=ExciterParameters(ideal=True, stroke_limit=1.0), accelerometer=NOISE_FREE
    )
    rig = RigSimulation(config)
    run(rig, [40.0] * 20, [1e-4] * 20)
    q_good = rig.rope_snapshot().q
    block = rig.step_block(50, motor_setpoint=40.0, exciter_command=0.95, command_age=0.0)
    assert block.done == 0 and block.fault is not None and 'diverged' in block.fault
    assert rig.fault == block.fault and rig.index == 20
    assert rig.rope_snapshot().q == q_good
    assert rig._drive.output.speed == 0.0  # braked where it stands
    with pytest.raises(ModelDivergenceError, match='FAULT'):
        rig.step_block(1, motor_setpoint=0.0, exciter_command=0.0, command_age=0.0)
    rig.reset()
    assert rig.step_block(3, motor_setpoint=0.0, exciter_command=0.0, command_age=0.0).done == 3


def test_a_block_refuses_bad_arguments_before_anything_moves() -> None:
    rig = RigSimulation(RigConfig())
    held = {'motor_setpoint': 10.0, 'exciter_command': 0.0, 'command_age': 0.0}
    for count in (-1, 2.5, True, '3'):
        with pytest.raises(ParameterError) as error:
            rig.step_block(count, **held)  # type: ignore[arg-type]
        assert error.value.name == 'count'
    for name, bad in (
        ('motor_setpoint', math.nan),
        ('exciter_command', 1.0),
        ('command_age', -1.0),
    ):
        with pytest.raises(ParameterError):
            rig.step_block(10, **(held | {name: bad}))
    assert rig.index == 0 and rig.last_sample is None
    empty = rig.step_block(0, **held)
    assert empty.done == 0 and empty.measured.shape == (0, 3)


@pytest.mark.parametrize('ideal', [False, True])
def test_the_rigs_drive_exciter_and_sensor_are_the_plant_models_float_for_float(ideal) -> None:
    """One implementation: the rig's samples are what the plant classes give for its inputs."""
    config = RigConfig(
        initial_length=2.0,
        seed=11,
        exciter=ExciterParameters(ideal=ideal),
        accelerometer=AccelerometerParameters(
            bias_mean=0.03, dynamic_bias_stddev=0.02, dynamic_bias_correlation_time=0.2
        ),
    )
    rig = RigSimulation(config)
    count, dt = 1500, rig.sample_period
    setpoints = [80.0 * math.sin(2.0 * math.pi * k / 1000.0) for k in range(count)]
    commands = sine_commands(count, config.accelerometer.rate, amplitude=2e-3)
    ages = [0.0 if k < 1000 else 0.6 for k in range(count)]  # the watchdog fires at the end
    samples = [
        rig.step_sample(motor_setpoint=s, exciter_command=c, command_age=a)
        for s, c, a in zip(setpoints, commands, ages, strict=True)
    ]
    drive = Drive(config.drive, config.rig, initial_length=2.0)
    exciter = Exciter(config.exciter)
    estimator = CommandDerivativeEstimator(config.derivative_cutoff)
    sensor = Accelerometer(config.accelerometer, seed=11)
    for sample, s, c, a in zip(samples, setpoints, commands, ages, strict=True):
        out = drive.step(dt, setpoint=s, command_age=a)
        if ideal:
            velocity, acceleration = estimator.update(dt, c)
            e = exciter.step(dt, c, command_velocity=velocity, command_acceleration=acceleration)
        else:
            e = exciter.step(dt, c)
        measured = sensor.measure(sample.time, sample.specific_force)
        assert (sample.length, sample.speed, sample.acceleration, sample.jerk) == (
            out.length,
            out.speed,
            out.acceleration,
            out.jerk,
        )
        assert (sample.sheave_torque, sample.motor_speed, sample.drive_state) == (
            out.sheave_torque,
            out.motor_speed,
            out.state,
        )
        assert (sample.excitation, sample.excitation_velocity) == (e.displacement, e.velocity)
        assert sample.excitation_acceleration == e.acceleration
        assert sample.measured == measured
    assert samples[-1].drive_state is DriveState.STOPPING_NO_REFERENCE
    assert sensor.bias == rig._sensor.bias
