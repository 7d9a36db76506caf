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

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

EXPERIMENTS = ("position-only", "force-control", "interference", "generalize", "obstacle")
PARTNERS = (1, 2, 3, 4)
ROOT = Path(__file__).resolve().parents[2]
#: the carry's stack: the paper's, with the carry's repulsion (its own ``L_max`` and
#: ``v_max``) and a joint acceleration limit (docs/transport.md, "The avoidance")
CARRY_STACK = ROOT / "tasks" / "carry.yaml"
#: the carry admittance's integral gain on the force error (``AdmittanceGains.K_i``,
#: m/(N s^3)), from the lift cue on: as the box slides off its stand the admittance
#: follows the partner's give at 20-40 mm/s, which (A14) alone pays for with a
#: standing error of K_v v / K_f = 0.7-1.3 N; partners 1-4: 1.5 removed a third of
#: generalize's worst lift-off error, 3 brought force-control to <= 1.33 N and
#: generalize to <= 1.67 N, 5 no better (docs/transport.md)
CARRY_FORCE_INTEGRAL = 3.0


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
    grasp_ramp: float = 0.5
    #: the scripted interference: (start, delta N, rise s, hold s) each
    interference: tuple[tuple[float, float, float, float], ...] = ()
    #: when the partner felt the box slip under their palms (s): their slip reflexes
    felt_slips: tuple[float, ...] = ()
    #: the separation supervisor's stop distance (m; nan without the supervisor)
    stop_distance: float = float("nan")


def _scenario(path: str | Path | None):
    from wbc.world.scenario import default_scenario_path, load_scenario

    return load_scenario(path or default_scenario_path())


def learn_from_teaching(sc, seed: int = 0, out: Path | None = None,
                        hook: Callable | None = None):
    """Teach four demonstrations in ``sc``'s world, learn the Carry stage;
    ``hook(controller, world)`` is called before each demonstration."""
    from wbc.learning import FusionConfig, LearnConfig, learn_carry
    from wbc.transport.teach import teach_carry

    demos = teach_carry(sc, 4, seed=seed, out_dir=None if out is None else out / "demos",
                        hook=hook)
    # the carry keeps the learning settings its metrics were measured with (issue 18's
    # new defaults are not measured on the carry yet: docs/learning.md)
    carry_learning = LearnConfig(goal_response="spring", tail_weight=1.0,
                                 fusion=FusionConfig(hold=0.05, anchor=0.0))
    stage = learn_carry(demos, carry_learning)
    if out is not None:
        stage.save(out / "carry_stage.json")
    return stage, demos


def carry(sc, stage, *, seed: int, force_control: bool, obstacles: bool,
          start: np.ndarray | None = None, goal_shift: np.ndarray | None = None,
          force_scale: float = 1.0, perception: bool = False,
          hook: Callable | None = None, perception_pad: float = 0.0,
          stack: str | Path | None = None, separation: bool | Mapping[str, Any] = False,
          lift: bool | None = None) -> CarryRun:
    """One carry in ``sc`` with partner ``seed``; returns the logs.

    ``goal_shift`` (m, world): the carry's displacement (default: the learned
    one); ``force_scale``: the force DMP's start and goal are scaled by it (a
    heavier box); ``perception``: obstacles from the depth camera instead of
    the world's ground truth, with every perceived distance shrunk by
    ``perception_pad`` (m; :class:`~wbc.transport.sources.PaddedObstacles`);
    ``hook(controller, world)`` is called before the carry starts (e.g. to
    attach a live view); ``stack``: the task stack YAML (default
    :data:`CARRY_STACK`, ``tasks/carry.yaml``); ``separation``: run the
    separation supervisor (:mod:`wbc.transport.supervisor`, its default settings);
    ``lift``: the lift-off's vertical compliance on or off (:mod:`wbc.transport.lift`,
    its default settings; None: :class:`~wbc.config.carry.LiftConfig`'s default)."""
    from wbc.config.carry import CarryConfig
    from wbc.control.admittance import AdmittanceController, AdmittanceGains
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
    stack = load_stack(CARRY_STACK if stack is None else stack)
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
                                                  perception_config(stack))
            if perception_pad > 0:
                from wbc.transport.sources import PaddedObstacles

                source = PaddedObstacles(source, perception_pad)
        else:
            # (pairs from beyond the repulsion's reach: no β jump when one comes in)
            source = TruthObstacles(world.truth, max(0.5, stack.repulsion.L_max + 0.1)
                                    if stack.repulsion is not None else 0.5)
    # the loop's settings are the carry's (wbc/config/carry.py), from the scenario's cue
    # (True: ISO/TS 15066's rule, `wbc experiment --separation`; False: the default)
    sep = ({"speed_monitoring": "iso"} if separation else {}) if isinstance(separation, bool) \
        else dict(separation)
    cfg = CarryConfig(start_time=s.carry.start_time, separation=sep,
                      **({} if lift is None else {"lift": {"enabled": bool(lift)}}))
    ctrl = CarryController(world.robot, stack, stage, cfg,
                           admittance=AdmittanceController(AdmittanceGains(
                               K_i=[0.0, 0.0, CARRY_FORCE_INTEGRAL])) if force_control else None,
                           obstacles=source)
    if hook is not None:
        hook(ctrl, world)
    log = ctrl.run(s.duration).arrays()
    run = CarryRun(seed, log, world.truth.history(), list(world.truth.events), s.carry.start_time,
                   s.carry.start_time + stage.duration + carry_delay(log, s.carry.start_time)
                   + 0.5,
                   (model.limits.q_min, model.limits.q_max),
                   stack.repulsion.L_min if stack.repulsion else 0.1, ctrl.config.grasp_ramp,
                   tuple((i.start, i.delta, i.rise, i.hold) for i in s.partner.interference),
                   world.truth.felt_slips,
                   ctrl.supervisor.stop_distance if ctrl.supervisor is not None
                   else float("nan"))
    world.close()
    return run


def carry_delay(log: dict, t_cue: float) -> float:
    """How much later than its own duration the carry ends (s): ``Σ (1 − pace)
    dt`` after the cue (the separation supervisor's and the partner's pace)."""
    if "pace" not in log or len(log["t"]) < 2:
        return 0.0
    after = np.asarray(log["t"]) >= t_cue
    return float(np.sum(1.0 - np.asarray(log["pace"])[after]) * (log["t"][1] - log["t"][0]))


def perception_config(stack, path: str | Path | None = None):
    """``tasks/perception.yaml`` (or ``path``), made to see as far as the stack's
    repulsion reaches: pairs up to ``L_max + 0.1`` m and points up to 0.1 m
    beyond that (the file's margins around the paper's ``L_max`` = 0.3 m).  A
    pair first reported inside ``L_max`` would make β jump (the carry's stack
    starts its repulsion at 0.6 m, beyond the file's 0.4 m)."""
    from wbc.perception.config import load_perception_config

    cfg = load_perception_config(path or ROOT / "tasks" / "perception.yaml")
    if stack.repulsion is not None:
        reach = stack.repulsion.L_max + 0.1
        if cfg.distance.max_distance < reach:
            cfg.distance.max_distance = reach
            cfg.roi.max_distance = max(cfg.roi.max_distance, reach + 0.1)
    return cfg


def force_samples(run: CarryRun) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The F/T sensor's samples of a run, each once: their times (s), the
    squeeze they read (N) and the expected force at those times (N)."""
    L = run.log
    ft, fr = L["f_t"], L["f_raw"]
    ok = np.isfinite(ft) & np.isfinite(fr)
    t_s, first = np.unique(ft[ok], return_index=True)
    f_s = fr[ok][first]
    f_d = np.interp(t_s, L["t"], L["f_d"])
    return t_s, f_s, f_d


def contact_dropouts(run: CarryRun, t_s: np.ndarray, ratio: float = 0.5,
                     half_window: int = 3) -> np.ndarray:
    """Which F/T samples (at times ``t_s``) fell on a *contact dropout*: the
    world's true pad-box normal force (ground truth, recorded at every F/T
    sample) below ``ratio`` of the median of its ``half_window`` neighbours on
    each side while those squeeze the box (> 2 N).  In MuJoCo the squeezed
    box's contact with the pad (box on box, the contact points at the pad's
    edges) can vanish for a single 2 ms step; the sensor then reads ~0 N for one
    sample although nothing let go (docs/transport.md)."""
    h = run.history
    P = np.interp(t_s, h["t"], h["pad_force"])
    n = len(P)
    out = np.zeros(n, dtype=bool)
    for i in range(n):
        nb = np.r_[P[max(0, i - half_window):i], P[i + 1:i + 1 + half_window]]
        if nb.size:
            ref = float(np.median(nb))
            out[i] = ref > 2.0 and P[i] < ratio * ref
    return out


def metrics(run: CarryRun, interference: bool = False) -> dict:
    """The per-partner metrics of the issue (SI units); see the module docstring.

    Force errors are on the F/T sensor's own samples (50 Hz, each once, noise
    and bias included, as the paper plots them) against the expected force at
    the sample's time, over the carry: from the lift cue to the end of the
    stage + 0.5 s.  The grasp before the cue (the pad squeezing in while the
    box rests on its support) is not part of the carry; its error after the
    squeeze-in ramp is reported apart (``grasp_force_err_max_N``), and so is
    the carry's error from 0.5 s after the box left its support
    (``carried_force_err_max_N``; ``lift_off_s`` is when it left, from the
    world's events), to show how much of the error is the lift-off.
    """
    L = run.log
    t = L["t"]
    t_s, f_s, f_d = force_samples(run)
    err_all = f_s - f_d
    in_carry = (t_s >= run.t_cue) & (t_s <= run.t_end)
    err = err_all[in_carry]
    drop = contact_dropouts(run, t_s)
    sel = (t >= run.t_cue) & (t <= run.t_end)
    dev = np.linalg.norm(L["ee"] - L["x_d"] - L["offset"], axis=1)[sel]
    kinds = [e.kind for e in run.events]
    lift = next((e.time for e in run.events if e.kind == "lift"), None)
    lo, hi = run.joint_limits

    def emax(mask: np.ndarray) -> float:
        return float(np.max(np.abs(err_all[mask]))) if mask.any() else float("nan")

    out = {
        "force_err_max_N": float(np.max(np.abs(err))),
        "force_err_rms_N": float(np.sqrt(np.mean(err ** 2))),
        "ee_dev_max_m": float(np.max(dev)),
        "min_obstacle_dist_m": float(np.min(run.history["min_distance"])),
        "dropped": "drop" in kinds,
        "crushed": "crush" in kinds,
        "collisions": kinds.count("collision"),
        "obstacle_box_contacts": kinds.count("obstacle_box"),
        "slips": kinds.count("slip"),
        "partner_slip_reflexes": len(run.felt_slips),
        "joint_limit_violations": int(np.sum((L["q"] < lo - 1e-6) | (L["q"] > hi + 1e-6))),
        "qp_failures": int(np.sum(~L["ok"].astype(bool))),
        "contact_dropouts": int(np.sum(drop & in_carry)),
        "force_err_max_no_dropout_N": emax(in_carry & ~drop),
        "lift_off_s": float(lift) if lift is not None else float("nan"),
        "carried_force_err_max_N": emax(in_carry & (t_s >= (lift if lift else run.t_cue) + 0.5)),
        "grasp_force_err_max_N": emax((t_s >= run.grasp_ramp) & (t_s < run.t_cue)),
    }
    res = np.asarray(L["residual"], float)[sel] if "residual" in L else np.zeros(0)
    out["pose_residual_max"] = float(np.max(res[np.isfinite(res)])) \
        if np.isfinite(res).any() else float("nan")
    pp = np.asarray(run.history.get("partner_pace", ()), float)
    if pp.size > 1:                      # the partner's own pace, held back by the robot
        ht = np.asarray(run.history["t"], float)
        out["partner_pace_min"] = float(np.min(pp))
        out["partner_held_s"] = float(np.sum((1.0 - pp[1:]) * np.diff(ht)))
    if "pace" in L and len(L["pace"]) > 1:     # the carry's pace (the supervisor's, the partner's)
        after = t >= run.t_cue
        out["pace_min"] = float(np.min(L["pace"][after])) if after.any() else 1.0
        out["carry_delay_s"] = carry_delay(L, run.t_cue)
    if interference:
        out.update(interference_metrics(run))
    return out


def interference_metrics(run: CarryRun) -> dict:
    """Fig. C1c: does the arm yield when the partner presses and close in when
    they ease off?  Over the scripted interference (from 0.5 s before the first
    to 1 s after the last): the correlation between the partner's intended
    squeeze (N) and the arm's yield, ``-offset_n`` (m, its back-off along the
    squeeze axis); and, per scripted change, how far the arm moved (mm, the
    extreme during the hold against the mean of the 0.5 s before it; > 0 backs
    off for a press, closes in for an ease)."""
    L, h = run.log, run.history
    t = L["t"]
    if not run.interference:
        return {"push_yield_correlation": float("nan")}
    a = run.interference[0][0] - 0.5
    b = max(s0 + 2 * r + hd for s0, _, r, hd in run.interference) + 1.0
    w = (t >= a) & (t <= b)
    push = np.interp(t[w], h["t"], h["intended_force"])
    yield_ = -L["offset_n"][w]
    out = {"push_yield_correlation": float(np.corrcoef(push, yield_)[0, 1])}
    for k, (s0, delta, rise, hold) in enumerate(run.interference):
        base = float(np.mean(L["offset_n"][(t >= s0 - 0.5) & (t < s0)]))
        held = L["offset_n"][(t >= s0 + rise) & (t <= s0 + rise + hold)]
        moved = (base - held.min()) if delta > 0 else (held.max() - base)
        out[f"{'press' if delta > 0 else 'ease'}_{k + 1}_response_mm"] = float(moved * 1e3)
    return out


#: metrics whose worst case is the smallest
_SMALLEST_WORST = ("min_obstacle_dist_m", "push_yield_correlation", "press_1_response_mm",
                   "ease_2_response_mm")


def _worst(per: dict[str, dict]) -> dict:
    """The worst partner's value of every metric: the largest error, the
    smallest distance or correlation, any event."""
    out: dict = {}
    for k, v0 in next(iter(per.values())).items():
        vals = [p[k] for p in per.values()]
        if isinstance(v0, bool):
            out[k] = any(vals)
        elif all(isinstance(v, (int, float)) and not math.isnan(v) for v in vals) or \
                any(isinstance(v, int) for v in vals):
            out[k] = min(vals) if k in _SMALLEST_WORST else max(vals)
        else:
            good = [v for v in vals if not math.isnan(v)]
            out[k] = (min(good) if k in _SMALLEST_WORST else max(good)) if good \
                else float("nan")
    return out


def _median(per: dict[str, dict]) -> dict:
    """The median over partners of every numeric metric (booleans: the share of
    partners for which it is true)."""
    out: dict = {}
    for k, v0 in next(iter(per.values())).items():
        vals = [p[k] for p in per.values()]
        if isinstance(v0, bool):
            out[k] = float(np.mean(vals))
        else:
            good = [float(v) for v in vals if not math.isnan(v)]
            out[k] = float(np.median(good)) if good else float("nan")
    return out


def experiment_setup(name: str, sc, stage, perception: bool = False,
                     hook: Callable | None = None,
                     separation: bool | Mapping[str, Any] = False, lift: bool | None = None):
    """The world and the carry's options of experiment ``name`` in scenario
    ``sc`` once the Carry stage is learned (in ``sc`` as it is): ``(scenario,
    kwargs of carry())``.  ``interference`` scripts the partner's push (in the
    carries only), ``generalize`` a new start, goal and a heavier box.  One
    place for ``wbc experiment`` and ``wbc sweep``: a sweep's row is the same
    carry as the experiment's for the same partner and scenario."""
    if name == "interference":
        from wbc.world.scenario import Interference

        # the partner's push changes only in the carries; after the squeeze has firmed
        # up (the teacher's grip: 0.6 + 2.5 s after the cue at 1 s)
        sc = sc.model_copy(deep=True)
        sc.partner.interference = [Interference(start=4.2, delta=8.0, rise=0.4, hold=1.0),
                                   Interference(start=6.5, delta=-6.0, rise=0.4, hold=1.0)]
    kw = dict(force_control=name != "position-only", obstacles=name == "obstacle",
              perception=perception, hook=hook, separation=separation, lift=lift)
    if name == "generalize":
        sc, kw2 = _generalized(sc, stage)
        kw.update(kw2)
    return sc, kw


def partner_run(name: str, sc, stage, seed: int, perception: bool = False,
                hook: Callable | None = None, separation: bool | Mapping[str, Any] = False,
                lift: bool | None = None) -> tuple[CarryRun, dict]:
    """Experiment ``name``'s carry with partner ``seed`` in scenario ``sc`` with
    the learned ``stage``: the run and its metrics (:func:`metrics`);
    ``separation``: with the separation supervisor; ``lift``: the lift-off's
    vertical compliance on / off (None: its default)."""
    from wbc.sysmem import trim_heap

    sc2, kw = experiment_setup(name, sc, stage, perception, hook, separation, lift)
    run = carry(sc2, stage, seed=seed, **kw)
    trim_heap()             # the world is gone: give its pages back (wbc/sysmem.py)
    return run, metrics(run, name == "interference")


def check_partner_seed(seed: int, what: str = "partner seed") -> int:
    """A partner seed is an integer >= 0 (numpy's generators take no negative
    seed); raise a WbcError naming ``what`` otherwise."""
    from wbc.errors import WbcError

    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise WbcError(f"{what} must be an integer >= 0 (got {seed!r})")
    return seed


def summarize(name: str, per: dict[str, dict], planned: Sequence[int]) -> dict:
    """``metrics.json``'s content for the partners finished so far: each one's
    metrics, the ``worst`` and the ``median`` over them; ``complete`` says
    whether every one of ``planned`` has finished."""
    done = [int(k.removeprefix("partner_")) for k in per]
    return {"experiment": name, "partners": done, "partners_planned": list(planned),
            "complete": len(done) == len(planned), "per_partner": per,
            "worst": _worst(per), "median": _median(per)}


def run_experiment(name: str, out: str | Path, seed: int | None = None,
                   scenario: str | Path | None = None, perception: bool = False,
                   progress: Callable[[str], None] | None = None,
                   hook: Callable | None = None,
                   partners: Sequence[int] | None = None,
                   separation: bool | Mapping[str, Any] = False,
                   lift: bool | None = None) -> dict:
    """Run experiment ``name``; write ``out/metrics.json`` and figures; return the metrics.

    The partners are ``seed`` alone, or ``partners``, or by default the four of
    Fig. C1 (:data:`PARTNERS`).  ``metrics.json`` has each partner's metrics, the
    ``worst`` over them and their ``median`` (how the numbers hold over more
    partners than four: ``--partners 1-16``).  ``hook(controller, world)``, if
    given, is called before every run of the controller (the four
    demonstrations, then each partner's carry), e.g. to attach a live view
    (``wbc.viz.feed.Watch.attach``).  ``separation``: the carries run the
    separation supervisor (:mod:`wbc.transport.supervisor`); ``lift``: the
    lift-off's vertical compliance on / off (:mod:`wbc.transport.lift`; None:
    its default).

    Nothing finished is lost: ``metrics.json`` is rewritten (atomically,
    :func:`wbc.outdir.write_json`) as each partner finishes, with ``complete``
    false until the last has; if the run is interrupted (Ctrl-C) or fails, it
    keeps the partners that finished and says so (``interrupted`` or
    ``error``), and :class:`RunInterrupted` tells how many.  The folder itself
    (lock, refusing another run's results) is the caller's:
    :func:`wbc.outdir.open_results`."""
    from wbc.errors import WbcError
    from wbc.outdir import save_npz, write_json

    if name not in EXPERIMENTS:
        raise WbcError(f"unknown experiment {name!r}; known: {', '.join(EXPERIMENTS)}")
    if seed is not None and partners is not None:
        raise WbcError("give one partner seed or a list of partners, not both")
    if partners is not None and len(partners) == 0:
        raise WbcError("partners is an empty list: give at least one partner seed")
    seeds = (seed,) if seed is not None else tuple(partners) if partners is not None \
        else PARTNERS
    for s_ in seeds:
        check_partner_seed(s_)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    say = progress or (lambda msg: None)
    sc = _scenario(scenario)
    say("teaching 4 demonstrations")
    stage, demos = learn_from_teaching(sc, out=out, hook=hook)   # in the scenario as it is
    runs: list[CarryRun] = []
    per: dict[str, dict] = {}
    try:
        for s_ in seeds:
            say(f"carrying with partner {s_}")
            run, per[f"partner_{s_}"] = partner_run(name, sc, stage, s_, perception, hook,
                                                    separation, lift)
            runs.append(run)
            write_json(out / "metrics.json", summarize(name, per, seeds))
    except BaseException as exc:
        if per:
            result = summarize(name, per, seeds)
            if isinstance(exc, KeyboardInterrupt):
                result["interrupted"] = True
            else:
                result["error"] = f"{type(exc).__name__}: {exc}"
            write_json(out / "metrics.json", result)
        if isinstance(exc, KeyboardInterrupt):
            raise RunInterrupted(
                f"{len(per)} of {len(seeds)} partner(s) finished"
                + (f", kept in {out / 'metrics.json'} (complete: false)" if per else
                   ": nothing kept")) from None
        raise
    result = summarize(name, per, seeds)
    from wbc.transport.figures import experiment_figures

    result["figures"] = [str(p) for p in experiment_figures(name, runs, stage, demos, out)]
    write_json(out / "metrics.json", result)
    save_npz(out / "runs.npz", **{f"p{r.seed}_{k}": v for r in runs for k, v in r.log.items()})
    return result


class RunInterrupted(KeyboardInterrupt):
    """An experiment (or sweep) stopped by Ctrl-C; the message says what was kept."""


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
