"""numba's on-disk cache of the package's kernels, keyed on all of their sources.

numba checks a cached function (`@njit(cache=True)`, *.nbi/*.nbc) against a stamp of the one
file that defines it. A kernel that calls a kernel of another module has that callee compiled
into its own machine code, so when only the callee's module changes, numba still loads the
caller's stale code: it runs the old callee on new data, without any error (this happened with
a layout change of `model._kernels.rhs`'s matrices, called from `rig._kernel`).

Here the stamp of every function of a registered module is one SHA-256 over the bytes of all
the modules registered with it (`register`): changing any of them recompiles every kernel of
the group. The package's group is `PACKAGE_KERNEL_SOURCES`: the kernel modules and the package
modules whose constants they compile in. Each kernel module imports this module before its
first decorator runs (numba picks the locator and the stamp when `njit(cache=True)` decorates).

Where the cache lives is numba's choice as before: NUMBA_CACHE_DIR if it is set, else the
module's __pycache__, else the user-wide cache directory. Functions of other files keep
numba's own locators. NUMBA_CACHE_LOCATOR_CLASSES, if set, overrides all of this (numba's rule).
"""

from __future__ import annotations

from collections.abc import Iterable
import functools
import hashlib
import os
from pathlib import Path
from typing import Any

from numba.core import caching

_PACKAGE = Path(__file__).resolve().parent

# The package's numba kernel modules and what they compile in (test_kernel_cache checks that
# every module with a cached kernel, and every package module it imports, is listed).
PACKAGE_KERNEL_SOURCES = (
    'model/_kernels.py',
    'model/_batch_kernels.py',
    'model/_compiled.py',  # NONLINEARITY_CODES, frozen into model/_kernels.py
    'plant/_kernels.py',
    'rig/_kernel.py',
    'analysis/_replay_kernel.py',
)

# resolved source path -> the group of sources its functions' cache depends on
_GROUPS: dict[str, tuple[str, ...]] = {}


def _resolved(path: str | os.PathLike[str]) -> str:
    return str(Path(path).resolve())


def register(sources: Iterable[str | os.PathLike[str]]) -> None:
    """Key the numba cache of every function defined in `sources` on all of their bytes.

    Call before the modules' decorators run. A source registered again joins the new group.
    """
    group = tuple(sorted({_resolved(source) for source in sources}))
    missing = [source for source in group if not Path(source).is_file()]
    if missing:
        raise FileNotFoundError(f'kernel source not found: {", ".join(missing)}')
    for source in group:
        _GROUPS[source] = group
    _install_locators()


@functools.cache
def _hash_group(files: tuple[tuple[str, int, int], ...]) -> str:
    """SHA-256 over the files' paths and bytes; keyed on (path, mtime ns, size) like numba's."""
    digest = hashlib.sha256()
    for path, _, _ in files:
        data = Path(path).read_bytes()
        digest.update(f'{Path(path).name}\0{len(data)}\0'.encode())
        digest.update(data)
    return digest.hexdigest()


def group_stamp(source: str | os.PathLike[str]) -> str:
    """The stamp of a registered source's group (it changes when any file of the group does)."""
    files = []
    for path in _GROUPS[_resolved(source)]:
        status = os.stat(path)
        files.append((path, status.st_mtime_ns, status.st_size))
    return _hash_group(tuple(files))


class _GroupStampMixin:
    """A numba source-file locator whose stamp covers the function's whole group of sources."""

    _py_file: str

    def get_source_stamp(self) -> tuple[str, str]:
        return ('hoist_rig_sim kernel group', group_stamp(self._py_file))

    @classmethod
    def from_function(cls, py_func: Any, py_file: str) -> Any:
        if _resolved(py_file) not in _GROUPS:
            return None  # not ours: numba's next locator
        return super().from_function(py_func, py_file)  # type: ignore[misc]


# numba's source-file locators, in numba's order (NUMBA_CACHE_DIR first, then __pycache__, then
# the user-wide directory), each stamped by the group.
class GroupUserProvidedCacheLocator(_GroupStampMixin, caching.UserProvidedCacheLocator):
    """NUMBA_CACHE_DIR, when the user sets it."""


class GroupInTreeCacheLocator(_GroupStampMixin, caching.InTreeCacheLocator):
    """The module's __pycache__, when writable."""


class GroupUserWideCacheLocator(_GroupStampMixin, caching.UserWideCacheLocator):
    """The user-wide cache directory."""


GROUP_LOCATORS = (
    GroupUserProvidedCacheLocator,
    GroupInTreeCacheLocator,
    GroupUserWideCacheLocator,
)


def _install_locators() -> None:
    """Put the group locators before numba's own (once per process)."""
    classes: list[Any] = caching.CacheImpl._locator_classes
    if classes[: len(GROUP_LOCATORS)] != list(GROUP_LOCATORS):
        classes[:] = list(GROUP_LOCATORS) + [c for c in classes if c not in GROUP_LOCATORS]


register(_PACKAGE / source for source in PACKAGE_KERNEL_SOURCES)
