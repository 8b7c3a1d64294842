"""Per-call cost of the plant models called from Python, measured side by side in one run.

Each call validates its inputs and runs the model's compiled kernel (plant/_kernels.py); the
rig calls those kernels from its own compiled sample instead (bench_rig_step.py).

Run: python bench/bench_plant.py [--calls N]
"""

from __future__ import annotations

import argparse
import itertools
import math
import time

import numpy as np

from hoist_rig_sim.model import RigParameters
from hoist_rig_sim.plant import (
    Accelerometer,
    AccelerometerParameters,
    Drive,
    DriveParameters,
    Exciter,
    ExciterParameters,
)

DT = 1e-3


def per_call_us(function, calls: int) -> float:
    """Best of three timed loops, in microseconds per call."""
    best = math.inf
    for _ in range(3):
        start = time.perf_counter()
        for k in range(calls):
            function(k)
        best = min(best, (time.perf_counter() - start) / calls)
    return best * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--calls', type=int, default=50_000)
    calls = parser.parse_args().calls

    drive = Drive(DriveParameters(), RigParameters(), initial_length=2.8)

    def drive_step(k: int) -> None:
        drive.step(DT, setpoint=60.0 if (k // 2000) % 2 else -60.0, command_age=0.0)

    exciter = Exciter(ExciterParameters())

    def exciter_step(k: int) -> None:
        exciter.step(DT, 5e-4 * math.sin(math.pi * k * DT))

    ideal = Exciter(ExciterParameters(ideal=True))

    def ideal_step(k: int) -> None:
        ideal.step(DT, 5e-4, command_velocity=0.0, command_acceleration=0.0)

    params = AccelerometerParameters(dynamic_bias_stddev=1e-3, dynamic_bias_correlation_time=100)
    sensor = Accelerometer(params, seed=1)
    force = (-9.81, 0.3, 0.0)

    samples = itertools.count()

    def measure(_: int) -> None:
        sensor.measure(next(samples) * DT, force)

    block_sensor = Accelerometer(params, seed=1)
    Accelerometer(params, seed=1).measure_block([0.0], [force])  # load the compiled block
    t = np.arange(calls) * DT
    forces = np.tile(force, (calls, 1))
    start = time.perf_counter()
    block_sensor.measure_block(t, forces)
    block_us = (time.perf_counter() - start) / calls * 1e6

    print(f'per-call cost, best of 3 x {calls} calls (us):')
    print(f'  Drive.step                     {per_call_us(drive_step, calls):7.2f}')
    print(f'  Exciter.step (dynamic)         {per_call_us(exciter_step, calls):7.2f}')
    print(f'  Exciter.step (ideal)           {per_call_us(ideal_step, calls):7.2f}')
    print(f'  Accelerometer.measure          {per_call_us(measure, calls):7.2f}')
    print(f'  Accelerometer.measure_block    {block_us:7.2f}  (per sample, one block)')


if __name__ == '__main__':
    main()
