"""numba's on-disk cache (``@njit(cache=True)``), safe for processes that compile at once:
the ranks of a parallel run, and runs and tests sharing one ``NUMBA_CACHE_DIR``.

numba (0.68) saves a new overload by reading the function's index, taking the first data
file number it does not list, writing the index, then the data file, with no lock.  Two
processes compiling two signatures of one function at once can take the same number; a
later process then loads one signature's machine code for the other's arguments (measured
with a pause between the steps: a ``float64`` kernel's code called on ``int64`` data, 7
read as 3.5e-323; with arrays of another layout it reads and writes outside them).
:func:`install` holds an exclusive ``flock`` on ``<index>.lock`` while an entry is saved
and a shared one while an entry is loaded.
"""

from __future__ import annotations

import fcntl
from contextlib import contextmanager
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


def install() -> None:
    """Lock numba's cache-file saves and loads (idempotent)."""
    cls = caching.IndexDataCacheFile
    if getattr(cls, "locked_by_valvepetsc", False):
        return
    save, load = cls.save, cls.load

    def locked_save(self, key, data):
        with _locked(self, fcntl.LOCK_EX):
            save(self, key, data)

    def locked_load(self, key):
        with _locked(self, fcntl.LOCK_SH):
            return load(self, key)

    cls.save, cls.load, cls.locked_by_valvepetsc = locked_save, locked_load, True
