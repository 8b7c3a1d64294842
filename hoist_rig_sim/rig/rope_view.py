"""The rope drawn for a viewer: its deflected shape y(x, t), exaggerated, and where things are.

ROS-free: `rig_simulator` turns a `RopeView` into a visualization_msgs/MarkerArray on
/hoist/rope/markers (nodes/_rope_markers.py) from the rope snapshot it publishes on
/hoist/rope/state, on its executor thread, never on the stepping thread.

Frame (`markers.frame_id`, REP 103): z up, origin where the rope leaves the traction sheave
(x = 0 of the model), the rope hanging along -z to the car at z = -l; y is the excitation plane
(the IMU's y); a transverse displacement y is drawn as `markers.exaggeration` * y along +y.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from hoist_rig_sim.model.schema import ParameterSchema

__all__ = ['MARKER_SCHEMAS', 'ROPE_POINTS', 'RopeView', 'rope_points']

ROPE_POINTS = 64  # vertices of the line strip from the sheave to the car (plus the sensor's)
FloatArray = NDArray[np.float64]

MARKER_SCHEMAS = (
    ParameterSchema(
        'markers.rate',
        30.0,
        'rate of the rope markers on hoist/rope/markers, from the latest rope snapshot; 0 = off',
        minimum=0.0,
        maximum=100.0,
        unit='Hz',
    ),
    ParameterSchema(
        'markers.exaggeration',
        100.0,
        'factor on the transverse displacement drawn by the rope markers (1 = true scale: '
        'millimetres on metres of rope are invisible)',
        minimum=1.0,
        maximum=100000.0,
        unit='1',
    ),
    ParameterSchema(
        'markers.frame_id',
        'hoist_rig',
        "frame_id of the rope markers (z up, origin at the sheave); a viewer's fixed or "
        'display frame set to it shows them with no TF publisher',
        allow_empty=False,
    ),
    ParameterSchema(
        'markers.in_lockstep',
        False,
        'publish the rope markers in lockstep too (off by default: lockstep runs are for data)',
    ),
)


class RopeView(NamedTuple):
    """What the markers are drawn from: one rope snapshot (the /hoist/rope/state values).

    Attributes:
        stamp_ns: the snapshot's stamp (ns), as on /hoist/rope/state.
        length: rope length l from the sheave to the car (m).
        excitation: exciter displacement e at the top (m).
        q: modal coordinates q_1 .. q_n (m).
        sensor_distance: sensor.distance_above_car (m).
        sensor_displacement: y at the sensor (m), as /hoist/rope/state reports it.
    """

    stamp_ns: int
    length: float
    excitation: float
    q: tuple[float, ...]
    sensor_distance: float
    sensor_displacement: float

    @property
    def sensor_position(self) -> float:
        """x_s = l - sensor.distance_above_car (m from the top)."""
        return self.length - self.sensor_distance


def rope_points(view: RopeView, points: int = ROPE_POINTS) -> tuple[FloatArray, FloatArray]:
    """(x, y) along the rope: x from the top (m), the sensor's x_s among them; y(x, t) (m).

    y = sum_i sqrt(2) sin(i pi x / l) q_i + e (1 - x / l), the model's expansion
    (model/galerkin.py), evaluated at `points` evenly spaced x and at x_s: always points + 1
    values, in order (the markers' message has a fixed layout).
    """
    even = np.linspace(0.0, 1.0, points)
    sensor = view.sensor_position / view.length
    zeta = np.insert(even, np.searchsorted(even, sensor), sensor)
    modes = np.arange(1, len(view.q) + 1) * math.pi
    y = math.sqrt(2.0) * np.sin(np.multiply.outer(zeta, modes)) @ np.asarray(view.q, float)
    return zeta * view.length, y + view.excitation * (1.0 - zeta)
