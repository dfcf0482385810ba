"""Give memory that Python has freed back to the operating system.

Every page that connects is sent the whole scene and GUI state: large, short-lived buffers
built on viser's threads. glibc keeps such freed memory in its per-thread arenas instead of
returning it, so under many connections coming and going the server's resident size creeps up
although nothing is leaked (Python's own heap stays flat). ``malloc_trim(0)`` hands the free
pages back. Elsewhere than glibc this does nothing.
"""

from __future__ import annotations

import ctypes
import ctypes.util

TRIM_INTERVAL_S = 20.0  # a trim costs a few milliseconds; memory creeps at most ~3 MB per 20 s


def _load_trim():
    name = ctypes.util.find_library("c")
    if name is None:
        return None
    try:
        return ctypes.CDLL(name).malloc_trim
    except (OSError, AttributeError):  # not glibc
        return None


_malloc_trim = _load_trim()


def release_free_memory() -> bool:
    """Return freed heap memory to the OS; False where the C library cannot."""
    if _malloc_trim is None:
        return False
    _malloc_trim(0)
    return True
