"""Two known, well-separated modes: MCMC seeded from both finds both and weighs them right.

The target is a two-component normal mixture in eight dimensions (weights 0.7 and 0.3, 12 sd
apart along the first), so the mass of each mode is known exactly. In eight dimensions the
ordinary differential-evolution jump (gamma = 2.38 / sqrt(16)) cannot cross between the modes.
The walkers start half in each mode (as the least-squares modes seed them); the mode-hopping
share of the moves has to move walkers so that the masses settle at 0.7 and 0.3, not at the
seeding's 0.5 / 0.5.
"""

from dataclasses import dataclass
from types import MappingProxyType

import numpy as np
from scipy.special import logsumexp

from crashfit.case.priors import Prior
from crashfit.inference.lsq import LeastSquaresFit, Mode
from crashfit.inference.mcmc import mode_masses, run_mcmc
from crashfit.inference.parameters import Parameter, ParameterRegistry

DIMENSIONS = 8
CENTRES = np.zeros((2, DIMENSIONS))
CENTRES[:, 0] = (-3.0, 3.0)
NAMES = tuple(f"x{k}" for k in range(DIMENSIONS))
WEIGHTS = np.array([0.7, 0.3])
SD = 0.5


@dataclass(frozen=True)
class MixturePosterior:
    registry: ParameterRegistry

    def log_parts(self, theta):
        """(log prior, log likelihood): uniform on the support, the mixture."""
        theta = np.atleast_2d(theta)
        inside = self.registry.in_support(theta)
        parts = [np.log(w) - 0.5 * np.sum(((theta - c) / SD) ** 2, axis=1)
                 for w, c in zip(WEIGHTS, CENTRES, strict=True)]
        return (np.where(inside, 0.0, -np.inf),
                np.where(inside, logsumexp(np.stack(parts), axis=0), -np.inf))

    def log_prob(self, theta):
        prior, likelihood = self.log_parts(theta)
        return prior + likelihood


def two_mode_problem():
    prior = Prior("uniform", (-10.0, 10.0))
    registry = ParameterRegistry(tuple(Parameter(name, "", "", 1.0, name, prior)
                                       for name in NAMES), MappingProxyType({}))
    modes = tuple(Mode(x=c.copy(), cost=float(-np.log(w)), success=True, starts=1)
                  for c, w in zip(CENTRES, WEIGHTS, strict=True))
    fit = LeastSquaresFit(names=NAMES, best=CENTRES[0], cost=modes[0].cost,
                          covariance=np.eye(DIMENSIONS) * SD ** 2,
                          standard_errors=np.full(DIMENSIONS, SD),
                          residual_names=(), residuals=np.zeros(0), modes=modes, n_starts=2,
                          n_evaluations=0)
    return MixturePosterior(registry), fit


def test_walkers_seeded_in_both_modes_settle_at_the_true_masses():
    posterior, fit = two_mode_problem()
    run = run_mcmc(posterior, fit, seed=1, walkers=32, max_steps=6000, check_every=1000,
                   progress=False)
    draws = run.chain.reshape(-1, DIMENSIONS)
    masses = mode_masses(draws, fit.modes, posterior.registry)
    assert np.all(masses > 0.15)  # both modes are found and kept
    np.testing.assert_allclose(masses, WEIGHTS, atol=0.08)
    # the walkers do cross: each one visits both modes over the run
    sides = np.sign(run.chain[:, :, 0])
    assert np.mean(np.any(sides > 0, axis=1) & np.any(sides < 0, axis=1)) > 0.8


def test_mode_masses_counts_the_nearest_mode():
    posterior, fit = two_mode_problem()
    draws = np.zeros((4, DIMENSIONS))
    draws[:, 0] = (-2.5, -3.3, 2.9, 0.1)
    np.testing.assert_allclose(mode_masses(draws, fit.modes, posterior.registry),
                               [0.5, 0.5])
