"""Files, paths and plan files through the installed executables (issue 17).

Each case was a reproduction that failed: `offline --csv` replaced a FIFO, a symlink or a
device by a regular file; a 300-character file name gave `OSError: File name too long`
tracebacks (and the recorder an AttributeError); plan files gave 7-line parser messages,
UnicodeDecodeError and RecursionError, and a Latin-1 plan file set on a running vfd_controller
killed it; `repair_bag` on one file of a split bag cut the bag down to that file; `demo --bag NEW`
overwrote NEW_logs/; `compare --against` a shorter bag said only in the JSON that samples were
left out; a full disk under the rig's record.bag_path was a traceback at SIGINT, the recorder's
summary said `0 lost` beside the disk-full error. (A stopped rig advised to lower model.modes:
test_rig_engine, on a fake clock; this machine's rig catches up before its health check.)

FIFOs and symlinks are made in the test's folder (a FIFO read in a thread); /dev/null is only a
write target whose inode is checked after. Full disks are 2 MB tmpfs mounts in a mount namespace
of the process's own (`unshare -m`), skipped where that is not allowed.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
import json
import os
from pathlib import Path
import shutil
import signal
import socket
import stat
import subprocess
import time

from compare_support import SHORT_TRAVEL, cut, mcap_file, short_bag
import pytest
from rcl_interfaces.srv import SetParametersAtomically
from rclpy.parameter import Parameter
from recording_support import write_run
from ros_support import (
    Command,
    GraphProbe,
    NodeProcess,
    installed_executable,
    output_lines,
    run_in_parallel,
    run_installed,
)
from std_msgs.msg import String
import yaml

from hoist_rig_sim.analysis import read_recording
from hoist_rig_sim.recording.repair import repair_bag

LONG = 'n' * 300
OFFLINE = ('--profile', 'constant', '--duration', '0.05')
SHORT = tuple(f'-p{name}:={value}' for name, value in SHORT_TRAVEL.items())
LATIN1_PLAN = b'name: caf\xe9\nsteps:\n  - rest: {duration: 1.0}\n'
BAD_PLANS = {
    'bad YAML': (b'steps: [\n  - move: {to: 2\n', 'invalid YAML at line 2'),
    'not UTF-8': (LATIN1_PLAN, 'not UTF-8'),
    'nested 3000 deep': (b'[' * 3000 + b']' * 3000, 'nested more than'),
}


def one_line_refusal(result: subprocess.CompletedProcess[str], code: int, *words: str) -> None:
    output = result.stdout + result.stderr
    assert result.returncode == code, output
    assert 'Traceback' not in output, output
    lines = output_lines(result)
    assert len(lines) == 1, output
    for word in words:
        assert word in lines[0], output


# -- the output rule ---------------------------------------------------------------------------


def test_offline_writes_into_a_fifo_and_leaves_it_a_fifo(tmp_path: Path) -> None:
    fifo = tmp_path / 'pipe'
    os.mkfifo(fifo)
    with ThreadPoolExecutor(max_workers=1) as pool:
        received = pool.submit(fifo.read_bytes)
        result = run_installed('offline', *OFFLINE, '--csv', str(fifo))
        data = received.result(timeout=60)
    assert result.returncode == 0, result.stderr
    assert data.startswith(b't,l,v,a,e,') and data.count(b'\n') == 52  # header + 51 samples
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)


def test_offline_replaces_a_symlinks_target_and_keeps_the_link(tmp_path: Path) -> None:
    (tmp_path / 'real.csv').write_text('old\n')
    link = tmp_path / 'link.csv'
    link.symlink_to('real.csv')
    result = run_installed('offline', *OFFLINE, '--csv', str(link))
    assert result.returncode == 0, result.stderr
    assert link.is_symlink() and os.readlink(link) == 'real.csv'
    assert (tmp_path / 'real.csv').read_text().startswith('t,l,v,a,e,')


def test_offline_writes_into_a_character_device_without_replacing_it() -> None:
    before = os.stat('/dev/null')
    result = run_installed('offline', *OFFLINE, '--csv', '/dev/null')
    after = os.stat('/dev/null')
    assert result.returncode == 0, result.stderr
    assert stat.S_ISCHR(after.st_mode) and after.st_ino == before.st_ino


def test_offline_csv_dash_is_standard_output_and_the_summary_goes_to_stderr() -> None:
    result = run_installed('offline', *OFFLINE, '--csv', '-')
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith('t,l,v,a,e,') and result.stdout.count('\n') == 52
    assert 'offline: 51 samples' in result.stderr


@pytest.mark.parametrize('name', ['-', '/dev/stdout'])
def test_offline_appends_to_a_file_that_standard_output_appends_to(
    tmp_path: Path, name: str
) -> None:
    earlier = tmp_path / 'all.csv'
    earlier.write_text('earlier\n')
    with earlier.open('a') as appended:  # a shell's `offline --csv - >> all.csv`
        result = subprocess.run(
            [str(installed_executable('offline')), *OFFLINE, '--csv', name],
            stdout=appended,
            stderr=subprocess.PIPE,
            text=True,
            check=False,
        )
    assert result.returncode == 0, result.stderr
    text = earlier.read_text()
    assert text.startswith('earlier\nt,l,v,a,e,') and text.count('\n') == 53


def test_offline_refuses_a_socket_before_any_work(tmp_path: Path) -> None:
    path = tmp_path / 'sock'
    with socket.socket(socket.AF_UNIX) as sock:
        sock.bind(str(path))
        result = run_installed('offline', *OFFLINE, '--csv', str(path))
    one_line_refusal(result, 1, '--csv', 'is a socket')


# -- the path check: 300-character names -------------------------------------------------------


def long_name_commands(tmp_path: Path, bag: Path) -> dict[str, tuple[Command, int]]:
    long = str(tmp_path / LONG)
    return {
        'compare BAG': (Command('compare', (long, '--against-model')), 2),
        'compare --json': (Command('compare', (str(bag), '--against-model', '--json', long)), 2),
        'compare --report': (
            Command('compare', (str(bag), '--against-model', '--report', long)),
            2,
        ),
        'repair_bag BAG': (Command('repair_bag', (long,)), 2),
        'repair_bag --out': (Command('repair_bag', (str(bag), '--out', long)), 2),
        'offline --csv': (Command('offline', (*OFFLINE, '--csv', long)), 1),
        'demo --bag': (Command('demo', ('--bag', long), ros=True), 2),
        'record.bag_path': (
            Command('rig_simulator', ('--ros-args', '-p', f'record.bag_path:={long}'), ros=True),
            1,
        ),
        'bag_path': (
            Command('mcap_recorder', ('--ros-args', '-p', f'bag_path:={long}'), ros=True),
            1,
        ),
    }


def test_a_300_character_file_name_is_one_line_in_every_tool_and_node(tmp_path: Path) -> None:
    bag = short_bag(tmp_path / 'forced_down')
    cases = long_name_commands(tmp_path, bag)
    results = run_in_parallel(command for command, _ in cases.values())
    for case, (command, code) in cases.items():
        result = results[command]
        option = case.split()[-1] if ' ' in case else case
        one_line_refusal(result, code, option, 'too long')


# -- plan files ---------------------------------------------------------------------------------


def test_bad_plan_files_are_one_line_and_exit_1(tmp_path: Path) -> None:
    commands = {}
    for case, (content, reason) in BAD_PLANS.items():
        path = tmp_path / f'{case.replace(" ", "_")}.yaml'
        path.write_bytes(content)
        args = ('--ros-args', '-p', 'plan.type:=file', '-p', f'plan.file:={path}')
        commands[case] = (Command('vfd_controller', args, ros=True), reason)
    results = run_in_parallel(command for command, _ in commands.values())
    for command, reason in commands.values():
        one_line_refusal(results[command], 1, 'plan file', reason)


def test_params_files_are_read_with_the_same_limits(tmp_path: Path) -> None:
    path = tmp_path / 'deep.yaml'
    path.write_bytes(b'[' * 3000 + b']' * 3000)
    result = run_installed('offline', *OFFLINE, '--params-file', str(path), '--csv', '-')
    one_line_refusal(result, 1, 'nested more than')


def set_atomically(probe: GraphProbe, **values: object) -> tuple[bool, str]:
    client = probe.node.create_client(
        SetParametersAtomically, '/vfd_controller/set_parameters_atomically'
    )
    assert client.wait_for_service(timeout_sec=10.0)
    request = SetParametersAtomically.Request(
        parameters=[
            Parameter(name.replace('__', '.'), value=value).to_parameter_msg()
            for name, value in values.items()
        ]
    )
    future = client.call_async(request)
    assert probe.spin_until(future.done, 10.0)
    result = future.result().result
    return result.successful, result.reason


def test_a_bad_plan_file_set_on_a_running_controller_is_refused_and_the_plan_goes_on(
    ros_env: dict[str, str], tmp_path: Path
) -> None:
    latin1 = tmp_path / 'latin1.yaml'
    latin1.write_bytes(LATIN1_PLAN)
    good = tmp_path / 'good.yaml'
    good.write_text('name: short\nsteps:\n  - rest: {duration: 0.5}\n')
    args = ['--ros-args', '-p', 'initial_wait:=0.2', '-p', 'wait_for_drive:=false']
    with NodeProcess('vfd_controller', args, ros_env) as node, GraphProbe() as probe:
        states: list[str] = []
        probe.node.create_subscription(
            String, '/vfd_controller/status', lambda m: states.append(m.data), 10
        )
        assert probe.spin_until(lambda: len(states) >= 2, 20.0), 'no status'
        ok, reason = set_atomically(probe, plan__type='file', plan__file=str(latin1))
        assert not ok and 'not UTF-8' in reason
        ok, reason = set_atomically(probe, plan__file=str(latin1))  # checked though `cycle`
        assert not ok and 'not UTF-8' in reason
        assert set_atomically(probe, plan__file=str(good)) == (True, '')
        count = len(states)
        assert probe.spin_until(lambda: len(states) > count + 2, 10.0), 'the controller stopped'
        assert node.process.poll() is None
        status = json.loads(states[-1])
        assert status['plan'] == 'paper_cycle' and status['state'] != 'idle', status
        code, _ = node.interrupt(10.0)
        assert code == 0
        assert 'Traceback' not in node.output()


# -- repair_bag on a split bag -----------------------------------------------------------------


def split_bag(folder: Path) -> Path:
    """A bag of several files whose last one was cut (a crash while recording)."""
    write_run(folder, 6000, split_size=60_000, fsync=False).close()
    files = sorted(folder.glob('*.mcap'))
    assert len(files) >= 3
    cut(files[-1], 0.6, files[-1])
    return folder


def test_repair_bag_on_one_file_of_a_split_bag_repairs_the_whole_bag_and_keeps_metadata(
    tmp_path: Path,
) -> None:
    bag = split_bag(tmp_path / 'split')
    names = sorted(p.name for p in bag.glob('*.mcap'))
    original = (bag / 'metadata.yaml').read_text()
    result = run_installed('repair_bag', str(bag / names[0]))
    assert result.returncode == 0, result.stdout + result.stderr
    assert 'every file of its folder' in result.stdout
    assert (bag / 'metadata.yaml.orig').read_text() == original
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert sorted(Path(p).name for p in info['relative_file_paths']) == names
    imu = read_recording(bag).imu_stamp_ns
    assert len(imu) > 5000  # all the complete files, and the cut one's complete chunks


def test_repair_bag_refuses_a_bag_whose_metadata_lists_a_missing_file(tmp_path: Path) -> None:
    bag = split_bag(tmp_path / 'split')
    files = sorted(bag.glob('*.mcap'))
    files[1].unlink()
    before = (bag / 'metadata.yaml').read_text()
    result = run_installed('repair_bag', str(bag))
    one_line_refusal(result, 1, files[1].name, 'nothing changed')
    assert (bag / 'metadata.yaml').read_text() == before


# -- demo: nothing earlier overwritten ---------------------------------------------------------


def test_demo_refuses_a_new_bag_whose_logs_folder_exists(
    ros_env: dict[str, str], tmp_path: Path
) -> None:
    logs = tmp_path / 'NEW_logs'
    logs.mkdir()
    (logs / 'rig_simulator.log').write_text('the earlier run\n')
    result = run_installed('demo', '--bag', str(tmp_path / 'NEW'), env=ros_env)
    one_line_refusal(result, 2, 'NEW_logs', 'exists already')
    assert (logs / 'rig_simulator.log').read_text() == 'the earlier run\n'
    assert not (tmp_path / 'NEW').exists()


# -- compare: the console says what the JSON says about left-out data --------------------------


def test_compare_against_a_shorter_bag_says_on_the_console_what_was_left_out(
    tmp_path: Path,
) -> None:
    own = short_bag(tmp_path / 'own')
    half = tmp_path / 'half'
    cut(mcap_file(own), 0.5, half / 'half_0.mcap')
    repair_bag(half)
    json_out = tmp_path / 'figures.json'
    result = run_installed(
        'compare', str(own), '--against', str(half), *SHORT, '--json', str(json_out)
    )
    assert result.returncode == 0, result.stderr
    notes = json.loads(json_out.read_text())['notes']
    left_out = [note for note in notes if 'left out' in note]
    assert left_out
    assert all(f'compare: note: {note}' in result.stdout for note in left_out)


# -- full disks ----------------------------------------------------------------------------------


def in_small_tmpfs(
    folder: Path, name: str, args: list[str], env: dict[str, str], *, size: str = '2m'
) -> subprocess.Popen[str]:
    """`name` started in a mount namespace of its own where `folder` is a tmpfs of `size`."""
    if shutil.which('unshare') is None:
        pytest.skip('no unshare')
    probe = subprocess.run(
        ['unshare', '-m', 'sh', '-c', f'mount -t tmpfs -o size=2m tmpfs {folder}'],
        capture_output=True,
        check=False,
    )
    if probe.returncode != 0:
        pytest.skip(f'cannot mount a tmpfs here: {probe.stderr.decode().strip()}')
    script = 'mount -t tmpfs -o size=2m tmpfs "$0" && exec "$@"'
    command = ['unshare', '-m', 'sh', '-c', script, str(folder), str(installed_executable(name))]
    return subprocess.Popen(
        [*command, *args],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )


def stop(process: subprocess.Popen[str], after_s: float) -> tuple[int, str]:
    time.sleep(after_s)
    process.send_signal(signal.SIGINT)
    try:
        out, err = process.communicate(timeout=30.0)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)
        out, err = process.communicate()
    return process.returncode, out + err


def test_a_full_disk_under_the_rigs_own_recording_is_one_line_at_sigint(
    ros_env: dict[str, str], tmp_path: Path
) -> None:
    folder = tmp_path / 'small'
    folder.mkdir()
    args = ['--ros-args', '-p', f'record.bag_path:={folder}/rig', '-p', 'real_time_factor:=0.0']
    process = in_small_tmpfs(folder, 'rig_simulator', args, ros_env)
    code, output = stop(process, after_s=15.0)
    assert 'Traceback' not in output, output
    assert code == 1, output
    errors = [
        line for line in output.splitlines() if 'record.bag_path' in line and 'ERROR' in line
    ]
    assert len(errors) == 1 and 'disk is full' in errors[0], output


def test_the_recorders_disk_full_summary_does_not_say_nothing_was_lost(
    ros_env: dict[str, str], tmp_path: Path
) -> None:
    folder = tmp_path / 'small'
    folder.mkdir()
    rig_args = ['--ros-args', '-p', 'real_time_factor:=0.0']
    with NodeProcess('rig_simulator', rig_args, ros_env):
        recorder = in_small_tmpfs(
            folder,
            'mcap_recorder',
            ['--ros-args', '-p', f'bag_path:={folder}/bag'],
            ros_env,
            size='48k',  # compressed, a few seconds of the rig's topics
        )
        code, output = stop(recorder, after_s=15.0)
    assert 'Traceback' not in output, output
    assert code == 1 and 'disk is full' in output, output
    assert ', 0 lost' not in output, output
    assert 'before the recording failed' in output
