"""Give the memory a finished run freed back to the operating system.

A process that runs carries back to back (``wbc bench soak``, a sweep's
worker, ``wbc experiment --partners 1-64``) builds and frees a MuJoCo world,
a stack and their logs every carry.  glibc's allocator keeps the freed pages
of its heap for reuse instead of returning them, and with the carries' mix of
large (MuJoCo) and small (Python) blocks the heap's top stays pinned: over a
60-minute soak (2001 carries) the resident memory grew linearly from 268 to
311 MiB (+16 %) while the live allocations did not (``malloc_trim`` brought it
back to the start; docs/transport.md "Soak").  :func:`trim_heap` after each
carry returns those pages.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools


@functools.cache
def _libc() -> ctypes.CDLL | None:
    name = ctypes.util.find_library("c")
    try:
        lib = ctypes.CDLL(name) if name else None
    except OSError:
        return None
    return lib if lib is not None and hasattr(lib, "malloc_trim") else None


def trim_heap() -> bool:
    """glibc's ``malloc_trim(0)``: release the heap's free pages to the OS.
    Returns whether it released any; False where there is no glibc (macOS,
    musl) and nothing is done."""
    lib = _libc()
    return bool(lib.malloc_trim(0)) if lib is not None else False
