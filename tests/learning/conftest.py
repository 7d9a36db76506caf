"""Shared references for the learning tests: analytic trajectories and synthetic demos.

The suite runs with ``--import-mode=importlib``, so test files cannot import this
module: they get its helpers through the ``refs`` fixture.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from wbc.learning import Demonstration
from wbc.learning import orientation as so3


def min_jerk(u: np.ndarray) -> np.ndarray:
    """Minimum-jerk profile 0 -> 1 over u in [0, 1] (rest at both ends)."""
    return 10 * u**3 - 15 * u**4 + 6 * u**5


def curved_path(u: np.ndarray) -> np.ndarray:
    """A curved 3-D path [m], at rest at both ends: an arc in x-y with a lift in z."""
    m = min_jerk(u)
    return np.column_stack([
        0.55 + 0.30 * m,
        -0.20 + 0.25 * np.sin(np.pi * m) + 0.10 * m,
        0.10 + 0.15 * m - 0.05 * np.sin(2 * np.pi * m),
    ])


def carry_truth(u: np.ndarray) -> np.ndarray:
    """x, y, z [m] and squeeze force f [N] of a carry, at rest at both ends."""
    m = min_jerk(u)
    return np.column_stack([curved_path(u), 20.0 + 6.0 * np.sin(np.pi * m) ** 2])


def orientation_truth(u: np.ndarray) -> np.ndarray:
    """A smooth EE orientation path (scalar-last quaternions), ~50 deg about a tilted axis."""
    m = min_jerk(u)
    q0 = so3.normalize([0.0, 1.0, 0.0, 0.1])
    r = np.column_stack([0.3 * m, 0.15 * np.sin(np.pi * m), 0.8 * m])
    return so3.multiply(q0, so3.exp(r))


def noisy_demos(n_demos: int = 4, seed: int = 0, n_samples: int = 400,
                noise: tuple[float, float] = (0.003, 0.4), bump: tuple[float, float] = (0.004, 0.4),
                base_duration: float = 4.0) -> tuple[list[Demonstration], np.ndarray]:
    """Demos of :func:`carry_truth` of different lengths and durations, with sensor noise
    and a smooth per-demo deviation; returns them and their random durations."""
    rng = np.random.default_rng(seed)
    demos, durations = [], []
    for i in range(n_demos):
        duration = base_duration * (1.0 + 0.15 * rng.uniform(-1, 1))
        n = n_samples + 37 * i  # different lengths (and sampling rates)
        t = 1.5 + np.linspace(0.0, duration, n)  # any time origin
        u = (t - t[0]) / duration
        y = carry_truth(u)
        scale = np.array([noise[0]] * 3 + [noise[1]])
        y = y + rng.normal(size=y.shape) * scale
        dev = rng.normal(size=4) * np.array([bump[0]] * 3 + [bump[1]])
        y = y + np.outer(np.sin(np.pi * min_jerk(u)), dev)
        q = so3.make_continuous(orientation_truth(u))
        q = so3.normalize(so3.multiply(q, so3.exp(rng.normal(size=(n, 3)) * 0.005)))
        demos.append(Demonstration.from_arrays(t, y[:, :3], q, y[:, 3], source=f"demo{i}"))
        durations.append(duration)
    return demos, np.array(durations)


@pytest.fixture(scope="session")
def refs() -> SimpleNamespace:
    """The analytic references and the demo generator of this module."""
    return SimpleNamespace(min_jerk=min_jerk, curved_path=curved_path, carry_truth=carry_truth,
                           orientation_truth=orientation_truth, noisy_demos=noisy_demos)


@pytest.fixture(scope="session")
def demos4() -> list[Demonstration]:
    """Four noisy Carry demonstrations (with orientation), shared by several tests."""
    return noisy_demos()[0]
