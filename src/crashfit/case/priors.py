"""Prior distributions of unknown case inputs: a small frozen, vectorized description.

Kinds and parameters (all SI inside the package):

- ``uniform``: (lo, hi), lo < hi, both finite
- ``normal``: (mean, sd), sd > 0
- ``truncnormal``: (mean, sd, lo, hi): a normal(mean, sd) restricted to [lo, hi], lo < hi; the
  bounds may be infinite but the interval must carry probability mass
- ``lognormal``: (median, sd_log): log(x) ~ normal(log(median), sd_log), median > 0, sd_log > 0
- ``loguniform``: (lo, hi), 0 < lo < hi, both finite: log(x) ~ uniform(log lo, log hi), density
  1 / (x log(hi / lo)) on [lo, hi]; the scale-invariant prior of a positive scale quantity

``logpdf`` is vectorized, -inf outside the support and never NaN; ``ppf`` is the inverse CDF.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from scipy import special

__all__ = ["PRIOR_KINDS", "Prior"]

PriorKind = Literal["uniform", "normal", "truncnormal", "lognormal", "loguniform"]
PRIOR_KINDS: dict[str, tuple[str, ...]] = {
    "uniform": ("lo", "hi"),
    "normal": ("mean", "sd"),
    "truncnormal": ("mean", "sd", "lo", "hi"),
    "lognormal": ("median", "sd_log"),
    "loguniform": ("lo", "hi"),
}
_MAX_TAIL_SD = 30.0  # truncnormal intervals farther than this many sd from the mean are refused
_LOG_SQRT_2PI = 0.5 * math.log(2.0 * math.pi)


def _log_normal_mass(alpha: float, beta: float) -> float:
    """log(Phi(beta) - Phi(alpha)) for alpha < beta, accurate in both tails."""
    if alpha > 0:  # both in the upper tail: use the mirror image
        alpha, beta = -beta, -alpha
    log_b = special.log_ndtr(beta)
    log_a = special.log_ndtr(alpha)
    with np.errstate(divide="ignore"):
        return float(log_b + np.log1p(-np.exp(log_a - log_b)))


@dataclass(frozen=True)
class Prior:
    """A prior distribution ``kind`` with parameters ``params`` (SI units).

    Construction checks the parameters and raises ``ValueError`` naming what is wrong.
    """

    kind: PriorKind
    params: tuple[float, ...]

    def __post_init__(self) -> None:
        if self.kind not in PRIOR_KINDS:
            raise ValueError(f"unknown prior kind {self.kind!r}, expected one of "
                             f"{', '.join(PRIOR_KINDS)}")
        names = PRIOR_KINDS[self.kind]
        try:
            params = tuple(float(p) for p in self.params)
        except (TypeError, ValueError, OverflowError):
            raise ValueError(f"{self.kind} parameters must be numbers, got {self.params!r}"
                             ) from None
        if len(params) != len(names):
            raise ValueError(f"{self.kind} takes {len(names)} parameters "
                             f"[{', '.join(names)}], got {len(params)}")
        object.__setattr__(self, "params", params)
        if any(math.isnan(p) for p in params):
            raise ValueError(f"{self.kind} parameters must not be NaN, got {list(params)}")
        bounded = ("lo", "hi") if self.kind == "truncnormal" else ()
        for name, value in zip(names, params, strict=True):
            if name not in bounded and not math.isfinite(value):
                raise ValueError(f"{self.kind} {name} must be finite, got {value}")
        kind, p = self.kind, params
        if kind in ("uniform", "loguniform") and not p[0] < p[1]:
            raise ValueError(f"{kind} needs lo < hi, got lo = {p[0]:g}, hi = {p[1]:g}")
        if kind == "loguniform" and not p[0] > 0:
            raise ValueError(f"loguniform needs lo > 0, got lo = {p[0]:g}")
        if kind in ("normal", "truncnormal") and not p[1] > 0:
            raise ValueError(f"{kind} needs sd > 0, got sd = {p[1]:g}")
        if kind == "truncnormal":
            if not p[2] < p[3]:
                raise ValueError(f"truncnormal needs lo < hi, got lo = {p[2]:g}, hi = {p[3]:g}")
            alpha, beta = self._standard_bounds
            if alpha > _MAX_TAIL_SD or beta < -_MAX_TAIL_SD or not math.isfinite(self._log_mass):
                raise ValueError(f"truncnormal [{p[2]:g}, {p[3]:g}] lies more than "
                                 f"{_MAX_TAIL_SD:g} sd from the mean {p[0]:g} (sd {p[1]:g}): "
                                 f"no probability mass")
        if kind == "lognormal":
            if not p[0] > 0:
                raise ValueError(f"lognormal needs median > 0, got {p[0]:g}")
            if not p[1] > 0:
                raise ValueError(f"lognormal needs sd_log > 0, got {p[1]:g}")

    # ---- derived constants ---------------------------------------------------------------
    @property
    def _standard_bounds(self) -> tuple[float, float]:
        mean, sd, lo, hi = self.params
        return (lo - mean) / sd, (hi - mean) / sd

    @property
    def _log_mass(self) -> float:
        alpha, beta = self._standard_bounds
        return _log_normal_mass(alpha, beta)

    @property
    def _log_ratio(self) -> float:
        """log(hi / lo) of a loguniform prior."""
        return math.log(self.params[1] / self.params[0])

    @property
    def support(self) -> tuple[float, float]:
        """(lower, upper) of the support; infinite where unbounded."""
        if self.kind in ("uniform", "loguniform"):
            return self.params[0], self.params[1]
        if self.kind == "truncnormal":
            return self.params[2], self.params[3]
        if self.kind == "lognormal":
            return 0.0, math.inf
        return -math.inf, math.inf

    @property
    def median(self) -> float:
        """The 50% quantile."""
        if self.kind == "uniform":
            return 0.5 * (self.params[0] + self.params[1])
        if self.kind in ("normal", "lognormal"):
            return self.params[0]
        if self.kind == "loguniform":
            return math.sqrt(self.params[0] * self.params[1])
        return float(self.ppf(np.array(0.5)))

    @property
    def mean(self) -> float:
        """Expectation."""
        p = self.params
        if self.kind == "uniform":
            return 0.5 * (p[0] + p[1])
        if self.kind == "normal":
            return p[0]
        if self.kind == "lognormal":
            return p[0] * math.exp(0.5 * p[1] ** 2)
        if self.kind == "loguniform":
            return (p[1] - p[0]) / self._log_ratio
        from scipy import stats  # imported on use: scipy.stats is slow to import

        alpha, beta = self._standard_bounds
        mean, _ = stats.truncnorm.stats(alpha, beta, loc=p[0], scale=p[1], moments="mv")
        return float(mean)

    @property
    def sd(self) -> float:
        """Standard deviation."""
        p = self.params
        if self.kind == "uniform":
            return (p[1] - p[0]) / math.sqrt(12.0)
        if self.kind == "normal":
            return p[1]
        if self.kind == "lognormal":
            return self.mean * math.sqrt(math.expm1(p[1] ** 2))
        if self.kind == "loguniform":
            second_moment = (p[1] ** 2 - p[0] ** 2) / (2.0 * self._log_ratio)
            return math.sqrt(max(second_moment - self.mean ** 2, 0.0))
        from scipy import stats

        alpha, beta = self._standard_bounds
        _, variance = stats.truncnorm.stats(alpha, beta, loc=p[0], scale=p[1], moments="mv")
        return float(np.sqrt(variance))

    # ---- vectorized functions ------------------------------------------------------------
    def logpdf(self, x) -> np.ndarray:
        """Log density at ``x`` (any shape); -inf outside the support or at NaN, never NaN."""
        x = np.asarray(x, dtype=float)
        p = self.params
        with np.errstate(all="ignore"):
            if self.kind == "uniform":
                inside = (x >= p[0]) & (x <= p[1])
                out = np.where(inside, -math.log(p[1] - p[0]), -np.inf)
            elif self.kind == "normal":
                z = (x - p[0]) / p[1]
                out = -0.5 * z * z - math.log(p[1]) - _LOG_SQRT_2PI
            elif self.kind == "truncnormal":
                z = (x - p[0]) / p[1]
                inside = (x >= p[2]) & (x <= p[3])
                value = -0.5 * z * z - math.log(p[1]) - _LOG_SQRT_2PI - self._log_mass
                out = np.where(inside, value, -np.inf)
            elif self.kind == "loguniform":
                inside = (x >= p[0]) & (x <= p[1])
                safe = np.where(inside, x, 1.0)
                out = np.where(inside, -np.log(safe) - math.log(self._log_ratio), -np.inf)
            else:
                positive = x > 0
                safe = np.where(positive & np.isfinite(x), x, 1.0)
                z = (np.log(safe) - math.log(p[0])) / p[1]
                value = -0.5 * z * z - np.log(safe) - math.log(p[1]) - _LOG_SQRT_2PI
                out = np.where(positive & np.isfinite(x), value, -np.inf)
        return np.where(np.isnan(out), -np.inf, out)

    def ppf(self, u) -> np.ndarray:
        """Inverse CDF at probabilities ``u`` in [0, 1] (any shape)."""
        u = np.asarray(u, dtype=float)
        p = self.params
        if self.kind == "uniform":
            return p[0] + u * (p[1] - p[0])
        if self.kind == "normal":
            return p[0] + p[1] * special.ndtri(u)
        if self.kind == "lognormal":
            with np.errstate(over="ignore"):
                return p[0] * np.exp(p[1] * special.ndtri(u))
        if self.kind == "loguniform":
            return np.clip(p[0] * np.exp(u * self._log_ratio), p[0], p[1])
        from scipy import stats

        alpha, beta = self._standard_bounds
        out = stats.truncnorm.ppf(u, alpha, beta, loc=p[0], scale=p[1])
        return np.clip(out, p[2], p[3])

    def sample(self, rng: np.random.Generator, size=None) -> np.ndarray:
        """Random draws of shape ``size`` from ``rng``."""
        return self.ppf(rng.uniform(size=size))

    def scaled(self, factor: float) -> Prior:
        """The same prior for ``factor`` times the variable (factor > 0, e.g. a unit factor).

        Every location and scale parameter is multiplied; lognormal ``sd_log`` is unchanged.
        """
        factor = float(factor)
        if not (math.isfinite(factor) and factor > 0):
            raise ValueError(f"scale factor must be finite and > 0, got {factor}")
        if self.kind == "lognormal":
            return Prior("lognormal", (self.params[0] * factor, self.params[1]))
        return Prior(self.kind, tuple(p * factor for p in self.params))

    def __str__(self) -> str:
        return f"{self.kind}({', '.join(f'{p:.6g}' for p in self.params)})"
