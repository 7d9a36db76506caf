"""GMR over several demonstrations (Appendix B) with gmr + scikit-learn's EM."""

from __future__ import annotations

import numpy as np
import pytest

from wbc.learning import Fusion, FusionConfig, fuse


def _series(demos, with_force: bool = True):
    return [(d.t, d.signals(with_force)) for d in demos]


def _rel_rms(err: np.ndarray, rng: np.ndarray) -> np.ndarray:
    return np.sqrt(np.mean((err / rng) ** 2, axis=0))


def test_gmr_over_four_noisy_demos_beats_every_single_demo(refs) -> None:
    demos, durations = refs.noisy_demos(seed=4)
    fusion = fuse(_series(demos), names="xyzf", config=FusionConfig(n_components=10))
    truth = refs.carry_truth(fusion.u)
    rng = np.ptp(truth, axis=0)
    err_gmr = _rel_rms(fusion.mean - truth, rng)
    err_demos = np.array([_rel_rms(d.signals() - refs.carry_truth((d.t - d.t[0]) / d.duration),
                                   rng) for d in demos])
    assert np.all(err_gmr < err_demos.min(axis=0)), (err_gmr, err_demos)
    assert err_gmr.mean() < 0.6 * err_demos.min(axis=0).mean()
    assert fusion.duration == pytest.approx(durations.mean())
    assert fusion.durations == pytest.approx(tuple(durations))


def test_mean_is_gmrs_and_covariance_matches_gmrs_conditional(demos4) -> None:
    fusion = fuse(_series(demos4), names="xyzf", config=FusionConfig(n_components=6, anchor=0.0))
    u = np.array([0.0, 0.13, 0.5, 0.77, 1.0])
    mean, cov = fusion.predict(u)
    np.testing.assert_allclose(mean, fusion.gmm.predict(np.array([0]), u[:, None]), atol=1e-12)
    for i, ui in enumerate(u):
        mvn = fusion.gmm.condition(np.array([0]), np.array([ui])).to_mvn()
        np.testing.assert_allclose(mean[i], mvn.mean, atol=1e-10)
        np.testing.assert_allclose(cov[i], mvn.covariance, atol=1e-10, rtol=1e-8)
    assert np.all(np.linalg.eigvalsh(fusion.cov) > 0.0)


def test_exact_derivatives_of_the_mean(demos4) -> None:
    fusion = fuse(_series(demos4), names="xyzf", config=FusionConfig(n_components=6))
    u = np.linspace(0.0, 1.0, 20001)
    mean, d1, d2 = fusion.derivatives(u)
    t = u * fusion.duration
    num1 = np.gradient(mean, t, axis=0, edge_order=2)
    num2 = np.gradient(d1, t, axis=0, edge_order=2)
    np.testing.assert_allclose(d1[5:-5], num1[5:-5], atol=1e-5 * np.abs(d1).max())
    np.testing.assert_allclose(d2[5:-5], num2[5:-5], atol=1e-4 * np.abs(d2).max())


def test_covariance_shows_where_the_demos_agreed(refs) -> None:
    """Demos that agree at both ends and spread in the middle: so does the GMR's std.

    (The conditional covariance also holds what a component's local linear model misses
    of a curved mean; a straight mean path keeps that part small here.)
    """
    rng = np.random.default_rng(7)
    series = []
    for c in (-0.12, -0.03, 0.05, 0.1):
        t = np.linspace(0.0, 3.0, 300)
        u = t / 3.0
        y = 0.5 * u + c * np.sin(np.pi * u) + rng.normal(size=300) * 0.002
        series.append((t, y[:, None]))
    fusion = fuse(series, names=["y"], config=FusionConfig(n_components=6))
    std = fusion.std[:, 0]
    mid = std[np.abs(fusion.u - 0.5) < 0.1].mean()
    ends = np.r_[std[fusion.u < 0.05], std[fusion.u > 0.95]].mean()
    assert mid > 4.0 * ends


def test_bic_chooses_among_the_candidates(demos4) -> None:
    cfg = FusionConfig(bic_candidates=(2, 3, 4, 5, 6, 7, 8, 9, 10), bic_patience=2)
    fusion = fuse(_series(demos4), names="xyzf", config=cfg)
    assert fusion.bic, "the BIC of each tried candidate is recorded"
    assert fusion.n_components == min(fusion.bic, key=fusion.bic.get)
    assert fusion.n_components > 2
    tried = sorted(fusion.bic)
    assert tried == list(range(2, tried[-1] + 1))  # in order, stopped by the patience rule
    fixed = fuse(_series(demos4), names="xyzf", config=FusionConfig(n_components=5))
    assert fixed.n_components == 5 and fixed.bic == {}


def test_time_normalisation_removes_speed_and_time_origin(demos4) -> None:
    """A demonstration replayed three times slower from another time origin adds nothing:
    after normalising time the two fuse exactly like the first one alone."""
    d = demos4[0]
    slow = (5.0 + 3.0 * (d.t - d.t[0]), d.signals())
    cfg = FusionConfig(n_components=6, n_out=300)
    both = fuse([(d.t, d.signals()), slow], names="xyzf", config=cfg)
    alone = fuse([(d.t, d.signals())], names="xyzf", config=cfg)
    assert both.duration == pytest.approx(2.0 * d.duration)
    # equal up to where EM stops (tol 1e-3 on the mean log-likelihood per sample)
    rng = np.ptp(alone.mean, axis=0)
    assert np.all(np.abs(both.mean - alone.mean).max(axis=0) < 2e-3 * rng)


def test_roundtrip_and_plot(tmp_path, demos4) -> None:
    fusion = fuse(_series(demos4), names="xyzf", config=FusionConfig(n_components=5))
    back = Fusion.from_dict(fusion.to_dict())
    np.testing.assert_allclose(back.mean, fusion.mean, atol=1e-12)
    np.testing.assert_allclose(back.cov, fusion.cov, atol=1e-12)
    png = tmp_path / "fusion.png"
    fusion.plot(png, demos=_series(demos4), units=["m", "m", "m", "N"])
    assert png.stat().st_size > 10_000
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_fuse_rejects_inconsistent_input(demos4) -> None:
    series = _series(demos4)
    with pytest.raises(ValueError, match="signals"):
        fuse([series[0], (series[1][0], series[1][1][:, :3])])
    with pytest.raises(ValueError, match="names"):
        fuse(series, names=["x"])
    with pytest.raises(ValueError, match="at least one"):
        fuse([])
    with pytest.raises(ValueError):
        FusionConfig(n_components=0)


def _multimodal(seed: int = 8) -> list[tuple[np.ndarray, np.ndarray]]:
    """Seven 2-D handwriting demos [mm] from two start regions 30-50 mm apart."""
    from wbc.bench.learning import handwriting_demos

    return handwriting_demos(seed, multimodal=True)


def test_anchored_mean_starts_and_ends_on_the_demos_mean_even_multimodal() -> None:
    """Issue 18: the fused mean starts and ends within 0.1 % of the range of the demos'
    mean start and goal (GMR alone: 3-8 mm off on multi-modal handwriting), at rest,
    with K still chosen by BIC; elsewhere it is GMR's mean."""
    demos = _multimodal()
    starts = np.mean([y[0] for _, y in demos], axis=0)
    goals = np.mean([y[-1] for _, y in demos], axis=0)
    rng = np.ptp(np.vstack([y for _, y in demos]), axis=0).max()
    assert np.ptp([y[0] for _, y in demos], axis=0).max() > 25.0  # two start regions
    fused = fuse(demos)  # the defaults: BIC, anchor 0.1
    plain = fuse(demos, config=FusionConfig(anchor=0.0))
    assert fused.bic and fused.n_components == min(fused.bic, key=fused.bic.get)
    assert np.linalg.norm(plain.mean[0] - starts) > 1e-3 * rng  # the problem is real
    assert np.linalg.norm(fused.mean[0] - starts) < 1e-3 * rng
    assert np.linalg.norm(fused.mean[-1] - goals) < 1e-3 * rng
    mean, d1, d2 = fused.derivatives(np.array([0.0, 0.5, 1.0]))
    np.testing.assert_allclose(d1[[0, 2]], 0.0, atol=1e-9)  # at rest at both ends
    np.testing.assert_allclose(mean[1], plain.derivatives(np.array([0.5]))[0][0], atol=1e-9)
    # exact derivatives through the blend (finite differences)
    u = np.linspace(0.0, 1.0, 20001)
    m, v, a = fused.derivatives(u)
    tt = u * fused.duration
    np.testing.assert_allclose(v[3:-3], np.gradient(m, tt, axis=0)[3:-3],
                               atol=1e-5 * np.abs(v).max())
    np.testing.assert_allclose(a[3:-3], np.gradient(v, tt, axis=0)[3:-3],
                               atol=2e-3 * np.abs(a).max())
    back = Fusion.from_dict(fused.to_dict())
    np.testing.assert_allclose(back.mean, fused.mean, atol=1e-12)
