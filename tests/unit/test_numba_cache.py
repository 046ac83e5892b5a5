"""numba's cache under concurrent writers (valvepetsc.numba_cache): two overloads of one
function saved at once, both processes having read the index before either writes it, keep
their own data files (without the lock both take number 1 and the index names the other's
code: this test fails)."""

import threading
import time

from numba.core import caching

import valvepetsc  # noqa: F401  (installs the lock)


def test_two_writers_at_once_keep_their_own_entries(tmp_path, monkeypatch):
    load_index = caching.IndexDataCacheFile._load_index

    def slow(self):  # the pause of a process descheduled after reading the index
        out = load_index(self)
        time.sleep(0.3)
        return out

    monkeypatch.setattr(caching.IndexDataCacheFile, "_load_index", slow)
    files = [caching.IndexDataCacheFile(str(tmp_path), "kern.f-1.py311", ("stamp", 1)) for _ in range(2)]
    writers = [threading.Thread(target=f.save, args=(key, f"machine code of {key}")) for f, key in
               zip(files, ("float64 signature", "int64 signature"))]
    for w in writers:
        w.start()
    for w in writers:
        w.join()
    reader = caching.IndexDataCacheFile(str(tmp_path), "kern.f-1.py311", ("stamp", 1))
    for key in ("float64 signature", "int64 signature"):
        assert reader.load(key) == f"machine code of {key}"
