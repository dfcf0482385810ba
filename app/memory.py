"""Give memory that Python has freed back to the operating system.

glibc gives every thread that meets contention an arena of its own (up to eight per core), and
memory freed in one arena is not reused by the others: a burst of large buffers on viser's
threads (a download, a flood) leaves the process hundreds of MB larger for good.
:func:`limit_arenas` caps the arenas, as ``MALLOC_ARENA_MAX=2`` would, before the lab starts
its threads. Every page that connects is sent the whole scene and GUI state: large,
short-lived buffers built on viser's threads. glibc keeps such freed memory in its per-thread
arenas instead of returning it, so under many connections coming and going the server's
resident size creeps up although nothing is leaked (Python's own heap stays flat).
``malloc_trim(0)`` hands the free pages back. Elsewhere than glibc this does nothing.
"""

from __future__ import annotations

import ctypes
import ctypes.util

TRIM_INTERVAL_S = 20.0  # a trim costs a few milliseconds; memory creeps at most ~3 MB per 20 s
MAX_ARENAS = 2  # the simulation thread and everything else; more only fragments the heap
_M_ARENA_MAX = -8  # mallopt parameter number, from glibc's malloc.h


def _load(function: str):
    name = ctypes.util.find_library("c")
    if name is None:
        return None
    try:
        return getattr(ctypes.CDLL(name), function)
    except (OSError, AttributeError):  # not glibc
        return None


_malloc_trim = _load("malloc_trim")
_mallopt = _load("mallopt")


def limit_arenas(arenas: int = MAX_ARENAS) -> bool:
    """Cap glibc's malloc arenas (call before starting threads); False where it cannot."""
    if _mallopt is None:
        return False
    return bool(_mallopt(_M_ARENA_MAX, arenas))


def release_free_memory() -> bool:
    """Return freed heap memory to the OS; False where the C library cannot."""
    if _malloc_trim is None:
        return False
    _malloc_trim(0)
    return True
