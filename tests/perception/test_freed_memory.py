"""keep_freed_memory (perception/freed_memory.py): once set, a frame's worth
of activations allocated and freed again and again is paged in once, not at
every frame (without it glibc trims the freed top of its heap each time:
about 40000 page faults over the 20 frames below)."""

import platform
import resource

import numpy as np
import pytest

from drake_objattn.perception.freed_memory import keep_freed_memory


def minor_faults() -> int:
    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt


def one_frame(size: int) -> None:
    """Four 4 MB activations alive at once, then all freed."""
    arrays = []
    for _ in range(4):
        a = np.empty(size, np.uint8)
        a.fill(1)
        arrays.append(a)
    del arrays


@pytest.mark.skipif(platform.system() != "Linux" or platform.libc_ver()[0] != "glibc",
                    reason="mallopt is glibc's")
def test_freed_blocks_are_reused_without_page_faults():
    assert keep_freed_memory() is True
    assert keep_freed_memory() is True  # once per process; again is harmless
    size = 4 * 1024 * 1024
    one_frame(size)  # the first frame pages its memory in
    before = minor_faults()
    for _ in range(20):
        one_frame(size)
    assert minor_faults() - before < size // resource.getpagesize()  # less than one array
