"""Single-threaded BLAS for the small dense algebra of learning.

The matrices here are small (40x40 normal equations, 5x5 covariances, a few
thousand rows), so BLAS threads never pay off; on a loaded 2-core machine
multi-threaded OpenBLAS made a DMP fit 25 times slower (230 ms instead of 9 ms)
and a GMR fit 3-15 times slower.  Fitting therefore runs inside
:func:`single_thread_blas`.  It only limits the calling process's BLAS pool for the
duration of the block (``threadpoolctl``, a scikit-learn dependency).
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

_depth = 0


@contextmanager
def single_thread_blas() -> Iterator[None]:
    """Limit BLAS to one thread inside the block (re-entrant, cheap when nested)."""
    global _depth
    if _depth:
        _depth += 1
        try:
            yield
        finally:
            _depth -= 1
        return
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1, user_api="blas"):
        _depth = 1
        try:
            yield
        finally:
            _depth = 0
