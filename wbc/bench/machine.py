"""The machine's own tail: a fixed computation timed as a tick is.

Issue 15 asks every tick's p99 to stay within 2x its median.  On a small VM
that ratio is not the code's alone: anything that stops the CPU for a while
(timer and other interrupts, the host taking the vCPU) lands in more than 1 %
of the ticks once a tick lasts long enough, and then it is the p99.  This
times a computation whose work is the same every time (one ``numpy.matmul``
of two fixed n x n matrices into a fixed output, one BLAS thread: no
allocation, no branch on data), sized so that its median is a given tick's,
in the same loop as that tick (back to back, or after the same work between
ticks), so that the bench prints beside each case's p99 / median what this
machine gives a computation of that length that has no tail of its own.

It is a reference, not a correction: the cases' figures are printed as
measured.  Times are wall clock (``time.perf_counter_ns``), µs.
"""

from __future__ import annotations

import gc
import time
from collections.abc import Callable

import numpy as np


def _matmul(n: int) -> Callable[[], None]:
    rng = np.random.default_rng(n)
    a, b = rng.random((n, n)), rng.random((n, n))
    out = np.empty((n, n))
    return lambda: np.matmul(a, b, out=out)


def _time(work: Callable[[], None], n_ticks: int, between: Callable[[], object] | None,
          warmup: int = 200) -> np.ndarray:
    pc = time.perf_counter_ns
    t = np.empty(n_ticks)
    gc.collect()
    gc.disable()
    try:
        for k in range(warmup + n_ticks):
            if between is not None:
                between()
            t0 = pc()
            work()
            t1 = pc()
            if k >= warmup:
                t[k - warmup] = (t1 - t0) / 1e3
    finally:
        gc.enable()
    return t


def size_for(target_us: float, n_max: int = 400) -> int:
    """The matmul size whose median time is closest to ``target_us`` (µs), by
    bisection on n (the time grows as n³)."""
    lo, hi = 2, n_max
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if float(np.median(_time(_matmul(mid), 300, None, warmup=50))) < target_us:
            lo = mid
        else:
            hi = mid
    return hi


def fixed_work(target_us: float, n_ticks: int,
               between: Callable[[], object] | None = None) -> dict[str, float]:
    """A fixed computation of about ``target_us`` µs (:func:`size_for`) timed
    ``n_ticks`` times, with ``between()`` run untimed before each: its
    ``median_us``, ``p99_us``, their ratio and the matmul size ``n``."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1):
        n = size_for(target_us)
        t = _time(_matmul(n), n_ticks, between)
    med, p99 = float(np.median(t)), float(np.percentile(t, 99))
    return {"median_us": med, "p99_us": p99, "p99/median": p99 / med, "n": float(n)}
