"""The fixed-step run's kernels built ahead of time (`_compiled`) against numba's JIT."""

from __future__ import annotations

import json
import os
from pathlib import Path
import subprocess
import sys

from ament_index_python.packages import get_package_prefix
import numpy as np
import pytest

from hoist_rig_sim.model import ConstantLength, RigParameters, SineExcitation, _compiled, simulate

INSTALLED = next(
    (Path(get_package_prefix('hoist_rig_sim')) / 'lib').glob('python3*/site-packages'), None
)


def _installed(code: str) -> str:
    """Run code with the installed package (where make build put the prebuilt module)."""
    env = {k: v for k, v in os.environ.items() if k != _compiled.DISABLE_VARIABLE}
    env['PYTHONPATH'] = os.pathsep.join([str(INSTALLED), env.get('PYTHONPATH', '')])
    out = subprocess.run(
        [sys.executable, '-c', code], capture_output=True, text=True, env=env,
        cwd=Path(__file__).parent, timeout=300, check=False,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    return out.stdout.strip()


AOT_BUILT = (
    INSTALLED is not None
    and _installed(
        'from hoist_rig_sim.model import _compiled; print(_compiled.prebuilt() is not None)'
    )
    == 'True'
)
needs_aot = pytest.mark.skipif(
    not AOT_BUILT, reason='no matching _kernels_aot in the install (make build builds it)'
)

BOTH_WAYS = """
import os
import numpy as np
from hoist_rig_sim.model import _compiled, RigParameters, SineExcitation, paper_down, simulate
from hoist_rig_sim.model.simulate import simulate_inputs


def both(run):
    _compiled.prebuilt.cache_clear()
    assert _compiled.prebuilt() is not None
    aot = run()
    os.environ[_compiled.DISABLE_VARIABLE] = '1'
    _compiled.prebuilt.cache_clear()
    assert _compiled.prebuilt() is None
    jit = run()
    del os.environ[_compiled.DISABLE_VARIABLE]
    return aot, jit
"""


@needs_aot
@pytest.mark.parametrize('nonlinearity', ['paper', 'kirchhoff', 'none'])
def test_the_prebuilt_run_gives_the_jits_bits(nonlinearity):
    code = (
        BOTH_WAYS
        + f"""
params = RigParameters.from_flat({{'model.modes': 6, 'model.nonlinearity': {nonlinearity!r}}})
aot, jit = both(lambda: simulate(
    params, paper_down(params), SineExcitation(amplitude=2e-4, frequency=4.0),
    duration=3.0, rate=1000.0, initial_amplitude=1e-3,
))
names = ('q', 'q_dot', 'accel_sensor', 'energy')
print([name for name in names if not np.array_equal(getattr(aot, name), getattr(jit, name))])
print(float(np.abs(aot.accel_sensor).max()) > 0)
"""
    )
    assert _installed(code).splitlines() == ['[]', 'True']


@needs_aot
def test_the_prebuilt_run_reports_divergence_where_the_jit_does():
    code = (
        BOTH_WAYS
        + """
rows = np.zeros((50, 6))
rows[:, 0] = 2.0
rows[20:, 3] = 3.0  # the top jumps 3 m: mean-square slope above 1 from row 20


def run():
    try:
        simulate_inputs(RigParameters(), rows, rate=1000.0, initial_amplitude=1e-3)
    except Exception as error:
        return f'{type(error).__name__}: {error}'
    return 'no error'


aot, jit = both(run)
print(aot == jit)
print(aot)
"""
    )
    same, message = _installed(code).splitlines()
    assert same == 'True'
    assert message.startswith('ModelDivergenceError: rope model diverged before t = 0.02 s')


def test_a_stamp_of_another_source_or_cpu_is_not_used(tmp_path, monkeypatch):
    monkeypatch.setattr(_compiled, '_HERE', tmp_path)
    # the kernels, the loader whose constants they bake in, and their export
    sources = ('_kernels.py', '_compiled.py', '_aot_build.py')
    for name in sources:
        (tmp_path / name).write_text(f'# {name}\n')
    _compiled.prebuilt.cache_clear()
    try:
        assert _compiled.prebuilt() is None  # no stamp
        stamp = _compiled.build_stamp()
        assert stamp is not None
        (tmp_path / _compiled.AOT_STAMP).write_text(json.dumps({**stamp, 'cpu': 'another'}))
        _compiled.prebuilt.cache_clear()
        assert _compiled.prebuilt() is None
        (tmp_path / _compiled.AOT_STAMP).write_text(json.dumps(stamp))
        for name in sources:
            (tmp_path / name).write_text(f'# {name}, edited since\n')
            _compiled.prebuilt.cache_clear()
            assert _compiled.build_stamp() != stamp, name
            assert _compiled.prebuilt() is None
            (tmp_path / name).write_text(f'# {name}\n')
        _compiled.prebuilt.cache_clear()
        assert _compiled.build_stamp() == stamp  # the stamp is of the sources' bytes alone
    finally:
        _compiled.prebuilt.cache_clear()


def test_the_jit_path_runs_without_a_prebuilt_module(monkeypatch):
    monkeypatch.setenv(_compiled.DISABLE_VARIABLE, '1')
    _compiled.prebuilt.cache_clear()
    try:
        result = simulate(
            RigParameters(), ConstantLength(2.0), SineExcitation(), duration=0.2, rate=1000.0
        )
    finally:
        _compiled.prebuilt.cache_clear()
    assert np.all(np.isfinite(result.accel_sensor)) and np.abs(result.y_sensor).max() > 0


@needs_aot
def test_an_offline_run_does_not_import_numba():
    code = (
        'import sys; from hoist_rig_sim.model import RigParameters, ConstantLength, '
        'SineExcitation, simulate; '
        'simulate(RigParameters(), ConstantLength(2.0), SineExcitation(), duration=0.1, '
        'rate=1e3); print(sorted(m for m in sys.modules if m.split(".")[0] in '
        '("numba", "scipy", "llvmlite")))'
    )
    assert _installed(code) == '[]'


@needs_aot
def test_the_offline_tool_imports_neither_numba_nor_scipy(tmp_path: Path):
    # the whole `offline` path: its options' checks (control.waveforms) and the CSV, not only
    # the model
    csv = tmp_path / 'run.csv'
    code = (
        'import sys; from hoist_rig_sim.tools import offline; '
        f"offline.main(['--profile', 'down', '--duration', '1', '--excitation-amplitude', "
        f"'1e-4', '--excitation-frequency', '5', '--csv', {str(csv)!r}]); "
        'print(sorted(m for m in sys.modules if m.split(".")[0] in '
        '("numba", "scipy", "llvmlite")))'
    )
    assert _installed(code).splitlines()[-1] == '[]'
    assert csv.stat().st_size > 0
