"""The cooperative carry with force control: Baxter and a simulated partner hold a
box between the pad and the partner's palms; the robot squeezes it with the
expected force while its hand follows the carry's path (a short run: the grasp
and the start of the lift).

Every 10 ms tick the ``CarryController`` (wbc.transport, docs/transport.md)
reads the joints and the F/T sensor (50 Hz), steps the stage primitive (the
path ``x_d`` and the expected squeeze ``F_d``), runs the admittance controller
on the squeeze axis, ``M Δx'' + D Δx' + K Δx = F - F_d`` (A14-A15), offsets
the pose target by ``Δx`` (``x^_d = x_d + Δx``, A17) and solves the carry's
stack (``tasks/carry.yaml``: the paper's (A16-A30) with a joint acceleration
limit) into joint targets for the servos (A30).

The stage here is the teacher's (:class:`wbc.transport.teach.TeacherStage`: a
minimum-jerk displacement and a squeeze profile above the slip threshold
``m g / (2 mu)``), so nothing has to be learned first; ``wbc run`` teaches,
learns (GMR + DMPs) and carries the whole way.  The world is MuJoCo, headless.

Run:  python examples/carry_with_force_control.py [--view] [--duration S]
Test: --duration 1.8
"""

from __future__ import annotations

import numpy as np
from _common import ROOT, check, parser, teacher_carry

from wbc.control.admittance import AdmittanceController
from wbc.transport.loop import CarryController
from wbc.world.box import slip_threshold
from wbc.world.scenario import load_scenario
from wbc.world.world import World


def main() -> None:
    args = parser(__doc__, steps=None, duration=(float, 2.5, "carry time, s (default 2.5)")
                  ).parse_args()
    sc = load_scenario(ROOT / "scenarios" / "default.yaml")
    sc.obstacles, sc.camera.enabled = [], False           # the carry alone
    world, view = World(sc, camera=False), None
    try:
        stack, stage, start = teacher_carry(world, sc)
        ctrl = CarryController(world.robot, stack, stage, {"start_time": sc.carry.start_time},
                               admittance=AdmittanceController())
        if args.view:                             # wbc's own live view (docs/viz.md)
            from wbc.viz import LiveView, Watch

            view = LiveView(stack.robot)
            print(f"live view at {view.url}")
            Watch([view], realtime=True).attach(ctrl, world)
        log = ctrl.run(args.duration).arrays()
        events = [e.kind for e in world.truth.events]
    finally:
        world.close()
        if view is not None:
            view.close()

    held = log["t"] > sc.carry.start_time        # squeezing, after the grasp ramp
    f_err = np.abs(log["f_raw"][held] - log["f_d"][held])
    lift = log["ee"][-1] - start
    print(f"expected squeeze {log['f_d'][-1]:.1f} N (slip threshold "
          f"{slip_threshold(sc.box.mass, sc.box.friction):.1f} N); the hand moved "
          f"{np.round(lift * 100, 1)} cm; world events: {sorted(set(events)) or 'none'}")
    check("squeeze error after the grasp, max", f_err.max(), "<", 2.0, "N")
    check("hand vs its target x_d + offset, max",
          np.linalg.norm(log["ee"][held] - log["x_d"][held] - log["offset"][held], axis=1).max(),
          "<", 5e-3, "m")
    check("box dropped or crushed", float(any(k in ("drop", "crush") for k in events)), "<=", 0)


if __name__ == "__main__":
    main()
