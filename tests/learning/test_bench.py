"""The ``learning`` bench section runs and reports its figures (no timing is asserted)."""

from __future__ import annotations

import json

import pytest

KEYS = ("fit_ms", "rollout_ms", "step_us", "repro_rms",
        "mp_fit_ms", "mp_rollout_ms", "mp_step_us", "mp_repro_rms")


def test_learning_bench_quick(capsys: pytest.CaptureFixture[str]) -> None:
    from wbc.bench.learning import run

    out = run(quick=True)
    json.dumps(out)  # JSON-able
    for key in KEYS:
        assert key in out
    for key in KEYS[:4]:
        assert out[key] > 0.0
    table = capsys.readouterr().out
    assert "step [us]" in table and "movement_primitives" in table
    if out["mp_repro_rms"] is not None:
        # quality, not speed: our reproduction is no worse than movement_primitives'
        assert out["repro_rms"] <= out["mp_repro_rms"]
