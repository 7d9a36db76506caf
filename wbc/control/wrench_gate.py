"""The F/T sample gate: broken and physically impossible samples never reach the admittance.

The admittance law (A14-A15, :mod:`wbc.control.admittance`) turns the force
error into an offset acceleration: one sample 50 N off would throw the arm by
``K_f`` x 50 N = 30 m/s² for a sample period.  So each new sample
(:class:`wbc.interface.WrenchSample`, a new ``seq``) is judged first, from the
sensor's own data only:

- **not finite** (a NaN or inf in the force or the torque): rejected;
- **a spike**: a force (N, sensor frame, the norm over its three axes) that
  differs from the last *accepted* sample's by more than ``max_jump`` (default
  15 N).  What the carry does between two samples (50 Hz), measured
  (docs/transport.md, "Faults inside the loop"): at most 2.2 N over partners
  1-4 (noise 0.1 N; a partner's slip reflex is a 10 N rise over ~0.1 s, under
  4 N a sample; the stiffest contact, the box stuck on its stand, 1.8 kN/m, at
  the arm's 0.1 m/s offset-rate bound, 3.6 N a sample): 15 N in 20 ms is no
  carry.  A level that really changed is accepted once ``confirm``
  consecutive rejected samples agree with each other (each within
  ``max_jump`` of the one before; default 4, 80 ms at 50 Hz, under the
  admittance's ``stale_after``): the last of them becomes the reference.  A
  sensor whose samples keep failing goes stale, which the admittance holds and
  then stops on (``stale_after``, ``stop_after``).

A rejected sample is treated as missing: it is not fed to the admittance, so
the filtered force and its age stay those of the last good sample.
"""

from __future__ import annotations

import math

import numpy as np

from wbc.interface import WrenchSample


class WrenchGate:
    """Judge each new F/T sample (module docstring).  ``max_jump`` (N) bounds
    the change of the force from the last accepted sample; ``confirm``
    consecutive rejected samples that agree with each other are a new level."""

    def __init__(self, max_jump: float = 15.0, confirm: int = 4) -> None:
        if not (math.isfinite(max_jump) and max_jump > 0):
            raise ValueError(f"max_jump must be finite and > 0 N, got {max_jump}")
        if isinstance(confirm, bool) or not isinstance(confirm, int) or confirm < 2:
            raise ValueError(f"confirm must be an integer >= 2 samples, got {confirm!r}")
        self.max_jump = float(max_jump)
        self.confirm = int(confirm)
        self.reset()

    def reset(self) -> None:
        """Forget the last accepted sample."""
        self._force: np.ndarray | None = None
        self._run: list[np.ndarray] = []   # consecutive rejected samples that agree
        self.rejected = 0          #: samples rejected since the last accepted one

    def check(self, sample: WrenchSample) -> str | None:
        """Why ``sample`` must not be used (a sentence), or None to use it (and
        take it as the reference for the next)."""
        f = np.asarray(sample.force, dtype=float)
        tau = np.asarray(sample.torque, dtype=float)
        if f.shape != (3,) or not (np.all(np.isfinite(f)) and np.all(np.isfinite(tau))):
            self.rejected += 1
            self._run = []
            return "not finite"
        if self._force is not None:
            jump = float(np.linalg.norm(f - self._force))
            if jump > self.max_jump:
                if self._run and np.linalg.norm(f - self._run[-1]) > self.max_jump:
                    self._run = []
                self._run.append(f.copy())
                if len(self._run) < self.confirm:
                    self.rejected += 1
                    return (f"a jump of {jump:.1f} N from the last accepted sample (at most "
                            f"{self.max_jump:g} N)")
        self._force = f.copy()
        self._run = []
        self.rejected = 0
        return None
