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

Second workload, ``hw_*``: handwriting as a user of movement_primitives or dmpbbo
tries it (issue 18): 2-D shapes in millimetres, 7 demonstrations each, arriving at
the goal still moving, the last four from two start regions (multi-modal);
synthetic, shaped like the LASA handwriting set (which no installed package ships).
Per shape the demos are fused by wbc's GMR, and wbc's DMP (``learn_move``, default
``LearnConfig``) and movement_primitives' DMP (same gains, 40 weights per dimension)
are fitted on the same fused mean.  Figures, mean and worst over the shapes:

* ``hw_repro_mm`` - RMS of the rollout against the fused mean [mm];
* ``hw_goal_err`` - with the goal moved 20 mm (three directions), the distance to
  the goal when the motion is finished (``t = tau``) and its largest value after, up
  to ``3 tau``, as fractions of the shape's range (target: 0.1 %);
* ``hw_gmr_end_mm`` - how far the fused mean starts and ends from the demos' mean
  start and goal, wbc's fusion and a plain GMR (no hold, no anchor) beside it;
* ``hw_fit_ms``, ``hw_step_us`` - fitting one shape (GMR + DMP) and one tick.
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
    out.update(run_handwriting(quick))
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


# ------------------------------------------------------------- handwriting
HW_SHIFT_MM = 20.0


def handwriting_demos(seed: int, n_demos: int = 7, n: int = 1000,
                      multimodal: bool = False) -> list[tuple[np.ndarray, np.ndarray]]:
    """One synthetic handwriting shape: ``n_demos`` demos ``(t [s], y (n, 2) [mm])``.

    A start 20-60 mm from the goal (the origin), three decaying wiggles, per-demo
    deviations and durations (2-4 s); each demo starts at rest and arrives at the goal
    still moving (5-15 % of its mean speed, as recorded pen strokes do).  Multi-modal:
    every other demo starts 30-50 mm away on the other side.
    """
    rng = np.random.default_rng(seed)
    start = rng.uniform([-60, -40], [-20, 40])
    amp = rng.normal(size=(3, 2)) * 12.0 / np.arange(1, 4)[:, None]
    ph = rng.uniform(0, 2 * np.pi, size=(3, 2))
    starts = [start]
    if multimodal:
        starts.append(start + np.array([rng.uniform(-10, 10),
                                        rng.choice([-1, 1]) * rng.uniform(30, 50)]))
    demos = []
    for i in range(n_demos):
        st = starts[i % len(starts)] + rng.normal(size=2) * 2.0
        duration = rng.uniform(2.0, 4.0)
        t = np.linspace(0.0, duration, n)
        u = t / duration
        lam = rng.uniform(0.05, 0.15)
        p = (1 - lam) * u * u * (3 - 2 * u) + lam * u * u  # dp/du = 2 lam at the end
        env = 1 - p
        wig = sum(amp[j] * np.sin(np.pi * (j + 1) * p[:, None] + ph[j]) * (env * p)[:, None]
                  for j in range(3))
        dev = rng.normal(size=(2, 2)) * 2.0
        dv = dev[0] * np.sin(np.pi * p)[:, None] + dev[1] * (np.sin(2 * np.pi * p) * env)[:, None]
        demos.append((t, st * env[:, None] + wig + dv * (1 - p[:, None] ** 4)))
    return demos


def handwriting_set(n_shapes: int = 12, n_multimodal: int = 4
                    ) -> list[list[tuple[np.ndarray, np.ndarray]]]:
    """``n_shapes`` shapes, the last ``n_multimodal`` of them multi-modal."""
    return [handwriting_demos(s, multimodal=s >= n_shapes - n_multimodal)
            for s in range(n_shapes)]


def _goal_errors(rollout: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]],
                 goal: np.ndarray, tau: float, rng: float) -> tuple[float, float]:
    """Worst distance to a goal moved 20 mm (3 directions) at ``t = tau`` and after."""
    fin = after = 0.0
    for d in ([1.0, 0.0], [0.0, 1.0], [-0.7071, 0.7071]):
        g = goal + HW_SHIFT_MM * np.array(d)
        tt, yy = rollout(g)
        k = int(np.argmin(np.abs(tt - tau)))
        err = np.linalg.norm(yy - g, axis=1) / rng
        fin, after = max(fin, float(err[k])), max(after, float(err[k:].max()))
    return fin, after


def _handwriting_shape(demos: list[tuple[np.ndarray, np.ndarray]],
                       config: LearnConfig | None, mp_cls: Any) -> dict[str, float]:
    """The handwriting figures of one shape."""
    from wbc.learning import fuse, learn_move

    t0 = time.perf_counter()
    stage = learn_move(demos, config)
    fit_ms = (time.perf_counter() - t0) * 1e3
    f = stage.fusion
    starts = np.mean([y[0] for _, y in demos], axis=0)
    goals = np.mean([y[-1] for _, y in demos], axis=0)
    rng = float(np.ptp(np.vstack([y for _, y in demos]), axis=0).max())
    plain = fuse(demos, config=FusionConfig(hold=0.0, anchor=0.0))
    dt = f.t[1] - f.t[0]
    dmp = stage.position
    roll = dmp.rollout(dt)
    repro = float(np.sqrt(np.mean(np.sum((roll.y - f.mean) ** 2, axis=1))))

    def ours(g: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        d = dmp.copy().configure(goal=g)
        r = d.rollout(0.005, t_end=3.0 * d.tau)
        return r.t, r.y

    fin, after = _goal_errors(ours, dmp.goal, dmp.tau, rng)
    stage.reset()
    step_us = _per_call_us(lambda: stage.step(0.01), 200, rounds=3)
    row = {"repro": repro, "fin": fin, "after": after, "fit_ms": fit_ms, "step_us": step_us,
           "start_mm": float(np.linalg.norm(f.mean[0] - starts)),
           "goal_mm": float(np.linalg.norm(f.mean[-1] - goals)),
           "plain_start_mm": float(np.linalg.norm(plain.mean[0] - starts)),
           "plain_goal_mm": float(np.linalg.norm(plain.mean[-1] - goals))}
    if mp_cls is not None:
        tau = float(f.t[-1])
        with single_thread_blas():
            t1 = time.perf_counter()
            mp = mp_cls(n_dims=2, execution_time=tau, dt=dt, n_weights_per_dim=40)
            mp.imitate(f.t, f.mean)
            row["mp_fit_ms"] = (time.perf_counter() - t1) * 1e3
        mp.configure(start_y=f.mean[0], goal_y=f.mean[-1])
        tt, yy = mp.open_loop()
        ref = np.column_stack([np.interp(tt, f.t, f.mean[:, j]) for j in range(2)])
        row["mp_repro"] = float(np.sqrt(np.mean(np.sum((yy - ref) ** 2, axis=1))))

        def theirs(g: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            mp.configure(start_y=f.mean[0], goal_y=g)
            return mp.open_loop(run_t=3.0 * tau)

        row["mp_fin"], row["mp_after"] = _goal_errors(theirs, f.mean[-1], tau, rng)
    return row


def run_handwriting(quick: bool = False, config: LearnConfig | None = None) -> dict[str, Any]:
    """The handwriting figures (see the module docstring), wbc beside movement_primitives."""
    shapes = handwriting_set(6, 2) if quick else handwriting_set()
    try:
        mp_cls, _ = _import_mp_dmp()
    except ImportError:  # pragma: no cover - a dev dependency
        mp_cls = None
    rows = [_handwriting_shape(demos, config, mp_cls) for demos in shapes]

    def agg(key: str) -> tuple[float | None, float | None]:
        vals = [r[key] for r in rows if key in r]
        return (float(np.mean(vals)), float(np.max(vals))) if vals else (None, None)

    out: dict[str, Any] = {"hw_shapes": len(shapes), "hw_multimodal": 2 if quick else 4}
    for key, name in (("repro", "hw_repro_mm"), ("fin", "hw_goal_err_finished"),
                      ("after", "hw_goal_err_after"), ("start_mm", "hw_gmr_start_mm"),
                      ("goal_mm", "hw_gmr_goal_mm"), ("plain_start_mm", "hw_plain_gmr_start_mm"),
                      ("plain_goal_mm", "hw_plain_gmr_goal_mm"), ("fit_ms", "hw_fit_ms"),
                      ("step_us", "hw_step_us"), ("mp_repro", "hw_mp_repro_mm"),
                      ("mp_fin", "hw_mp_goal_err_finished"), ("mp_after", "hw_mp_goal_err_after"),
                      ("mp_fit_ms", "hw_mp_fit_ms")):
        out[f"{name}_mean"], out[f"{name}_worst"] = agg(key)
    _print_handwriting(out)
    return out


def _print_handwriting(r: dict[str, Any]) -> None:
    def f(v: Any, fmt: str) -> str:
        return "n/a" if v is None else format(v, fmt)

    def ratio(a: Any, b: Any) -> str:
        return "n/a" if a is None or b is None or a == 0 else f"{b / a:.2f}"

    print(f"learning: handwriting, {r['hw_shapes']} 2-D shapes x 7 demos in mm "
          f"({r['hw_multimodal']} multi-modal), goal moved {HW_SHIFT_MM:g} mm")
    print(f"{'figure (mean / worst over shapes)':<38}{'wbc':>20}{'movement_primitives':>22}"
          f"{'mp / wbc':>12}")
    rows = [("repro RMS to the fused mean [mm]", "hw_repro_mm", "hw_mp_repro_mm", ".3f"),
            ("goal error when finished [of range]", "hw_goal_err_finished",
             "hw_mp_goal_err_finished", ".1e"),
            ("goal error after finished [of range]", "hw_goal_err_after",
             "hw_mp_goal_err_after", ".1e"),
            ("fused start off the demos' [mm]", "hw_gmr_start_mm", "hw_plain_gmr_start_mm", ".3f"),
            ("fused goal off the demos' [mm]", "hw_gmr_goal_mm", "hw_plain_gmr_goal_mm", ".3f"),
            ("fit [ms] (wbc: GMR + DMP)", "hw_fit_ms", "hw_mp_fit_ms", ".1f"),
            ("step [us]", "hw_step_us", None, ".2f")]
    for name, ours, theirs, fmt in rows:
        a = f"{f(r[ours + '_mean'], fmt)} / {f(r[ours + '_worst'], fmt)}"
        b = ("" if theirs is None
             else f"{f(r[theirs + '_mean'], fmt)} / {f(r[theirs + '_worst'], fmt)}")
        rt = "" if theirs is None else ratio(r[ours + "_worst"], r[theirs + "_worst"])
        print(f"{name:<38}{a:>20}{b:>22}{rt:>12}")
    print("(fused start/goal: movement_primitives has no fusion; its column is a plain GMR, "
          "no hold, no anchor)")
