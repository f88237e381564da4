"""Keep freed memory in the process for the next frame (no Drake, no torch).

A camera frame through the backbone allocates and frees the same few
megabytes of activations (up to 3.7 MB a tensor at 320x240) every call.
glibc's malloc serves blocks above its mmap threshold with fresh mappings
and returns the top of its heap to the kernel above its trim threshold, so
a frame can page-fault (and have the kernel zero) its activations again:
1-4 ms of system CPU time a frame on the shared machine the figures in
docs/speed.md were measured on, none once those blocks stay in the heap.
:func:`keep_freed_memory` raises both thresholds (``mallopt``) for the
whole process; the arithmetic is untouched. Elsewhere than glibc it does
nothing.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools

__all__ = ["keep_freed_memory"]

# mallopt parameters (malloc.h).
_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3
#: glibc's ceiling for the mmap threshold on 64-bit (DEFAULT_MMAP_THRESHOLD_MAX).
MMAP_THRESHOLD = 32 * 1024 * 1024
#: Keep up to this much free memory at the top of the heap.
TRIM_THRESHOLD = 512 * 1024 * 1024


@functools.cache
def keep_freed_memory() -> bool:
    """Serve blocks up to 32 MB from the heap and keep up to 512 MB of freed
    heap in the process (glibc); True when set, False where there is no
    glibc ``mallopt``. Once per process."""
    name = ctypes.util.find_library("c")
    if name is None:
        return False
    try:
        libc = ctypes.CDLL(name)
        mallopt = libc.mallopt
        libc.gnu_get_libc_version  # noqa: B018 - only glibc has it
    except (OSError, AttributeError):
        return False
    mallopt.argtypes = (ctypes.c_int, ctypes.c_int)
    mallopt.restype = ctypes.c_int
    return bool(mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD)
                and mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD))
