"""The machine reference of ``wbc bench tick`` (wbc.bench.machine): the fixed
computation grows with the asked duration, runs the between-tick work before
every tick, and reports the figures the bench prints."""

from __future__ import annotations

from wbc.bench import machine


def test_a_longer_tick_gets_a_larger_fixed_computation():
    small, large = machine.size_for(3.0), machine.size_for(60.0)
    # matmul time ~ n^3: 20x the time is ~2.7x the size; 1.5x leaves the clock's noise room
    assert large >= 1.5 * small


def test_the_between_work_runs_before_every_timed_and_warm_up_tick():
    calls = []
    r = machine.fixed_work(5.0, 40, between=lambda: calls.append(1))
    assert len(calls) == 40 + 200
    assert r["p99_us"] >= r["median_us"] > 0
    assert abs(r["p99/median"] - r["p99_us"] / r["median_us"]) < 1e-12
    assert r["n"] == int(r["n"]) >= 2
