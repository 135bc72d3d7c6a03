"""Parallel tempering of the differential-evolution ensemble (sampler ``"de+tempering"``).

K ensembles of W walkers each sample a tempered posterior

    p_k(x) proportional to prior(x) L(x)^beta_k,   1 = beta_0 > beta_1 > ... > beta_{K-1},

on a geometric ladder (Geyer 1991; Earl & Deem 2005). One step:

1. every ensemble makes a differential-evolution move (ter Braak 2006) in two halves, as
   emcee's ensembles do: each walker of one half proposes x + gamma (x_a - x_b), a and b two
   distinct walkers of the other half of its own ensemble, gamma = 2.38 / sqrt(2 d) (times
   1 + 1e-4 z, a jitter that keeps the chain irreducible), or gamma = 1 in 10 % of the
   proposals (a jump by the difference of two walkers: from one mode to another), accepted with
   the tempered Metropolis ratio. The half-ensembles of all K temperatures are proposed
   together and evaluated in ONE posterior call of K W / 2 states;
2. neighbouring temperatures propose to exchange the states of their walker j, for every j,
   accepted with min(1, exp((beta_k - beta_{k+1}) (log L_{k+1} - log L_k))).

Each move leaves the product of the tempered densities invariant, so the beta = 1 ensemble
samples the exact posterior; the hotter ensembles, where the likelihood's ridges are wider,
move between modes (a rest heading reached on another whole turn, ``rest_turns``) and pass
such states down by the exchanges. The kept chain is the beta = 1 ensemble's; the stopping
rule is :func:`crashfit.inference.mcmc.run_mcmc`'s (longer than 50 integrated
autocorrelation times, emcee's estimator; R-hat and bulk ESS from arviz on every parameter and
monitored quantity).
"""

from __future__ import annotations

import numpy as np
from emcee.autocorr import integrated_time

from crashfit.errors import InputError
from crashfit.inference.mcmc import (
    SamplerRun,
    _burn_thin,
    columns_settled,
    deferred_interrupt,
    initial_walkers,
    monitored_columns,
    sampler_walkers,
)

__all__ = ["SAMPLER", "TEMPERATURES", "BETA_MIN", "ladder", "run_tempered", "exchange",
           "differential_evolution_step"]

SAMPLER = "de+tempering"
#: temperatures of the ladder, and the smallest beta (the hottest ensemble's)
TEMPERATURES = 4
BETA_MIN = 0.05
#: share of the differential-evolution proposals that jump with gamma = 1
MODE_JUMP_SHARE = 0.1
#: relative jitter of gamma
GAMMA_JITTER = 1e-4


def ladder(count: int = TEMPERATURES, beta_min: float = BETA_MIN) -> np.ndarray:
    """The inverse temperatures beta_k = beta_min^(k / (count - 1)), from 1 down to beta_min."""
    if count < 1 or not (0.0 < beta_min < 1.0):
        raise InputError(f"temperatures: expected at least 1 and 0 < beta_min < 1, got "
                         f"{count} and {beta_min}")
    if count == 1:
        return np.ones(1)
    return beta_min ** (np.arange(count) / (count - 1))


def differential_evolution_step(x, prior, likelihood, beta, log_parts, rng):
    """One differential-evolution step of every tempered ensemble, in place: x (K, W, P),
    prior and likelihood (K, W) their log densities, beta (K,). Returns the acceptance
    (K, W) of the step (0 or 1 per walker)."""
    temperatures, walkers, ndim = x.shape
    half = walkers // 2
    gamma0 = 2.38 / np.sqrt(2 * ndim)
    accepted = np.zeros((temperatures, walkers))
    for first in (0, 1):
        moving = np.arange(half) + first * half
        fixed = np.arange(walkers - half) + (1 - first) * half
        a = rng.integers(0, fixed.size, (temperatures, half))
        b = (a + rng.integers(1, fixed.size, (temperatures, half))) % fixed.size
        gamma = np.where(rng.random((temperatures, half)) < MODE_JUMP_SHARE, 1.0,
                         gamma0 * (1.0 + GAMMA_JITTER * rng.standard_normal((temperatures,
                                                                              half))))
        others = x[:, fixed]
        step = (np.take_along_axis(others, a[..., None], axis=1)
                - np.take_along_axis(others, b[..., None], axis=1))
        proposal = x[:, moving] + gamma[..., None] * step
        new_prior, new_likelihood = (part.reshape(temperatures, half) for part in
                                     log_parts(proposal.reshape(-1, ndim)))
        with np.errstate(invalid="ignore"):
            log_ratio = (new_prior + beta[:, None] * new_likelihood
                         - prior[:, moving] - beta[:, None] * likelihood[:, moving])
        take = np.log(rng.random((temperatures, half))) < np.where(np.isfinite(log_ratio),
                                                                   log_ratio, -np.inf)
        rows, cols = np.nonzero(take)
        x[rows, moving[cols]] = proposal[rows, cols]
        prior[rows, moving[cols]] = new_prior[rows, cols]
        likelihood[rows, moving[cols]] = new_likelihood[rows, cols]
        accepted[rows, moving[cols]] = 1.0
    return accepted


def exchange(x, prior, likelihood, beta, rng) -> np.ndarray:
    """Exchanges of walker j's states between neighbouring temperatures, hottest pair first,
    in place. Returns the acceptance (K - 1, W) of the exchanges."""
    temperatures, walkers, _ = x.shape
    accepted = np.zeros((max(temperatures - 1, 0), walkers))
    for k in range(temperatures - 2, -1, -1):
        with np.errstate(invalid="ignore"):
            log_ratio = (beta[k] - beta[k + 1]) * (likelihood[k + 1] - likelihood[k])
        take = np.log(rng.random(walkers)) < np.where(np.isfinite(log_ratio), log_ratio,
                                                      -np.inf)
        for array in (x, prior, likelihood):
            array[k, take], array[k + 1, take] = array[k + 1, take].copy(), array[k, take].copy()
        accepted[k] = take
    return accepted


def run_tempered(posterior, fit, *, seed: int = 0, walkers: int | None = None,
                 max_steps: int = 20000, check_every: int = 50, rhat_target: float = 1.01,
                 ess_target: float = 1000.0, monitor=None, temperatures: int = TEMPERATURES,
                 beta_min: float = BETA_MIN) -> SamplerRun:
    """Sample the posterior by parallel tempering; bit-for-bit reproducible for a seed.

    ``walkers`` per temperature (default and checks of :func:`mcmc.sampler_walkers`); the
    stopping rule and ``monitor`` as in :func:`mcmc.run_mcmc`, on the beta = 1 ensemble.
    ``posterior`` needs ``log_parts`` (log prior and log likelihood apart).
    """
    ndim = posterior.registry.size
    walkers = sampler_walkers(ndim, walkers, max_steps)
    beta = ladder(temperatures, beta_min)
    rng = np.random.default_rng([seed, 7])
    x = np.stack([initial_walkers(posterior, fit, walkers, rng) for _ in beta])
    prior, likelihood = (part.reshape(beta.size, walkers) for part in
                         posterior.log_parts(x.reshape(-1, ndim)))
    evaluations = x.shape[0] * walkers
    chain = np.empty((max_steps, walkers, ndim))
    log_prob = np.empty((max_steps, walkers))
    moves = np.zeros((beta.size, walkers))
    swaps = np.zeros((max(beta.size - 1, 0), walkers))
    tau = np.full(ndim, np.inf)
    converged = False
    steps = 0
    with deferred_interrupt() as interrupted:
        while steps < max_steps:
            for _ in range(min(check_every, max_steps - steps)):
                moves += differential_evolution_step(x, prior, likelihood, beta,
                                                     posterior.log_parts, rng)
                evaluations += beta.size * walkers
                swaps += exchange(x, prior, likelihood, beta, rng)
                chain[steps] = x[0]
                log_prob[steps] = prior[0] + likelihood[0]
                steps += 1
                if interrupted():
                    raise KeyboardInterrupt
            with np.errstate(invalid="ignore"):  # a walker that stayed put: tau is nan
                tau = integrated_time(chain[:steps], tol=0)
            if np.all(np.isfinite(tau)) and steps > 50 * np.max(tau):
                converged = True
                burn_in, thin = _burn_thin(steps, float(np.max(tau)))
                kept = chain[burn_in:steps:thin]
                columns = [column.T for column in monitored_columns(kept, monitor)]
                if columns_settled(columns, rhat_target, ess_target):
                    break
    tau_max = float(np.max(tau)) if np.all(np.isfinite(tau)) else steps / 50
    burn_in, thin = _burn_thin(steps, tau_max)
    return SamplerRun(
        chain=np.swapaxes(chain[burn_in:steps:thin], 0, 1),
        log_prob=log_prob[burn_in:steps:thin].T,
        acceptance=moves[0] / steps,
        autocorrelation=tau,
        steps=steps,
        burn_in=burn_in,
        thin=thin,
        converged=converged,
        walkers=walkers,
        forward_evaluations=evaluations,
        sampler=SAMPLER,
        tempering={"betas": beta.tolist(),
                   "acceptance": (moves.mean(axis=1) / steps).tolist(),
                   "exchange_acceptance": (swaps.mean(axis=1) / steps).tolist()},
    )
