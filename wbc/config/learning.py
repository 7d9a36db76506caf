"""Schemas of the learning configuration: how demonstrations become a stage.

:class:`LearnConfig` (the DMPs of a stage and how they are fitted) holds a
:class:`FusionConfig` (the GMR fusion of several demonstrations, Appendix B).
Both derive from :class:`wbc.config.base.Strict` (unknown keys, NaN/inf and
booleans for numbers are refused) and load from YAML with
:func:`wbc.config.load_model`, errors naming file, field and value::

    from wbc.config import load_model
    from wbc.config.learning import LearnConfig

    cfg = load_model(LearnConfig, "learn.yaml")

The paper's constants (NOTES.md section 1, Appendix C) are defined here, the one
place the learning modules read them from; :mod:`wbc.learning.canonical` and
:mod:`wbc.learning.dmp` explain them.
"""

from __future__ import annotations

import math
from typing import Literal

from pydantic import ConfigDict, Field, field_validator

from wbc.config.base import Strict

#: ``alpha_1`` of (A3): the phase is 0.01 at the nominal end of the movement.
ALPHA_PHASE: float = math.log(100.0)
#: ``alpha_2`` of (A8): equal to ``alpha_1`` (see :mod:`wbc.learning.dmp`).
ALPHA_GOAL: float = ALPHA_PHASE
#: paper's damping ``D`` of the motion DMPs (Appendix C); ``K = D^2 / 4``
DEFAULT_D: float = 25.0
#: paper's force-DMP damping ``N`` (Appendix C); ``M = N^2 / 4``
DEFAULT_N: float = 25.0
#: relative size of ``|g - θ0|`` below which a dimension falls back to a fixed amplitude
AMPLITUDE_TOL: float = 0.5
#: weight of the (A6) forcing-term residual in the "rollout" fit (regularisation)
ROLLOUT_A6_WEIGHT: float = 1e-2
#: the fit also asks the DMP to rest at the goal for this fraction of tau after the end
FIT_TAIL: float = 0.5
#: ridge of the normal equations, relative to their mean diagonal
FIT_RIDGE: float = 1e-10

Scaling = Literal["axis", "similarity"]
FitMethod = Literal["rollout", "lstsq", "lwr"]


class FusionConfig(Strict):
    """Settings of the GMR fusion (loadable from YAML with ``wbc.config.load_model``)."""

    model_config = ConfigDict(frozen=True)

    #: number of Gaussian components, or ``"bic"`` to choose among ``bic_candidates``
    n_components: int | Literal["bic"] = "bic"
    #: tried in increasing order; the search stops after ``bic_patience`` candidates
    #: in a row fail to lower the best BIC
    bic_candidates: tuple[int, ...] = tuple(range(2, 16))
    bic_patience: int = Field(default=2, ge=1)
    #: EM tolerance while screening BIC candidates; the winner is then refined to ``tol``
    bic_tol: float = Field(default=1e-2, gt=0.0)
    #: points per demonstration fed to EM (uniform in normalised time); None: all
    samples_per_demo: int | None = Field(default=150, ge=10)
    #: each demonstration is held at its first and last values for this fraction of its
    #: duration before and after (in normalised time) while fitting the mixture
    hold: float = Field(default=0.05, ge=0.0, le=1.0)
    #: points of the fused trajectory; None: the median length of the demonstrations
    n_out: int | None = Field(default=None, ge=10)
    #: covariance floor, in units of each signal's standard deviation squared
    reg_covar: float = Field(default=1e-6, gt=0.0)
    max_iter: int = Field(default=200, ge=1)
    #: EM stops when the mean log-likelihood per sample gains less than this
    tol: float = Field(default=1e-3, gt=0.0)

    @field_validator("n_components")
    @classmethod
    def _positive(cls, v: int | str) -> int | str:
        if isinstance(v, int) and v < 1:
            raise ValueError("must be at least 1 (or 'bic')")
        return v

    @field_validator("bic_candidates")
    @classmethod
    def _candidates(cls, v: tuple[int, ...]) -> tuple[int, ...]:
        if not v or min(v) < 1:
            raise ValueError("need at least one candidate, each >= 1")
        return tuple(sorted(set(v)))


class LearnConfig(Strict):
    """How a stage is learned (loadable from YAML with ``wbc.config.load_model``).

    Defaults are the paper's (Appendix C): ``D = N = 25``, ``K = M = 25^2/4``,
    40 basis functions.
    """

    model_config = ConfigDict(frozen=True)

    n_basis: int = Field(default=40, ge=2)
    #: damping and stiffness of the motion DMPs (A10); K = D^2/4 if None
    D: float = Field(default=DEFAULT_D, gt=0.0)
    K: float | None = Field(default=None, gt=0.0)
    #: damping N and stiffness M of the force DMP (A11); M = N^2/4 if None
    force_N: float = Field(default=DEFAULT_N, gt=0.0)
    force_M: float | None = Field(default=None, gt=0.0)
    alpha_phase: float = Field(default=ALPHA_PHASE, gt=0.0)
    alpha_goal: float = Field(default=ALPHA_GOAL, gt=0.0)
    moving_goal: bool = True
    position_scaling: Scaling = "axis"
    orientation_scaling: Scaling = "axis"
    amplitude_tol: float = Field(default=AMPLITUDE_TOL, ge=0.0, lt=1.0)
    fit_method: FitMethod = "rollout"
    fusion: FusionConfig = FusionConfig()
