"""The partner's noise processes: postural drift, force noise and tremor.

The person of :mod:`wbc.world.partner` is not a clean servo: their hands drift
(:class:`SlowDrift`), their squeeze carries signal-dependent low-frequency
noise (:class:`OU`; Harris & Wolpert 1998; Slifkin & Newell 1999) and a
physiological tremor of 8-12 Hz (:class:`Tremor`; Elble & Koller 1990; McAuley
& Marsden 2000).  Each process is sampled exactly every ``dt`` (s) from its own
numpy ``Generator``, in blocks of draws (:class:`Normals`), so a seeded person
is reproduced to the last digit.  docs/world.md section 6.
"""

from __future__ import annotations

import math

import numpy as np


class Normals:
    """Standard normal draws, generated in blocks (one RNG call per 1024 steps)."""

    def __init__(self, rng: np.random.Generator, dim: int, block: int = 1024) -> None:
        self.rng, self.dim, self.block = rng, dim, block
        self._buf = rng.standard_normal((block, dim))
        self._i = 0

    def next(self) -> np.ndarray:
        if self._i >= self.block:
            self._buf = self.rng.standard_normal((self.block, self.dim))
            self._i = 0
        self._i += 1
        return self._buf[self._i - 1]


class OU:
    """Ornstein-Uhlenbeck process of stationary std ``sigma`` and time constant
    ``tau``, sampled exactly every ``dt``."""

    def __init__(self, sigma: float, tau: float, dt: float, rng: np.random.Generator,
                 dim: int = 1) -> None:
        self.a = math.exp(-dt / tau) if tau > 0 else 0.0
        self.b = sigma * math.sqrt(1.0 - self.a * self.a)
        self.x = np.zeros(dim)
        self._n = Normals(rng, dim)

    def step(self) -> np.ndarray:
        if self.b > 0.0:
            self.x = self.a * self.x + self.b * self._n.next()
        return self.x


class SlowDrift:
    """Slow postural drift: an Ornstein-Uhlenbeck process (``sigma``, ``tau``)
    through a first-order lag of time constant ``smoothing`` (s), rescaled by
    ``sqrt((tau + smoothing) / tau)`` so that its stationary standard deviation
    stays ``sigma``.

    The OU process alone has a white-noise rate: its increments over a 2 ms
    step are ``sigma sqrt(2 dt / tau)``, 0.2 mm for 6 mm and 3.5 s, at any step,
    so the hands' equilibrium point jitters at every frequency.  At the grasp,
    before the grip holds the hands to the box, partner 9's walked 1.9 mm in
    40 ms, the hands slid down the box face at up to 17 mm/s and felt it as a
    slip at 0.08 s: a slip reflex, i.e. a 20 % harder squeeze, before the
    carry (docs/world.md section 6).  Postural drift is slow; through the lag
    the drift moves at ``sigma / sqrt(tau * smoothing)`` RMS (1-7 mm/s over
    the parameter ranges at 0.5 s).  It uses the same normal draws as the
    plain process, so nothing else of the person changes; ``smoothing`` 0 is
    the plain process."""

    def __init__(self, sigma: float, tau: float, smoothing: float, dt: float,
                 rng: np.random.Generator, dim: int = 1) -> None:
        self._ou = OU(sigma, tau, dt, rng, dim)
        self.c = 1.0 - math.exp(-dt / smoothing) if smoothing > 0 else 1.0
        self.scale = math.sqrt((tau + smoothing) / tau) if tau > 0 else 1.0
        self.y = np.zeros(dim)

    def step(self) -> np.ndarray:
        self.y = self.y + self.c * (self._ou.step() - self.y)
        return self.y * self.scale


class Tremor:
    """Narrow-band noise of unit RMS at ``f`` Hz (bandwidth ~1.5 Hz): a
    second-order resonator driven by white noise, sampled every ``dt``."""

    def __init__(self, f: float, dt: float, rng: np.random.Generator, bw: float = 1.5) -> None:
        r = math.exp(-math.pi * bw * dt)
        w = 2.0 * math.pi * f * dt
        self.c1, self.c2 = 2.0 * r * math.cos(w), -r * r
        # stationary variance of the AR(2) process with unit input variance
        var = (1 + r * r) / ((1 - r * r) * ((1 + r * r) ** 2 - (2 * r * math.cos(w)) ** 2))
        self.gain = 1.0 / math.sqrt(var)
        self.y1 = self.y2 = 0.0
        self._n = Normals(rng, 1)

    def step(self) -> float:
        y = self.c1 * self.y1 + self.c2 * self.y2 + float(self._n.next()[0])
        self.y2, self.y1 = self.y1, y
        return y * self.gain
