"""Giving freed memory back to the system between the stages of a command.

glibc's allocator keeps the pages of freed small and medium blocks (Python's objects, numpy arrays
under its mmap threshold, which it raises after each large free) and gives them back only from the
top of its heap. After a stage that made many temporaries (reading a large scene, the end of a run,
the render's per-sequence passes) `malloc_trim(0)` returns every whole free page inside the heap as
well: at 10,000 faces x 123 frames it took ~40 MB off the resident size after a run, which every
later stage (and every render worker forked from the process) would otherwise carry.
"""
from __future__ import annotations

import ctypes
import ctypes.util
import gc

_LIBC = None


def _libc():
    global _LIBC
    if _LIBC is None:
        try:
            _LIBC = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
            _LIBC.malloc_trim.argtypes = [ctypes.c_size_t]
        except (OSError, AttributeError):  # not glibc (musl, macOS): nothing to trim
            _LIBC = False
    return _LIBC


def release_free_memory() -> bool:
    """Collect cycles, then return the heap's free pages to the system (glibc); whether it could."""
    gc.collect()
    libc = _libc()
    if not libc:
        return False
    libc.malloc_trim(0)
    return True
