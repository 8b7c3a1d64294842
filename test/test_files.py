"""`hoist_rig_sim.files`: the output rule, the path check and the YAML reader, on their own.

Streams are a FIFO made here (read in a thread) and /dev/null (written into, never replaced:
its inode and type are checked after); symlinks and sockets live in the test's folder.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
import os
from pathlib import Path
import socket
import stat
import subprocess
import sys

import pytest

from hoist_rig_sim.errors import ParameterFileError
from hoist_rig_sim.files import (
    PathError,
    check_input,
    check_output_file,
    check_output_folder,
    read_yaml_file,
    write_text,
)

LONG_NAME = 'n' * 300


def test_a_regular_file_is_replaced_whole_keeping_its_mode(tmp_path: Path) -> None:
    target = tmp_path / 'out.csv'
    target.write_text('old')
    target.chmod(0o640)
    write_text(target, 'new')
    assert target.read_text() == 'new'
    assert stat.S_IMODE(target.stat().st_mode) == 0o640
    assert sorted(p.name for p in tmp_path.iterdir()) == ['out.csv']  # no temporary left


def test_a_failed_write_leaves_the_old_file(tmp_path: Path) -> None:
    target = tmp_path / 'out.csv'
    target.write_text('old')

    def fail(_path: Path) -> None:
        raise OSError('the disk failed')

    from hoist_rig_sim.files import write_output

    with pytest.raises(OSError, match='the disk failed'):
        write_output(target, fail)
    assert target.read_text() == 'old'
    assert sorted(p.name for p in tmp_path.iterdir()) == ['out.csv']


def test_a_symlink_stays_and_its_target_is_replaced(tmp_path: Path) -> None:
    target = tmp_path / 'real.csv'
    target.write_text('old')
    link = tmp_path / 'link.csv'
    link.symlink_to(target.name)
    write_text(link, 'new')
    assert link.is_symlink() and target.read_text() == 'new'
    dangling = tmp_path / 'dangling.csv'
    dangling.symlink_to('made.csv')
    write_text(dangling, 'made')
    assert dangling.is_symlink() and (tmp_path / 'made.csv').read_text() == 'made'


def test_a_fifo_is_written_into_not_replaced(tmp_path: Path) -> None:
    fifo = tmp_path / 'pipe'
    os.mkfifo(fifo)
    pool = ThreadPoolExecutor(max_workers=1)
    received = pool.submit(fifo.read_bytes)
    write_text(fifo, 'through the pipe')
    assert received.result(timeout=10) == b'through the pipe'
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)


def test_a_character_device_is_written_into_not_replaced() -> None:
    before = os.stat('/dev/null')
    write_text('/dev/null', 'nothing')
    after = os.stat('/dev/null')
    assert stat.S_ISCHR(after.st_mode) and after.st_ino == before.st_ino


def test_dash_is_standard_output_and_appends_where_it_appends(tmp_path: Path) -> None:
    assert check_output_file('-', option='--csv').stream
    earlier = tmp_path / 'all.csv'
    earlier.write_text('earlier\n')
    script = 'from hoist_rig_sim.files import write_text; write_text("-", "new\\n")'
    with earlier.open('a') as appended:  # as a shell's `>> all.csv`
        subprocess.run([sys.executable, '-c', script], stdout=appended, check=True)
    assert earlier.read_text() == 'earlier\nnew\n'


@pytest.mark.parametrize('kind', ['socket', 'folder'])
def test_what_is_neither_a_file_nor_a_stream_is_refused_before_work(
    tmp_path: Path, kind: str
) -> None:
    path = tmp_path / kind
    if kind == 'socket':
        with socket.socket(socket.AF_UNIX) as sock:
            sock.bind(str(path))
            with pytest.raises(PathError, match='is a socket'):
                check_output_file(path, option='--csv')
    else:
        path.mkdir()
        with pytest.raises(PathError, match='is a folder'):
            check_output_file(path, option='--csv')


def test_a_name_too_long_is_one_line_naming_the_option(tmp_path: Path) -> None:
    for check in (
        lambda p: check_output_file(p, option='--csv'),
        lambda p: check_output_folder(p, option='--csv', new=True),
        lambda p: check_input(p, option='--csv'),
    ):
        with pytest.raises(PathError) as caught:
            check(tmp_path / LONG_NAME)
        message = str(caught.value)
        assert message.startswith('--csv ') and 'too long' in message and '\n' not in message
        assert '(' in message and len(message) < 300  # the name is shortened in the message


def test_a_new_folder_must_not_exist_and_a_parent_must_be_a_folder(tmp_path: Path) -> None:
    (tmp_path / 'bag').mkdir()
    with pytest.raises(PathError, match='exists already'):
        check_output_folder(tmp_path / 'bag', option='--bag', new=True)
    (tmp_path / 'file').write_text('')
    with pytest.raises(PathError, match='not a folder'):
        check_output_folder(tmp_path / 'file' / 'bag', option='--bag', new=True)
    assert check_output_folder(tmp_path / 'a' / 'b', option='--bag', new=True)  # made later


def test_a_missing_input_is_named(tmp_path: Path) -> None:
    with pytest.raises(PathError, match='does not exist'):
        check_input(tmp_path / 'nope', option='BAG')


@pytest.mark.parametrize(
    ('content', 'reason'),
    [
        (b'steps: [\n  - move: {to: 2\n', 'invalid YAML at line'),
        (b'name: caf\xe9\nsteps: []\n', 'not UTF-8'),
        (b'[' * 3000 + b']' * 3000, 'nested more than'),
        (b'{a: ' * 3000 + b'1' + b'}' * 3000, 'nested more than'),
    ],
)
def test_a_bad_yaml_file_is_one_line(tmp_path: Path, content: bytes, reason: str) -> None:
    path = tmp_path / 'plan.yaml'
    path.write_bytes(content)
    with pytest.raises(ParameterFileError) as caught:
        read_yaml_file(path, what='plan file')
    assert reason in str(caught.value) and '\n' not in str(caught.value)


def test_a_yaml_file_too_large_is_refused_unread(tmp_path: Path) -> None:
    path = tmp_path / 'big.yaml'
    path.write_bytes(b'#' * 2048)
    with pytest.raises(ParameterFileError, match='larger than 1024 bytes'):
        read_yaml_file(path, what='plan file', max_bytes=1024)
