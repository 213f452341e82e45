"""heap.release_free_memory gives freed heap pages back to the system (glibc)."""
from __future__ import annotations

import platform

import numpy as np
import pytest

from origami_anim import heap


def resident_mb() -> float:
    with open("/proc/self/status") as f:
        return next(int(line.split()[1]) for line in f if line.startswith("VmRSS:")) / 1024


@pytest.mark.skipif(platform.system() != "Linux" or platform.libc_ver()[0] != "glibc", reason="glibc's malloc_trim")
def test_freed_blocks_inside_the_heap_go_back_to_the_system():
    blocks = [np.ones(8000) for _ in range(600)]  # 64 KB each: under glibc's mmap threshold, in the heap
    last = np.ones(8000)  # allocated after them: the heap's top stays in use, so plain free() keeps their pages
    held = resident_mb()
    del blocks
    assert heap.release_free_memory()
    assert resident_mb() < held - 20  # ~37 MB were freed inside the heap
    assert last.sum() == 8000
