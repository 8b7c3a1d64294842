"""Build `_kernels_aot`: the fixed-step run's kernels compiled ahead of time (see `_compiled`).

`python -m hoist_rig_sim.model._aot_build` (run by `make build` in the install tree) compiles
`_kernels.run` and `_kernels.diverged` with numba.pycc for this machine's CPU into the package's
directory and writes the stamp `_compiled` checks before using it. Without a C compiler, or on a
machine whose CPU cannot be identified, it says so in one line and builds nothing: the kernels
then come from numba's JIT, as before.
"""

from __future__ import annotations

import json
import sys
import warnings

import numpy as np
from numpy.typing import NDArray

from hoist_rig_sim.model import _compiled

Array = NDArray[np.float64]
Vector = Array  # 1-D, C-contiguous
Matrix = Array  # 2-D, C-contiguous

_VECTOR = 'f8[::1]'
_MATRIX = 'f8[:, ::1]'
# the types numba's JIT compiles for these calls: float64, C-contiguous
RUN_SIGNATURE = (
    f'i8({_VECTOR}, {_VECTOR}, f8, {_MATRIX}, f8[:, :, ::1], {_MATRIX}, {_MATRIX}, {_MATRIX}, '
    f'{_VECTOR}, f8, f8, f8, i8, {_MATRIX}, {_MATRIX}, {_MATRIX}, {_MATRIX})'
)
DIVERGED_SIGNATURE = f'b1({_VECTOR}, {_VECTOR}, f8, f8, {_MATRIX})'


def build() -> str:
    """Compile the module into the package directory; returns what was done, in one line."""
    stamp = _compiled.build_stamp()
    if stamp is None:
        return 'not built: this CPU cannot be identified (/proc/cpuinfo); numba JIT is used'
    if _compiled.prebuilt() is not None:
        return f'{_compiled.AOT_MODULE} is up to date in {_compiled._HERE}'
    stamp_path = _compiled._HERE / _compiled.AOT_STAMP
    stamp_path.unlink(missing_ok=True)  # no stamp while the module may be half-written
    import llvmlite.binding as llvm

    try:
        with warnings.catch_warnings():
            warnings.simplefilter('ignore')  # numba.pycc is pending deprecation
            from numba.pycc import CC
    except ImportError as error:  # a numba without pycc: the JIT stays the only path
        return f'not built (numba.pycc: {error}); numba JIT is used'

    kernels = _compiled.jit()
    cc = CC(_compiled.AOT_MODULE)
    cc.output_dir = str(_compiled._HERE)
    cc.target_cpu = llvm.get_host_cpu_name()
    cc.verbose = False
    run_kernel, diverged_kernel = kernels.run, kernels.diverged

    # Thin exports that call the JIT dispatchers: each kernel is compiled with its own options
    # (fastmath, error model), exactly as numba's JIT compiles it.
    def run(
        q: Vector, qd: Vector, dt: float, inputs: Matrix, mats: Array, vecs: Matrix,
        phi: Matrix, dphi: Matrix, consts: Vector, stab: float, acc: float, acc_high: float,
        count: int, tab: Matrix, q_out: Matrix, qd_out: Matrix, qdd_out: Matrix,
    ) -> int:  # fmt: skip
        return run_kernel(
            q, qd, dt, inputs, mats, vecs, phi, dphi, consts, stab, acc, acc_high, count, tab,
            q_out, qd_out, qdd_out,
        )  # fmt: skip

    def diverged(q: Vector, qd: Vector, length: float, e: float, vecs: Matrix) -> bool:
        return diverged_kernel(q, qd, length, e, vecs)

    cc.export('run', RUN_SIGNATURE)(run)
    cc.export('diverged', DIVERGED_SIGNATURE)(diverged)
    try:
        cc.compile()
    except Exception as error:  # no compiler, linker failure: the JIT stays the only path
        return f'not built ({type(error).__name__}: {error}); numba JIT is used'
    stamp_path.write_text(json.dumps(stamp, indent=1) + '\n', encoding='utf-8')
    return f'built {_compiled.AOT_MODULE} for {cc.target_cpu} in {_compiled._HERE}'


def main() -> int:
    """Build, print one line; exit 0 either way (the JIT is always there)."""
    print(f'_aot_build: {build()}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
