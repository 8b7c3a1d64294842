"""The report's plots of long runs: what is drawn keeps what the signal shows."""

from __future__ import annotations

from matplotlib.figure import Figure
import numpy as np

from hoist_rig_sim.analysis.comparison import PHASES, compare_signals
from hoist_rig_sim.tools._compare_report import (
    PHASE_COLOURS,
    PLOT_COLUMNS,
    _shade_phases,
    decimated,
    pooled_columns,
)


def test_a_decimated_trace_keeps_every_peak_and_the_tail():
    rng = np.random.default_rng(3)
    count = 607_823  # not a multiple of the columns: the last bin is short
    t = np.arange(count) * 1e-3
    values = 0.01 * rng.standard_normal(count)
    spikes = np.sort(rng.choice(count, 40, replace=False))
    spikes[-1] = count - 2  # one in the short last bin
    values[spikes] = np.where(np.arange(40) % 2 == 0, 1.0, -1.0) * (1.0 + np.arange(40))
    shown_t, shown = decimated(t, values)
    assert len(shown) <= 2 * PLOT_COLUMNS
    assert np.all(np.diff(shown_t) >= 0.0)  # in time order
    for k in spikes:  # each single-sample spike is drawn, at its own time
        drawn = np.flatnonzero(shown_t == t[k])
        assert len(drawn) and shown[drawn[0]] == values[k]
    assert shown.max() == values.max() and shown.min() == values.min()
    assert shown_t[-1] >= t[-1] - count / PLOT_COLUMNS * 1e-3  # the trace reaches the end


def test_a_short_trace_is_drawn_as_it_is():
    t = np.arange(100.0)
    shown_t, shown = decimated(t, np.sin(t))
    assert shown_t is t and np.array_equal(shown, np.sin(t))


def test_pooled_spectrogram_columns_keep_a_line_of_one_segment():
    power = np.ones((5, 2428))
    power[2, 2427] = 50.0  # the last segment alone
    power[4, 1000] = 9.0
    pooled, size = pooled_columns(power, columns=1000)
    assert size == 3 and pooled.shape == (5, 810)
    assert pooled[2, -1] == 50.0 and pooled[4, 1000 // 3] == 9.0
    assert pooled.sum() == 5 * 810 - 2 + 50.0 + 9.0


def test_phases_are_shaded_by_one_collection_of_one_rectangle_per_run():
    t = np.arange(4000) * 1e-3
    speed = np.concatenate([np.linspace(0, 1, 1000), np.ones(1000), np.linspace(1, 0, 1000),
                            np.zeros(1000)])  # fmt: skip
    acceleration = np.gradient(speed, t)
    zeros = np.zeros_like(t)
    comparison = compare_signals(
        t, np.sin(t), np.cos(t), length=1.0 + zeros, speed=speed, acceleration=acceleration,
        natural_frequencies=10.0 + zeros[:, None], excitation_frequency=None,
    )  # fmt: skip
    runs = 1 + np.count_nonzero(np.diff(comparison.phase))
    axis = Figure().subplots()
    axis.plot(t, 5.0 + np.sin(t))
    _shade_phases(axis, comparison)
    (shading,) = axis.collections
    assert len(shading.get_paths()) == runs >= 3
    first_phase = PHASES[int(comparison.phase[0])]
    assert tuple(shading.get_facecolors()[0][:3]) == tuple(
        int(PHASE_COLOURS[first_phase][i : i + 2], 16) / 255 for i in (1, 3, 5)
    )
    assert axis.get_ylim()[0] > 3.0  # full height in axes units: the data limits are the line's
