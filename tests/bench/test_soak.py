"""``wbc bench soak``: carries back to back, memory and tick time over windows."""

from __future__ import annotations

import json

import numpy as np
import pytest

from wbc.bench.soak import TickStats, summarize
from wbc.cli import main


def _row(i: int, t_min: float, rss: float, fails: list[str] = ()) -> dict:
    return {"carry": i, "experiment": "obstacle", "partner": 1 + i, "t_min": t_min,
            "rss_mib": rss, "failures": list(fails)}


def _stats(*arrays: list[float]) -> TickStats:
    st = TickStats()
    for a in arrays:
        st.add(np.asarray(a, float))
    return st


def test_tick_stats_percentiles_within_their_bins_resolution():
    rng = np.random.default_rng(3)
    x = rng.lognormal(5.5, 0.8, 200_000)              # µs, a tick-time-like spread
    st = _stats(x[:100_000], x[100_000:])
    for q in (50, 90, 99, 99.9):
        assert st.percentile(q) == pytest.approx(np.percentile(x, q), rel=5e-3)
    assert st.n == len(x) and st.max == x.max()
    assert TickStats().percentile(50) != TickStats().percentile(50)   # nan when empty


def test_the_summary_measures_growth_after_warm_up_and_p99_per_window():
    rows = [_row(0, 0.5, 100.0),                      # warm-up: not the base
            _row(1, 1.0, 200.0),
            _row(2, 6.0, 210.0, ["box dropped"])]
    first = np.r_[[10.0] * 99 + [500.0], [20.0] * 100]
    wall = {0: _stats(first), 1: _stats([30.0] * 100)}
    cpus = {0: _stats(first / 2), 1: _stats([15.0] * 100)}
    r = summarize(rows, wall, cpus, window=300.0, warmup=2, minutes=10.0)
    assert r["rss_after_warmup_mib"] == 200.0 and r["rss_end_mib"] == 210.0
    assert r["rss_growth_pct"] == pytest.approx(5.0)
    assert r["rss_peak_mib"] == 210.0
    assert [w["carries"] for w in r["windows"]] == [2, 1]       # minutes 0-5 and 5-10
    assert r["windows"][0]["tick_p99_us"] == pytest.approx(np.percentile(first, 99), rel=5e-3)
    assert r["windows"][1]["tick_p99_us"] == pytest.approx(30.0, rel=5e-3)
    p0 = r["windows"][0]["tick_p99_us"]
    assert r["p99_drift_pct"] == pytest.approx(100 * (r["windows"][1]["tick_p99_us"] - p0) / p0)
    assert r["cpu_p99_us"] == pytest.approx(np.percentile(np.r_[first / 2, [15.0] * 100], 99),
                                            rel=5e-3)
    assert r["ticks"] == 300 and r["windows"][0]["tick_max_us"] == 500.0
    assert r["failed_carries"] == 1 and "box dropped" in r["failures"][0]
    # a soak of 6 min: its second window (5-10 min) is cut short, left out of the drift
    assert summarize(rows, wall, cpus, window=300.0, warmup=2, minutes=6.0)["p99_drift_pct"] == 0.0


def test_a_quick_soak_runs_a_carry_and_reports_every_tick(capsys):
    assert main(["bench", "soak", "--quick", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)["soak"]
    assert r["carries"] == 1 and r["ticks"] == 300              # 3 s at 100 Hz
    assert r["failed_carries"] == 0, r["failures"]
    row = r["carries_table"][0]
    assert 0 < row["tick_p50_us"] <= row["tick_p99_us"] <= row["tick_max_us"]
    assert 0 < row["cpu_p50_us"] <= row["cpu_p99_us"]
    assert row["rss_mib"] > 50


def test_minutes_belongs_to_the_soak(capsys):
    assert main(["bench", "tick", "--minutes", "3"]) == 2
    assert "wbc bench soak --minutes 3" in capsys.readouterr().err


@pytest.mark.parametrize("value", ["0", "inf", "nan", "-1", "ten"])
def test_minutes_is_a_finite_positive_number(value, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["bench", "soak", "--minutes", value])
    assert exc.value.code == 2
    assert "--minutes" in capsys.readouterr().err
