"""numba's on-disk cache (``@njit(cache=True)``), safe for processes that compile at once
(the ranks of a parallel run, and runs and tests sharing one ``NUMBA_CACHE_DIR``) and fresh
when a kernel's callee changes.

numba (0.68) saves a new overload by reading the function's index, taking the first data
file number it does not list, writing the index, then the data file, with no lock.  Two
processes compiling two signatures of one function at once can take the same number; a
later process then loads one signature's machine code for the other's arguments (measured
with a pause between the steps: a ``float64`` kernel's code called on ``int64`` data, 7
read as 3.5e-323; with arrays of another layout it reads and writes outside them).
:func:`install` holds an exclusive ``flock`` on ``<index>.lock`` while an entry is saved
and a shared one while an entry is loaded.

numba judges a cached kernel fresh by its own source file only, but a kernel's machine code
holds the njit functions it calls (and the globals it reads) from other files: after an
edit there (e.g. a material's point function, called through ``materials.stress``) the
callers' cache still ran the old code (measured: the fibre law's smoothed switch ignored,
the stress of the sharp one returned).  :func:`install` therefore adds to the stamp of a
kernel in a package the hash of every ``.py`` file of that package, so any edit in the
package recompiles its kernels.
"""

from __future__ import annotations

import fcntl
import functools
import hashlib
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

from numba.core import caching


@contextmanager
def _locked(cache_file, mode: int) -> Iterator[None]:
    """Hold ``mode`` (``fcntl.LOCK_EX`` / ``LOCK_SH``) on the index's lock file, if it can
    be opened (a cache folder that does not exist yet or cannot be written holds nothing
    to race on)."""
    try:
        f = open(cache_file._index_path + ".lock", "a")
    except OSError:
        yield
        return
    with f:
        fcntl.flock(f, mode)
        yield


@functools.lru_cache(maxsize=None)
def package_hash(root: Path) -> str:
    """sha256 of the names and contents of the ``.py`` files under the package ``root``."""
    h = hashlib.sha256()
    for f in sorted(root.rglob("*.py")):
        h.update(str(f.relative_to(root)).encode())
        h.update(f.read_bytes())
    return h.hexdigest()


def _package_root(py_file: str) -> Path | None:
    """The top-level package folder holding ``py_file`` (None outside a package)."""
    root = None
    d = Path(py_file).resolve().parent
    while (d / "__init__.py").is_file():
        root, d = d, d.parent
    return root


def install() -> None:
    """Lock numba's cache-file saves and loads, and stamp a package's kernels with the
    package's source hash (idempotent)."""
    cls = caching.IndexDataCacheFile
    if getattr(cls, "locked_by_valvepetsc", False):
        return
    stamp = caching._SourceFileBackedLocatorMixin.get_source_stamp

    def package_stamp(self):
        root = _package_root(self._py_file)
        return stamp(self) if root is None else (stamp(self), package_hash(root))

    caching._SourceFileBackedLocatorMixin.get_source_stamp = package_stamp
    save, load = cls.save, cls.load

    def locked_save(self, key, data):
        with _locked(self, fcntl.LOCK_EX):
            save(self, key, data)

    def locked_load(self, key):
        with _locked(self, fcntl.LOCK_SH):
            return load(self, key)

    cls.save, cls.load, cls.locked_by_valvepetsc = locked_save, locked_load, True
