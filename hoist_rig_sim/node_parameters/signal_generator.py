"""The parameters of `signal_generator`: its waveform, its gate, its rate and the exciter's stroke.

Each parameter's own range is its schema in `control` (`waveforms`, `generator`); what depends
on other parameters (the stroke, half the publish_rate, a burst that fits its period) is checked
when the waveform is made (`control.generator.generator_settings`).
"""

from __future__ import annotations

import dataclasses

from hoist_rig_sim.control.generator import GATE_SCHEMAS
from hoist_rig_sim.control.waveforms import OUTPUT_RATE, WAVEFORM_SCHEMAS
from hoist_rig_sim.model.schema import ParameterSchema
from hoist_rig_sim.node_parameters._plant import plant_schemas
from hoist_rig_sim.plant import DriveParameters, ExciterParameters
from hoist_rig_sim.topics import JOINT_STATES

__all__ = ['TABLE']

TABLE: tuple[ParameterSchema, ...] = (
    *WAVEFORM_SCHEMAS,
    *GATE_SCHEMAS,
    dataclasses.replace(OUTPUT_RATE, read_only=True),
    # Shared with the simulator's plant parameters (same names, ranges and defaults).
    *plant_schemas(ExciterParameters(), only=('exciter.stroke_limit',)),
    *plant_schemas(DriveParameters(), only=('drive.sheave_radius',)),
    ParameterSchema(
        'lockstep.enabled',
        False,
        f'answer each {JOINT_STATES} message with one command (no timer)',
        read_only=True,
    ),
)
