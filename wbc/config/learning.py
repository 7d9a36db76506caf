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
from typing import Annotated, Literal

import numpy as np
from pydantic import ConfigDict, Field, field_validator, model_validator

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
#: weight of each tail sample against one of the demonstration in the "rollout" fit:
#: 100 puts a shifted goal within 0.1 % of the range when the motion is finished
#: (2e-4 worst on the bench's handwriting; 1.4e-3 with 1; docs/learning.md)
FIT_TAIL_WEIGHT: float = 100.0
#: ridge of the normal equations, relative to their mean diagonal
FIT_RIDGE: float = 1e-10

#: bounds that keep a model file's numbers where the equations stay finite (a file
#: with ``n_basis: 1e9`` would allocate ~24 GB; ``alpha_phase: 0`` makes (A5) 0/0)
MAX_BASIS = 1000
MAX_DIMS = 1000
MAX_ALPHA_PHASE = 20.0  # s = 2e-9 at the nominal end
MAX_MAGNITUDE = 1e15    # any stored coordinate, amplitude or weight
MAX_OUT = 100_000       # fused samples

Scaling = Literal["axis", "similarity"]
FitMethod = Literal["rollout", "lstsq", "lwr"]
#: the forcing term's function approximator (:mod:`wbc.learning.basis`)
Approximator = Literal["rbfn", "lwr"]
#: how a dimension of fixed amplitude follows a new goal (:mod:`wbc.learning.dmp`)
GoalResponse = Literal["min_jerk", "spring"]


class FusionConfig(Strict):
    """Settings of the GMR fusion (loadable from YAML with ``wbc.config.load_model``)."""

    model_config = ConfigDict(frozen=True)

    #: number of Gaussian components, or ``"bic"`` to choose among ``bic_candidates``
    n_components: int | Literal["bic"] = "bic"
    #: tried in increasing order; the search stops after ``bic_patience`` candidates
    #: in a row fail to lower the best BIC
    bic_candidates: tuple[int, ...] = Field(default=tuple(range(2, 16)), max_length=100)
    bic_patience: int = Field(default=2, ge=1)
    #: EM tolerance while screening BIC candidates; the winner is then refined to ``tol``
    bic_tol: float = Field(default=1e-2, gt=0.0)
    #: points per demonstration fed to EM (uniform in normalised time); None: all
    samples_per_demo: int | None = Field(default=150, ge=10, le=MAX_OUT)
    #: each demonstration is held at its first and last values for this fraction of its
    #: duration before and after (in normalised time) while fitting the mixture
    hold: float = Field(default=0.02, ge=0.0, le=1.0)
    #: the fused mean is blended, over this fraction of the duration at each end, onto
    #: the demonstrations' mean start and mean goal, at rest (0: GMR's mean as it is)
    anchor: float = Field(default=0.1, ge=0.0, le=0.5)
    #: points of the fused trajectory; None: the median length of the demonstrations
    n_out: int | None = Field(default=None, ge=10, le=MAX_OUT)
    #: covariance floor, in units of each signal's standard deviation squared
    reg_covar: float = Field(default=1e-6, gt=0.0)
    max_iter: int = Field(default=200, ge=1)
    #: EM stops when the mean log-likelihood per sample gains less than this
    tol: float = Field(default=1e-3, gt=0.0)

    @field_validator("n_components")
    @classmethod
    def _positive(cls, v: int | str) -> int | str:
        if isinstance(v, int) and not 1 <= v <= 1000:
            raise ValueError("must be in [1, 1000] (or 'bic')")
        return v

    @field_validator("bic_candidates")
    @classmethod
    def _candidates(cls, v: tuple[int, ...]) -> tuple[int, ...]:
        if not v or min(v) < 1 or max(v) > 1000:
            raise ValueError("need at least one candidate, each in [1, 1000]")
        return tuple(sorted(set(v)))


class LearnConfig(Strict):
    """How a stage is learned (loadable from YAML with ``wbc.config.load_model``).

    Defaults are the paper's (Appendix C): ``D = N = 25``, ``K = M = 25^2/4``,
    40 basis functions.
    """

    model_config = ConfigDict(frozen=True)

    n_basis: int = Field(default=40, ge=2, le=MAX_BASIS)
    #: damping and stiffness of the motion DMPs (A10); K = D^2/4 if None
    D: float = Field(default=DEFAULT_D, gt=0.0)
    K: float | None = Field(default=None, gt=0.0)
    #: damping N and stiffness M of the force DMP (A11); M = N^2/4 if None
    force_N: float = Field(default=DEFAULT_N, gt=0.0)
    force_M: float | None = Field(default=None, gt=0.0)
    alpha_phase: float = Field(default=ALPHA_PHASE, gt=0.0, le=MAX_ALPHA_PHASE)
    alpha_goal: float = Field(default=ALPHA_GOAL, gt=0.0, le=1e3)
    moving_goal: bool = True
    position_scaling: Scaling = "axis"
    orientation_scaling: Scaling = "axis"
    amplitude_tol: float = Field(default=AMPLITUDE_TOL, ge=0.0, lt=1.0)
    fit_method: FitMethod = "rollout"
    #: the forcing term's function approximator: "rbfn" (A4) or "lwr" (local lines)
    approximator: Approximator = "rbfn"
    #: neighbouring basis functions cross at this value (the basis width, A5)
    overlap: float = Field(default=0.5, gt=0.0, lt=1.0)
    #: the fit also asks the DMP to rest at the goal for this fraction of tau after the end
    tail: float = Field(default=FIT_TAIL, ge=0.0, le=5.0)
    #: weight of each tail sample against one of the demonstration ("rollout" fit)
    tail_weight: float = Field(default=FIT_TAIL_WEIGHT, ge=0.0, le=1e6)
    #: regularisation: ridge of the normal equations (relative to their mean diagonal)
    ridge: float = Field(default=FIT_RIDGE, ge=0.0, le=1.0)
    #: regularisation: weight of the (A6) forcing residual in the "rollout" fit
    a6_weight: float = Field(default=ROLLOUT_A6_WEIGHT, ge=0.0, le=1e6)
    #: how a fixed-amplitude dimension follows a new goal: "min_jerk" (reached by the
    #: nominal end) or "spring" (the moving goal (A8) alone)
    goal_response: GoalResponse = "min_jerk"
    fusion: FusionConfig = FusionConfig()


# ----------------------------------------------------------------- model files

Finite = Annotated[float, Field(ge=-MAX_MAGNITUDE, le=MAX_MAGNITUDE)]
Positive = Annotated[float, Field(gt=0.0, le=MAX_MAGNITUDE)]


class DMPModel(Strict):
    """One DMP entry of a model file (:meth:`wbc.learning.dmp.DMP.to_dict`), checked
    before anything is allocated: sizes bounded, gains positive, shapes consistent."""

    type: Literal["dmp", "force"] = "dmp"
    n_dims: int = Field(ge=1, le=MAX_DIMS)
    names: list[str]
    n_basis: int = Field(ge=2, le=MAX_BASIS)
    overlap: float = Field(gt=0.0, lt=1.0)
    D: float = Field(gt=0.0, le=1e4)
    K: float = Field(gt=0.0, le=1e8)
    alpha_phase: float = Field(gt=0.0, le=MAX_ALPHA_PHASE)
    alpha_goal: float = Field(gt=0.0, le=1e3)
    moving_goal: bool
    scaling: Scaling
    amplitude_tol: float = Field(ge=0.0, lt=1.0)
    fitted: bool
    weights: list[list[Annotated[float, Field(ge=-1e12, le=1e12)]]]
    fit_start: list[Finite]
    fit_goal: list[Finite]
    fit_span: list[Positive]
    goal_scaled: list[bool]
    fit_amplitude: list[Finite]
    start: list[Finite]
    goal: list[Finite]
    tau: float = Field(ge=1e-3, le=1e6)
    start_velocity: list[Finite] | None = None
    goal_velocity: list[Finite] | None = None
    approximator: Approximator = "rbfn"
    #: files written before goal responses existed follow a new goal by the spring
    goal_response: GoalResponse = "spring"

    @model_validator(mode="after")
    def _shapes(self) -> DMPModel:
        n = self.n_dims
        for name in ("names", "fit_start", "fit_goal", "fit_span", "goal_scaled",
                     "fit_amplitude", "start", "goal", "start_velocity", "goal_velocity"):
            v = getattr(self, name)
            if v is not None and len(v) != n:
                raise ValueError(f"{name} has {len(v)} entries, n_dims is {n}")
        nf = self.n_basis * (2 if self.approximator == "lwr" else 1)
        if len(self.weights) != n or any(len(r) != nf for r in self.weights):
            shape = (len(self.weights), sorted({len(r) for r in self.weights}))
            raise ValueError(f"weights must be {n} rows of {nf} numbers ({self.approximator}, "
                             f"n_basis {self.n_basis}), got {shape[0]} rows of {shape[1]}")
        if any(a == 0.0 for a, s in zip(self.fit_amplitude, self.goal_scaled, strict=True)
               if not s):
            raise ValueError("fit_amplitude is 0 for a dimension that is not goal-scaled")
        return self


class FusionModel(Strict):
    """The GMR fusion entry of a model file (:meth:`wbc.learning.gmr_fusion.Fusion.to_dict`):
    a mixture over ``(u, signals)`` whose covariances must be symmetric positive definite."""

    names: list[str] = Field(min_length=1, max_length=MAX_DIMS)
    n_out: int = Field(ge=2, le=MAX_OUT)
    duration: float = Field(gt=0.0, le=1e6)
    durations: list[Annotated[float, Field(gt=0.0, le=1e6)]] = Field(min_length=1)
    priors: list[Annotated[float, Field(ge=0.0, le=1.0)]] = Field(min_length=1, max_length=1000)
    means: list[list[Finite]]
    covariances: list[list[list[Finite]]]
    bic: dict[str, float] = {}
    anchor: float = Field(default=0.0, ge=0.0, le=0.5)
    anchor_start: list[Finite] | None = None
    anchor_goal: list[Finite] | None = None

    @model_validator(mode="after")
    def _mixture(self) -> FusionModel:
        k, d = len(self.priors), len(self.names) + 1
        if sum(self.priors) <= 0.0:
            raise ValueError("the priors sum to 0")
        if len(self.means) != k or any(len(m) != d for m in self.means):
            raise ValueError(f"means must be {k} rows of {d} numbers (u and the signals)")
        if len(self.covariances) != k or any(len(c) != d or any(len(r) != d for r in c)
                                            for c in self.covariances):
            raise ValueError(f"covariances must be {k} matrices of {d}x{d}")
        for end in (self.anchor_start, self.anchor_goal):
            if end is not None and len(end) != d - 1:
                raise ValueError(f"anchor_start and anchor_goal need {d - 1} numbers")
        for i, c in enumerate(self.covariances):
            a = np.asarray(c, dtype=float)
            if not np.allclose(a, a.T, rtol=1e-9, atol=1e-12 * float(np.abs(a).max() or 1.0)):
                raise ValueError(f"covariance {i} is not symmetric")
            try:
                np.linalg.cholesky(a)
            except np.linalg.LinAlgError:
                raise ValueError(f"covariance {i} is not positive definite") from None
        return self
