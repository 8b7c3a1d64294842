"""What the engine publishes of the samples it advanced, each with its exact stamp (no ROS).

`SamplePublisher` owns the engine's outputs (`interfaces.Outputs`) and what they must not
repeat or lose: the last /clock stamp published, the last joint-state stamp recorded, and the
rope state's fault entry (the code latched now and the stamp it latched at, FAULT_CODES).
"""

from __future__ import annotations

from hoist_rig_sim.rig.health import limit_switch
from hoist_rig_sim.rig.interfaces import Outputs
from hoist_rig_sim.rig.pacing import NS_PER_S, SampleClock
from hoist_rig_sim.rig.samples import SamplesDone
from hoist_rig_sim.rig.settings import FAULT_CODES
from hoist_rig_sim.rig.simulation import RigSimulation

__all__ = ['SamplePublisher', 'fault_code']


def fault_code(rig: RigSimulation) -> int:
    """The rope state's fault code of the rig now (FAULT_CODES): diverged, a limit switch, 0."""
    if rig.fault is not None:
        return FAULT_CODES['diverged']
    return FAULT_CODES[limit_switch(rig.drive_state)]


class SamplePublisher:
    """The outputs of the stepping thread: samples, rope states, /clock, joint states."""

    def __init__(self, outputs: Outputs) -> None:
        """Publish to `outputs`; no stamp published or recorded yet, no fault latched."""
        self._outputs = outputs
        self._last_clock_ns = -1
        self._recorded_joint_ns = -1  # the last joint-state stamp recorded (no repeat recorded)
        self.fault_code = 0
        self.fault_stamp_s = 0.0  # the stamp (s) the latched fault latched at

    def clear_fault(self) -> None:
        """Forget the latched fault (a reset)."""
        self.fault_code, self.fault_stamp_s = 0, 0.0

    def samples(
        self,
        block: SamplesDone,
        first: int,
        pacer: SampleClock,
        inputs: tuple[float, float, float],
        *,
        clock_every: int,
        joint_every: int,
    ) -> None:
        """Publish the samples of `block`, the first of them sample `first`.

        Each sample: /clock on every `clock_every`-th sample (0: never), the IMU, the applied
        `inputs` (motor setpoint rad/s, exciter command m, command age s), and the joint state
        on every `joint_every`-th sample (0: never), recorded.
        """
        outputs, measured = self._outputs, block.measured
        motor_setpoint, exciter_command, age = inputs
        for offset in range(block.done):
            index = first + offset
            stamp_ns = pacer.stamp_ns(index)
            if clock_every and index % clock_every == 0:
                self.clock(stamp_ns)
            outputs.imu(stamp_ns, measured[offset])
            outputs.applied_inputs(stamp_ns, motor_setpoint, exciter_command, age)
            if joint_every and index % joint_every == 0:
                angle, speed, torque = block.joints()
                outputs.joint_state(
                    stamp_ns, angle[offset], speed[offset], torque[offset], record=True
                )

    def note_fault(
        self, rig: RigSimulation, block: SamplesDone, first: int, last: int, pacer: SampleClock
    ) -> bool:
        """True when a fault latched in `block` (samples `first` to `last`): its stamp noted.

        A divergence latches at the last sample kept; a limit switch at the sample it tripped.
        """
        code = fault_code(rig)
        if code == self.fault_code:
            return False
        self.fault_code = code
        if not code:
            self.fault_stamp_s = 0.0
            return False
        index = last if code == FAULT_CODES['diverged'] else first + block.first_fault()
        self.fault_stamp_s = pacer.stamp_ns(index) / NS_PER_S
        return True

    def rope_state(self, rig: RigSimulation, stamp_ns: int) -> None:
        """The rope state of the rig's last sample, with the fault entry, if anyone receives it."""
        sample = rig.last_sample
        if sample is None or not self._outputs.rope_state_wanted():
            return
        fault = (self.fault_code, self.fault_stamp_s)
        self._outputs.rope_state(stamp_ns, sample, rig.rope_snapshot(), fault)

    def clock(self, stamp_ns: int) -> None:
        """/clock at `stamp_ns` (recorded), unless a later or equal stamp went out already."""
        if stamp_ns > self._last_clock_ns:
            self._outputs.clock(stamp_ns, record=True)
            self._last_clock_ns = stamp_ns

    def joint_now(self, rig: RigSimulation, stamp_ns: int) -> None:
        """The sheave as it is now at `stamp_ns`, and /clock (lockstep).

        A stamp published before (the t = 0 joint state re-sent at the start, a republication
        after a timeout) is published again but not recorded again.
        """
        sample = rig.last_sample
        if sample is not None:
            joint = (sample.sheave_angle, sample.sheave_speed, sample.sheave_torque)
        else:  # at rest in the initial state: no sample since the start or the last reset
            joint = rig.sheave
        record = stamp_ns > self._recorded_joint_ns
        self._recorded_joint_ns = max(self._recorded_joint_ns, stamp_ns)
        self._outputs.joint_state(stamp_ns, *joint, record=record)
        self._outputs.clock(stamp_ns, record=record)
        self._last_clock_ns = max(self._last_clock_ns, stamp_ns)
