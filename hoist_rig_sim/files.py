"""Paths the package reads and writes: one check, one output rule, one YAML reader (no ROS).

The output rule, for every file a tool or node writes (CSV, plots, reports, JSON, bag metadata):

- a regular file, or a name that does not exist yet: written into a temporary file beside it
  and renamed over it, so that a reader sees the old file or the new one, never a part (and a
  failure leaves the old one as it was); missing parent folders are created;
- a symbolic link: resolved first; its target is what gets replaced (the link stays a link);
- a stream - a FIFO, a character device such as /dev/null, or `-` for standard output: written
  into directly, never replaced;
- anything else (a folder where a file is expected, a socket, a block device): refused.

Every path a command line or a parameter names is checked before any work starts
(`check_output_file`, `check_output_folder`, `check_input`): a name too long for the file
system, a parent that is not a folder, a folder that cannot be written in, a path that exists
where a new one is required, a path that does not exist. Each refusal is a `PathError`, one
line naming the option or parameter and the path.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
import errno
import os
from pathlib import Path
import shutil
import stat
import sys
import tempfile
from typing import Any, Literal

from hoist_rig_sim.errors import ParameterError

__all__ = [
    'MAX_YAML_BYTES',
    'MAX_YAML_DEPTH',
    'STDOUT',
    'OutputFile',
    'PathError',
    'check_input',
    'check_output_file',
    'check_output_folder',
    'read_yaml_file',
    'shown',
    'write_output',
    'write_text',
]

#: The name that means standard output.
STDOUT = '-'
#: Limits of a YAML input (parameter and plan files): size (bytes) and nesting depth.
MAX_YAML_BYTES = 1024 * 1024
MAX_YAML_DEPTH = 64
_SHOWN_LENGTH = 120
_REASONS = {
    errno.ENAMETOOLONG: 'the name is too long for the file system',
    errno.ENOTDIR: 'a parent of it is not a folder',
    errno.EACCES: 'permission denied',
    errno.ELOOP: 'too many symbolic links (a loop)',
    errno.EROFS: 'the file system is read-only',
    errno.ENOSPC: 'the disk is full',
}


class PathError(ParameterError):
    """A path named by an option or a parameter (`name`) cannot be used; one line."""


@dataclass(frozen=True)
class OutputFile:
    """Where one output goes, by the output rule.

    Attributes:
        path: the file to write: a symlink's target, or `-` for standard output.
        stream: written into directly (FIFO, character device, standard output).
    """

    path: Path
    stream: bool


def shown(path: str | Path) -> str:
    """The path as a message shows it: printable anywhere, a very long one shortened."""
    text = os.fspath(path).encode('utf-8', 'backslashreplace').decode('utf-8')
    if len(text) > _SHOWN_LENGTH:
        return f'{text[:60]}...{text[-20:]} ({len(text)} characters)'
    return text


def _refuse(option: str, path: str | Path, reason: str) -> PathError:
    return PathError(option, f'{option} {shown(path)}: {reason}')


def _reason(error: OSError) -> str:
    return _REASONS.get(error.errno or 0) or error.strerror or str(error)


def _stat(path: Path, option: str, *, follow: bool = True) -> os.stat_result | None:
    """The path's status, None when it does not exist; PathError for any other failure."""
    _check_name(path, option)
    try:
        return os.stat(path) if follow else os.lstat(path)
    except FileNotFoundError:
        return None
    except OSError as error:
        raise _refuse(option, path, _reason(error)) from None


def _check_name(path: Path, option: str) -> None:
    """Refuse a name the file system cannot hold, before it is asked."""
    if not os.fspath(path):
        raise _refuse(option, path, 'the path is empty')
    encoded = os.fsencode(path)
    if b'\0' in encoded:
        raise _refuse(option, path, 'the path holds a NUL character')
    name_max = _name_max(path)
    for part in encoded.split(b'/'):
        if len(part) > name_max:
            raise _refuse(
                option,
                path,
                f'the name is too long for the file system ({len(part)} bytes in one name, '
                f'at most {name_max})',
            )
    if len(encoded) >= os.pathconf('/', 'PC_PATH_MAX'):
        raise _refuse(option, path, f'the path is too long ({len(encoded)} bytes)')


def _name_max(path: Path) -> int:
    folder = _nearest_existing(path.absolute().parent)
    try:
        return int(os.pathconf(folder, 'PC_NAME_MAX'))
    except (OSError, ValueError):
        return 255


def _nearest_existing(path: Path) -> Path:
    while True:
        try:
            os.stat(path)
            return path
        except OSError:
            if path == path.parent:
                return path
            path = path.parent


def _check_can_create_in(path: Path, option: str) -> None:
    """The nearest existing folder above `path` must accept a new file (tried, not guessed)."""
    folder = path.absolute().parent
    while True:
        found = _stat(folder, option)
        if found is not None:
            break
        folder = folder.parent
    if not stat.S_ISDIR(found.st_mode):
        raise _refuse(option, path, f'{shown(folder)} is not a folder')
    try:
        handle, probe = tempfile.mkstemp(dir=folder, prefix='.write_check.')
    except OSError as error:
        raise _refuse(option, path, f'cannot write in {shown(folder)}: {_reason(error)}') from None
    os.close(handle)
    os.unlink(probe)


def check_output_file(path: str | Path, *, option: str) -> OutputFile:
    """Where an output file goes by the output rule; refused in one line before any work.

    Args:
        path: the file, `-` for standard output.
        option: the option or parameter that named it, for the message (e.g. '--csv').

    Raises:
        PathError: a folder, a socket or a block device; a name too long; a folder that cannot
            be written in; a stream or file that is not writable.
    """
    if os.fspath(path) == STDOUT:
        return OutputFile(Path(STDOUT), stream=True)
    path = Path(path)
    if _stat(path, option, follow=False) is None:
        _check_can_create_in(path, option)
        return OutputFile(path, stream=False)
    found = _stat(path, option)
    if found is not None and _is_stdout(found):  # /dev/stdout, /dev/fd/1: as `-`
        return OutputFile(Path(STDOUT), stream=True)
    target = Path(os.path.realpath(path))
    if found is None:  # a symlink to nothing yet: its target is created
        _check_name(target, option)
        _check_can_create_in(target, option)
        return OutputFile(target, stream=False)
    mode = found.st_mode
    if stat.S_ISDIR(mode):
        raise _refuse(option, path, 'is a folder, expected a file')
    if not (stat.S_ISREG(mode) or stat.S_ISFIFO(mode) or stat.S_ISCHR(mode)):
        kind = 'a socket' if stat.S_ISSOCK(mode) else 'a block device'
        if not (stat.S_ISSOCK(mode) or stat.S_ISBLK(mode)):
            kind = 'not a regular file'
        raise _refuse(
            option,
            path,
            f'is {kind}: only regular files and streams (FIFO, character device, -) are written',
        )
    if not os.access(target, os.W_OK):
        raise _refuse(option, path, 'is not writable')
    if stat.S_ISREG(mode):
        _check_can_create_in(target, option)
        return OutputFile(target, stream=False)
    return OutputFile(path, stream=True)  # opened by its own name: /proc links resolve to none


def _is_stdout(found: os.stat_result) -> bool:
    try:
        out = os.fstat(1)
    except OSError:
        return False
    return (found.st_dev, found.st_ino) == (out.st_dev, out.st_ino)


def check_output_folder(path: str | Path, *, option: str, new: bool = False) -> Path:
    """An output folder (created if missing), or with `new` one that must not exist yet.

    Raises:
        PathError: a name too long, a path that is not a folder, one that exists when `new`
            (a dangling symlink counts), a place where nothing can be created.
    """
    path = Path(path)
    if _stat(path, option, follow=False) is not None:
        if new:
            raise _refuse(option, path, 'exists already: choose a new name')
        found = _stat(path, option)
        if found is None or not stat.S_ISDIR(found.st_mode):
            raise _refuse(option, path, 'exists and is not a folder')
        _check_can_create_in(path / 'probe', option)
        return path
    _check_can_create_in(path, option)
    return path


def check_input(
    path: str | Path, *, option: str, kind: Literal['file', 'folder', 'any'] = 'any'
) -> Path:
    """An input that must exist (following symlinks) and be readable; PathError otherwise."""
    path = Path(path)
    found = _stat(path, option)
    if found is None:
        raise _refuse(option, path, 'does not exist (no such file or folder)')
    is_dir = stat.S_ISDIR(found.st_mode)
    if kind == 'file' and is_dir:
        raise _refuse(option, path, 'is a folder, expected a file')
    if kind == 'folder' and not is_dir:
        raise _refuse(option, path, 'is not a folder')
    if not os.access(path, os.R_OK):
        raise _refuse(option, path, 'is not readable')
    return path


def write_output(
    path: str | Path | OutputFile,
    write: Callable[[Path], object],
    *,
    option: str = 'output',
    fsync: bool = False,
) -> None:
    """Write one output by the output rule; `write(file)` writes the whole content to `file`.

    A regular file is written beside its target and renamed over it (the old file untouched
    if `write` fails); a stream is written into directly.

    Raises:
        PathError: the path is refused by the rule (see `check_output_file`).
        OSError: the writing failed (the disk, a closed pipe).
    """
    target = path if isinstance(path, OutputFile) else check_output_file(path, option=option)
    if os.fspath(target.path) == STDOUT:
        _write_to_stdout(write)
        return
    if target.stream:
        write(target.path)
        return
    folder = target.path.parent
    folder.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(dir=folder, prefix=f'.{target.path.name}.', suffix='.tmp')
    os.close(handle)
    try:
        write(Path(temporary))
        os.chmod(temporary, _mode_of(target.path))  # mkstemp makes 0600; keep the usual mode
        if fsync:
            _fsync(Path(temporary))
        os.replace(temporary, target.path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


def write_text(
    path: str | Path | OutputFile, text: str, *, option: str = 'output', fsync: bool = False
) -> None:
    """Write `text` (UTF-8) by the output rule (`write_output`)."""
    write_output(
        path, lambda file: file.write_text(text, encoding='utf-8'), option=option, fsync=fsync
    )


def _write_to_stdout(write: Callable[[Path], object]) -> None:
    """Write standard output through a temporary file, copied into it.

    Reopening /dev/stdout would truncate a file that standard output appends to (`>> all.csv`).
    """
    with tempfile.TemporaryDirectory(prefix='hoist_rig_sim.') as folder:
        temporary = Path(folder) / 'output'
        write(temporary)
        sys.stdout.flush()
        with temporary.open('rb') as stream:
            shutil.copyfileobj(stream, sys.stdout.buffer)
        sys.stdout.buffer.flush()


def _mode_of(path: Path) -> int:
    """The permissions of the file replaced, else those of a new file (0666 less the umask)."""
    try:
        return stat.S_IMODE(os.stat(path).st_mode)
    except OSError:
        mask = os.umask(0)
        os.umask(mask)
        return 0o666 & ~mask


def _fsync(path: Path) -> None:
    descriptor = os.open(path, os.O_RDONLY)
    try:
        os.fsync(descriptor)
    finally:
        os.close(descriptor)


def read_yaml_file(
    path: str | Path,
    *,
    what: str,
    max_bytes: int = MAX_YAML_BYTES,
    max_depth: int = MAX_YAML_DEPTH,
) -> Any:
    """The document of a YAML file (safe loader), within limits of size and nesting.

    Args:
        path: the file.
        what: what the file is, for the message (e.g. 'plan file'); '' for the name alone.
        max_bytes: larger files are refused unread.
        max_depth: deeper nesting of mappings and sequences is refused before it is built.

    Raises:
        ParameterFileError: one line naming the file and the problem: it cannot be read, is
            too large, is not UTF-8, is not YAML (with line and column) or is nested too deep.
    """
    import yaml  # local import: only the file readers need PyYAML

    from hoist_rig_sim.errors import ParameterFileError

    name = shown(path)

    def refuse(reason: str) -> ParameterFileError:
        return ParameterFileError(os.fspath(path), f'{what} {name}: {reason}'.lstrip())

    try:
        with open(path, 'rb') as stream:
            data = stream.read(max_bytes + 1)
    except OSError as error:
        raise refuse(f'cannot read: {_reason(error)}') from None
    if len(data) > max_bytes:
        raise refuse(f'larger than {max_bytes} bytes')
    try:
        text = data.decode('utf-8')
    except UnicodeDecodeError as error:
        line = data[: error.start].count(b'\n') + 1
        raise refuse(f'not UTF-8 text (byte {data[error.start]:#04x} on line {line})') from None
    try:
        _check_depth(yaml.parse(text, Loader=yaml.SafeLoader), max_depth)
        return yaml.safe_load(text)
    except yaml.YAMLError as error:
        raise refuse(f'invalid YAML{yaml_where(error)}') from None
    except _TooDeepError:
        raise refuse(f'nested more than {max_depth} levels deep') from None
    except RecursionError:
        raise refuse('nested too deep') from None


class _TooDeepError(Exception):
    pass


def _check_depth(events: Any, max_depth: int) -> None:
    import yaml

    depth = 0
    for event in events:
        if isinstance(event, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
            depth += 1
            if depth > max_depth:
                raise _TooDeepError
        elif isinstance(event, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
            depth -= 1


def yaml_where(error: Exception) -> str:
    """' at line L, column C: problem' of a YAML error, on one line."""
    mark = getattr(error, 'problem_mark', None)
    problem = getattr(error, 'problem', None) or ' '.join(str(error).split())
    if mark is None:
        return f': {problem}'
    return f' at line {mark.line + 1}, column {mark.column + 1}: {problem}'
