"""Where the rope model's compiled kernels come from: numba's JIT, or a module built ahead of time.

The kernels are `_kernels` (numba, cached on disk). A short offline run spends most of its time
in numba's start, not in the kernels: importing numba costs ~0.25 s and its first call ~0.3 s
(initialising its code generator, even with every kernel in its cache), against ~0.2 s for 60 s
of the rope at 1 kHz. So `make build` also compiles the two kernels of the fixed-step run
(`run`, `diverged`) from the same source into an extension module beside this one
(`_kernels_aot`, numba.pycc, for this machine's CPU; see `_aot_build`), whose import needs no
numba and costs well under a millisecond. It is used only where it matches: the same
`_kernels.py` and `_aot_build.py` (SHA-256), numpy and CPU (/proc/cpuinfo model name and flags)
as at its build; otherwise, or with HOIST_RIG_SIM_NO_AOT=1, numba's kernels are used. Both are
the LLVM code of the same source for the same CPU; test_model_compiled checks that they give
identical bits.

Everything else (the rig's sample, the per-tick step) is numba's.
"""

from __future__ import annotations

import functools
import hashlib
import importlib
import json
import os
from pathlib import Path
from types import ModuleType

import numpy as np
from numpy.typing import NDArray

NONLINEARITY_CODES = {'none': 0, 'paper': 1, 'kirchhoff': 2}

AOT_MODULE = '_kernels_aot'
AOT_STAMP = '_kernels_aot.json'
DISABLE_VARIABLE = 'HOIST_RIG_SIM_NO_AOT'
_HERE = Path(__file__).resolve().parent
_CPUINFO = Path('/proc/cpuinfo')


def jit() -> ModuleType:
    """The numba kernels (importing them imports numba)."""
    from hoist_rig_sim.model import _kernels

    return _kernels


def cpu_identity() -> str | None:
    """This CPU's model name and feature flags (Linux), or None where they cannot be read."""
    try:
        lines = _CPUINFO.read_text(encoding='utf-8', errors='replace').splitlines()
    except OSError:
        return None
    wanted = ('model name', 'flags')
    found = {}
    for line in lines:
        key, _, value = line.partition(':')
        key = key.strip()
        if key in wanted and key not in found:
            found[key] = ' '.join(value.split())
        if len(found) == len(wanted):
            return hashlib.sha256(repr(sorted(found.items())).encode()).hexdigest()
    return None


def build_stamp() -> dict[str, str] | None:
    """What a prebuilt module must have been built from to be used here; None: cannot tell."""
    cpu = cpu_identity()
    if cpu is None:
        return None
    sources = hashlib.sha256()
    # the kernels, the constants baked into them (NONLINEARITY_CODES here), how they were exported
    for name in ('_kernels.py', '_compiled.py', '_aot_build.py'):
        sources.update((_HERE / name).read_bytes())
    return {'sources_sha256': sources.hexdigest(), 'numpy': np.__version__, 'cpu': cpu}


@functools.cache
def prebuilt() -> ModuleType | None:
    """The ahead-of-time module if it is built and matches this source and machine, else None."""
    if os.environ.get(DISABLE_VARIABLE, '') not in ('', '0'):
        return None
    try:
        stamp = json.loads((_HERE / AOT_STAMP).read_text(encoding='utf-8'))
    except (OSError, ValueError):
        return None
    if stamp != build_stamp():
        return None
    try:
        return importlib.import_module(f'hoist_rig_sim.model.{AOT_MODULE}')
    except ImportError:
        return None


def run(*arguments: object) -> int:
    """`_kernels.run`: the fixed-step run over rows of inputs (see there)."""
    module = prebuilt()
    return int((jit() if module is None else module).run(*arguments))


def diverged(
    q: NDArray[np.float64], qd: NDArray[np.float64], length: float, e: float, vecs: NDArray
) -> bool:
    """`_kernels.diverged`: the state is not finite or its mean-square slope exceeds 1."""
    module = prebuilt()
    if module is None:
        return bool(jit().diverged(q, qd, length, e, vecs))
    # the exported signature takes writable C arrays; a state's arrays are read-only
    return bool(module.diverged(np.array(q), np.array(qd), length, e, np.array(vecs)))
