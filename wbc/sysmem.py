"""Give the memory a finished run freed back to the operating system.

A process that runs carries back to back (``wbc bench soak``, a sweep's
worker, ``wbc experiment --partners 1-64``) builds and frees a MuJoCo world,
a stack and their logs every carry.  glibc's allocator keeps the freed pages
of its heap for reuse instead of returning them, and with the carries' mix of
large (MuJoCo) and small (Python) blocks the heap's top stays pinned.
Measured: 300 worlds built and closed in one process (camera off) grew the
resident memory by 3.95 MiB per 100 worlds, by 2.54 MiB per 100 with
:func:`trim_heap` after each; a trim at the end brought either down to
0.48 MiB per 100 (what stays allocated).  So the experiments trim after each
carry (:func:`wbc.transport.experiments.partner_run`).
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
