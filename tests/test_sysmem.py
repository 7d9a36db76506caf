"""wbc.sysmem: the heap's free pages back to the OS after a run."""

from __future__ import annotations

import sys

import pytest

from wbc import sysmem


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's malloc_trim")
def test_trim_heap_returns_freed_pages_on_glibc():
    import numpy as np

    from wbc.bench.soak import rss_mib

    assert sysmem._libc() is not None
    blocks = [np.ones(256) for _ in range(50_000)]       # ~100 MiB in 2 KiB malloc blocks
    full = rss_mib()
    del blocks[: len(blocks) - 1]                         # the last one pins the heap's top
    kept = rss_mib()
    assert sysmem.trim_heap() is True
    after = rss_mib()
    assert kept > full - 30 and after < kept - 60          # freed, kept by glibc, returned


def test_each_partner_run_trims_the_heap(monkeypatch):
    import wbc.transport.experiments as E

    calls = []
    monkeypatch.setattr(sysmem, "trim_heap", lambda: calls.append(1) or True)
    monkeypatch.setattr(E, "carry", lambda sc, stage, **kw: "run")
    monkeypatch.setattr(E, "metrics", lambda run, interference=False: {})
    assert E.partner_run("force-control", E._scenario(None), None, 1) == ("run", {})
    assert calls == [1]
