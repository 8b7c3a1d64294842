"""A recording checked against the motion plan it ran (no ROS): samples, end lengths, summary.

What `demo` prints and fails on, for any bag of a planned run: every IMU sample of the plan's
span, whether each move ended within a tolerance of its target, what the recorder lost, and a
summary of the runs (vibration energy at start and end, the resonance passage of a forced run).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from hoist_rig_sim import topics
from hoist_rig_sim.analysis.recording import Recording
from hoist_rig_sim.analysis.runs import Run, envelope, find_runs
from hoist_rig_sim.control.motion_plan import CyclePlan

__all__ = [
    'EndLength',
    'ImuCheck',
    'PlannedRun',
    'check_end_lengths',
    'check_imu',
    'recorder_loss',
    'resonance_line',
    'summarise',
    'verify',
]

FloatArray = NDArray[np.float64]
NS_PER_S = 1_000_000_000


@dataclass(frozen=True)
class PlannedRun:
    """What a recording is checked against.

    Attributes:
        plan: the motion plan, on its own clock from 0.
        imu_rate: the IMU's sample rate (Hz).
        excitation_end: the plan time (s) the excitation ended at; runs starting before are
            forced (0: none is).
        excitation_frequency: the excitation's frequency (Hz).
        length_tolerance: how far from its target a move may end (m).
    """

    plan: CyclePlan
    imu_rate: float
    excitation_end: float = 0.0
    excitation_frequency: float = 0.0
    length_tolerance: float = 5e-3


@dataclass(frozen=True)
class ImuCheck:
    """Which IMU samples of the plan's span the bag holds.

    Attributes:
        expected: samples the simulator produced in the span (duration x rate).
        recorded: of those, how many the bag holds.
        gaps: spacings between consecutive recorded samples other than 1 / rate.
        longest_gap_s: the longest spacing (s) in the whole recording.
        spacing_min_s: the shortest spacing (s) in the whole recording.
    """

    expected: int
    recorded: int
    gaps: int
    longest_gap_s: float
    spacing_min_s: float

    @property
    def complete(self) -> bool:
        """Every sample of the span is there, and none is doubled or out of step."""
        return self.recorded == self.expected and self.gaps == 0


@dataclass(frozen=True)
class EndLength:
    """Where a move of the plan ended: measured at rest, just before the next move."""

    move: str  # e.g. 'down 1'
    planned: float  # m
    measured: float  # m

    @property
    def error(self) -> float:
        """Measured minus planned (m)."""
        return self.measured - self.planned


def check_imu(
    stamps_ns: NDArray[np.int64], start_ns: int, duration_s: float, rate: float
) -> ImuCheck:
    """Every IMU sample of the span (start, start + duration] (ns, s) at `rate` (Hz)."""
    period_ns = round(NS_PER_S / rate)
    expected = round(duration_s * rate)
    end_ns = start_ns + expected * period_ns
    in_span = stamps_ns[(stamps_ns > start_ns) & (stamps_ns <= end_ns)]
    spacing = np.diff(stamps_ns)
    return ImuCheck(
        expected=expected,
        recorded=len(np.unique(in_span)),
        gaps=int(np.count_nonzero(spacing != period_ns)),
        longest_gap_s=float(spacing.max()) / NS_PER_S if len(spacing) else float('inf'),
        spacing_min_s=float(spacing.min()) / NS_PER_S if len(spacing) else float('inf'),
    )


def check_end_lengths(
    rope: dict[str, FloatArray], start_s: float, plan: CyclePlan
) -> list[EndLength]:
    """The length at rest after each move of the plan, just before the next move starts.

    The rope state's 'stamp' (s) minus `start_s` is the plan's clock. After the last move the
    last recorded length counts.
    """
    plan_time = rope['stamp'] - start_s
    segments = plan.segments
    ends: list[EndLength] = []
    counts: dict[str, int] = {}
    for k, segment in enumerate(segments):
        if segment.name not in ('down', 'up'):
            continue
        counts[segment.name] = counts.get(segment.name, 0) + 1
        later_moves = [s for s in segments[k + 1 :] if s.name in ('down', 'up')]
        until = later_moves[0].start_time if later_moves else float('inf')
        before = np.flatnonzero(plan_time < until)
        measured = float(rope['l'][before[-1]]) if len(before) else float('nan')
        planned = segment.profile.sample(segment.profile.duration).length
        ends.append(EndLength(f'{segment.name} {counts[segment.name]}', planned, measured))
    return ends


def summarise(recording: Recording, plan: PlannedRun, start_s: float) -> list[str]:
    """What the bag holds: counts, energy per run, resonance passages (t on the plan's clock).

    A run that starts before `plan.excitation_end` is forced: its resonance passage is
    described (`resonance_line`).
    """
    lines = ['messages recorded:']
    lines += [f'  {topic:32s} {count:7d}' for topic, count in sorted(recording.counts.items())]
    rope = recording.rope
    t, energy, speed = rope['stamp'] - start_s, rope['energy'], rope['v']
    displacement = rope['y_sensor']
    first_frequency = rope['f_1']
    travel = float(np.ptp(rope['l']))
    for run in find_runs(speed, length=rope['l'], min_distance=0.5 * travel):
        forced = t[run.start] < plan.excitation_end
        e0, e1 = energy[run.start], energy[run.stop]
        lines.append(
            f'{"forced" if forced else "free":6s} {run.direction:4s} '
            f't = {t[run.start]:6.2f} .. {t[run.stop]:6.2f} s, '
            f'l = {rope["l"][run.start]:.3f} -> {rope["l"][run.stop]:.3f} m: vibration energy '
            f'{e0 * 1e3:.4g} -> {e1 * 1e3:.4g} mJ ({100 * (e1 - e0) / e0:+.0f} %)'
        )
        if forced:
            resonance = resonance_line(
                t, displacement, first_frequency, run, plan.excitation_frequency
            )
            lines.append('       ' + resonance)
    return lines


def resonance_line(
    t: FloatArray, y: FloatArray, first_frequency: FloatArray, run: Run, frequency: float
) -> str:
    """When f_1 crosses the excitation frequency, and when the sensor amplitude grows fastest."""
    span = slice(run.start, run.stop + 1)
    detuning = first_frequency[span] - frequency
    crossings = np.flatnonzero(np.diff(np.sign(detuning)))
    amplitude = envelope(t[span], y[span], 0.5)
    growth = run.start + int(np.argmax(np.gradient(amplitude, t[span])))
    crossed = f't = {t[run.start + crossings[0]]:.2f} s' if len(crossings) else 'never'
    return (
        f'f_1 crosses {frequency:.2f} Hz at {crossed}; the amplitude 0.5 m '
        f'above the car grows fastest at t = {t[growth]:.2f} s, '
        f'{amplitude[0] * 1e3:.3f} -> {amplitude[-1] * 1e3:.3f} mm over the run'
    )


def recorder_loss(recording: Recording) -> dict[str, int]:
    """Messages the recorder lost per topic (the bag's custom_data, msg_docs/mcap_recorder.md)."""
    custom = recording.metadata.get('custom_data')
    if not isinstance(custom, dict):
        return {}
    prefix = 'loss.topic.'
    lost = {
        key[len(prefix) :]: int(value) for key, value in custom.items() if key.startswith(prefix)
    }
    return {topic: count for topic, count in lost.items() if count}


def verify(recording: Recording, start_ns: int, plan: PlannedRun) -> tuple[list[str], list[str]]:
    """Check the recording against the plan that started at start_ns: (summary lines, failures).

    Failures: a message the recorder lost, an IMU sample of the plan's span missing or out of
    step, no rope state, a move that ended farther than plan.length_tolerance from its target.
    """
    duration = plan.plan.duration
    lines: list[str] = []
    failures: list[str] = []
    imu = check_imu(recording.imu_stamp_ns, start_ns, duration, plan.imu_rate)
    lines.append(
        f'IMU: {imu.recorded} of {imu.expected} samples of the {duration:.3f} s plan '
        f'recorded ({plan.imu_rate:g} Hz); stamp spacing {imu.spacing_min_s * 1e3:.3f} .. '
        f'{imu.longest_gap_s * 1e3:.3f} ms, {imu.gaps} gaps'
    )
    lost = recorder_loss(recording)
    if 'loss.total' in recording.metadata.get('custom_data', {}):  # type: ignore[operator]
        lines.append(f'recorder: {sum(lost.values())} messages lost {lost or ""}'.rstrip())
    if lost:
        failures.append(f'the recorder lost {sum(lost.values())} messages: {lost}')
    if not imu.complete:
        failures.append(
            f'the bag misses {imu.expected - imu.recorded} of {imu.expected} IMU samples of the '
            f'plan ({imu.gaps} gaps, the longest {imu.longest_gap_s * 1e3:.1f} ms)'
        )
    if not len(recording.rope.get('l', ())):
        failures.append(f'the bag holds no {topics.ROPE_STATE}: the end lengths are unknown')
        return lines, failures
    ends = check_end_lengths(recording.rope, start_ns / NS_PER_S, plan.plan)
    lines.append(
        'end lengths: '
        + ', '.join(f'{e.move} {e.measured:.4f} m ({e.error * 1e3:+.1f} mm)' for e in ends)
        + f'; tolerance {plan.length_tolerance * 1e3:g} mm'
    )
    failures += [
        f"{e.move} ended at {e.measured:.4f} m, {e.error * 1e3:+.1f} mm from the plan's "
        f'{e.planned:.4f} m (tolerance {plan.length_tolerance * 1e3:g} mm)'
        for e in ends
        if not abs(e.error) <= plan.length_tolerance
    ]
    return lines, failures
