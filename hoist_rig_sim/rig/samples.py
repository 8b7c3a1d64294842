"""What the rig gives per sample (no ROS): a RigSample, a RigBlock of many, a RopeSnapshot."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from hoist_rig_sim.errors import ModelDivergenceError
from hoist_rig_sim.plant import DRIVE_STATES, DriveState
from hoist_rig_sim.rig import _kernel

if TYPE_CHECKING:
    from hoist_rig_sim.rig.simulation import RigSimulation

__all__ = ['RigBlock', 'RigSample', 'RopeSnapshot', 'SamplesDone', 'sample_of']

FloatArray = NDArray[np.float64]


class RigSample(NamedTuple):
    """The rig at the end of one sample (a tuple: cheap to build at 1 kHz).

    Attributes:
        number: sample number k since the last reset (1 for the first sample).
        time: t = k / rate (s) since the last reset.
        measured: accelerometer output (a_x, a_y, a_z) (m/s^2): filtered, noisy, saturated,
            quantised; x down the rope, y transverse in the excitation plane.
        specific_force: the true specific force (f_x, f_y, f_z) (m/s^2) it measured.
        transverse_acceleration: noise-free transverse material acceleration at the sensor
            (m/s^2), = specific_force[1].
        length: rope length l (m).
        speed: v = dl/dt (m/s), positive lowering.
        acceleration: a = dv/dt (m/s^2).
        jerk: da/dt (m/s^3).
        excitation: e (m).
        excitation_velocity: e' (m/s).
        excitation_acceleration: e'' (m/s^2).
        sheave_angle: (l - travel.min_length) / sheave_radius (rad), positive paying out.
        sheave_speed: sheave angular velocity (rad/s).
        sheave_torque: torque of the car-side rope on the sheave (N m).
        motor_speed: motor shaft speed (rad/s).
        drive_state: status of the drive.
        setpoint_refused: the setpoint pointed into a latched limit and was replaced by 0.
        at_stroke_limit: the exciter is at a hard stop.
        motor_setpoint: the setpoint held over the sample (rad/s).
        exciter_command: the exciter command held over the sample (m).
    """

    number: int
    time: float
    measured: tuple[float, float, float]
    specific_force: tuple[float, float, float]
    transverse_acceleration: float
    length: float
    speed: float
    acceleration: float
    jerk: float
    excitation: float
    excitation_velocity: float
    excitation_acceleration: float
    sheave_angle: float
    sheave_speed: float
    sheave_torque: float
    motor_speed: float
    drive_state: DriveState
    setpoint_refused: bool
    at_stroke_limit: bool
    motor_setpoint: float
    exciter_command: float


class RopeSnapshot(NamedTuple):
    """The rope's state for plotting, computed on demand (tens of microseconds).

    Attributes:
        time: t since the last reset (s).
        sensor_displacement: transverse displacement y at the sensor (m).
        top_tension_change: dynamic tension change at the top (N), `RopeModel.top_tension_change`.
        energy: transverse vibration energy of Eq. 17 (J).
        q: modal coordinates q_1 .. q_n (m).
        q_dot: their rates (m/s).
        natural_frequencies: linear natural frequencies at rest at the current length (Hz).
    """

    time: float
    sensor_displacement: float
    top_tension_change: float
    energy: float
    q: tuple[float, ...]
    q_dot: tuple[float, ...]
    natural_frequencies: tuple[float, ...]


class RigBlock:
    """Samples advanced by one `RigSimulation.step_block` call, as arrays (one entry per sample).

    The fields after `fault` are those of RigSample for the samples done, in order: read-only
    views of the kernel's output rows, made when first read (a block costs nothing it is not
    asked for).

    Attributes:
        done: samples done (fewer than asked when the rope diverged).
        fault: the divergence that stopped the block (the rig is in FAULT), or None.
        number: sample numbers k (int64).
        time: t (s).
        measured: accelerometer output, shape (done, 3) (m/s^2).
        specific_force: the true specific force, shape (done, 3) (m/s^2).
        transverse_acceleration: m/s^2.
        length: m.
        speed: m/s.
        acceleration: m/s^2.
        jerk: m/s^3.
        excitation: m.
        excitation_velocity: m/s.
        excitation_acceleration: m/s^2.
        sheave_angle: rad.
        sheave_speed: rad/s.
        sheave_torque: N m.
        motor_speed: rad/s.
        drive_state: codes (int8): DriveState DRIVE_STATES[code].
        setpoint_refused: bool.
        at_stroke_limit: bool.
        motor_setpoint: rad/s (the held setpoint).
        exciter_command: m (the held command).
    """

    __slots__ = ('_first', '_rows', 'done', 'fault')

    def __init__(self, rows: FloatArray, first: int, fault: str | None) -> None:
        """Wrap the kernel's rows (OUTPUTS, done) of samples first, first + 1, ..."""
        rows.setflags(write=False)
        self._rows = rows
        self._first = first
        self.done: int = rows.shape[1]
        self.fault = fault

    def _row(self, offset: int) -> FloatArray:
        return self._rows[offset - _kernel.O_TIME]

    @property
    def number(self) -> NDArray[np.int64]:  # noqa: D102
        return _read_only(np.arange(self._first, self._first + self.done, dtype=np.int64))

    @property
    def time(self) -> FloatArray:  # noqa: D102
        return self._row(_kernel.O_TIME)

    @property
    def measured(self) -> FloatArray:  # noqa: D102
        row = _kernel.O_MEASURED - _kernel.O_TIME
        return self._rows[row : row + 3].T

    @property
    def specific_force(self) -> FloatArray:  # noqa: D102
        force = np.zeros((self.done, 3))
        force[:, 0] = self._row(_kernel.O_FORCE_X)
        force[:, 1] = self._row(_kernel.O_TRANSVERSE)
        return _read_only(force)

    @property
    def transverse_acceleration(self) -> FloatArray:  # noqa: D102
        return self._row(_kernel.O_TRANSVERSE)

    @property
    def length(self) -> FloatArray:  # noqa: D102
        return self._row(_kernel.O_LENGTH)

    @property
    def speed(self) -> FloatArray:  # noqa: D102
        return self._row(_kernel.O_SPEED)

    @property
    def acceleration(self) -> FloatArray:  # noqa: D102
        return self._row(_kernel.O_ACCELERATION)

    @property
    def jerk(self) -> FloatArray:  # noqa: D102
        return self._row(_kernel.O_JERK)

    @property
    def excitation(self) -> FloatArray:  # noqa: D102
        return self._row(_kernel.O_EXCITATION)

    @property
    def excitation_velocity(self) -> FloatArray:  # noqa: D102
        return self._row(_kernel.O_EXCITATION_VELOCITY)

    @property
    def excitation_acceleration(self) -> FloatArray:  # noqa: D102
        return self._row(_kernel.O_EXCITATION_ACCELERATION)

    @property
    def sheave_angle(self) -> FloatArray:  # noqa: D102
        return self._row(_kernel.O_SHEAVE_ANGLE)

    @property
    def sheave_speed(self) -> FloatArray:  # noqa: D102
        return self._row(_kernel.O_SHEAVE_SPEED)

    @property
    def sheave_torque(self) -> FloatArray:  # noqa: D102
        return self._row(_kernel.O_SHEAVE_TORQUE)

    @property
    def motor_speed(self) -> FloatArray:  # noqa: D102
        return self._row(_kernel.O_MOTOR_SPEED)

    @property
    def drive_state(self) -> NDArray[np.int8]:  # noqa: D102
        return _read_only(self._row(_kernel.O_DRIVE_STATE).astype(np.int8))

    @property
    def setpoint_refused(self) -> NDArray[np.bool_]:  # noqa: D102
        return _read_only(self._row(_kernel.O_REFUSED) != 0.0)

    @property
    def at_stroke_limit(self) -> NDArray[np.bool_]:  # noqa: D102
        return _read_only(self._row(_kernel.O_AT_STROKE_LIMIT) != 0.0)

    @property
    def motor_setpoint(self) -> FloatArray:  # noqa: D102
        return self._row(_kernel.O_MOTOR_SETPOINT)

    @property
    def exciter_command(self) -> FloatArray:  # noqa: D102
        return self._row(_kernel.O_EXCITER_COMMAND)

    def sample(self, k: int) -> RigSample:
        """Sample k of the block (0 <= k < done; negative from the end) as a RigSample."""
        if not -self.done <= k < self.done:
            raise IndexError(f'sample {k} of a block of {self.done}')
        o = self._rows[:, k].tolist()
        number = self._first + (k if k >= 0 else self.done + k)
        return sample_of(number, o, o[_kernel.OUTPUTS - 2], o[_kernel.OUTPUTS - 1])


_new_tuple = tuple.__new__  # RigSample(...) without the Python-level __new__ of NamedTuple


def _read_only(array: NDArray[Any]) -> NDArray[Any]:
    array.setflags(write=False)
    return array


def sample_of(
    index: int, o: list[float], motor_setpoint: float, exciter_command: float
) -> RigSample:
    """The RigSample of the kernel's outputs o (O_TIME .., as a list of floats)."""
    return _new_tuple(
        RigSample,
        (
            index,
            o[0],
            (o[1], o[2], o[3]),
            (o[4], o[5], 0.0),
            o[5],
            o[6],
            o[7],
            o[8],
            o[9],
            o[10],
            o[11],
            o[12],
            o[13],
            o[14],
            o[15],
            o[16],
            DRIVE_STATES[int(o[17])],
            o[18] != 0.0,
            o[19] != 0.0,
            motor_setpoint,
            exciter_command,
        ),
    )


class SamplesDone:
    """Samples just advanced, as the engine publishes them: a step_block, or one step_sample."""

    __slots__ = ('_block', '_joints', '_sample', 'done', 'fault', 'measured')

    def __init__(
        self,
        block: RigBlock | None,
        sample: RigSample | None,
        fault: str | None,
    ) -> None:
        self._block, self._sample, self.fault = block, sample, fault
        self._joints: tuple[list[float], list[float], list[float]] | None = None
        self.measured: list[Sequence[float]]
        if block is not None:
            self.done = block.done
            self.measured = block.measured.tolist()
        else:
            self.done = 0 if sample is None else 1
            self.measured = [] if sample is None else [sample.measured]

    @classmethod
    def step(
        cls, rig: RigSimulation, size: int, setpoint: float, command: float, age: float
    ) -> SamplesDone:
        """Advance `size` samples (>= 1) of `rig` with the commands held."""
        if size > 1:
            block = rig.step_block(
                size, motor_setpoint=setpoint, exciter_command=command, command_age=age
            )
            return cls(block, None, block.fault)
        try:
            sample = rig.step_sample(
                motor_setpoint=setpoint, exciter_command=command, command_age=age
            )
        except ModelDivergenceError as error:
            return cls(None, None, str(error))
        return cls(None, sample, None)

    def first_fault(self) -> int:
        """The offset of the first sample with a latched limit switch (0 if none is)."""
        if self._block is not None:
            for offset, code in enumerate(self._block.drive_state.tolist()):
                if DRIVE_STATES[code].is_fault:
                    return offset
        return 0

    def joints(self) -> tuple[list[float], list[float], list[float]]:
        """Sheave angles (rad), speeds (rad/s), torques (N m) of the samples."""
        if self._joints is None:
            block, sample = self._block, self._sample
            if block is not None:
                self._joints = (
                    block.sheave_angle.tolist(),
                    block.sheave_speed.tolist(),
                    block.sheave_torque.tolist(),
                )
            elif sample is not None:
                self._joints = [sample.sheave_angle], [sample.sheave_speed], [sample.sheave_torque]
            else:
                self._joints = [], [], []
        return self._joints
