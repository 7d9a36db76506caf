"""Benchmark section ``learning``: fit, rollout and step of a Carry stage, vs movement_primitives.

The workload is the issue's: four noisy demonstrations of one 4-D trajectory
(x, y, z [m] and the squeeze force f [N]), 1000 samples each, of slightly different
durations; GMR fusion and a 4-D DMP with 40 basis functions per dimension.
movement_primitives' ``DMP`` (same gains: ``alpha_y = 25 = D``,
``beta_y = 6.25 -> K = 156.25``, 40 weights per dimension) is fitted on the same
trajectory (the GMR mean) in the same run.

Figures (fit and rollout: medians over repetitions; step: best of 5 rounds of many
calls; timings depend on the machine and its load):

* ``fit_ms`` - demonstrations to a runnable stage: GMR (BIC choice of the number of
  components, the default) + fitting the 3-D position and 1-D force DMPs.
  ``fit_fixed_ms`` is the same with the number of components set in the config,
  ``dmp_fit_ms`` the DMP fits alone (compare with ``mp_fit_ms``).
* ``rollout_ms`` - one vectorised rollout of the stage, 1000 steps.
* ``step_us`` - one control tick ``StagePrimitive.step(0.01)`` (returns the sample).
* ``repro_rms`` - RMS over time and dimensions of the rollout's error against the
  trajectory it was fitted on, each dimension divided by its range (dimensionless;
  ``repro_rms_pos_mm`` and ``repro_rms_force_N`` in units).
* ``mp_*`` - the same four figures for movement_primitives (its ``step`` advances
  one ``dt`` with its default RK4 integrator, Cython if available), run with BLAS
  single-threaded as wbc's fitting is.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from wbc.learning import Demonstration, FusionConfig, LearnConfig, learn_carry
from wbc.learning import orientation as so3
from wbc.learning._blas import single_thread_blas
from wbc.learning.integration import rollout_design

N_SAMPLES = 1000
N_DEMOS = 4


def _truth(u: np.ndarray) -> np.ndarray:
    mj = 10 * u**3 - 15 * u**4 + 6 * u**5
    return np.column_stack([
        0.60 + 0.30 * mj,
        -0.20 + 0.25 * np.sin(np.pi * mj),
        0.10 + 0.15 * mj - 0.05 * np.sin(2 * np.pi * mj),
        20.0 + 6.0 * np.sin(np.pi * u) ** 2,
    ])


def make_demos(seed: int = 0) -> list[Demonstration]:
    """Four noisy demonstrations of one Carry trajectory (1000 samples, ~4 s each)."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(N_DEMOS):
        duration = 4.0 * (1.0 + 0.1 * rng.uniform(-1, 1))
        t = np.linspace(0.0, duration, N_SAMPLES)
        u = t / duration
        y = _truth(u)
        y = y + rng.normal(size=y.shape) * np.array([0.003, 0.003, 0.003, 0.5])
        # each person deviates smoothly from the common path, at rest at both ends
        mj = 10 * u**3 - 15 * u**4 + 6 * u**5
        y = y + np.outer(np.sin(np.pi * mj), rng.normal(size=4) * [0.01, 0.01, 0.01, 1.0])
        q = np.tile(so3.normalize([0.0, 1.0, 0.0, 0.05]), (N_SAMPLES, 1))
        out.append(Demonstration.from_arrays(t, y[:, :3], q, y[:, 3]))
    return out


def _median_ms(fn: Callable[[], Any], reps: int) -> tuple[float, Any]:
    times, out = [], None
    for _ in range(reps):
        t0 = time.perf_counter()
        out = fn()
        times.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(times), out


def _per_call_us(fn: Callable[[], Any], n: int, rounds: int = 5) -> float:
    """Mean time per call over ``n`` calls, best of ``rounds`` (timeit's convention:
    the other processes on the machine only ever add time)."""
    best = []
    for _ in range(rounds):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        best.append((time.perf_counter() - t0) / n * 1e6)
    return min(best)


def _rel_rms(err: np.ndarray, ref: np.ndarray) -> float:
    rng = np.ptp(ref, axis=0)
    rng[rng == 0.0] = 1.0
    return float(np.sqrt(np.mean((err / rng) ** 2)))


def run(quick: bool = False) -> dict[str, Any]:
    """Run the benchmark, print a table, return the figures (JSON-able)."""
    reps = 3 if quick else 11
    n_step = 2000 if quick else 20000
    demos = make_demos()
    learn_carry(demos)  # warm-up: imports, caches

    def fit(config: LearnConfig | None = None) -> Any:
        rollout_design.cache_clear()
        return learn_carry(demos, config)

    fit_ms, stage = _median_ms(fit, reps)
    k = stage.fusion.n_components
    fixed = LearnConfig(fusion=FusionConfig(n_components=k))
    fit_fixed_ms, _ = _median_ms(lambda: fit(fixed), reps)

    fusion = stage.fusion
    t_fit = fusion.t
    mean, d1, d2 = fusion.derivatives()

    def fit_dmps() -> None:
        rollout_design.cache_clear()  # no memoisation across repetitions
        stage.position.copy().fit(t_fit, mean[:, :3], d1[:, :3], d2[:, :3])
        stage.force.copy().fit(t_fit, mean[:, 3:], d1[:, 3:], d2[:, 3:])

    dmp_fit_ms, _ = _median_ms(fit_dmps, reps)

    dt_roll = stage.duration / (N_SAMPLES - 1)
    rollout_ms, traj = _median_ms(lambda: stage.rollout(dt_roll), reps)
    ours = np.column_stack([traj.position, traj.force])
    ref = np.column_stack([np.interp(traj.t, t_fit, mean[:, j]) for j in range(4)])
    err = ours - ref
    repro = _rel_rms(err, ref)
    repro_pos_mm = float(np.sqrt(np.mean(err[:, :3] ** 2)) * 1e3)
    repro_f = float(np.sqrt(np.mean(err[:, 3] ** 2)))

    stage.reset()
    step_us = _per_call_us(lambda: stage.step(0.01), n_step // 5)

    out: dict[str, Any] = {
        "fit_ms": fit_ms, "fit_fixed_ms": fit_fixed_ms, "dmp_fit_ms": dmp_fit_ms,
        "rollout_ms": rollout_ms, "step_us": step_us, "repro_rms": repro,
        "repro_rms_pos_mm": repro_pos_mm, "repro_rms_force_N": repro_f,
        "n_components": k, "n_demos": N_DEMOS, "n_samples": N_SAMPLES, "n_basis": 40,
    }
    with single_thread_blas():  # as wbc's own fitting does: same conditions for both
        out.update(_movement_primitives(t_fit, mean, reps, n_step))
    _print_table(out)
    return out


def _import_mp_dmp() -> tuple[Any, str]:
    """movement_primitives' plain DMP class, and a note on how it was imported.

    ``movement_primitives.dmp`` imports ``pytransform3d`` at package level for its
    Cartesian DMPs, but declares it only in its ``all`` extra.  If it is missing, the
    import is retried with placeholder ``pytransform3d`` modules (the plain ``DMP``
    used here never touches them) and the note says so.
    """
    import importlib
    import sys
    import types

    try:
        return importlib.import_module("movement_primitives.dmp").DMP, ""
    except ModuleNotFoundError as exc:
        if not (exc.name or "").startswith("pytransform3d"):
            raise
    names = ["pytransform3d", "pytransform3d.rotations", "pytransform3d.batch_rotations",
             "pytransform3d.transformations", "pytransform3d.urdf"]
    added = [n for n in names if n not in sys.modules]
    for n in added:
        sys.modules[n] = types.ModuleType(n)
    try:
        for mod in [m for m in sys.modules if m.startswith("movement_primitives")]:
            del sys.modules[mod]
        cls = importlib.import_module("movement_primitives.dmp").DMP
    finally:
        for n in added:
            sys.modules.pop(n, None)
    return cls, "pytransform3d missing: imported with placeholders (unused by the plain DMP)"


def _movement_primitives(t: np.ndarray, y: np.ndarray, reps: int, n_step: int
                         ) -> dict[str, Any]:
    try:
        MPDMP, note = _import_mp_dmp()
    except ImportError as exc:  # pragma: no cover - a dev dependency
        return {"mp_fit_ms": None, "mp_rollout_ms": None, "mp_step_us": None,
                "mp_repro_rms": None, "mp_note": f"movement_primitives unavailable: {exc}"}
    duration = float(t[-1] - t[0])
    dt = duration / (N_SAMPLES - 1)

    def make() -> Any:
        dmp = MPDMP(n_dims=y.shape[1], execution_time=duration, dt=dt, n_weights_per_dim=40)
        dmp.imitate(t - t[0], y)
        return dmp

    make()
    mp_fit_ms, dmp = _median_ms(make, reps)
    dmp.configure(start_y=y[0], goal_y=y[-1])
    mp_rollout_ms, (tt, yy) = _median_ms(lambda: dmp.open_loop(), reps)
    ref = np.column_stack([np.interp(tt, t - t[0], y[:, j]) for j in range(y.shape[1])])
    err = yy - ref
    dmp.reset()
    state = {"y": y[0].copy(), "yd": np.zeros(y.shape[1])}

    def step() -> None:
        state["y"], state["yd"] = dmp.step(state["y"], state["yd"])

    mp_step_us = _per_call_us(step, max(n_step // 20, 100))
    out = {"mp_fit_ms": mp_fit_ms, "mp_rollout_ms": mp_rollout_ms, "mp_step_us": mp_step_us,
            "mp_repro_rms": _rel_rms(err, ref),
            "mp_repro_rms_pos_mm": float(np.sqrt(np.mean(err[:, :3] ** 2)) * 1e3),
            "mp_repro_rms_force_N": float(np.sqrt(np.mean(err[:, 3] ** 2)))}
    if note:
        out["mp_note"] = note
    return out


def _print_table(r: dict[str, Any]) -> None:
    def f(v: Any, fmt: str) -> str:
        return "n/a" if v is None else format(v, fmt)

    print(f"learning: Carry stage, {r['n_demos']} demos x {r['n_samples']} samples, "
          f"4-D DMP, {r['n_basis']} basis functions, GMR K = {r['n_components']} (BIC)")
    print(f"{'figure':<30}{'wbc':>14}{'movement_primitives':>22}{'target':>12}")
    rows = [
        ("fit [ms] (GMR+DMP, BIC)", f(r["fit_ms"], ".1f"), "", "< 100"),
        ("fit [ms] (GMR+DMP, fixed K)", f(r["fit_fixed_ms"], ".1f"), "", ""),
        ("fit [ms] (DMP only)", f(r["dmp_fit_ms"], ".2f"), f(r.get("mp_fit_ms"), ".2f"), ""),
        ("rollout 1000 steps [ms]", f(r["rollout_ms"], ".2f"), f(r.get("mp_rollout_ms"), ".2f"),
         ""),
        ("step [us]", f(r["step_us"], ".2f"), f(r.get("mp_step_us"), ".2f"), "< 10"),
        ("repro RMS [fraction of range]", f(r["repro_rms"], ".2e"),
         f(r.get("mp_repro_rms"), ".2e"), "<= mp"),
        ("repro RMS position [mm]", f(r["repro_rms_pos_mm"], ".3f"),
         f(r.get("mp_repro_rms_pos_mm"), ".3f"), ""),
        ("repro RMS force [N]", f(r["repro_rms_force_N"], ".4f"),
         f(r.get("mp_repro_rms_force_N"), ".4f"), ""),
    ]
    for name, a, b, tgt in rows:
        print(f"{name:<30}{a:>14}{b:>22}{tgt:>12}")
    if r.get("mp_note"):
        print(f"note: {r['mp_note']}")


if __name__ == "__main__":  # pragma: no cover
    run()
