"""Fuzz: every path-valued argument of every executable, with hostile paths, never a traceback.

Seeded and bounded. The paths: a 300-character name, a path longer than PATH_MAX, unicode,
bytes that are not UTF-8, a folder, a socket, a dangling symlink, a symlink loop, /dev/null (a
character device: written into or read as empty, never replaced), a name under a regular file.
Each run either succeeds, or refuses in one line (exit 1 or 2) - no traceback, no hang. The
tools run to their end, the nodes until they refuse or have started (then SIGINT: a clean
stop), a few processes at a time.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
import os
from pathlib import Path
import random
import signal
import socket
import stat
import subprocess

from compare_support import short_bag
import pytest
from ros_support import acquire_domain_env, installed_executable

SEED = 20261222
CASES_PER_TOOL = 4
CASES_PER_NODE = 3
START_TIMEOUT_S = 30.0  # a refusal comes within the start-up (slow on a loaded machine)
KINDS = (
    'long name',
    'longer than PATH_MAX',
    'unicode',
    'not UTF-8',
    'folder',
    'socket',
    'dangling symlink',
    'symlink loop',
    '/dev/null',
    'under a file',
)


class HostilePaths:
    """The paths of KINDS, made in one folder (a fresh name per case where it matters)."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self.count = 0
        (root / 'folder').mkdir()
        (root / 'file').write_text('')
        (root / 'loop_a').symlink_to('loop_b')
        (root / 'loop_b').symlink_to('loop_a')
        self._socket = socket.socket(socket.AF_UNIX)
        self._socket.bind(str(root / 'socket'))

    def close(self) -> None:
        self._socket.close()

    def make(self, kind: str) -> bytes:
        self.count += 1
        fresh = f'case{self.count}'
        root = os.fsencode(self.root)
        return {
            'long name': root + b'/' + b'n' * 300,
            'longer than PATH_MAX': root + (b'/' + b'd' * 200) * 25,
            'unicode': root + f'/{fresh}_ünïcødé ✓'.encode(),
            'not UTF-8': root + f'/{fresh}_'.encode() + b'\xff\xfe',
            'folder': root + b'/folder',
            'socket': root + b'/socket',
            'dangling symlink': self._dangling(fresh),
            'symlink loop': root + b'/loop_a',
            '/dev/null': b'/dev/null',
            'under a file': root + b'/file/' + fresh.encode(),
        }[kind]

    def _dangling(self, fresh: str) -> bytes:
        link = self.root / f'{fresh}_link'
        link.symlink_to(f'{fresh}_nowhere')
        return os.fsencode(link)


@pytest.fixture(scope='module')
def paths(tmp_path_factory: pytest.TempPathFactory) -> HostilePaths:
    made = HostilePaths(tmp_path_factory.mktemp('hostile'))
    yield made  # type: ignore[misc]
    made.close()


@pytest.fixture(scope='module')
def bag(tmp_path_factory: pytest.TempPathFactory) -> bytes:
    return os.fsencode(short_bag(tmp_path_factory.mktemp('fuzz_bag') / 'forced_down'))


def tool_arguments(name: str, option: str, path: bytes, bag: bytes) -> list[bytes]:
    """The command line of tool `name` with `path` in `option`, the rest valid."""
    offline = [b'--profile', b'constant', b'--duration', b'0.05']
    defaults = {
        'offline': {'--csv': b'/dev/null'},
        'compare': {'BAG': bag, '--against-model': None},
        'repair_bag': {'BAG': None},
        'paper_figures': {'--rate': b'50', '--rest': b'0.1'},
        'demo': {'--bag': None},
    }[name]
    values = dict(defaults)
    values[option] = path
    args = offline if name == 'offline' else []
    if 'BAG' in values:
        args.append(values.pop('BAG') or bag)
    for key, value in values.items():
        args += [key.encode()] if value is None else [key.encode(), value]
    return args


TOOL_OPTIONS = {
    'offline': ['--csv', '--plot', '--params-file'],
    'compare': ['BAG', '--json', '--report', '--params-file'],
    'repair_bag': ['BAG', '--out'],
    'paper_figures': ['--out-dir', '--params-file'],
    'demo': ['--bag'],
}
# A new folder of a valid name is a whole run of these (minutes): the fuzz gives them the others.
WHOLE_RUNS = {'paper_figures', 'demo'}
REFUSED_KINDS = tuple(kind for kind in KINDS if kind not in ('unicode', 'not UTF-8'))
NODE_PARAMETERS = {
    'rig_simulator': 'record.bag_path',
    'mcap_recorder': 'bag_path',
    'vfd_controller': 'plan.file',
}


def check(code: int, stdout: str, stderr: str, command: object) -> None:
    output = stdout + stderr
    assert 'Traceback' not in output, (command, output)
    assert code in (0, 1, 2), (command, code, output)
    if code != 0:
        refusals = [line for line in stderr.splitlines() if line.strip()]
        assert len(refusals) == 1, (command, output)


def run_tool(command: list[bytes]) -> tuple[int, str, str]:
    env = dict(os.environ)
    if Path(os.fsdecode(command[0])).name == 'demo':  # a refused --bag never reaches the graph
        with acquire_domain_env() as env:
            return _run(command, env, timeout=60.0)
    return _run(command, env, timeout=120.0)


def _run(command: list[bytes], env: dict[str, str], timeout: float) -> tuple[int, str, str]:
    result = subprocess.run(command, capture_output=True, env=env, timeout=timeout, check=False)
    decode = lambda data: data.decode('utf-8', 'replace')  # noqa: E731
    return result.returncode, decode(result.stdout), decode(result.stderr)


def start_node(command: list[bytes]) -> tuple[int, str, str]:
    """Run a node until it refuses or has started (then SIGINT, a clean stop required)."""
    with acquire_domain_env() as env:
        env['PYTHONUNBUFFERED'] = '1'
        process = subprocess.Popen(
            command, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE
        )
        started = False
        try:
            out, err = process.communicate(timeout=START_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            started = True
            process.send_signal(signal.SIGINT)
            out, err = process.communicate(timeout=20.0)
        finally:
            if process.poll() is None:
                process.kill()
                process.communicate()
    code = process.returncode
    if started:
        assert code in (0, 1), (command, code, err)
    return code, out.decode('utf-8', 'replace'), err.decode('utf-8', 'replace')


def test_tools_refuse_hostile_paths_in_one_line_or_succeed(
    paths: HostilePaths, bag: bytes
) -> None:
    rng = random.Random(SEED)
    commands = []
    for name, options in TOOL_OPTIONS.items():
        executable = os.fsencode(installed_executable(name))
        for _ in range(CASES_PER_TOOL):
            kinds = REFUSED_KINDS if name in WHOLE_RUNS else KINDS
            option, kind = rng.choice(options), rng.choice(kinds)
            commands.append([executable, *tool_arguments(name, option, paths.make(kind), bag)])
    with ThreadPoolExecutor(max_workers=2) as pool:  # a few at a time
        outcomes = list(pool.map(run_tool, commands))
    for command, (code, out, err) in zip(commands, outcomes, strict=True):
        check(code, out, err, command)
    assert stat.S_ISCHR(os.stat('/dev/null').st_mode)  # written into, never replaced


@pytest.mark.parametrize('name', sorted(NODE_PARAMETERS))
def test_nodes_refuse_hostile_path_parameters_in_one_line_or_start_cleanly(
    paths: HostilePaths, name: str
) -> None:
    rng = random.Random(f'{SEED}-{name}')
    executable = os.fsencode(installed_executable(name))
    parameter = NODE_PARAMETERS[name].encode()
    commands = []
    for kind in rng.sample(KINDS, CASES_PER_NODE):
        args = [b'--ros-args', b'-p', parameter + b':=' + paths.make(kind)]
        if name == 'vfd_controller':
            args += [b'-p', b'plan.type:=file']
        commands.append([executable, *args])
    with ThreadPoolExecutor(max_workers=2) as pool:
        outcomes = list(pool.map(start_node, commands))
    for command, (code, out, err) in zip(commands, outcomes, strict=True):
        check(code, out, err, command)
