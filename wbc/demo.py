"""The main job (``wbc run``) and the kinematic demonstration of the core.

:func:`run_demo` is the main job on its built-in default scenario
(``scenarios/default.yaml``), the whole method end to end: teach four Carry
demonstrations in the simulated world (a 0.8 kg box carried 0.25 m), learn the
Carry stage (GMR over the demos, then the motion and force DMPs), generalise it
to the default task (a 1 kg box, so a larger force goal, and another goal),
then carry the box with force control past a forearm that comes at the elbow at
4 s (the carry's stack, ``tasks/carry.yaml``), and print a summary.

:func:`run_kinematic_demo` is the core alone: a kinematic run of the paper's
stack (``tasks/avoid.yaml``) on Baxter's right arm with perfect joint tracking
(``q <- q + q' dt``, (A30)).  The EE carries a box-like path (a 0.25 m arc at
constant orientation, as in the "Carry" stage); a spherical obstacle (radius
5 cm) approaches the elbow at t = 4 s and leaves at t = 7 s; the repulsion and
posture tasks trade places through β (A29), and the hand keeps its path.  It
writes ``log.npz``, ``metrics.json`` and figures and prints a summary.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pinocchio as pin

from wbc.profiles import min_jerk_array

ROOT = Path(__file__).resolve().parents[1]
OBSTACLE_RADIUS = 0.05  # m


def ee_path(T0: pin.SE3, t: np.ndarray, duration: float) -> tuple[np.ndarray, np.ndarray]:
    """Positions and velocities (world, m and m/s) of a minimum-jerk arc from T0."""
    ph, dph = min_jerk_array(t / duration)
    dph = dph / duration
    d = np.array([0.0, 0.25, 0.0])
    lift = np.array([0.0, 0.0, 0.08])
    pos = T0.translation + np.outer(ph, d) + np.outer(np.sin(np.pi * ph), lift)
    vel = np.outer(dph, d) + np.outer(np.pi * np.cos(np.pi * ph) * dph, lift)
    return pos, vel


def obstacle_position(t: float, elbow0: np.ndarray, t_in: float = 4.0, t_out: float = 7.0
                      ) -> np.ndarray:
    """The obstacle: comes from 0.6 m away towards a point 0.12 m from the
    initial elbow in 1 s from ``t_in``, stays, leaves from ``t_out`` (world, m)."""
    near = elbow0 + np.array([0.0, 0.12, 0.05])
    far = elbow0 + np.array([0.0, 0.7, 0.05])
    if t < t_in:
        a = 0.0
    elif t < t_in + 1.0:
        a = t - t_in
    elif t < t_out:
        a = 1.0
    elif t < t_out + 1.0:
        a = 1.0 - (t - t_out)
    else:
        a = 0.0
    a = 0.5 - 0.5 * np.cos(np.pi * a)
    return far + a * (near - far)


def sphere_points(center: np.ndarray, radius: float, n: int = 200) -> np.ndarray:
    """Points on a sphere's surface (what a depth camera would see of it)."""
    i = np.arange(n) + 0.5
    phi = np.arccos(1 - 2 * i / n)
    th = np.pi * (1 + 5**0.5) * i
    return center + radius * np.c_[np.cos(th) * np.sin(phi), np.sin(th) * np.sin(phi), np.cos(phi)]


def run_demo(out: str | Path = "out/run", scenario: str | Path | None = None,
             progress: bool = True, hook=None, duration: float | None = None,
             stack: str | Path | None = None) -> int:
    """The main job; see the module docstring.  ``hook(controller, world)``, if
    given, is called before each run of the controller starts (the four
    demonstrations and the carry; e.g. to attach a live view);
    ``duration`` (s) overrides the scenario's.  ``stack``: the carry runs the
    carry's stack, ``tasks/carry.yaml`` (the paper's with the carry's repulsion
    and a joint acceleration limit, docs/transport.md); ``tasks/avoid.yaml``,
    the paper's as printed, may be asked for instead; another is refused.
    Returns the exit status: 0, or 1 when the box was dropped or crushed (a
    target failed; the summary says so)."""
    from wbc.errors import WbcError

    shipped = {(ROOT / "tasks" / n).resolve() for n in ("carry.yaml", "avoid.yaml")}
    if stack is not None and Path(stack).resolve() not in shipped:
        raise WbcError(f"the main job runs tasks/carry.yaml or tasks/avoid.yaml (got --stack "
                       f"{stack}); use wbc.transport.experiments.carry from Python for "
                       "another stack")
    from tqdm import tqdm

    from wbc.outdir import write_json
    from wbc.transport.experiments import carry, learn_from_teaching, metrics
    from wbc.world.scenario import default_scenario_path, load_scenario

    out_dir = Path(out)
    out_dir.mkdir(parents=True, exist_ok=True)
    sc = load_scenario(scenario or default_scenario_path())
    if duration is not None:
        if not (np.isfinite(duration) and duration > sc.carry.start_time):
            raise WbcError(f"--duration {duration:g} s must be finite and longer than the "
                           f"carry's start (the lift cue, scenario carry.start_time = "
                           f"{sc.carry.start_time:g} s)")
        sc.duration = float(duration)
    steps = tqdm(total=3, desc="wbc run", disable=not progress, leave=False,
                 bar_format="{desc}: {n}/{total} {postfix}")
    steps.set_postfix_str("teaching 4 demonstrations (a 0.8 kg box)")
    teach = sc.model_copy(deep=True)
    teach.box.mass = 0.8 * sc.box.mass
    d = np.asarray(sc.carry.displacement, dtype=float)
    teach.carry.displacement = tuple(d * np.array([1.0, 1.0, 0.7]))
    stage, demos = learn_from_teaching(teach, out=out_dir, hook=hook)
    steps.update()
    steps.set_postfix_str("generalising and carrying past the obstacle")
    m_ratio = sc.box.mass / teach.box.mass
    run = carry(sc, stage, seed=sc.partner.seed, force_control=True, obstacles=True,
                goal_shift=d, force_scale=m_ratio, hook=hook, stack=stack)
    steps.update()
    met = metrics(run)
    from wbc.transport.figures import experiment_figures

    figs = experiment_figures("obstacle", [run], stage, demos, out_dir)
    write_json(out_dir / "metrics.json", met)
    steps.update()
    steps.close()
    print("wbc run: teach, learn, generalise, and carry with force control past an obstacle")
    print(f"  {'demonstrations taught':40s} {len(demos):10d}")
    print(f"  {'box mass: taught -> carried':40s} {teach.box.mass:6.2f} -> {sc.box.mass:.2f} kg")
    f_goal = stage.learned_task.force_goal
    print(f"  {'force goal: learned -> generalised':40s} "
          f"{f_goal:6.2f} -> {f_goal * m_ratio:.2f} N")
    print(f"  {'force error, max / rms (F/T sensor)':40s} {met['force_err_max_N']:6.2f} / "
          f"{met['force_err_rms_N']:.2f} N")
    print(f"  {'EE deviation from its path, max':40s} {met['ee_dev_max_m'] * 1e3:6.2f} mm")
    print(f"  {'closest robot-obstacle distance':40s} {met['min_obstacle_dist_m'] * 1e3:6.1f} mm")
    ev = ", ".join(f"{k}" for k in ("dropped", "crushed") if met[k]) or "none"
    print(f"  {'box dropped / crushed':40s} {ev:>10s}")
    print(f"  {'collisions / QP failures':40s} {met['collisions']:4d} / {met['qp_failures']}")
    print(f"  files: {out_dir / 'metrics.json'}")
    for f in figs:
        print(f"         {f}")
    failed = [k for k in ("dropped", "crushed") if met[k]]
    if failed:
        import sys

        print(f"wbc run: target failed: the box was {' and '.join(failed)}", file=sys.stderr)
        return 1
    return 0


def run_kinematic_demo(stack: str | None = None, duration: float = 10.0, out: str = "out/kin",
                       progress: bool = True) -> int:
    """The core alone: the paper's stack on a kinematic Baxter (see the module docstring)."""
    out_dir = Path(out)
    out_dir.mkdir(parents=True, exist_ok=True)
    L = _simulate(stack, duration, progress, obstacle=True)
    free = _simulate(stack, duration, False, obstacle=False)
    return _report(L, free, out_dir)


def _simulate(stack: str | None, duration: float, progress: bool, obstacle: bool) -> dict:
    from tqdm import tqdm

    from wbc.stack import load_stack

    st = load_stack(stack or ROOT / "tasks" / "avoid.yaml")
    robot, dt = st.robot, st.dt
    q = robot.neutral()
    robot.update(q)
    T0 = pin.SE3(robot.ee_pose())
    elbow0 = robot.frame_pose(robot.frame_id("right_lower_elbow")).translation.copy()
    n = int(round(duration / dt))
    t = np.arange(n) * dt
    pos, vel = ee_path(T0, t, min(duration, 8.0))
    log = {k: [] for k in ("t", "q", "q_dot", "ee", "ee_ref", "dist", "beta", "ok")}
    L_max = st.repulsion.L_max if st.repulsion else 0.3
    for k in tqdm(range(n), desc="wbc run", unit="tick", disable=not progress, leave=False):
        robot.update(q)
        if obstacle:
            c = obstacle_position(t[k], elbow0)
            pairs = robot.capsules.closest_pairs(sphere_points(c, OBSTACLE_RADIUS),
                                                 max_distance=max(L_max, 1.0))
        else:
            pairs = []
        dist = pairs[0].distance if pairs else np.inf
        target = pin.SE3(T0.rotation, pos[k])
        st.pose.set_target(target, np.r_[vel[k], 0.0, 0.0, 0.0])
        cmd = st.step(q, [p for p in pairs if p.distance < L_max])
        log["t"].append(t[k])
        log["q"].append(q.copy())
        log["q_dot"].append(cmd.q_dot)
        log["ee"].append(robot.ee_pose().translation.copy())
        log["ee_ref"].append(pos[k])
        log["dist"].append(dist)
        log["beta"].append(cmd.beta)
        log["ok"].append(cmd.ok)
        q = cmd.q_target
    L = {k: np.asarray(v) for k, v in log.items()}
    L["_robot"] = robot
    L["_thresholds"] = (st.repulsion.L_min, L_max) if st.repulsion else (0.1, L_max)
    return L


def _report(L: dict, free: dict, out_dir: Path) -> int:
    robot = L.pop("_robot")
    L_min, L_max = L.pop("_thresholds")
    free.pop("_robot")
    free.pop("_thresholds")
    dt = float(L["t"][1] - L["t"][0])
    np.savez(out_dir / "log.npz", **L, q_without_obstacle=free["q"])
    lim = robot.limits
    ee_dev = np.linalg.norm(L["ee"] - L["ee_ref"], axis=1)
    metrics = {
        "ee_dev_max_m": float(ee_dev[int(0.5 / dt):].max()),
        "min_obstacle_dist_m": float(L["dist"].min()),
        "beta_min": float(L["beta"].min()),
        "qp_failures": int((~L["ok"]).sum()),
        "joint_limit_violations": int(np.sum((L["q"] < lim.q_min - 1e-9) |
                                             (L["q"] > lim.q_max + 1e-9))),
        "velocity_limit_violations": int(np.sum(np.abs(L["q_dot"]) > lim.v_max + 1e-6)),
        # after the obstacle has gone: S1/E1/W1 against the run without obstacle
        "posture_gap_end_rad": float(np.abs(L["q"][-1, robot.recovery_indices]
                                            - free["q"][-1, robot.recovery_indices]).max()),
        "posture_gap_max_rad": float(np.abs(L["q"][:, robot.recovery_indices]
                                            - free["q"][:, robot.recovery_indices]).max()),
    }
    (out_dir / "metrics.json").write_text(json.dumps(metrics, indent=2))
    figs = _figures({**L, "q_without_obstacle": free["q"]}, robot, out_dir, L_min=L_min,
                    L_max=L_max)
    print("wbc run: the paper's QP stack on Baxter (kinematic arm); an obstacle comes to the "
          "elbow at t = 4 s and leaves at 7 s")
    print(f"  {'EE deviation from its path (max, after 0.5 s)':48s} "
          f"{metrics['ee_dev_max_m'] * 1e3:8.3f} mm")
    print(f"  {'closest robot-obstacle distance':48s} "
          f"{metrics['min_obstacle_dist_m'] * 1e3:8.1f} mm")
    print(f"  {'smallest beta (0: full repulsion)':48s} {metrics['beta_min']:8.2f}")
    print(f"  {'S1/E1/W1 off the obstacle-free run: max, at end':48s} "
          f"{metrics['posture_gap_max_rad']:8.3f} / {metrics['posture_gap_end_rad']:.4f} rad")
    print(f"  {'QP failures / limit violations':48s} {metrics['qp_failures']:4d} / "
          f"{metrics['joint_limit_violations'] + metrics['velocity_limit_violations']}")
    print(f"  files: {out_dir / 'metrics.json'}, {out_dir / 'log.npz'}")
    for f in figs:
        print(f"         {f}")
    return 0


def _figures(L: dict, robot, out_dir: Path, L_min: float, L_max: float) -> list[Path]:
    from wbc.plotting import pyplot, save_figure

    plt = pyplot()
    t = L["t"]
    near = t[np.asarray(L["dist"]) < L_max]
    span = (near.min(), near.max()) if len(near) else None
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for i, name in enumerate(robot.joint_names):
        ln, = ax.plot(t, L["q"][:, i], label=name.replace("right_", "").upper(),
                      lw=2.2 if i in robot.recovery_indices else 1.0)
        if "q_without_obstacle" in L:
            ax.plot(t, L["q_without_obstacle"][:, i], ls=":", c=ln.get_color(), lw=1)
    if span:
        ax.axvspan(*span, color="0.85", label="obstacle within $L_{max}$")
    ax.set(xlabel="time (s)", ylabel="joint angle (rad)",
           title="Joint angles during obstacle avoidance (cf. Fig. A1); dotted: no obstacle")
    ax.legend(ncol=4, fontsize=8)
    ax.grid(alpha=0.3)
    f1 = save_figure(fig, out_dir / "joints.png", dpi=120)

    fig, axs = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    axs[0].plot(t, np.asarray(L["dist"]) * 100, label="closest distance L")
    axs[0].axhline(L_min * 100, ls="--", c="r", lw=1, label="$L_{min}$")
    axs[0].axhline(L_max * 100, ls="--", c="g", lw=1, label="$L_{max}$")
    axs[0].set(ylabel="distance (cm)", ylim=(0, 60))
    ax2 = axs[0].twinx()
    ax2.plot(t, L["beta"], c="k", lw=1, label=r"$\beta$")
    ax2.set(ylabel=r"$\beta$", ylim=(-0.05, 1.05))
    axs[0].legend(loc="lower left", fontsize=8)
    ee_dev = np.linalg.norm(L["ee"] - L["ee_ref"], axis=1) * 1e3
    axs[1].plot(t, ee_dev)
    axs[1].set(xlabel="time (s)", ylabel="EE deviation (mm)")
    for a in axs:
        a.grid(alpha=0.3)
        if span:
            a.axvspan(*span, color="0.9")
    f2 = save_figure(fig, out_dir / "distance_beta.png", dpi=120)
    return [f1, f2]
