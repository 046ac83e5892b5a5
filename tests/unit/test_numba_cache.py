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


CALLEE = "from numba import njit\n\n\n@njit(cache=True)\ndef f():\n    return {}\n"
CALLER = "from numba import njit\n\nfrom kernpkg.callee import f\n\n\n@njit(cache=True)\ndef g():\n    return f()\n"


def test_a_callee_edit_recompiles_its_callers(tmp_path):
    """A cached kernel g in a package calls f from another file of it; f is edited (g's file
    is not): the next process runs the new f through g (numba alone judges g's cache by g's
    file and returns the old value: this test fails without :func:`numba_cache.install`'s
    stamp)."""
    import os
    import subprocess
    import sys

    pkg = tmp_path / "kernpkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "caller.py").write_text(CALLER)
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"), PYTHONPATH=str(tmp_path))
    code = "import valvepetsc; from kernpkg.caller import g; print(g())"

    def run():
        return subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                              check=True).stdout.strip()

    (pkg / "callee.py").write_text(CALLEE.format(1))
    assert run() == "1"
    (pkg / "callee.py").write_text(CALLEE.format(2))
    assert run() == "2"
