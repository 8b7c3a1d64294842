"""The demonstration's scenario: its plan, its excitation and what each node is told (no ROS).

Two down - pause - up cycles of the controller; the generator runs at the first natural
frequency of mid-travel from the plan's start to the middle of the pause between the cycles.
`resolve_scenario` builds it from the values each node will start with (the user's arguments
checked by the nodes' tables, `hoist_rig_sim.node_parameters`); `node_arguments` is what the
demo sets on each node over the user's arguments, in real time and in lockstep.
"""

from __future__ import annotations

from collections.abc import Callable, Collection, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hoist_rig_sim import topics
from hoist_rig_sim.analysis.plan_check import PlannedRun
from hoist_rig_sim.control.generator import generator_settings
from hoist_rig_sim.control.motion_plan import CyclePlan, build_cycle_plan
from hoist_rig_sim.control.waveforms import WAVEFORM_SCHEMAS
from hoist_rig_sim.model.frequencies import crossing_frequency
from hoist_rig_sim.model.parameters import PARAMETER_NAMES, RigParameters
from hoist_rig_sim.model.schema import Value
from hoist_rig_sim.node_parameters.vfd_controller import PLAN, TRAVEL, travel_limits

#: The values node `name` starts with: (name, the demo's overrides, only these names or None).
NodeValues = Callable[[str, Mapping[str, object], Collection[str] | None], dict[str, Value]]

INITIAL_WAIT_S = 1.0
PAUSE_S = 2.0
CYCLES = 2
END_MARGIN_S = 1.0  # the run goes on this long after the plan, at rest
# The exciter interpolates its command linearly: 200 Hz carries a ~10 Hz sine.
GENERATOR_RATE_HZ = 200.0
#: --excitation-amplitude is the signal generator's `amplitude` (control.waveforms).
AMPLITUDE = next(schema for schema in WAVEFORM_SCHEMAS if schema.name == 'amplitude')
LENGTH_TOLERANCE_M = 5e-3
DEMO_SCENARIO = (
    'demo: two down - pause - up cycles, cycle 1 forced at f_1 of mid-travel, cycle 2 free'
)
# Relative names, as the nodes have them: the demo runs in the namespace of its ROS arguments
# (`--ros-args -r __ns:=/lab1`: every node, topic and service of the rig under /lab1).
LOCKSTEP_TOPICS = tuple(topics.relative(t) for t in (topics.SPEED_COMMAND, topics.EXCITER_COMMAND))


@dataclass(frozen=True)
class Scenario:
    """Timing and excitation of the demonstration, in seconds on the plan's clock."""

    plan: CyclePlan
    excitation_end: float  # s, middle of the pause between the two cycles
    excitation_frequency: float  # Hz
    excitation_amplitude: float  # m
    imu_rate: float  # Hz

    @property
    def duration(self) -> float:
        """Length of the plan (s)."""
        return self.plan.duration

    def planned_run(self) -> PlannedRun:
        """What the demonstration's bag is checked against (analysis.plan_check)."""
        return PlannedRun(
            plan=self.plan,
            imu_rate=self.imu_rate,
            excitation_end=self.excitation_end,
            excitation_frequency=self.excitation_frequency,
            length_tolerance=LENGTH_TOLERANCE_M,
        )


def controller_overrides() -> dict[str, Any]:
    """The demonstration's plan: what the controller is told, over the user's arguments."""
    return {'cycles': CYCLES, 'initial_wait': INITIAL_WAIT_S, 'pause': PAUSE_S}


def resolve_scenario(
    values_of: NodeValues, amplitude: float, *, lockstep: bool = False
) -> Scenario:
    """The scenario for the parameters the nodes will get (the user's ROS arguments).

    The values of the parameters the scenario depends on are what each node will start with:
    the user's arguments for its name (`-p`, params files matched by node name, `/**:`), as
    `values_of` reads them (the demo: a short-lived node of the same name), checked by the
    node's table in `hoist_rig_sim.node_parameters`, else the defaults. A node refuses the rest
    of its values itself (and the demo then fails naming it). The generator's settings, with
    the demo's excitation switched on, are checked by the generator's own code
    (`control.generator.generator_settings`: the stroke, half its publish_rate).

    Raises:
        HoistRigSimError: a parameter is invalid; the message names it.
    """
    rig = values_of('rig_simulator', {}, {*PARAMETER_NAMES, 'accelerometer.rate'})
    params = RigParameters.from_flat({name: rig[name] for name in PARAMETER_NAMES})
    plan_names = {schema.name for schema in PLAN + TRAVEL}
    controller = values_of('vfd_controller', controller_overrides(), plan_names)
    plan = build_cycle_plan(
        travel_limits(controller),
        kind=str(controller['profile']),  # type: ignore[arg-type]
        initial_wait=float(controller['initial_wait']),  # type: ignore[arg-type]
        pause=float(controller['pause']),  # type: ignore[arg-type]
        cycles=int(controller['cycles']),  # type: ignore[arg-type]
    )
    names = [segment.name for segment in plan.segments]
    between_cycles = plan.segments[names.index('up') + 1]  # the pause at the top
    scenario = Scenario(
        plan=plan,
        excitation_end=between_cycles.start_time + 0.5 * PAUSE_S,
        excitation_frequency=crossing_frequency(params),
        excitation_amplitude=amplitude,
        imu_rate=float(rig['accelerometer.rate']),  # type: ignore[arg-type]
    )
    switched_on = {**generator_arguments(scenario, lockstep), 'waveform': 'sine'}
    generator_settings(values_of('signal_generator', switched_on, None))
    return scenario


def node_arguments(name: str, scenario: Scenario, bag: Path, lockstep: bool) -> dict[str, Any]:
    """What the demonstration sets on node `name`, after (so over) the user's ROS arguments.

    In real time the simulator starts paused and is resumed once the recorder listens, and the
    demo switches the generator on at the plan's start and off at `excitation_end`. In lockstep
    every node takes its time from the joint states' stamps (the plan starts at t = 0), so the
    generator's own `duration` ends the excitation, deterministically.
    """
    if name == 'mcap_recorder':
        return {'bag_path': str(bag), 'imu.rate': scenario.imu_rate, 'scenario': DEMO_SCENARIO}
    if name == 'rig_simulator':
        if lockstep:  # ends at the plan's end + margin: two runs give the same bag
            return {
                'lockstep.enabled': True,
                'lockstep.topics': list(LOCKSTEP_TOPICS),
                'lockstep.duration': scenario.duration + END_MARGIN_S,
                'record.bag_path': str(bag),
            }
        return {'start_paused': True}
    if name == 'vfd_controller':
        return {**controller_overrides(), **({'lockstep.enabled': True} if lockstep else {})}
    return generator_arguments(scenario, lockstep)


def generator_arguments(scenario: Scenario, lockstep: bool) -> dict[str, Any]:
    """What the demonstration sets on the signal generator (see `node_arguments`)."""
    excitation = {
        'amplitude': scenario.excitation_amplitude,
        'frequency': scenario.excitation_frequency,
    }
    if lockstep:
        return {
            **excitation,
            'waveform': 'sine',
            'duration': scenario.excitation_end,
            'lockstep.enabled': True,
        }
    return {**excitation, 'waveform': 'none', 'publish_rate': GENERATOR_RATE_HZ}
