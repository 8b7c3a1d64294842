"""The simulator's threads: with other_threads_priority the others run SCHED_FIFO below stepping.

Issue 10: under a 20 000 msg/s command flood the SCHED_FIFO stepping thread waited 5-20 ms for
locks held by the process's normal threads (perf sched: the GIL, handed over by the executor's
thread, and the middleware's mutexes, held by the receive thread that takes every flood
message), which other processes' threads had preempted. With `other_threads_priority` N (0,
off, by default: it costs about 5 % of a core at real time) every other thread of the process
runs SCHED_FIFO N while the stepping thread runs SCHED_FIFO: no normal thread can preempt a
holder (bench/README.md, the flood's figures).
Read through the installed executable, from /proc and sched_getscheduler.
"""

from __future__ import annotations

import os
from pathlib import Path
import time

import pytest
from ros_support import NodeProcess, output_lines, ros_args, run_installed

from hoist_rig_sim.errors import ParameterError
from hoist_rig_sim.rig.engine import thread_priorities


def thread_scheduling(pid: int) -> dict[int, tuple[str, int, int]]:
    """Every thread of `pid`: (name, policy, SCHED_FIFO priority)."""
    found = {}
    for task in Path(f'/proc/{pid}/task').iterdir():
        tid = int(task.name)
        try:
            name = (task / 'comm').read_text().strip()
            found[tid] = (name, os.sched_getscheduler(tid), os.sched_getparam(tid).sched_priority)
        except (OSError, ProcessLookupError):
            continue  # the thread ended
    return found


def scheduling_once_stepping(node: NodeProcess) -> dict[int, tuple[str, int, int]]:
    """The threads once the stepping thread has set its scheduling (right after its name)."""
    end = time.monotonic() + 60.0
    while not any(
        entry[0] == 'rig_stepping' for entry in thread_scheduling(node.process.pid).values()
    ):
        assert node.process.poll() is None and time.monotonic() < end, node.output()
        time.sleep(0.05)
    time.sleep(1.0)  # apply_scheduling follows the naming at once; a second is plenty
    return thread_scheduling(node.process.pid)


def split(threads: dict[int, tuple[str, int, int]]) -> tuple[tuple[int, int], set]:
    stepping = [(policy, priority) for name, policy, priority in threads.values()
                if name == 'rig_stepping']  # fmt: skip
    others = {(policy, priority) for name, policy, priority in threads.values()
              if name != 'rig_stepping'}  # fmt: skip
    assert len(stepping) == 1, threads
    return stepping[0], others


def running(parameters: dict[str, object], env: dict[str, str]) -> dict:
    with NodeProcess('rig_simulator', ros_args(**parameters), env) as node:
        threads = scheduling_once_stepping(node)
        code, _ = node.interrupt(timeout_s=20.0)
        output = node.output()
    assert code == 0, output
    stepping, _ = split(threads)
    if stepping[0] != os.SCHED_FIFO:
        pytest.skip(f'no right to SCHED_FIFO here: {output}')
    return threads


def test_other_threads_priority_1_puts_every_other_thread_at_fifo_1(
    ros_env: dict[str, str],
) -> None:
    threads = running({'other_threads_priority': 1}, ros_env)
    stepping, others = split(threads)
    assert stepping == (os.SCHED_FIFO, 50)
    assert others == {(os.SCHED_FIFO, 1)}, threads
    names = {name for name, _, _ in threads.values()}
    assert any(name.startswith('dds.') for name in names), names  # the middleware's included
    assert len(threads) > 5, threads


def test_other_threads_priority_sets_their_priority_and_0_leaves_them_normal(
    ros_env: dict[str, str],
) -> None:
    stepping, others = split(
        running({'thread_priority': 30, 'other_threads_priority': 29}, ros_env)
    )
    assert (stepping, others) == ((os.SCHED_FIFO, 30), {(os.SCHED_FIFO, 29)})
    stepping, others = split(running({}, ros_env))  # the default, 0
    assert (stepping, others) == ((os.SCHED_FIFO, 50), {(os.SCHED_OTHER, 0)})


def test_as_fast_as_possible_no_thread_is_real_time(ros_env: dict[str, str]) -> None:
    args = ros_args(real_time_factor=0.0, other_threads_priority=1)
    with NodeProcess('rig_simulator', args, ros_env) as node:
        threads = scheduling_once_stepping(node)
        code, _ = node.interrupt(timeout_s=20.0)
    assert code == 0, node.output()
    assert {policy for _, policy, _ in threads.values()} == {os.SCHED_OTHER}, threads


def test_other_threads_at_or_above_the_stepping_thread_are_refused_in_one_line(
    ros_env: dict[str, str],
) -> None:
    args = ros_args(thread_priority=20, other_threads_priority=20)
    node = run_installed('rig_simulator', *args, env=ros_env)
    assert node.returncode == 1
    (line,) = output_lines(node)
    with pytest.raises(ParameterError) as caught:
        thread_priorities(20, 20)
    assert caught.value.name == 'other_threads_priority'
    assert line == f'ERROR: {caught.value}', line
    assert line.startswith('ERROR: other_threads_priority (20) must be below thread_priority (20)')
    assert thread_priorities(0, 20) == (0, 20)  # no real-time stepping thread: nothing to order
