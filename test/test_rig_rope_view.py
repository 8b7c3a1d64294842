"""The rope markers' shape is the model's y(x, t), through the sensor point (rig/rope_view.py)."""

from __future__ import annotations

import numpy as np
import pytest

from hoist_rig_sim.model import RigParameters
from hoist_rig_sim.model.galerkin import RopeInputs, RopeModel, RopeState
from hoist_rig_sim.rig.rope_view import MARKER_SCHEMAS, ROPE_POINTS, RopeView, rope_points


def test_the_drawn_shape_is_the_models_displacement_from_the_sheave_to_the_car() -> None:
    model = RopeModel(RigParameters())
    q = np.array([2e-3, -5e-4, 1e-4, -3e-5])[: model.params.model.modes]
    state = RopeState(q, np.zeros_like(q))
    inputs = RopeInputs(length=2.3, excitation=4e-4)
    distance = model.params.sensor.distance_above_car
    sensor_y = float(model.displacement(state, inputs, inputs.length - distance))
    view = RopeView(10, inputs.length, inputs.excitation, tuple(q), distance, sensor_y)
    x, y = rope_points(view)
    np.testing.assert_allclose(y, model.displacement(state, inputs, x), rtol=0, atol=1e-15)
    assert x[0] == 0.0 and x[-1] == pytest.approx(inputs.length)
    assert y[0] == pytest.approx(inputs.excitation) and y[-1] == pytest.approx(0.0, abs=1e-15)
    assert np.isclose(x, view.sensor_position, rtol=0, atol=1e-12).sum() == 1
    assert len(x) == ROPE_POINTS + 1 and np.all(np.diff(x) >= 0), 'down the rope, fixed size'


def test_the_marker_parameters_have_ranges_and_units() -> None:
    schemas = {schema.name: schema for schema in MARKER_SCHEMAS}
    assert (schemas['markers.rate'].minimum, schemas['markers.rate'].unit) == (0.0, 'Hz')
    assert schemas['markers.exaggeration'].minimum == 1.0
    assert schemas['markers.exaggeration'].maximum == 100000.0
    assert schemas['markers.frame_id'].default == 'hoist_rig'
    assert schemas['markers.in_lockstep'].default is False
