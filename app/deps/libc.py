"""Give memory that Python has freed back to the operating system.

Every page that connects is sent the whole scene and GUI state: large, short-lived buffers
built on viser's threads. glibc keeps such freed memory in its per-thread arenas instead of
returning it, so under many connections coming and going the server's resident size creeps up
although nothing is leaked (Python's own heap stays flat). ``malloc_trim(0)`` hands the free
pages back. Elsewhere than glibc this does nothing.

A rebuilt model is the other source: each rebuild compiles a model and frees the last one,
megabytes at a time. glibc serves blocks above its mmap threshold with their own mappings,
returned on free, but it raises that threshold to the largest such block freed so far (up to
32 MB), after which the model's buffers land in the arenas and stay there.
:func:`fix_mmap_threshold` keeps the threshold at 1 MiB (``scripts/rebuild_memory.py``
measures both).
"""

from __future__ import annotations

import ctypes
import ctypes.util

TRIM_INTERVAL_S = 20.0  # a trim costs a few milliseconds; memory creeps at most ~3 MB per 20 s


MMAP_THRESHOLD_BYTES = 1 << 20
_M_MMAP_THRESHOLD = -3  # mallopt's parameter number in glibc's malloc.h


def _load(name: str):
    path = ctypes.util.find_library("c")
    if path is None:
        return None
    try:
        return getattr(ctypes.CDLL(path), name)
    except (OSError, AttributeError):  # not glibc
        return None


_malloc_trim = _load("malloc_trim")
_mallopt = _load("mallopt")


def release_free_memory() -> bool:
    """Return freed heap memory to the OS; False where the C library cannot."""
    if _malloc_trim is None:
        return False
    _malloc_trim(0)
    return True


def fix_mmap_threshold(size_bytes: int = MMAP_THRESHOLD_BYTES) -> bool:
    """Serve every heap block of ``size_bytes`` or more with its own mapping, from now on and
    for the whole process (which also stops glibc from raising the threshold); False where
    the C library cannot."""
    if _mallopt is None:
        return False
    return bool(_mallopt(_M_MMAP_THRESHOLD, int(size_bytes)))
