"""From demonstrations to the fitted DMPs of a stage (Appendix B): fuse, then fit.

The demonstrations of a stage are fused by GMR (:mod:`wbc.learning.gmr_fusion`)
and each DMP is fitted on the fused mean with its exact derivatives; the nominal
duration ``tau`` is the mean duration of the demonstrations.

* **Carry**: ``x, y, z`` and the squeeze force ``f`` [N] (the paper's 4 DMPs),
  fused together; the force DMP (A11-A13) has its own gains ``N, M``.  The held
  orientation is the average of the demonstrations' (when they have one).
* **Move**: the EE position, and the orientation when every demonstration has
  quaternions: the orientations are written in the log-map chart about their
  average (:mod:`wbc.learning.orientation`), fused with the position, mapped back
  to quaternions and fitted by a 3-D DMP in the chart about the fused start.

:func:`learn_parts` returns what :class:`~wbc.learning.stage.StagePrimitive` is
built from (:class:`StageParts`); :meth:`StagePrimitive.learn
<wbc.learning.stage.StagePrimitive.learn>` and :func:`~wbc.learning.stage.learn_carry`
are the usual entry points.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from wbc.config.learning import LearnConfig, Scaling
from wbc.learning import orientation as so3
from wbc.learning.demos import Demonstration, as_demonstrations
from wbc.learning.dmp import DMP
from wbc.learning.force import ForceDMP
from wbc.learning.gmr_fusion import Fusion, fuse
from wbc.learning.stage_data import StageKind

#: largest rotation from the average orientation accepted in Move demonstrations
MAX_CHART_ANGLE = 0.9 * math.pi


def position_names(n: int) -> tuple[str, ...]:
    """Labels of an ``n``-D position: ``x, y, z`` (or ``x, y``), else ``p0, p1, ...``."""
    return ("x", "y", "z")[:n] if n <= 3 else tuple(f"p{i}" for i in range(n))


@dataclass
class StageParts:
    """The fitted pieces of a stage (the arguments of ``StagePrimitive(...)``)."""

    kind: StageKind
    position: DMP
    fusion: Fusion
    config: LearnConfig
    orientation: DMP | None = None
    start_orientation: NDArray[np.float64] | None = None
    goal_orientation: NDArray[np.float64] | None = None
    force: ForceDMP | None = None
    carry_orientation: NDArray[np.float64] | None = None
    chart_reference: NDArray[np.float64] | None = None


def learn_parts(kind: StageKind, demos: Sequence[Demonstration | Sequence[Any]],
                cfg: LearnConfig) -> StageParts:
    """Fuse ``demos`` by GMR and fit the DMPs of a ``kind`` stage on the fused mean.

    ``demos``: :class:`Demonstration` objects or tuples ``(t, position, quaternion,
    force)`` (validated like files).  Carry needs ``force``; Move learns orientation
    when every demo has quaternions.  Raises ``ValueError`` for inconsistent input.
    """
    demos = as_demonstrations(demos)
    if not demos:
        raise ValueError("need at least one demonstration")
    have_q = [d.quaternion is not None for d in demos]
    if kind == "carry":
        missing = [d.source or str(i) for i, d in enumerate(demos) if d.force is None]
        if missing:
            raise ValueError(f"a carry stage needs the force column; missing in {missing}")
    elif kind != "move":
        raise ValueError(f"kind must be 'move' or 'carry', got {kind!r}")
    if kind == "move" and any(have_q) and not all(have_q):
        raise ValueError("either every move demonstration has quaternions or none has")

    dims = {d.position.shape[1] for d in demos}
    if len(dims) != 1:
        raise ValueError(f"the demonstrations' positions differ in dimension: {sorted(dims)}")
    nd = dims.pop()
    pos_names = position_names(nd)
    fit = {"method": cfg.fit_method, "tail": cfg.tail, "tail_weight": cfg.tail_weight,
           "ridge": cfg.ridge, "a6_weight": cfg.a6_weight}

    def motion_dmp(names: Sequence[str], scaling: Scaling) -> DMP:
        return DMP(len(names), n_basis=cfg.n_basis, D=cfg.D, K=cfg.K,
                   alpha_phase=cfg.alpha_phase, alpha_goal=cfg.alpha_goal,
                   moving_goal=cfg.moving_goal, scaling=scaling,
                   amplitude_tol=cfg.amplitude_tol, overlap=cfg.overlap, names=names,
                   approximator=cfg.approximator, goal_response=cfg.goal_response)

    position = motion_dmp(pos_names, cfg.position_scaling)
    if kind == "carry":
        series = [(d.t, d.signals(with_force=True)) for d in demos]
        fusion = fuse(series, names=(*pos_names, "f"), config=cfg.fusion)
        mean, d1, d2 = fusion.derivatives()
        t = fusion.t
        position.fit(t, mean[:, :nd], d1[:, :nd], d2[:, :nd], **fit)
        force = ForceDMP(N=cfg.force_N, M=cfg.force_M, n_basis=cfg.n_basis,
                         alpha_phase=cfg.alpha_phase, alpha_goal=cfg.alpha_goal,
                         moving_goal=cfg.moving_goal, amplitude_tol=cfg.amplitude_tol,
                         overlap=cfg.overlap, approximator=cfg.approximator,
                         goal_response=cfg.goal_response)
        force.fit(t, mean[:, nd:], d1[:, nd:], d2[:, nd:], **fit)
        carry_q = None
        if all(have_q):
            carry_q = so3.mean(np.vstack([d.quaternion for d in demos]))  # type: ignore[misc]
        return StageParts("carry", position, fusion, cfg, force=force,
                          carry_orientation=carry_q)

    if not all(have_q):
        series = [(d.t, d.position) for d in demos]
        fusion = fuse(series, names=pos_names, config=cfg.fusion)
        mean, d1, d2 = fusion.derivatives()
        position.fit(fusion.t, mean, d1, d2, **fit)
        return StageParts("move", position, fusion, cfg)

    quats = [d.quaternion for d in demos]
    ref = so3.mean(np.vstack(quats))  # type: ignore[arg-type]
    ref_chart = so3.OrientationChart(ref)
    series = []
    for d in demos:
        r = ref_chart.to_chart(d.quaternion)
        worst = int(np.argmax(np.linalg.norm(r, axis=1)))
        if np.linalg.norm(r[worst]) > MAX_CHART_ANGLE:
            raise ValueError(f"{d.source or 'a demonstration'}: orientation at sample "
                             f"{worst} is {math.degrees(np.linalg.norm(r[worst])):.0f} deg "
                             "from the average; the log-map chart needs < 162 deg")
        series.append((d.t, np.column_stack([d.position, r])))
    fusion = fuse(series, names=(*pos_names, "rx", "ry", "rz"), config=cfg.fusion)
    mean, d1, d2 = fusion.derivatives()
    t = fusion.t
    position.fit(t, mean[:, :nd], d1[:, :nd], d2[:, :nd], **fit)
    q_path = ref_chart.from_chart(mean[:, nd:])
    start_q = q_path[0]
    r_start = so3.OrientationChart(start_q).to_chart(q_path)
    orientation = motion_dmp(("rx", "ry", "rz"), cfg.orientation_scaling)
    orientation.fit(t, r_start, **fit)
    return StageParts("move", position, fusion, cfg, orientation=orientation,
                      start_orientation=start_q, goal_orientation=q_path[-1],
                      chart_reference=ref)
