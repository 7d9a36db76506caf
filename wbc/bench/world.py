"""Bench section ``world``: real-time factor of the whole simulated world.

The default scenario (Baxter, box, partner, a moving obstacle; NOTES.md
section 5) with the depth camera rendering every frame at 30 Hz (each frame is
read, so each is rendered and noised), driven by a pre-computed joint
trajectory that carries the box (so the controller's own cost is not counted).
Prints the breakdown -- physics (``mj_step``), rendering, depth noise, the
world's Python services -- and returns them; ``realtime_factor`` is simulated
seconds per wall-clock second.  Target: at least 5.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from wbc.world.partner import min_jerk
from wbc.world.scenario import default_scenario_path, load_scenario

if TYPE_CHECKING:
    from wbc.world.scenario import Scenario
    from wbc.world.world import World


def carry_trajectory(world: World, dt: float, duration: float) -> tuple[np.ndarray, np.ndarray]:
    """Joint positions and velocities (rad, rad/s) every ``dt`` that move the EE
    along the scenario's carry (damped least squares on the controller's model,
    joint centring in the null space)."""
    rm, sc = world.robot_model, world.scenario
    q = world.q0.copy()
    rm.update(q)
    M0 = rm.ee_pose().copy()
    disp = np.asarray(sc.carry.displacement, float)
    lo, hi = rm.limits.q_min, rm.limits.q_max
    mid, half = (lo + hi) / 2, (hi - lo) / 2
    n = int(round(duration / dt))
    Q, V = np.empty((n, rm.nv)), np.empty((n, rm.nv))
    for k in range(n):
        t = (k + 1) * dt
        target = M0.translation + disp * min_jerk((t - sc.carry.start_time) / sc.carry.duration)
        rm.update(q)
        M = rm.ee_pose()
        e = np.r_[target - M.translation, pin.log3(M0.rotation @ M.rotation.T)]
        J = rm.frame_jacobian(rm.ee_frame_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        Jp = np.linalg.pinv(J)
        dq = Jp @ (e / dt) + (np.eye(rm.nv) - Jp @ J) @ (-(q - mid) / half ** 2)
        q = q + dq * dt
        Q[k], V[k] = q, dq
    return Q, V


def _run_world(sc: Scenario, dt: float, camera: bool) -> dict[str, float]:
    from wbc.world.world import World

    t0 = time.perf_counter()
    world = World(sc, camera=camera)
    build = time.perf_counter() - t0
    Q, V = carry_trajectory(world, dt, sc.duration)
    robot = world.robot
    if camera:                       # the first frame sets up the GL context: not timed
        robot.depth_frame()
        world.camera.render_time = world.camera.noise_time = 0.0
        world.camera.rendered = 0
    frames, last = 0, -1
    t0 = time.perf_counter()
    for k in range(len(Q)):
        robot.command(Q[k], V[k])
        robot.clock.sleep_until((k + 1) * dt)
        if camera:
            f = robot.depth_frame()
            if f is not None and f.seq != last:
                last, frames = f.seq, frames + 1
    wall = time.perf_counter() - t0
    cam = world.camera
    render = cam.render_time if cam else 0.0
    noise = cam.noise_time if cam else 0.0
    out = {
        "sim_s": sc.duration, "wall_s": wall, "realtime_factor": sc.duration / wall,
        "build_s": build, "physics_s": world.physics_time, "render_s": render,
        "noise_s": noise, "services_s": wall - world.physics_time - render - noise,
        "frames": frames, "render_ms_per_frame": 1e3 * render / max(cam.rendered, 1) if cam
        else 0.0, "noise_ms_per_frame": 1e3 * noise / max(cam.rendered, 1) if cam else 0.0,
        "dropped": bool(world.truth.events.first("drop")),
    }
    world.close()
    return out


def _render_ms(width: int, height: int, n: int) -> tuple[float, float]:
    """Median render and noise time (ms) of one frame at ``width`` x ``height``."""
    from wbc.world.world import World

    sc = load_scenario(default_scenario_path())
    sc.camera.width, sc.camera.height = width, height
    world = World(sc, camera=True)
    cam = world.camera
    world.forward()
    cam.true_depth(world.data)
    r, z = [], []
    for _ in range(n):
        t0 = time.perf_counter()
        depth = cam.true_depth(world.data)
        t1 = time.perf_counter()
        cam.noise.apply(depth, cam.rng)
        r.append(t1 - t0)
        z.append(time.perf_counter() - t1)
    world.close()
    return 1e3 * float(np.median(r)), 1e3 * float(np.median(z))


def run(quick: bool = False) -> dict[str, Any]:
    sc = load_scenario(default_scenario_path())
    if quick:
        sc.duration = 3.0
    dt = 0.01
    full = _run_world(sc, dt, camera=True)
    nocam = _run_world(sc, dt, camera=False)
    vga_r, vga_n = _render_ms(640, 480, 5 if quick else 20)
    out = {
        "realtime_factor": round(full["realtime_factor"], 2),
        "realtime_factor_no_camera": round(nocam["realtime_factor"], 2),
        "sim_s": full["sim_s"],
        "wall_s": round(full["wall_s"], 3),
        "physics_s": round(full["physics_s"], 3),
        "render_s": round(full["render_s"], 3),
        "noise_s": round(full["noise_s"], 3),
        "services_s": round(full["services_s"], 3),
        "frames": full["frames"],
        "qvga_render_ms": round(full["render_ms_per_frame"], 2),
        "qvga_noise_ms": round(full["noise_ms_per_frame"], 2),
        "vga_render_ms": round(vga_r, 2),
        "vga_noise_ms": round(vga_n, 2),
        "build_s": round(full["build_s"], 3),
        "box_dropped": full["dropped"],
        "timestep_s": sc.physics.timestep,
        "camera": f"{sc.camera.width}x{sc.camera.height} @ {sc.camera.rate:g} Hz",
    }
    w = full["wall_s"]
    print(f"world: {sc.name} scenario, {out['sim_s']:g} s simulated, camera {out['camera']}")
    print(f"  {'part':<26}{'wall s':>9}{'share':>8}")
    for name, key in (("physics (mj_step)", "physics_s"), ("depth rendering", "render_s"),
                      ("depth noise model", "noise_s"), ("services (partner, ...)",
                                                         "services_s")):
        print(f"  {name:<26}{out[key]:>9.3f}{100 * out[key] / w:>7.1f}%")
    print(f"  {'total':<26}{w:>9.3f}")
    print(f"  real-time factor: {out['realtime_factor']:.2f}x with the camera "
          f"(target >= 5), {out['realtime_factor_no_camera']:.2f}x without")
    print(f"  per frame: 320x240 render {out['qvga_render_ms']:.2f} ms + noise "
          f"{out['qvga_noise_ms']:.2f} ms; 640x480 render {out['vga_render_ms']:.2f} ms + "
          f"noise {out['vga_noise_ms']:.2f} ms")
    return out
