"""The one switch for leafwind's compiled kernels.

numba is a core dependency, imported only when a kernel is first needed (never by
``import leafwind``). ``LEAFWIND_NO_JIT=1`` (or a missing numba) selects the numpy
fallbacks, which every kernel keeps and which tests compare against the compiled path.
"""

from __future__ import annotations

import os
from types import ModuleType

__all__ = ["JIT_OPTIONS", "numba_or_none"]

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
