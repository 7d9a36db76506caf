"""One figure per fault run (:mod:`wbc.transport.fault_runs`): the fault's signal,
its detection and the response, over time (s), units on every axis.

Every panel shades the fault's window (world truth: the ``fault`` /
``fault_end`` events), marks the controller's messages (dotted lines: what it
detected and when) and its stop (a red line, the stop reason in the title's
second line).  Where a run without the monitors is given (``bare``), it is
drawn in grey: what the fault does to the loop without them.
"""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np

from wbc.plotting import pyplot, save_figure


def _windows(run) -> list[tuple[float, float]]:
    starts: dict[int, float] = {}
    out = []
    for e in run.events:
        if e.kind == "fault":
            starts[e.detail["index"]] = e.time
        elif e.kind == "fault_end" and e.detail["index"] in starts:
            out.append((starts.pop(e.detail["index"]), e.time))
    end = run.log.t[-1] if run.log.t else 0.0
    out += [(a, end) for a in starts.values()]
    return out


def _marks(ax, run) -> None:
    for a, b in _windows(run):
        ax.axvspan(a, b, color="tab:orange", alpha=0.15, zorder=0)
    for m in run.log.messages:
        if m.startswith("t="):
            ax.axvline(float(m[2:m.index(":")]), c="0.4", lw=0.7, ls=":")
    if run.log.stopped:
        ax.axvline(run.log.t[-1], c="tab:red", lw=1.2)
    ax.grid(alpha=0.3)


def _speed(log) -> tuple[np.ndarray, np.ndarray]:
    t, ee = np.asarray(log.t), np.asarray(log.ee)
    if len(t) < 2:
        return t, np.zeros_like(t)
    return t[1:], np.linalg.norm(np.diff(ee, axis=0), axis=1) / np.diff(t)


def _samples(log) -> tuple[np.ndarray, np.ndarray]:
    ft, fr = np.asarray(log.f_t), np.asarray(log.f_raw)
    ok = np.isfinite(ft)
    t_s, first = np.unique(ft[ok], return_index=True)
    return t_s, fr[ok][first]


def _force_panel(ax, run, bare=None) -> None:
    L = run.log
    t_s, f_s = _samples(L)
    ax.plot(L.t, L.f_d, "g--", lw=1.0, label="expected $F_d$")
    ax.plot(t_s, f_s, ".", ms=3, c="tab:blue", label="F/T samples (raw)")
    ax.plot(L.t, L.f_meas, c="tab:purple", lw=1.0, label="filtered (admittance input)")
    if bare is not None:
        ax.plot(bare.log.t, bare.log.f_meas, c="0.6", lw=1.0, label="filtered, no monitors")
    lo, hi = np.nanpercentile(np.r_[L.f_d, L.f_meas, f_s], [0, 100])
    ax.set_ylim(min(lo, 0.0) - 5.0, hi + 10.0)
    ax.set_ylabel("squeeze (N)")
    ax.legend(fontsize=7, loc="upper left", ncol=2)


def _speed_panel(ax, run, bare=None) -> None:
    t, v = _speed(run.log)
    ax.plot(t, 1e3 * v, c="tab:blue", lw=1.0, label="EE speed")
    if bare is not None:
        tb, vb = _speed(bare.log)
        ax.plot(tb, 1e3 * vb, c="0.6", lw=1.0, label="EE speed, no monitors")
    ax.set_ylabel("EE speed (mm/s)")
    ax.legend(fontsize=7, loc="upper left")


def fault_figure(run, bare, path: str | Path, title: str = "") -> Path:
    """The figure of fault run ``run`` (and ``bare``, the same without the
    monitors, or None), written to ``path`` (PNG) under ``title``."""
    plt = pyplot()
    fig, axs = plt.subplots(3, 1, figsize=(8, 7.2), sharex=True)
    L, name = run.log, run.name
    t = np.asarray(L.t)
    ex = run.series
    if name in ("ft_stale", "ft_nan", "ft_spike"):
        _force_panel(axs[0], run, bare if name == "ft_spike" else None)
        ft = np.asarray(L.f_t)
        axs[1].plot(t, 1e3 * (t - ft), c="tab:blue", lw=1.0, label="age of the F/T sample held")
        axs[1].axhline(100, c="tab:orange", ls="--", lw=0.8, label="stale: hold (100 ms)")
        axs[1].axhline(500, c="tab:red", ls="--", lw=0.8, label="silent: stop (500 ms)")
        held = np.array([s != "ok" for s in L.force_status])
        axs[1].fill_between(t, 0, 600, where=held, color="tab:red", alpha=0.12, step="mid",
                            label="admittance not OK (offset held)")
        rej = ex["rejected"]
        axs[1].plot(t[rej], np.full(int(rej.sum()), 300.0), "x", c="tab:red", ms=5,
                    label="F/T gate rejecting (NaN / spike)")
        axs[1].set(ylabel="sample age (ms)", ylim=(0, 650))
        axs[1].legend(fontsize=7, loc="upper left")
        axs[2].plot(t, 1e3 * np.asarray(L.offset_n), c="tab:blue", lw=1.0,
                    label="admittance offset $\\Delta x$ (squeeze axis)")
        if bare is not None:
            axs[2].plot(bare.log.t, 1e3 * np.asarray(bare.log.offset_n), c="0.6", lw=1.0,
                        label="offset, no gate")
        axs[2].set_ylabel("offset (mm)")
        axs[2].legend(fontsize=7, loc="upper left")
    elif name == "camera_dropout":
        axs[0].plot(t, 1e3 * ex["frame_age"], c="tab:blue", lw=1.0, label="age of the depth frame")
        axs[0].axhline(100, c="tab:orange", ls="--", lw=0.8, label="stale (100 ms)")
        axs[0].axhline(500, c="tab:red", ls="--", lw=0.8, label="stop (500 ms)")
        axs[0].set(ylabel="frame age (ms)")
        axs[0].legend(fontsize=7, loc="upper left")
        axs[1].plot(t, ex["pace"], c="tab:green", lw=1.2, label="pace (speed scale)")
        axs[1].set(ylabel="pace (-)", ylim=(-0.05, 1.1))
        axs[1].legend(fontsize=7, loc="lower left")
        _speed_panel(axs[2], run)
    elif name == "partner_release":
        _force_panel(axs[0], run, bare)
        axs[0].plot(t, 0.3 * np.asarray(L.f_d), c="tab:red", ls=":", lw=1.0,
                    label="load lost below 0.3 $F_d$")
        axs[0].legend(fontsize=7, loc="upper right", ncol=2)
        axs[1].plot(t, 1e3 * np.asarray(L.offset_n), c="tab:blue", label="offset (monitors)")
        if bare is not None:
            axs[1].plot(bare.log.t, 1e3 * np.asarray(bare.log.offset_n), c="0.6",
                        label="offset, no monitors (the arm chases the lost box)")
        axs[1].set_ylabel("offset along the squeeze axis (mm)")
        axs[1].legend(fontsize=7, loc="upper left")
        _speed_panel(axs[2], run, bare)
    elif name == "obstacle_appear":
        d = np.asarray(L.min_dist)
        axs[0].plot(t, 1e3 * np.where(np.isfinite(d), d, np.nan), c="tab:blue",
                    label="closest obstacle distance")
        if bare is not None:
            db = np.asarray(bare.log.min_dist)
            axs[0].plot(bare.log.t, 1e3 * np.where(np.isfinite(db), db, np.nan), c="0.6",
                        label="distance, no monitors")
        axs[0].axhline(100, c="tab:orange", ls="--", lw=0.8, label="$L_{min}$ (100 mm)")
        axs[0].axhline(50, c="tab:red", ls="--", lw=0.8, label="held below 50 mm")
        axs[0].set_ylabel("distance (mm)")
        axs[0].legend(fontsize=7, loc="lower right")
        axs[1].plot(t, ex["pace"], c="tab:green", lw=1.2, label="pace")
        axs[1].plot(t, L.beta, c="tab:purple", lw=1.0, label="β (A29)")
        axs[1].set(ylabel="pace, β (-)", ylim=(-0.05, 1.1))
        axs[1].legend(fontsize=7, loc="lower right")
        dev = np.linalg.norm(np.asarray(L.ee) - np.asarray(L.x_d) - np.asarray(L.offset), axis=1)
        axs[2].plot(t, 1e3 * dev, c="tab:blue", label="EE deviation from its target")
        axs[2].set_ylabel("EE deviation (mm)")
        axs[2].legend(fontsize=7, loc="upper left")
    else:                                   # servo_stuck, servo_lag
        gap = ex["servo_gap"]
        names = [n.removeprefix("right_") for n in run.joint_names] or \
            [f"j{i}" for i in range(gap.shape[1])]
        for j in range(gap.shape[1]):
            axs[0].plot(t, 1e3 * gap[:, j], lw=1.0, label=names[j])
        axs[0].axhline(120, c="tab:red", ls="--", lw=0.8)
        axs[0].axhline(-120, c="tab:red", ls="--", lw=0.8, label="±120 mrad: hold")
        axs[0].set_ylabel("measured - command (mrad)")
        axs[0].legend(fontsize=7, ncol=4, loc="lower left")
        j = int(np.argmax(np.abs(gap).max(axis=0)))
        q, qc = np.asarray(L.q)[:, j], np.asarray(L.q_cmd)[:, j]
        axs[1].plot(t, q, c="tab:blue", label=f"{names[j]} measured")
        axs[1].plot(t, qc, c="tab:orange", ls="--", label=f"{names[j]} commanded")
        axs[1].set_ylabel("joint angle (rad)")
        axs[1].legend(fontsize=7, loc="upper left")
        _speed_panel(axs[2], run)
    axs[-1].set_xlabel("time (s)")
    for ax in axs:
        _marks(ax, run)
    why = L.stopped or "no stop (the run went on to its end)"
    fig.suptitle((title or name) + "\n" + textwrap.fill(f"stop: {why}", 110), fontsize=9)
    return save_figure(fig, path)
