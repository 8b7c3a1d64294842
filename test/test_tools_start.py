"""The entry points of offline and compare: one BLAS thread unless the user chose."""

from __future__ import annotations

import os

import pytest

from hoist_rig_sim.tools import _start, compare, offline


@pytest.mark.parametrize(('entry', 'module'), [('offline', offline), ('compare', compare)])
@pytest.mark.parametrize(('user', 'expected'), [(None, '1'), ('3', '3')])
def test_the_entry_point_sets_one_blas_thread_unless_set(
    entry, module, user, expected, monkeypatch
):
    if user is None:
        monkeypatch.delenv('OPENBLAS_NUM_THREADS', raising=False)
    else:
        monkeypatch.setenv('OPENBLAS_NUM_THREADS', user)
    seen = []
    monkeypatch.setattr(
        module, 'main', lambda: seen.append(os.environ['OPENBLAS_NUM_THREADS']) or 5
    )
    assert getattr(_start, entry)() == 5
    assert seen == [expected]
