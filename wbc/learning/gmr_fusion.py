"""Fusing several demonstrations by Gaussian Mixture Regression (paper, Appendix B).

A Gaussian mixture is fitted to the joint samples ``(u, signals)`` of all the
demonstrations of a stage, and regressed on ``u``: the mean ``E[signals | u]`` is the
trajectory the DMPs are fitted on, the covariance ``Cov[signals | u]`` says where the
demonstrations agreed (it is kept, saved with the model, and plotted).

Choices (see ``docs/learning.md``):

* **Time** is normalised per demonstration, ``u = (t - t_0) / T_i`` in [0, 1], and
  the fused trajectory gets the mean duration ``T = mean(T_i)``.  This removes the
  main difference between human demonstrations of one task (their overall speed).
  We do **not** align them further (no dynamic time warping): four demonstrations of
  one guided motion have similar timing, GMR averages what is left, and the spread
  that timing differences leave is honest information in the covariance.  A warp
  found on the positions would also shift the force samples relative to the
  motion (or, found jointly, mix N and m in its cost), and DTW's step-like warps put
  spurious accelerations into the DMP's fitting target.
* **Rest at both ends**: a stage starts and ends at rest (and so does its DMP), but
  GMR's local linear models carry a slope up to the ends of the data: on the
  bench's demonstrations the fused force started at 1.2 N/s although every
  demonstration started at rest, and a DMP starting from rest then lags or lurches.
  Each demonstration is therefore held at its first and last value over
  ``hold`` (5 %) of its duration before and after while fitting the mixture;
  the regression is evaluated on [0, 1] only.
* Each demonstration is resampled to the same number of points
  (``samples_per_demo``) uniformly in ``u``, so that a demonstration recorded at a
  higher rate or for longer does not weigh more, and so that EM runs on a few
  hundred points per demo instead of thousands (the mean is a smooth function of
  ``u``; the components are much wider than the sample spacing).
* Columns are standardised before EM (metres and newtons differ by orders of
  magnitude; ``reg_covar`` is then relative to each signal's spread) and the
  parameters are mapped back to SI units afterwards.
* **EM** is scikit-learn's ``GaussianMixture`` (the ``gmr`` library's own EM took
  seconds on 7000 samples), initialised deterministically by cutting ``u`` into
  ``K`` equal segments (each component starts on one time slice, so EM converges in
  a few iterations and the result does not depend on a random seed).  ``K`` is
  set in the config or chosen by BIC: candidates are tried in increasing order
  until ``bic_patience`` of them in a row fail to improve it, each screened with a
  loose EM tolerance (``bic_tol``; the ranking hardly changes) and the winner then
  refined to ``tol`` from where its screening stopped.
* **Regression** is done by ``gmr`` (``gmr.GMM.predict``) from those parameters.
  The conditional covariance and the derivatives ``d/du``, ``d²/du²`` of the mean
  (exact, used as the DMP's velocity and acceleration targets) are computed here in
  closed form, vectorised over ``u``.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from wbc.config.learning import FusionConfig
from wbc.learning._blas import single_thread_blas

__all__ = ["Fusion", "FusionConfig", "fuse"]

if TYPE_CHECKING:  # gmr imports scipy.stats (~0.4 s): imported where used
    from gmr import GMM


@dataclass
class Fusion:
    """The fused trajectory of several demonstrations, as GMR over normalised time ``u``.

    ``mean`` has shape ``(len(u), n_signals)`` and ``cov`` ``(len(u), n, n)`` in the
    signals' SI units; the time in seconds is ``t = u * duration``.
    """

    names: tuple[str, ...]
    u: NDArray[np.float64]
    mean: NDArray[np.float64]
    cov: NDArray[np.float64]
    duration: float
    durations: tuple[float, ...]
    gmm: GMM
    bic: dict[int, float] = field(default_factory=dict)
    #: fraction of the duration over which the mean is blended onto ``anchor_start`` and
    #: ``anchor_goal`` at rest (0: GMR's mean as it is); see :meth:`end_correction`
    anchor: float = 0.0
    anchor_start: NDArray[np.float64] | None = None
    anchor_goal: NDArray[np.float64] | None = None

    def end_correction(self, u: ArrayLike) -> tuple[NDArray[np.float64], ...]:
        """What the anchoring adds to GMR's mean and its ``u``-derivatives at ``u``.

        GMR's mean does not pass through the demonstrations' mean start and goal: its
        local linear models carry slopes to the ends, and on demonstrations from
        several start regions (multi-modal) the mixture blends them (3-8 mm off on
        handwriting).  Over ``w = anchor`` at each end a quintic Hermite blend adds the
        difference in value and slope, ``dp H0(x) + dv w H1(x)`` (``x = u / w``, mirrored
        at the end), so the mean starts at ``anchor_start`` and ends at ``anchor_goal``
        with zero velocity, its curvature there unchanged, and stays C2 at ``x = 1``.
        """
        u = np.atleast_1d(np.asarray(u, dtype=float))
        n = len(self.names)
        c, c1, c2 = (np.zeros((u.size, n)) for _ in range(3))
        w = self.anchor
        if w <= 0.0 or self.anchor_start is None or self.anchor_goal is None:
            return c, c1, c2
        m, _, d1, _ = _regress(self.gmm, np.array([0.0, 1.0]))
        for x, sign, dp, dv in (((u / w), 1.0, self.anchor_start - m[0], -d1[0]),
                                ((1.0 - u) / w, -1.0, self.anchor_goal - m[1], -d1[1])):
            inside = x < 1.0
            xi = x[inside]
            h0, h1, g0, g1, e0, e1 = _quintic(xi)
            c[inside] += np.outer(h0, dp) + sign * w * np.outer(h1, dv)
            c1[inside] += sign * np.outer(g0, dp) / w + np.outer(g1, dv)
            c2[inside] += np.outer(e0, dp) / w**2 + sign * np.outer(e1, dv) / w
        return c, c1, c2

    @property
    def n_components(self) -> int:
        return int(self.gmm.n_components)

    @property
    def t(self) -> NDArray[np.float64]:
        """Time of the fused samples [s], ``u * duration``."""
        return self.u * self.duration

    @property
    def std(self) -> NDArray[np.float64]:
        """Standard deviation of each signal along ``u`` (square root of ``cov``'s diagonal)."""
        return np.sqrt(np.maximum(np.einsum("nii->ni", self.cov), 0.0))

    def predict(self, u: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """GMR mean (by ``gmr``) and covariance at normalised times ``u``."""
        u = np.atleast_1d(np.asarray(u, dtype=float))
        mean = self.gmm.predict(np.array([0]), u[:, None])
        _, cov, _, _ = _regress(self.gmm, u)
        if self.anchor > 0.0:
            mean = mean + self.end_correction(u)[0]
        return mean, cov

    def derivatives(self, u: ArrayLike | None = None
                    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Mean and its exact first and second derivatives **in seconds**, at ``u``."""
        u = self.u if u is None else np.atleast_1d(np.asarray(u, dtype=float))
        mean, _, d1, d2 = _regress(self.gmm, u)
        if self.anchor > 0.0:
            c, c1, c2 = self.end_correction(u)
            mean, d1, d2 = mean + c, d1 + c1, d2 + c2
        return mean, d1 / self.duration, d2 / self.duration**2

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON form: the mixture's parameters (the curves are recomputed on load)."""
        return {
            "names": list(self.names), "n_out": int(self.u.size), "duration": self.duration,
            "durations": list(self.durations), "priors": self.gmm.priors.tolist(),
            "means": self.gmm.means.tolist(), "covariances": self.gmm.covariances.tolist(),
            "bic": {str(k): v for k, v in self.bic.items()}, "anchor": self.anchor,
            "anchor_start": None if self.anchor_start is None else self.anchor_start.tolist(),
            "anchor_goal": None if self.anchor_goal is None else self.anchor_goal.tolist(),
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Fusion:
        priors = np.asarray(data["priors"], dtype=float)
        means = np.asarray(data["means"], dtype=float)
        covs = np.asarray(data["covariances"], dtype=float)
        names = tuple(str(n) for n in data["names"])
        from gmr import GMM

        k, d = priors.size, len(names) + 1
        if means.shape != (k, d) or covs.shape != (k, d, d):
            raise ValueError(f"mixture of {k} components over {d} columns has means "
                             f"{means.shape} and covariances {covs.shape}")
        gmm = GMM(n_components=k, priors=priors, means=means, covariances=covs)
        u = np.linspace(0.0, 1.0, int(data["n_out"]))
        mean, cov, _, _ = _regress(gmm, u)
        ends = [None if data.get(key) is None else np.asarray(data[key], dtype=float)
                for key in ("anchor_start", "anchor_goal")]
        for e in ends:
            if e is not None and e.shape != (d - 1,):
                raise ValueError(f"the anchors must have {d - 1} entries, got {e.shape}")
        out = cls(names=names, u=u, mean=mean, cov=cov, duration=float(data["duration"]),
                  durations=tuple(float(x) for x in data["durations"]), gmm=gmm,
                  bic={int(k): float(v) for k, v in data.get("bic", {}).items()},
                  anchor=float(data.get("anchor", 0.0)), anchor_start=ends[0],
                  anchor_goal=ends[1])
        if out.anchor > 0.0:
            out.mean = out.mean + out.end_correction(u)[0]
        return out

    def plot(self, path: str | Path | None = None,
             demos: Sequence[tuple[ArrayLike, ArrayLike]] | None = None,
             units: Sequence[str] | None = None, title: str | None = None) -> Any:
        """Plot each signal's mean with a ±2σ band, the demonstrations as grey dots.

        Mirrors the paper's Fig. B2.  ``demos`` are the ``(t, signals)`` pairs that were
        fused (drawn on the fused time axis).  Returns the matplotlib figure and writes
        it to ``path`` (PNG) if given.
        """
        import matplotlib

        if path is not None:
            matplotlib.use("Agg", force=False)
        import matplotlib.pyplot as plt

        n = len(self.names)
        fig, axes = plt.subplots(n, 1, figsize=(7.0, 1.9 * n + 0.6), sharex=True,
                                 squeeze=False)
        t, std = self.t, self.std
        for i, ax in enumerate(axes[:, 0]):
            for td, yd in demos or ():
                td = np.asarray(td, dtype=float)
                yd = np.asarray(yd, dtype=float).reshape(len(td), -1)
                uu = (td - td[0]) / (td[-1] - td[0])
                ax.plot(uu * self.duration, yd[:, i], ".", color="0.6", ms=1.5, zorder=1)
            ax.fill_between(t, self.mean[:, i] - 2 * std[:, i], self.mean[:, i] + 2 * std[:, i],
                            color="tab:green", alpha=0.25, lw=0, label="±2σ", zorder=2)
            ax.plot(t, self.mean[:, i], color="tab:green", lw=1.8, label="GMR mean", zorder=3)
            unit = f" [{units[i]}]" if units else ""
            ax.set_ylabel(f"{self.names[i]}{unit}")
            ax.grid(alpha=0.3)
        axes[0, 0].legend(loc="best", fontsize=8)
        axes[-1, 0].set_xlabel("t [s] (normalised time × mean duration)")
        fig.suptitle(title or f"GMR over {len(self.durations)} demonstrations "
                     f"({self.n_components} components)")
        if path is None:
            fig.tight_layout()
        else:
            from wbc.plotting import save_figure

            Path(path).parent.mkdir(parents=True, exist_ok=True)
            save_figure(fig, path, dpi=120)
        return fig


def _regress(gmm: GMM, u: NDArray[np.float64]) -> tuple[NDArray[np.float64], ...]:
    """GMR on column 0: mean, covariance and the mean's first two ``u``-derivatives.

    For component ``k``: ``mu_k(u) = m_o + beta_k (u - m_u)``, ``beta_k = S_ou / S_uu``,
    ``C_k = S_oo - S_ou S_uo / S_uu``, weight ``h_k(u) ∝ pi_k N(u; m_u, S_uu)``;
    ``E = sum h_k mu_k``, ``Cov = sum h_k (C_k + (mu_k - E)(mu_k - E)^T)``.
    With ``g_k = -(u - m_u)/S_uu``: ``h_k' = h_k (g_k - sum_j h_j g_j)``,
    ``E' = sum h_k' mu_k + h_k beta_k``, ``E'' = sum h_k'' mu_k + 2 h_k' beta_k``.
    """
    pri = np.asarray(gmm.priors, dtype=float)
    means = np.asarray(gmm.means, dtype=float)
    covs = np.asarray(gmm.covariances, dtype=float)
    mu_u, var_u = means[:, 0], covs[:, 0, 0]
    mu_o = means[:, 1:]
    c_ou = covs[:, 1:, 0]
    beta = c_ou / var_u[:, None]  # (K, d)
    cond = covs[:, 1:, 1:] - np.einsum("ki,kj->kij", c_ou, c_ou) / var_u[:, None, None]
    du = u[:, None] - mu_u  # (n, K)
    logp = np.log(np.maximum(pri, 1e-300)) - 0.5 * np.log(2 * math.pi * var_u) \
        - 0.5 * du**2 / var_u
    logp -= logp.max(axis=1, keepdims=True)
    h = np.exp(logp)
    h /= h.sum(axis=1, keepdims=True)  # (n, K)
    mu = mu_o[None] + du[:, :, None] * beta[None]  # (n, K, d)
    mean = np.einsum("nk,nkd->nd", h, mu)
    dev = mu - mean[:, None, :]
    cov = np.einsum("nk,kij->nij", h, cond) + np.einsum("nk,nki,nkj->nij", h, dev, dev)
    g = -du / var_u
    gbar = np.sum(h * g, axis=1, keepdims=True)
    h1 = h * (g - gbar)
    gp = -1.0 / var_u
    gbar1 = np.sum(h1 * g + h * gp, axis=1, keepdims=True)
    h2 = h1 * (g - gbar) + h * (gp - gbar1)
    d1 = np.einsum("nk,nkd->nd", h1, mu) + h @ beta
    d2 = np.einsum("nk,nkd->nd", h2, mu) + 2.0 * (h1 @ beta)
    return mean, cov, d1, d2


def _segment_init(x: NDArray[np.float64], k: int, reg: float
                  ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Initial weights, means and precisions: ``k`` equal slices of column 0 (time)."""
    edges = np.linspace(x[:, 0].min(), x[:, 0].max(), k + 1)
    idx = np.clip(np.searchsorted(edges, x[:, 0], side="right") - 1, 0, k - 1)
    counts = np.bincount(idx, minlength=k).astype(float)
    empty = counts < 2  # degenerate slice: fall back to the whole set
    onehot = np.zeros((x.shape[0], k))
    onehot[np.arange(x.shape[0]), idx] = 1.0
    onehot[:, empty] = 1.0
    counts = onehot.sum(axis=0)
    means = onehot.T @ x / counts[:, None]
    dev = x[:, None, :] - means[None]  # (n, k, d)
    covs = np.einsum("nk,nki,nkj->kij", onehot, dev, dev) / np.maximum(counts - 1.0, 1.0)[
        :, None, None]
    d = x.shape[1]
    covs += (reg * np.eye(d) + 1e-3 * np.diag(np.var(x, axis=0)))[None]
    return counts / counts.sum(), means, np.linalg.inv(covs)


def fuse(demos: Sequence[tuple[ArrayLike, ArrayLike]], names: Sequence[str] | None = None,
         config: FusionConfig | None = None) -> Fusion:
    """Fuse demonstrations ``[(t_i, Y_i), ...]`` (``t_i`` in s, ``Y_i`` of shape
    ``(len(t_i), d)``) into one trajectory by GMR over normalised time.

    Demonstrations may differ in length, sampling rate and duration.  Raises
    ``ValueError`` for inconsistent input (files are validated earlier, by
    :mod:`wbc.learning.demos`).  BLAS runs single-threaded (see
    :mod:`wbc.learning._blas`).
    """
    with single_thread_blas():
        return _fuse(demos, names, config or FusionConfig())


def _fuse(demos: Sequence[tuple[ArrayLike, ArrayLike]], names: Sequence[str] | None,
          cfg: FusionConfig) -> Fusion:
    from gmr import GMM
    from sklearn.mixture import GaussianMixture

    if len(demos) < 1:
        raise ValueError("need at least one demonstration")
    ts, ys, durations = [], [], []
    n_sig = None
    for i, (t, y) in enumerate(demos):
        t = np.asarray(t, dtype=float).ravel()
        y = np.asarray(y, dtype=float)
        y = y.reshape(len(t), -1) if y.ndim == 1 else y
        if y.shape[0] != t.size or t.size < 2:
            raise ValueError(f"demonstration {i}: {t.size} times but {y.shape[0]} samples")
        if n_sig is None:
            n_sig = y.shape[1]
        elif y.shape[1] != n_sig:
            raise ValueError(f"demonstration {i} has {y.shape[1]} signals, expected {n_sig}")
        if np.any(np.diff(t) <= 0.0):
            raise ValueError(f"demonstration {i}: time must be strictly increasing")
        ts.append(t)
        ys.append(y)
        durations.append(float(t[-1] - t[0]))
    assert n_sig is not None
    names = tuple(names) if names is not None else tuple(f"y{i}" for i in range(n_sig))
    if len(names) != n_sig:
        raise ValueError(f"{len(names)} names for {n_sig} signals")

    rows = []
    for t, y, dur in zip(ts, ys, durations, strict=True):
        u = (t - t[0]) / dur
        if cfg.samples_per_demo is not None or cfg.hold > 0.0:
            # uniform in u; np.interp holds the end values over the padding
            n_pts = cfg.samples_per_demo or t.size
            uu = np.linspace(-cfg.hold, 1.0 + cfg.hold,
                             int(round(n_pts * (1.0 + 2.0 * cfg.hold))))
            yy = np.column_stack([np.interp(uu, u, y[:, j]) for j in range(n_sig)])
            u, y = uu, yy
        rows.append(np.column_stack([u, y]))
    data = np.vstack(rows)
    centre = data.mean(axis=0)
    scale = data.std(axis=0)
    scale[scale <= 1e-12 * np.maximum(np.abs(centre), 1.0)] = 1.0
    z = (data - centre) / scale

    if cfg.n_components == "bic":
        candidates = [k for k in cfg.bic_candidates if k <= max(1, len(z) // (4 * z.shape[1]))]
        candidates = candidates or [min(cfg.bic_candidates)]
    else:
        candidates = [int(cfg.n_components)]
    screening = len(candidates) > 1
    best, best_bic, bics, misses = None, math.inf, {}, 0
    for k in candidates:
        if misses >= cfg.bic_patience:
            break
        w0, m0, p0 = _segment_init(z, k, cfg.reg_covar)
        gm = GaussianMixture(n_components=k, covariance_type="full", reg_covar=cfg.reg_covar,
                             max_iter=cfg.max_iter, tol=cfg.bic_tol if screening else cfg.tol,
                             weights_init=w0, means_init=m0, precisions_init=p0,
                             # all three given: skip the k-means that "kmeans" would run
                             init_params="random_from_data", random_state=0)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # ConvergenceWarning: still a usable mixture
            gm.fit(z)
        bic = float(gm.bic(z)) if screening else float("nan")
        bics[k] = bic
        if best is None or bic < best_bic:
            best, best_bic, misses = gm, bic, 0
        else:
            misses += 1
    assert best is not None
    if screening and cfg.tol < cfg.bic_tol:  # refine the winner from where screening stopped
        best.set_params(tol=cfg.tol, warm_start=True)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            best.fit(z)
    means = best.means_ * scale + centre
    covs = best.covariances_ * np.outer(scale, scale)[None]
    gmm = GMM(n_components=best.n_components, priors=best.weights_.copy(), means=means,
              covariances=covs)

    n_out = cfg.n_out or int(np.clip(np.median([t.size for t in ts]), 100, 5000))
    u_out = np.linspace(0.0, 1.0, n_out)
    mean = gmm.predict(np.array([0]), u_out[:, None])
    _, cov, _, _ = _regress(gmm, u_out)
    fusion = Fusion(names=names, u=u_out, mean=mean, cov=cov,
                    duration=float(np.mean(durations)), durations=tuple(durations), gmm=gmm,
                    bic=bics if len(candidates) > 1 else {})
    if cfg.anchor > 0.0:
        fusion.anchor = float(cfg.anchor)
        fusion.anchor_start = np.mean([_end_value(t, y, 0) for t, y in zip(ts, ys, strict=True)],
                                      axis=0)
        fusion.anchor_goal = np.mean([_end_value(t, y, -1) for t, y in zip(ts, ys, strict=True)],
                                     axis=0)
        fusion.mean = fusion.mean + fusion.end_correction(u_out)[0]
    return fusion


#: fraction of a demonstration whose samples estimate its start (or goal) value
END_WINDOW = 0.02


def _end_value(t: NDArray[np.float64], y: NDArray[np.float64], end: int) -> NDArray[np.float64]:
    """A demonstration's value at its start (``end = 0``) or goal (``-1``): a least-squares
    line over its first (last) 2 % of duration, evaluated at the end (it averages sensor
    noise; the end sample itself when the window holds fewer than 3 samples)."""
    u = (t - t[0]) / (t[-1] - t[0])
    sel = u <= END_WINDOW if end == 0 else u >= 1.0 - END_WINDOW
    if sel.sum() < 3:
        return y[end].copy()
    a = np.column_stack([np.ones(int(sel.sum())), u[sel] - u[end]])
    coef, *_ = np.linalg.lstsq(a, y[sel], rcond=None)
    return coef[0]


def _quintic(x: NDArray[np.float64]) -> tuple[NDArray[np.float64], ...]:
    """Quintic Hermite basis on [0, 1]: ``H0`` (value 1 at 0) and ``H1`` (slope 1 at 0),
    both 0 with zero slope and curvature at 1, and their first two derivatives."""
    x2, x3 = x * x, x * x * x
    return (1 - 10 * x3 + 15 * x3 * x - 6 * x3 * x2, x - 6 * x3 + 8 * x3 * x - 3 * x3 * x2,
            -30 * x2 + 60 * x3 - 30 * x3 * x, 1 - 18 * x2 + 32 * x3 - 15 * x3 * x,
            -60 * x + 180 * x2 - 120 * x3, -36 * x + 96 * x2 - 60 * x3)
