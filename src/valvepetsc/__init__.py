__version__ = "0.1.0"

from valvepetsc import numba_cache  # noqa: E402

numba_cache.install()  # before any cached kernel is compiled or loaded
