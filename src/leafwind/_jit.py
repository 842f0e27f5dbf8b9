"""The one switch for leafwind's compiled kernels.

numba is a core dependency, imported only when a kernel is first needed (never by
``import leafwind``). ``LEAFWIND_NO_JIT=1`` (or a missing numba) selects the numpy
fallbacks, which every kernel keeps and which tests compare against the compiled path.
"""

from __future__ import annotations

import os
import threading
from types import ModuleType

__all__ = ["JIT_OPTIONS", "LazyKernel", "numba_or_none"]

#: Options every kernel is compiled with: cached on disk, releases the GIL, numpy's
#: floating-point error semantics (no exceptions, no fast-math: the same bytes as numpy).
JIT_OPTIONS = {"cache": True, "nogil": True, "error_model": "numpy"}


def numba_or_none() -> ModuleType | None:
    """The numba module, or None when it is missing or ``LEAFWIND_NO_JIT`` is set."""
    if os.environ.get("LEAFWIND_NO_JIT", "") not in ("", "0"):
        return None
    try:
        import numba
    except ImportError:
        return None
    return numba


class LazyKernel:
    """A kernel compiled on first use: ``build(numba)`` returns the compiled object.

    ``get()`` returns it, or None without numba / with ``LEAFWIND_NO_JIT``; ``loaded``
    says whether the build has been tried (so callers can skip numba's import for small
    work until something has paid for it). The first ``get()`` builds under a lock, so
    threads racing on it share one build (the kernels release the GIL; callers thread).
    """

    __slots__ = ("_build", "_done", "_lock", "_value")

    def __init__(self, build):  # build: Callable[[ModuleType], object]
        self._build = build
        self._done = False
        self._lock = threading.Lock()
        self._value = None

    @property
    def loaded(self) -> bool:
        return self._done

    def get(self):
        if not self._done:
            with self._lock:
                if not self._done:
                    numba = numba_or_none()
                    self._value = None if numba is None else self._build(numba)
                    self._done = True
        return self._value
