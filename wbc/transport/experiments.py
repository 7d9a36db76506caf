"""The paper's experiments (NOTES §5, Fig. C1, C3, C4, A1) in the simulated world.

``wbc experiment NAME --out DIR [--seed N] [--scenario FILE]`` runs one of:

- ``position-only`` (Fig. C1a): the learned carry without force control;
- ``force-control`` (Fig. C1b): with the admittance controller (A14-A15);
- ``interference`` (Fig. C1c): the partner presses harder, then eases off;
- ``generalize`` (Fig. C3, C4a): a new start, a new goal and a heavier box
  (the force goal raised with the slip threshold, same safety factor);
- ``obstacle`` (Fig. C4b, A1): a forearm comes at the elbow at 4 s and leaves.

Each teaches four demonstrations in the scenario's world (without obstacles),
learns the Carry stage (GMR + DMPs), then carries the box with each of the four
partners of Fig. C1 (partner seeds 1-4; ``--seed`` for one other), and writes
``DIR/metrics.json`` and PNG figures.  Force errors are measured by the F/T
sensor (what the paper plots), from the lift cue to the end of the carry;
``ee_dev_max_m`` is the EE's distance from the DMP path plus the admittance
offset (the target it was asked to follow), from the measured joints.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

EXPERIMENTS = ("position-only", "force-control", "interference", "generalize", "obstacle")
PARTNERS = (1, 2, 3, 4)
ROOT = Path(__file__).resolve().parents[2]


@dataclass
class CarryRun:
    """One carry with one partner: the controller's log and the world's truth."""

    seed: int
    log: dict
    history: dict
    events: list
    t_cue: float
    t_end: float
    joint_limits: tuple[np.ndarray, np.ndarray]
    L_min: float


def _scenario(path: str | Path | None):
    from wbc.world.scenario import default_scenario_path, load_scenario

    return load_scenario(path or default_scenario_path())


def learn_from_teaching(sc, seed: int = 0, out: Path | None = None):
    """Teach four demonstrations in ``sc``'s world, learn the Carry stage."""
    from wbc.learning import learn_carry
    from wbc.transport.teach import teach_carry

    demos = teach_carry(sc, 4, seed=seed, out_dir=None if out is None else out / "demos")
    stage = learn_carry(demos)
    if out is not None:
        stage.save(out / "carry_stage.json")
    return stage, demos


def carry(sc, stage, *, seed: int, force_control: bool, obstacles: bool,
          start: np.ndarray | None = None, goal_shift: np.ndarray | None = None,
          force_scale: float = 1.0, perception: bool = False) -> CarryRun:
    """One carry in ``sc`` with partner ``seed``; returns the logs."""
    from wbc.control.admittance import AdmittanceController
    from wbc.stack import load_stack
    from wbc.transport.loop import CarryController
    from wbc.transport.sources import TruthObstacles
    from wbc.world.world import World

    s = sc.model_copy(deep=True)
    s.partner.seed = seed
    if not obstacles:
        s.obstacles = []
    if not perception:
        s.camera.enabled = False
    world = World(s)
    stack = load_stack(ROOT / "tasks" / "avoid.yaml")
    model = stack.robot
    model.update(world.robot.joint_state().q)
    p0 = model.ee_pose().translation.copy()
    task = stage.learned_task
    shift = task.goal - task.start if goal_shift is None else goal_shift
    stage.reset(task, start=p0, goal=p0 + shift, force_start=task.force_start * force_scale,
                force_goal=task.force_goal * force_scale)
    source = None
    if obstacles and s.obstacles:
        if perception:
            from wbc.perception.source import PerceptionSource

            source = PerceptionSource.from_config(world.robot, model,
                                                  ROOT / "tasks" / "perception.yaml")
        else:
            source = TruthObstacles(world.truth)
    ctrl = CarryController(world.robot, stack, stage,
                           admittance=AdmittanceController() if force_control else None,
                           obstacles=source, start_time=s.carry.start_time)
    log = ctrl.run(s.duration).arrays()
    run = CarryRun(seed, log, world.truth.history(), list(world.truth.events), s.carry.start_time,
                   s.carry.start_time + stage.duration + 0.5,
                   (model.limits.q_min, model.limits.q_max),
                   stack.repulsion.L_min if stack.repulsion else 0.1)
    world.close()
    return run


def metrics(run: CarryRun, interference: bool = False) -> dict:
    """The per-partner metrics of the issue (SI units)."""
    L = run.log
    t = L["t"]
    sel = (t >= run.t_cue) & (t <= run.t_end) & np.isfinite(L["f_raw"])
    err = L["f_raw"][sel] - L["f_d"][sel]
    dev = np.linalg.norm(L["ee"] - L["x_d"] - L["offset"], axis=1)[sel]
    kinds = [e.kind for e in run.events]
    lo, hi = run.joint_limits
    out = {
        "force_err_max_N": float(np.max(np.abs(err))),
        "force_err_rms_N": float(np.sqrt(np.mean(err ** 2))),
        "ee_dev_max_m": float(np.max(dev)),
        "min_obstacle_dist_m": float(np.min(run.history["min_distance"])),
        "dropped": "drop" in kinds,
        "crushed": "crush" in kinds,
        "collisions": kinds.count("collision"),
        "joint_limit_violations": int(np.sum((L["q"] < lo - 1e-6) | (L["q"] > hi + 1e-6))),
        "qp_failures": int(np.sum(~L["ok"].astype(bool))),
    }
    if interference:
        h = run.history
        push = np.interp(t[sel], h["t"], h["intended_force"])
        # the arm's yield: how far it backs off along the squeeze axis (m)
        R_dir = _squeeze_axis(L)
        yield_ = -(L["offset"][sel] @ R_dir)
        out["push_yield_correlation"] = float(np.corrcoef(push, yield_)[0, 1])
    return out


def _squeeze_axis(L: dict) -> np.ndarray:
    off = L["offset"]
    k = int(np.argmax(np.linalg.norm(off, axis=1)))
    n = np.linalg.norm(off[k])
    return off[k] / n if n > 0 else np.array([1.0, 0.0, 0.0])


def run_experiment(name: str, out: str | Path, seed: int | None = None,
                   scenario: str | Path | None = None, perception: bool = False,
                   progress: Callable[[str], None] | None = None) -> dict:
    """Run experiment ``name``; write ``out/metrics.json`` and figures; return the metrics."""
    from wbc.errors import WbcError

    if name not in EXPERIMENTS:
        raise WbcError(f"unknown experiment {name!r}; known: {', '.join(EXPERIMENTS)}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    say = progress or (lambda msg: None)
    sc = _scenario(scenario)
    if name == "interference":
        from wbc.world.scenario import Interference

        sc.partner.interference = [Interference(start=3.0, delta=8.0, rise=0.4, hold=1.0),
                                   Interference(start=5.5, delta=-6.0, rise=0.4, hold=1.0)]
    say("teaching 4 demonstrations")
    stage, demos = learn_from_teaching(sc, out=out)
    seeds = (seed,) if seed is not None else PARTNERS
    kw = dict(force_control=name != "position-only", obstacles=name == "obstacle",
              perception=perception)
    if name == "generalize":
        sc, kw2 = _generalized(sc, stage)
        kw.update(kw2)
    runs = []
    for s_ in seeds:
        say(f"carrying with partner {s_}")
        runs.append(carry(sc, stage, seed=s_, **kw))
    per = {f"partner_{r.seed}": metrics(r, name == "interference") for r in runs}
    summary = {k: (max(p[k] for p in per.values()) if not k.startswith("min")
                   else min(p[k] for p in per.values()))
               for k in next(iter(per.values())) if k not in ("dropped", "crushed")}
    summary["dropped"] = any(p["dropped"] for p in per.values())
    summary["crushed"] = any(p["crushed"] for p in per.values())
    result = {"experiment": name, "partners": list(seeds), "per_partner": per,
              "worst": summary}
    (out / "metrics.json").write_text(json.dumps(result, indent=2))
    from wbc.transport.figures import experiment_figures

    result["figures"] = [str(p) for p in experiment_figures(name, runs, stage, demos, out)]
    (out / "metrics.json").write_text(json.dumps(result, indent=2))
    np.savez(out / "runs.npz", **{f"p{r.seed}_{k}": v for r in runs for k, v in r.log.items()})
    return result


def _generalized(sc, stage):
    """New start, goal and a heavier box (NOTES §5, Fig. C3/C4a)."""
    s = sc.model_copy(deep=True)
    m_old = s.box.mass
    s.box.mass = 2.0 * m_old
    s.carry.displacement = (0.0, 0.20, 0.20)
    q0 = dict(s.robot.q0)
    q0["right_s0"] = q0["right_s0"] + 0.08      # a new start, ~6 cm along the carry
    s.robot.q0 = q0
    # the force goal rises with the slip threshold m g / (2 mu): same safety factor
    return s, dict(goal_shift=np.asarray(s.carry.displacement, dtype=float),
                   force_scale=s.box.mass / m_old)
