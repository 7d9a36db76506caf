"""The squeeze's oscillation guard: the admittance's force gain lowered while
the F/T reading oscillates.

The admittance (A14-A15) closes a loop through the arm's servos, the box and
the partner, sampled by a 50 Hz F/T sensor.  Its margin depends on the arm's
configuration: from above the elbow (scenarios/approaches/above.yaml) the
avoidance pins s1 at its limit for ~2 s, and there the squeeze went into a
25 Hz limit cycle (the F/T's Nyquist: the samples alternate, 16.5 / 20.2 N)
of +-2 N on three of partners 1-4, the largest force error of the run (2.3-2.9
N).  With the force gain halved the same run had none (1.35 N).  As in
Dimeas & Aspragathos, "Online stability in human-robot cooperation with
admittance control" (IEEE Trans. Haptics 9(2), 2016), the controller watches
the force signal for that instability and lowers the admittance's gain while
it lasts, from the sensor alone.

The index is the mean ``|s_k - 2 s_{k-1} + s_{k-2}|`` (N) of the last
``window`` squeeze samples ``s`` (each new F/T sample once): an alternation of
amplitude ``a`` gives ``4 a``.  With 4 samples, the carries without the limit
cycle reach 1.3-2.5 N, a partner's slip reflex or the lift-off 3.9 N for a
window, the limit cycle 4.2-10 N (partners 1-4).  Above ``index`` (3 N) the
gain factor is taken at once to ``max(floor, index / I)`` and held there
while the index stays above, then returns to 1 with the time constant
``release`` (s).  At 2 N it also acted on reflexes and lift-offs, and made
those worse (docs/transport.md, "Session 11").  :class:`wbc.transport.stages.Force`
multiplies the admittance's gain scale by :meth:`OscillationGuard.step` and says when the
guard acts.
"""

from __future__ import annotations

from collections import deque
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from wbc.config.carry import OscillationConfig


class OscillationGuard:
    """``observe(squeeze)`` for each new F/T sample (N), ``step(dt)`` once a
    tick (s): the force-gain factor in ``[floor, 1]``; see the module docstring.

    ``window``: samples in the index (>= 3); ``index``: N, where it acts;
    ``floor``: the lowest factor; ``release``: s, its return to 1."""

    def __init__(self, window: int = 4, index: float = 3.0, floor: float = 0.5,
                 release: float = 1.0) -> None:
        if not int(window) >= 3:
            raise ValueError(f"window must be >= 3 samples, got {window}")
        if not index > 0:
            raise ValueError(f"index must be > 0 N, got {index}")
        if not 0 < floor <= 1:
            raise ValueError(f"floor must be in (0, 1], got {floor}")
        if not release > 0:
            raise ValueError(f"release must be > 0 s, got {release}")
        self.window, self.threshold = int(window), float(index)
        self.floor, self.release = float(floor), float(release)
        self._s: deque[float] = deque(maxlen=self.window + 2)
        #: the last index (N; 0 before ``window + 2`` samples)
        self.index = 0.0
        #: the gain factor now
        self.gain = 1.0
        self._target = 1.0

    def reset(self) -> None:
        self._s.clear()
        self.index, self.gain, self._target = 0.0, 1.0, 1.0

    def observe(self, squeeze: float) -> None:
        """A new F/T sample's squeeze (N); a non-finite one is skipped."""
        if not np.isfinite(squeeze):
            return
        self._s.append(float(squeeze))
        if len(self._s) < self._s.maxlen:
            return
        s = np.fromiter(self._s, dtype=float)
        self.index = float(np.mean(np.abs(s[2:] - 2.0 * s[1:-1] + s[:-2])))
        if self.index > self.threshold:
            self._target = min(self._target, max(self.floor, self.threshold / self.index))

    def step(self, dt: float) -> float:
        """Advance one tick of ``dt`` s: the factor (taken down at once, back up
        with the time constant ``release``)."""
        if self.index > self.threshold:          # oscillating: held at the lowest
            self.gain = min(self.gain, self._target)
        else:
            self._target = 1.0
            if self.gain < 1.0:
                self.gain = min(1.0, self.gain + (1.0 - self.gain) * min(1.0, dt / self.release))
        return self.gain

    @property
    def acting(self) -> bool:
        return self.gain < 1.0


def oscillation_guard(cfg: OscillationConfig) -> OscillationGuard | None:
    """The guard of a carry's settings (``CarryConfig.oscillation``), or None
    when it is off."""
    if not cfg.enabled:
        return None
    return OscillationGuard(cfg.window, cfg.index, cfg.floor, cfg.release)
