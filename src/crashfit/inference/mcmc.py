"""Bayesian sampling with emcee (``vectorize=True``: one forward call per batch of walkers).

Walkers start around the least-squares modes with a scatter from the linearised covariance,
kept inside the prior support. Two samplers (``sampler``):

- ``"de"`` (default): differential evolution with a snooker share throughout.
- ``"de+independence"``: a warm-up with differential evolution, then, with the
  warm-up discarded, a mixture of differential-evolution moves and an independence
  Metropolis-Hastings move whose proposal (a mixture of multivariate t, one component per
  least-squares mode the warm-up visits) is fitted to the warm-up and then held fixed, its
  share of the moves its expected acceptance, from one trial call (none where it would mostly
  be rejected). Every
  move leaves the posterior invariant, so the kept chain samples the exact posterior; the
  independence move updates the whole ensemble in one forward call and, where the proposal
  fits, decorrelates in a few steps. On the rest posterior of RICSAC 6 it was not faster
  (``benchmarks/bench_fit.py``), hence not the default.

The run stops at the first check (every ``check_every`` steps) where the kept chain is longer
than 50 integrated autocorrelation times, the R-hat of every parameter and monitored quantity
is at most ``rhat_target`` and their bulk ESS at least ``ess_target``; or when the step budget
runs out. Either way the diagnostics say which.
"""

from __future__ import annotations

import signal
import sys
import threading
from contextlib import contextmanager
from dataclasses import dataclass, field

import emcee
import numpy as np
from scipy.linalg import solve_triangular
from scipy.special import gammaln, logsumexp

from crashfit.errors import InputError
from crashfit.inference._arviz import arviz as az
from crashfit.inference.likelihood import Posterior
from crashfit.inference.lsq import LeastSquaresFit

__all__ = ["SamplerRun", "run_mcmc", "initial_walkers", "mode_masses", "SAMPLERS"]


@dataclass(frozen=True)
class SamplerRun:
    chain: np.ndarray  #: (walkers, draws, P) after burn-in and thinning
    log_prob: np.ndarray  #: (walkers, draws)
    acceptance: np.ndarray  #: per walker
    autocorrelation: np.ndarray  #: integrated autocorrelation time per parameter (steps)
    steps: int
    burn_in: int
    thin: int
    converged: bool  #: steps > 50 tau for every parameter
    walkers: int
    forward_evaluations: int
    sampler: str = "de"  #: one of crashfit.inference.samplers.SAMPLERS
    warmup: int = 0  #: warm-up steps before the kept chain (not in ``steps``)
    independence_share: float = 0.0  #: share of independence moves in the kept chain
    #: the independence proposal's diagnostics ("pmc+independence"): importance ESS, Pareto k
    proposal: dict = field(default_factory=dict)
    #: the tempered sampler's ladder and acceptances ("de+tempering")
    tempering: dict = field(default_factory=dict)


def initial_walkers(posterior: Posterior, fit: LeastSquaresFit, walkers: int,
                    rng: np.random.Generator) -> np.ndarray:
    """Walkers around the least-squares modes (within 5 of the best cost), inside the support."""
    registry = posterior.registry
    modes = _start_modes(fit)
    prior_sd = np.array([p.prior.sd for p in registry.parameters])
    scale = np.sqrt(np.clip(np.diag(fit.covariance), 0, None))
    scale = np.where(np.isfinite(scale) & (scale > 0), np.minimum(scale, prior_sd), prior_sd)
    scale = np.where(np.isfinite(scale) & (scale > 0), scale, 1e-3)
    out = np.empty((walkers, registry.size))
    filled = 0
    for _ in range(100):
        centres = np.array([modes[k % len(modes)].x for k in range(walkers)])
        proposal = centres + 0.5 * scale * rng.standard_normal(centres.shape)
        proposal = registry.clip_inside(proposal)
        good = np.isfinite(posterior.log_prob(proposal))
        take = proposal[good][: walkers - filled]
        out[filled:filled + len(take)] = take
        filled += len(take)
        if filled == walkers:
            return out
        scale = scale * 0.5
    from crashfit.inference.feasibility import why_infeasible

    raise InputError(f"could not place the walkers where the posterior is finite: near the "
                     f"least-squares best fit {why_infeasible(posterior, fit.best)}; expected "
                     f"evidence the model can reach inside the priors")


#: largest chain emcee may hold in memory (walkers x steps x unknowns x 8 bytes)
MAX_CHAIN_BYTES = 4 << 30


def sampler_walkers(ndim: int, walkers: int | None, max_steps: int) -> int:
    """The number of walkers (the default when ``walkers`` is None), checked before sampling:
    an even number of at least twice the unknowns, and a chain that fits in memory."""
    if walkers is not None and (walkers < max(4, 2 * ndim) or walkers % 2):
        raise InputError(f"walkers: {walkers} given, expected an even number of at least "
                         f"{max(4, 2 * ndim)} (twice the {ndim} unknowns; the ensemble moves "
                         f"in two halves)")
    walkers = walkers or max(32, 2 * ((4 * ndim + 1) // 2))
    check_chain_memory(walkers, max_steps, ndim, "walkers")
    return walkers


def check_chain_memory(chains: int, max_steps: int, ndim: int, label: str) -> None:
    """Bad input where ``chains`` x ``max_steps`` x ``ndim`` doubles exceed MAX_CHAIN_BYTES."""
    size = chains * max_steps * ndim * 8
    if size > MAX_CHAIN_BYTES:
        raise InputError(f"steps: {chains} {label} x {max_steps} steps x {ndim} unknowns "
                         f"need {size / 2 ** 30:.1f} GiB for the chain, expected at most "
                         f"{MAX_CHAIN_BYTES / 2 ** 30:.0f} GiB; lower --steps or --walkers")


@contextmanager
def deferred_interrupt():
    """Turn SIGINT into a flag while sampling; yields a function telling whether it came.

    emcee catches every exception raised in the likelihood, KeyboardInterrupt included, and
    prints a traceback before re-raising it; the sampling loop checks the flag instead. In a
    thread other than the main one (a Dask worker) signals cannot be handled: no change.
    """
    if threading.current_thread() is not threading.main_thread():
        yield lambda: False
        return
    received = []

    def handler(signum, frame):
        received.append(signum)

    previous = signal.signal(signal.SIGINT, handler)
    try:
        yield lambda: bool(received)
    finally:
        signal.signal(signal.SIGINT, previous)


def _start_modes(fit: LeastSquaresFit) -> list:
    """The least-squares modes the walkers start in: within 5 of the best cost."""
    return [m for m in fit.modes if m.cost - fit.cost < 5.0] or [fit.modes[0]]


def mode_masses(draws: np.ndarray, modes, registry) -> np.ndarray:
    """Share of the posterior draws (N, P) nearest each mode (distance in prior-sd units)."""
    if not len(modes):
        return np.zeros(0)
    scale = np.array([p.prior.sd if np.isfinite(p.prior.sd) and p.prior.sd > 0 else 1.0
                      for p in registry.parameters])
    centres = np.array([m.x for m in modes])
    distance = np.linalg.norm((draws[:, None, :] - centres[None]) / scale, axis=-1)
    nearest = np.argmin(distance, axis=1)
    return np.bincount(nearest, minlength=len(modes)) / max(1, draws.shape[0])


def _burn_thin(steps: int, tau_max: float) -> tuple[int, int]:
    burn_in = int(min(max(3 * tau_max, 0.1 * steps), 0.5 * steps))
    return burn_in, max(1, int(tau_max / 2))


def _columns(sampler, tau, monitor=None) -> list:
    """The kept, thinned draws (draws, walkers) of every parameter and monitored quantity."""
    burn_in, thin = _burn_thin(sampler.iteration, float(np.max(tau)))
    return monitored_columns(sampler.get_chain(discard=burn_in, thin=thin), monitor)


def monitored_columns(kept: np.ndarray, monitor=None) -> list:
    """One (A, B) column per parameter and monitored quantity of kept draws (A, B, P)."""
    columns = [kept[:, :, j] for j in range(kept.shape[2])]
    if monitor is not None:
        derived = monitor(kept.reshape(-1, kept.shape[2]))
        columns += [np.asarray(v).reshape(kept.shape[:2]) for v in derived.values()]
    return columns


def columns_settled(columns, rhat_target: float, ess_target: float) -> bool:
    """R-hat at most ``rhat_target`` and bulk ESS at least ``ess_target`` for every column
    (chains, draws)."""
    return (max(float(az.rhat(column)) for column in columns) <= rhat_target
            and min(float(az.ess(column, method="bulk")) for column in columns) >= ess_target)


#: Warm-up steps of the "de+independence" sampler (at most a quarter of the step budget).
WARMUP_STEPS = 400
#: The independence proposal: multivariate t with these degrees of freedom, its covariance the
#: warm-up's times this factor squared (heavier tails and a wider body than the posterior, so
#: the importance weights stay bounded).
PROPOSAL_DOF = 5.0
PROPOSAL_WIDTH = 1.3
#: Below this expected acceptance the independence move is left out.
MIN_INDEPENDENCE_SHARE = 0.1
SAMPLERS = ("de", "de+independence")  #: emcee's; crashfit.inference.samplers has them all


class MultivariateTMixture:
    """A mixture of multivariate t densities (weights, means, covariances, common dof)."""

    def __init__(self, weights, means, covariances, dof):
        self.weights = np.asarray(weights, dtype=float) / np.sum(weights)
        self.means = np.asarray(means, dtype=float)
        self.chol = np.linalg.cholesky(np.asarray(covariances, dtype=float))
        self.dof = float(dof)
        d = self.means.shape[1]
        log_det = 2.0 * np.log(np.diagonal(self.chol, axis1=1, axis2=2)).sum(axis=1)
        self._norm = (np.log(self.weights) + gammaln((self.dof + d) / 2)
                      - gammaln(self.dof / 2) - 0.5 * d * np.log(self.dof * np.pi)
                      - 0.5 * log_det)

    def component_log_densities(self, x: np.ndarray) -> np.ndarray:
        """(K, N) log of weight_k t_k(x), the mixture's terms."""
        d = self.means.shape[1]
        out = np.empty((len(self.weights), x.shape[0]))
        for k in range(len(self.weights)):
            z = solve_triangular(self.chol[k], (x - self.means[k]).T, lower=True)
            out[k] = self._norm[k] - 0.5 * (self.dof + d) * np.log1p(
                np.sum(z * z, axis=0) / self.dof)
        return out

    def log_density(self, x: np.ndarray) -> np.ndarray:
        return logsumexp(self.component_log_densities(x), axis=0)

    def sample(self, count: int, random) -> np.ndarray:
        """``count`` draws with ``random`` (a numpy RandomState: emcee's)."""
        d = self.means.shape[1]
        component = np.searchsorted(np.cumsum(self.weights), random.rand(count) * (1 - 1e-12))
        z = random.randn(count, d)
        scale = np.sqrt(self.dof / random.chisquare(self.dof, count))
        return self.means[component] + np.einsum("nij,nj->ni", self.chol[component],
                                                 z) * scale[:, None]


def independence_move(proposal: MultivariateTMixture):
    """emcee move: every walker proposes a draw of ``proposal``, accepted with the
    Metropolis-Hastings ratio p(x') q(x) / (p(x) q(x'))."""

    def propose(coords, random):
        new = proposal.sample(coords.shape[0], random)
        return new, proposal.log_density(coords) - proposal.log_density(new)

    return emcee.moves.MHMove(propose)


def fit_proposal(draws: np.ndarray, modes, registry) -> MultivariateTMixture:
    """The independence proposal from warm-up draws (N, P): one t component per least-squares
    mode holding enough of the draws (nearest mode in prior-sd units), else one in all."""
    d = draws.shape[1]
    groups = [draws]
    if len(modes) > 1:
        scale = np.array([p.prior.sd if np.isfinite(p.prior.sd) and p.prior.sd > 0 else 1.0
                          for p in registry.parameters])
        centres = np.array([m.x for m in modes])
        nearest = np.argmin(np.linalg.norm((draws[:, None, :] - centres[None]) / scale,
                                           axis=-1), axis=1)
        split = [draws[nearest == k] for k in range(len(modes))]
        split = [g for g in split if len(g) >= 10 * d]
        if split:
            groups = split
    weights = [len(g) for g in groups]
    means = [g.mean(axis=0) for g in groups]
    covariances = []
    for g in groups:
        cov = np.atleast_2d(np.cov(g, rowvar=False))
        cov = cov + np.diag(1e-12 * np.maximum(np.diag(cov), 1e-300))  # positive definite
        covariances.append(PROPOSAL_WIDTH ** 2 * cov)
    return MultivariateTMixture(weights, means, covariances, PROPOSAL_DOF)


def independence_share(proposal: MultivariateTMixture, draws: np.ndarray,
                       log_prob: np.ndarray, proposed: np.ndarray,
                       proposed_log_prob: np.ndarray) -> float:
    """The share of independence moves: their expected acceptance at stationarity, estimated
    by pairing warm-up draws x (with their log posterior) with proposal draws x' (with
    theirs): the mean of min(1, w(x') / w(x)), w = p / q. At most 1/2, and none below
    ``MIN_INDEPENDENCE_SHARE``, where its calls would be spent on proposals it rejects."""
    count = min(len(draws), len(proposed))
    if count < 2:
        return 0.0
    with np.errstate(invalid="ignore", over="ignore"):
        log_w = log_prob[:count] - proposal.log_density(draws[:count])
        log_w_new = proposed_log_prob[:count] - proposal.log_density(proposed[:count])
        ratio = np.exp(np.minimum(log_w_new - log_w, 0.0))
    acceptance = float(np.mean(np.where(np.isfinite(ratio), ratio, 0.0)))
    return min(0.5, acceptance) if acceptance >= MIN_INDEPENDENCE_SHARE else 0.0


def _de_moves(several_modes: bool):
    moves = [(emcee.moves.DEMove(), 0.8), (emcee.moves.DESnookerMove(), 0.2)]
    if several_modes:
        # walkers start in every mode; a share of differential-evolution jumps with gamma = 1
        # (ter Braak 2006) carries a walker by the difference of two others, i.e. from one mode
        # to another, so the mass of each mode can settle instead of staying as seeded
        moves = [(emcee.moves.DEMove(), 0.7), (emcee.moves.DESnookerMove(), 0.2),
                 (emcee.moves.DEMove(gamma0=1.0), 0.1)]
    return moves


def _advance(sampler, state, steps, show, interrupted):
    """``steps`` more steps (Ctrl-C stops between steps, outside emcee's wrapper)."""
    for step in sampler.sample(state, iterations=steps, progress=show,
                               skip_initial_state_check=True):
        state = step
        if interrupted():
            raise KeyboardInterrupt
    return state


def _settled(sampler, tau, monitor, rhat_target, ess_target) -> bool:
    """R-hat at most ``rhat_target`` and bulk ESS at least ``ess_target``, for every parameter
    and monitored quantity."""
    columns = [np.swapaxes(column, 0, 1) for column in _columns(sampler, tau, monitor)]
    return columns_settled(columns, rhat_target, ess_target)


def run_mcmc(posterior: Posterior, fit: LeastSquaresFit, *, seed: int = 0,
             walkers: int | None = None, max_steps: int = 20000, check_every: int = 50,
             rhat_target: float = 1.01, ess_target: float = 1000.0, monitor=None,
             progress: bool | None = None, sampler: str = "de",
             warmup: int = WARMUP_STEPS) -> SamplerRun:
    """Sample the posterior; bit-for-bit reproducible for a given seed.

    Stops at the first check where the kept chain is longer than 50 autocorrelation times AND
    the rank-normalised split R-hat of every parameter, and of every quantity ``monitor``
    returns (a function of theta (N, P) giving a dict of (N,) arrays, e.g. both delta-Vs), is
    at most ``rhat_target`` and their bulk ESS at least ``ess_target``; or at ``max_steps``
    (warm-up included).
    """
    if sampler not in SAMPLERS:
        raise InputError(f"sampler: must be one of {', '.join(SAMPLERS)}, got {sampler!r}")
    ndim = posterior.registry.size
    walkers = sampler_walkers(ndim, walkers, max_steps)
    rng = np.random.default_rng(seed)
    start = initial_walkers(posterior, fit, walkers, rng)
    counter = {"n": 0}

    def log_prob(theta):
        counter["n"] += theta.shape[0]
        return posterior.log_prob(theta)

    modes = _start_modes(fit)
    moves = _de_moves(len(modes) > 1)
    state = emcee.State(start, random_state=np.random.RandomState(seed).get_state())
    show = sys.stderr.isatty() if progress is None else progress
    converged = False
    tau = np.full(ndim, np.inf)
    warm = 0
    share = 0.0
    with deferred_interrupt() as interrupted:
        if sampler == "de+independence":
            warm = min(int(warmup), max_steps // 4)
            ensemble = emcee.EnsembleSampler(walkers, ndim, log_prob, vectorize=True,
                                             moves=moves)
            state = _advance(ensemble, state, warm, show, interrupted)
            draws = ensemble.get_chain(discard=warm // 2).reshape(-1, ndim)
            proposal = fit_proposal(draws, modes, posterior.registry)
            # a trial: one forward call on proposal draws, paired with the last warm-up draws
            trial = proposal.sample(4 * walkers, np.random.RandomState([seed, 3]))
            last = slice(-4 * walkers, None)
            share = independence_share(
                proposal, draws[last],
                ensemble.get_log_prob(discard=warm // 2).reshape(-1)[last], trial,
                log_prob(trial))
            if share > 0:
                moves = ([(independence_move(proposal), share)]
                         + [(m, (1 - share) * w) for m, w in moves])
        ensemble = emcee.EnsembleSampler(walkers, ndim, log_prob, vectorize=True, moves=moves)
        budget = max_steps - warm
        while ensemble.iteration < budget:
            state = _advance(ensemble, state, min(check_every, budget - ensemble.iteration),
                             show, interrupted)
            with np.errstate(invalid="ignore"):  # a walker that stayed put: tau is nan
                tau = ensemble.get_autocorr_time(tol=0)
            if np.all(np.isfinite(tau)) and ensemble.iteration > 50 * np.max(tau):
                converged = True
                if _settled(ensemble, tau, monitor, rhat_target, ess_target):
                    break
    tau_max = float(np.max(tau)) if np.all(np.isfinite(tau)) else ensemble.iteration / 50
    burn_in, thin = _burn_thin(ensemble.iteration, tau_max)
    chain = ensemble.get_chain(discard=burn_in, thin=thin)  # (draws, walkers, P)
    log_p = ensemble.get_log_prob(discard=burn_in, thin=thin)
    return SamplerRun(
        chain=np.swapaxes(chain, 0, 1),
        log_prob=log_p.T,
        acceptance=ensemble.acceptance_fraction,
        autocorrelation=tau,
        steps=ensemble.iteration,
        burn_in=burn_in,
        thin=thin,
        converged=converged,
        walkers=walkers,
        forward_evaluations=counter["n"],
        sampler=sampler,
        warmup=warm,
        independence_share=share,
    )
