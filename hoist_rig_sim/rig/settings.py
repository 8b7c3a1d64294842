"""The simulator engine's settings (no ROS): their parameter schemas and checked records.

`ENGINE_SCHEMAS` and `LOCKSTEP_SCHEMAS` are the simulator's ROS parameters of the engine (the
node declares them, msg_docs lists them); `EngineSettings` and `LockstepSettings` are the
checked values the stepping thread reads (msg_docs/rig_simulator.md).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
import math
from typing import Any, Literal

from hoist_rig_sim import topics as rig_topics
from hoist_rig_sim.errors import ParameterError
from hoist_rig_sim.model.schema import ParameterSchema, field_schemas
from hoist_rig_sim.plant import AccelerometerParameters

__all__ = [
    'ENGINE_SCHEMAS',
    'FAULT_CODES',
    'LOCKSTEP_SCHEMAS',
    'MAX_BLOCK',
    'EngineSettings',
    'LockstepSettings',
    'thread_priorities',
]

MAX_BLOCK = 50  # paced catch-up: samples advanced before requests are served again
# The fault codes of the rope state's `fault` entry (msg_docs/rig_simulator.md).
FAULT_CODES = {None: 0, 'upper limit switch': 1, 'lower limit switch': 2, 'diverged': 3}
_SAMPLE_RATE = next(
    schema
    for schema in field_schemas(AccelerometerParameters, 'accelerometer')
    if schema.name == 'accelerometer.rate'
)
_HIGHEST_RATE = _SAMPLE_RATE.maximum  # no output can come more often than the samples


def _output_rate(name: str, default: float, description: str) -> ParameterSchema:
    return ParameterSchema(
        name,
        default,
        f'{description} (simulated); at most one per sample',
        0.1,
        _HIGHEST_RATE,
        unit='Hz',
        limit_note='the highest accelerometer.rate',
    )


#: One schema per setting of the engine (the simulator's ROS names). Ranges from what the engine
#: does: an output at most once per sample (up to the highest accelerometer.rate), SCHED_FIFO
#: priorities 1..99 (0 = normal), at most MAX_BLOCK samples per wake-up.
ENGINE_SCHEMAS: tuple[ParameterSchema, ...] = (
    ParameterSchema(
        'real_time_factor',
        1.0,
        'simulated seconds per wall second; 0 = as fast as possible; other than 1: stamps in '
        'simulated time from 0 and /clock published',
        0.0,
        1000.0,
    ),
    ParameterSchema('start_paused', False, 'start paused (~/resume or ~/step to go on)'),
    ParameterSchema(
        'thread_priority',
        50,
        'SCHED_FIFO priority of the stepping thread while paced (real_time_factor > 0), as '
        "ros2_control's controller manager; without the right (CAP_SYS_NICE or an rtprio "
        'limit) it warns and runs normally; 0 = normal scheduling',
        0,
        99,
        limit_note='the highest SCHED_FIFO priority',
    ),
    ParameterSchema(
        'other_threads_priority',
        0,
        "SCHED_FIFO priority of the process's other threads (the executor, the middleware's "
        'receive and event threads) while the stepping thread runs SCHED_FIFO: a thread that '
        'holds the GIL or a middleware lock the stepping thread waits for is then never '
        "preempted by other processes' normal threads (a 20 kHz command flood: IMU lag p99 "
        '2-3 ms instead of 3-6); costs about 5 % of a core more at real time; below '
        'thread_priority; 0 = leave them normal',
        0,
        98,
        limit_note='below the highest thread_priority',
    ),
    ParameterSchema(
        'samples_per_wakeup',
        2,
        'paced: the stepping thread wakes when this many samples are due and computes and '
        'publishes them together; each is stamped exactly, and leaves up to '
        '(samples_per_wakeup - 1) / accelerometer.rate after its stamp; fewer wake-ups cost '
        'less CPU (2: about 30 % less than 1); 1 = every sample at its own deadline',
        1,
        MAX_BLOCK,
        limit_note='the most samples the engine advances between two request polls',
    ),
    _output_rate('joint_states_rate', 100.0, f'{rig_topics.JOINT_STATES} rate'),
    _output_rate('rope_state_rate', 50.0, f'{rig_topics.ROPE_STATE} rate'),
    _output_rate('clock_rate', 1000.0, '/clock rate when real_time_factor != 1'),
    ParameterSchema(
        'max_command_rate',
        10000.0,
        'flood limit of each command topic [1/s of wall or simulated time, whichever runs faster]',
        1.0,
        1e6,
    ),
)
#: The lockstep settings: a period is a whole number of samples, so at least one sample of the
#: highest accelerometer.rate.
LOCKSTEP_SCHEMAS: tuple[ParameterSchema, ...] = (
    ParameterSchema(
        'lockstep.enabled',
        False,
        'synchronous mode: advance lockstep.period, publish, wait for every lockstep topic to '
        'answer the joint state (msg_docs/rig_simulator.md, Lockstep)',
    ),
    ParameterSchema(
        'lockstep.period',
        0.01,
        'simulated time per lockstep period, a whole number of samples',
        1.0 / _HIGHEST_RATE,  # type: ignore[operator]
        10.0,
        unit='s',
    ),
    ParameterSchema(
        'lockstep.topics',
        [rig_topics.relative(rig_topics.SPEED_COMMAND)],
        'the command topics whose answer every lockstep period waits for; a relative name is '
        "the rig's topic in the simulator's namespace",
    ),
    ParameterSchema(
        'lockstep.timeout',
        5.0,
        'steady-clock wait for a missing lockstep answer before it is reported',
        0.01,
        3600.0,
        unit='s',
    ),
    ParameterSchema(
        'lockstep.on_timeout',
        'wait',
        'after a lockstep timeout: wait (republish the joint state, wait on) or stop (exit 1)',
        choices=('wait', 'stop'),
    ),
    ParameterSchema(
        'lockstep.duration',
        0.0,
        'simulated time at which the run ends: stepping stops at the first sample at or after '
        'it and the recording (record.bag_path) is finished; 0 = unlimited',
        0.0,
        1e6,
        unit='s',
    ),
)
_SCHEMAS = {schema.name: schema for schema in ENGINE_SCHEMAS + LOCKSTEP_SCHEMAS}


def _checked(name: str, value: object) -> Any:
    return _SCHEMAS[name].check(value)


def thread_priorities(thread_priority: object, other_threads_priority: object) -> tuple[int, int]:
    """thread_priority and other_threads_priority, checked (ParameterError, one line).

    The others must stay below the stepping thread, which has to preempt them.
    """
    stepping = _checked('thread_priority', thread_priority)
    others = _checked('other_threads_priority', other_threads_priority)
    if stepping and others >= stepping:
        raise ParameterError(
            'other_threads_priority',
            f'other_threads_priority ({others}) must be below thread_priority ({stepping}): '
            'the stepping thread has to preempt the other threads',
        )
    return stepping, others


# Falling behind real time: the last sample left this long after its deadline, and later than at


@dataclass(frozen=True)
class LockstepSettings:
    """Synchronous mode (msg_docs/rig_simulator.md, Lockstep).

    Attributes:
        period_samples: samples advanced per period, N = lockstep.period x rate.
        topics: the command topics whose answers every period waits for.
        timeout_s: steady-clock wait before a missing answer is reported (s).
        on_timeout: 'wait' (report, republish the joint state, wait on) or 'stop'.
        end_samples: the run ends after this many samples (lockstep.duration), 0 = never.
    """

    period_samples: int
    topics: tuple[str, ...]
    timeout_s: float
    on_timeout: Literal['wait', 'stop']
    end_samples: int = 0

    @classmethod
    def create(
        cls,
        *,
        period_s: float,
        rate: float,
        topics: Sequence[str],
        known_topics: Sequence[str],
        timeout_s: float,
        on_timeout: str,
        duration_s: float = 0.0,
    ) -> LockstepSettings:
        """Checked settings (LOCKSTEP_SCHEMAS, then a whole number of samples and topics).

        Raises:
            ParameterError: naming the parameter, in its schema's words where the schema
                refuses it.
        """
        period_s = _checked('lockstep.period', period_s)
        topics = _checked('lockstep.topics', list(topics))
        timeout_s = _checked('lockstep.timeout', timeout_s)
        on_timeout = _checked('lockstep.on_timeout', on_timeout)
        duration_s = _checked('lockstep.duration', duration_s)
        end_samples = math.ceil(duration_s * rate - 1e-9) if duration_s > 0.0 else 0
        samples = period_s * rate
        count = round(samples)
        if count < 1 or abs(samples - count) > 1e-9 * max(1.0, samples):
            raise ParameterError(
                'lockstep.period',
                f'lockstep.period ({period_s!r} s) must be a whole number (>= 1) of samples of '
                f'1 / accelerometer.rate ({1.0 / rate!r} s)',
            )
        if not topics:
            raise ParameterError('lockstep.topics', 'lockstep.topics must name a command topic')
        unknown = sorted(set(topics) - set(known_topics))
        if unknown:
            raise ParameterError(
                'lockstep.topics',
                f'lockstep.topics: {", ".join(unknown)} is not a command topic of the rig '
                f'({", ".join(known_topics)})',
            )
        return cls(
            count,
            tuple(dict.fromkeys(topics)),
            float(timeout_s),
            on_timeout,  # type: ignore[arg-type]
            max(end_samples, 0),
        )


@dataclass(frozen=True)
class EngineSettings:
    """What applies at once at the next sample (no rebuild of the rig).

    Attributes:
        real_time_factor: simulated seconds per wall second, 0 = as fast as possible (not used
            in lockstep).
        sim_time: stamps in simulated time from 0 and /clock published (real_time_factor != 1
            or lockstep); fixed for the engine's life.
        joint_states_every: publish joint states every this many samples (not in lockstep).
        rope_state_every: publish the rope state every this many samples.
        clock_every: publish /clock every this many samples (sim_time, not in lockstep).
        max_command_rate: flood limit per command topic (1/s).
        lockstep: synchronous mode, or None.
        samples_per_wakeup: paced: the thread wakes when this many samples are due and
            computes them together (fewer wake-ups, less CPU; a sample leaves up to
            (samples_per_wakeup - 1) periods after its deadline).
    """

    real_time_factor: float
    sim_time: bool
    joint_states_every: int
    rope_state_every: int
    clock_every: int
    max_command_rate: float
    lockstep: LockstepSettings | None = None
    samples_per_wakeup: int = 1

    def __post_init__(self) -> None:
        """Check the settings that are parameters by their schemas (ENGINE_SCHEMAS)."""
        for name in ('real_time_factor', 'max_command_rate', 'samples_per_wakeup'):
            object.__setattr__(self, name, _checked(name, getattr(self, name)))

    @staticmethod
    def every(sample_rate: float, rate: float, *, name: str = 'rate') -> int:
        """A topic rate (Hz) as a whole number of samples (>= 1); `name`'s schema if known."""
        if name in _SCHEMAS:
            rate = _checked(name, rate)
        return max(1, round(sample_rate / rate))

    @classmethod
    def from_values(
        cls, values: Mapping[str, Any], sample_rate: float, known_topics: Sequence[str]
    ) -> EngineSettings:
        """The settings of the simulator's parameter values (ENGINE_SCHEMAS, LOCKSTEP_SCHEMAS).

        Raises:
            ParameterError: naming the first value refused, in its schema's words.
        """
        lockstep = None
        if _checked('lockstep.enabled', values['lockstep.enabled']):
            lockstep = LockstepSettings.create(
                period_s=values['lockstep.period'],
                rate=sample_rate,
                topics=values['lockstep.topics'],
                known_topics=known_topics,
                timeout_s=values['lockstep.timeout'],
                on_timeout=values['lockstep.on_timeout'],
                duration_s=values['lockstep.duration'],
            )
        factor = _checked('real_time_factor', values['real_time_factor'])
        rates = {
            name: cls.every(sample_rate, values[name], name=name)
            for name in ('joint_states_rate', 'rope_state_rate', 'clock_rate')
        }
        return cls(
            real_time_factor=factor,
            sim_time=factor != 1.0 or lockstep is not None,
            joint_states_every=rates['joint_states_rate'],
            rope_state_every=rates['rope_state_rate'],
            clock_every=rates['clock_rate'],
            max_command_rate=values['max_command_rate'],
            lockstep=lockstep,
            samples_per_wakeup=values['samples_per_wakeup'],
        )
