"""Nonlinear least squares on all the evidence (scipy.optimize.least_squares), multi-start.

Residuals are the whitened evidence residuals plus the priors as pseudo-observations
(``ParameterRegistry.prior_pseudo_residuals``) and the pseudo-residuals of the crush-energy
Jacobian and, with a run-out discrepancy, of its normaliser (``Posterior.normaliser_residuals``),
so that the cost is minus the log posterior up to a constant; uniform priors enter
and loguniform priors as box bounds only (loguniform is flat in log x, and priors of positive
scales enter through the density of log x: ``ParameterRegistry.prior_pseudo_residuals``).
Starting points: the convex momentum solution when given, the prior medians, and draws from the
prior.
The Jacobian is a forward-difference one, evaluated in ONE vectorized forward call per iterate.
Distinct local minima are reported as modes, never hidden.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from crashfit.inference.likelihood import Posterior

__all__ = ["LeastSquaresFit", "Mode", "fit_least_squares"]

_PENALTY = 1e3  # residual used where the forward chain gives a non-finite prediction


@dataclass(frozen=True)
class Mode:
    """One local minimum of the least-squares objective."""

    x: np.ndarray
    cost: float  #: 0.5 * sum of squared residuals (evidence + priors)
    success: bool
    starts: int  #: how many starting points converged here


@dataclass(frozen=True)
class LeastSquaresFit:
    names: tuple[str, ...]
    best: np.ndarray
    cost: float
    covariance: np.ndarray  #: linearised (J^T J)^-1 at the best fit
    standard_errors: np.ndarray
    residual_names: tuple[str, ...]
    residuals: np.ndarray  #: whitened evidence residuals at the best fit
    modes: tuple[Mode, ...]  #: distinct minima, best first
    n_starts: int
    n_evaluations: int

    @property
    def multimodal(self) -> bool:
        """True when another start found a distinct minimum within 3 units of cost (chi2/2)."""
        return sum(1 for m in self.modes if m.cost - self.cost < 3.0) > 1

    def as_dict(self) -> dict:
        return {
            "names": list(self.names),
            "best": self.best.tolist(),
            "cost": self.cost,
            "standard_errors": self.standard_errors.tolist(),
            "covariance": self.covariance.tolist(),
            "residual_names": list(self.residual_names),
            "residuals": self.residuals.tolist(),
            "modes": [{"x": m.x.tolist(), "cost": m.cost, "success": m.success,
                       "starts": m.starts} for m in self.modes],
            "multimodal": self.multimodal,
            "n_starts": self.n_starts,
            "n_evaluations": self.n_evaluations,
        }


class _Objective:
    """Stacked residuals of one or many theta, sharing one vectorized forward call."""

    def __init__(self, posterior: Posterior):
        self.posterior = posterior
        self.evaluations = 0

    def batch(self, theta: np.ndarray) -> np.ndarray:
        self.evaluations += theta.shape[0]
        predictions = self.posterior.forward(theta)
        with np.errstate(all="ignore"):
            r = np.concatenate([self.posterior.residuals(predictions),
                                self.posterior.normaliser_residuals(predictions)], axis=1)
        r = np.where(np.isfinite(r), r, _PENALTY)
        prior = self.posterior.registry.prior_pseudo_residuals(theta)
        return np.concatenate([r, prior], axis=1)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return self.batch(x[None, :])[0]

    def jacobian(self, x: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
        step = 1e-6 * np.maximum(np.abs(x), 1.0)
        # step away from a bound that is too close
        step = np.where(x + step > upper, -step, step)
        points = x[None, :] + np.diag(step)
        values = self.batch(np.vstack([x[None, :], points]))
        return ((values[1:] - values[0]) / step[:, None]).T


def fit_least_squares(posterior: Posterior, *, starts: int = 8, seed: int = 0,
                      initial: np.ndarray | None = None, max_nfev: int = 200
                      ) -> LeastSquaresFit:
    """Multi-start least squares; returns the best fit, its covariance and all modes."""
    registry = posterior.registry
    lower, upper = registry.lower, registry.upper
    rng = np.random.default_rng(seed)
    candidates = [registry.medians()]
    if initial is not None:
        candidates.insert(0, np.asarray(initial, dtype=float))
    if starts > len(candidates):
        candidates.extend(registry.sample_prior(rng, starts - len(candidates)))
    objective = _Objective(posterior)
    solutions = []
    for x0 in candidates:
        x0 = registry.clip_inside(np.asarray(x0, dtype=float))
        result = least_squares(objective, x0, jac=lambda x: objective.jacobian(x, lower, upper),
                               bounds=(lower, upper), method="trf", x_scale="jac",
                               max_nfev=max_nfev)
        solutions.append(result)
    modes = _distinct_modes(solutions, registry)
    best = modes[0]
    jac = objective.jacobian(best.x, lower, upper)
    covariance = np.linalg.pinv(jac.T @ jac)
    evidence_residuals = posterior.residuals(posterior.forward(best.x[None, :]))[0]
    return LeastSquaresFit(
        names=registry.names,
        best=best.x,
        cost=best.cost,
        covariance=covariance,
        standard_errors=np.sqrt(np.clip(np.diag(covariance), 0.0, None)),
        residual_names=posterior.residual_names,
        residuals=evidence_residuals,
        modes=tuple(modes),
        n_starts=len(candidates),
        n_evaluations=objective.evaluations,
    )


def _distinct_modes(solutions, registry) -> list[Mode]:
    """Group converged starts whose solutions agree to 2% of each prior's scale."""
    scale = np.array([p.prior.sd if np.isfinite(p.prior.sd) and p.prior.sd > 0 else 1.0
                      for p in registry.parameters])
    ordered = sorted(solutions, key=lambda r: r.cost)
    modes: list[list] = []
    for result in ordered:
        for group in modes:
            if np.max(np.abs(result.x - group[0].x) / scale) < 0.02:
                group.append(result)
                break
        else:
            modes.append([result])
    return [Mode(x=g[0].x, cost=float(g[0].cost), success=bool(g[0].success), starts=len(g))
            for g in modes]
