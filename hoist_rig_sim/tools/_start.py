"""Entry points of the command lines that set up their process before numpy loads.

`offline` and `compare` multiply matrices of 60 000+ rows by n x n ones (the energy's quadratic
forms, n ~ 4-16): OpenBLAS splits them over its threads, which on a busy machine then wait for a
core (each product 0.3 ms on one thread, ~30 ms threaded with two loaded cores). One thread
unless the user set OPENBLAS_NUM_THREADS; the results are the same bits (the split is by rows).
"""

from __future__ import annotations

import os


def _one_blas_thread() -> None:
    os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')


def offline() -> int:
    """`ros2 run hoist_rig_sim offline`."""
    _one_blas_thread()
    from hoist_rig_sim.tools.offline import main

    return main()


def compare() -> int:
    """`ros2 run hoist_rig_sim compare`."""
    _one_blas_thread()
    from hoist_rig_sim.tools.compare import main

    return main()
