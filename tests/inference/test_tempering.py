"""Parallel tempering of the differential-evolution ensemble: the ladder, the exchange rule,
exactness on a known target, and modes that only the hot ensembles reach."""

import dataclasses
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np
import pytest
from scipy import stats
from synthetic_cases import synthetic_separation_case
from test_multimodal import DIMENSIONS, NAMES, WEIGHTS, two_mode_problem

from crashfit.case.priors import Prior
from crashfit.errors import InputError
from crashfit.inference.lsq import LeastSquaresFit, Mode
from crashfit.inference.parameters import Parameter, ParameterRegistry
from crashfit.inference.pipeline import FitSettings, fit_case
from crashfit.inference.samplers import run_sampler
from crashfit.inference.tempering import exchange, ladder, run_tempered
from crashfit.report.html import report_context


def test_the_ladder_is_geometric_from_one_to_the_smallest_beta():
    betas = ladder(4, 0.05)
    assert betas[0] == 1.0 and betas[-1] == pytest.approx(0.05)
    np.testing.assert_allclose(betas[1:] / betas[:-1], 0.05 ** (1 / 3))
    assert ladder(1, 0.05).tolist() == [1.0]
    with pytest.raises(InputError):
        ladder(3, 1.5)


def test_an_exchange_is_taken_with_its_metropolis_probability():
    rng = np.random.default_rng(0)
    beta = np.array([1.0, 0.25])
    walkers = 20_000
    x = np.stack([np.zeros((walkers, 1)), np.ones((walkers, 1))])
    prior = np.stack([np.full(walkers, -1.0), np.full(walkers, -2.0)])
    # the hot walker is 2 less likely: exchanged with probability exp(-(1 - 0.25) 2)
    likelihood = np.stack([np.zeros(walkers), np.full(walkers, -2.0)])
    taken = exchange(x, prior, likelihood, beta, rng)[0].astype(bool)
    assert abs(taken.mean() - np.exp(-1.5)) < 4 * np.sqrt(np.exp(-1.5) / walkers)
    # an exchanged pair carries its states, priors and likelihoods along; the rest stay
    assert np.all(x[0, taken] == 1.0) and np.all(x[1, taken] == 0.0)
    assert np.all(prior[0, taken] == -2.0) and np.all(likelihood[0, taken] == -2.0)
    assert np.all(x[0, ~taken] == 0.0) and np.all(likelihood[1, ~taken] == -2.0)
    # a hot walker more likely than the cold one is always exchanged
    likelihood = np.stack([np.full(walkers, -3.0), np.zeros(walkers)])
    assert exchange(x, prior, likelihood, beta, rng).all()


@dataclass(frozen=True)
class GaussianPosterior:
    """A correlated Gaussian likelihood under a wide uniform prior."""

    registry: ParameterRegistry
    mean: np.ndarray
    covariance: np.ndarray

    def log_parts(self, theta):
        theta = np.atleast_2d(theta)
        inside = self.registry.in_support(theta)
        z = np.linalg.solve(np.linalg.cholesky(self.covariance), (theta - self.mean).T)
        return (np.where(inside, 0.0, -np.inf),
                np.where(inside, -0.5 * np.sum(z * z, axis=0), -np.inf))

    def log_prob(self, theta):
        prior, likelihood = self.log_parts(theta)
        return prior + likelihood


def _registry(names, low=-10.0, high=10.0):
    prior = Prior("uniform", (low, high))
    return ParameterRegistry(tuple(Parameter(name, "", "", 1.0, name, prior) for name in names),
                             MappingProxyType({}))


def _fit(names, centres, sd):
    modes = tuple(Mode(x=np.asarray(c, dtype=float), cost=0.0, success=True, starts=1)
                  for c in centres)
    return LeastSquaresFit(names=names, best=modes[0].x, cost=0.0,
                           covariance=np.eye(len(names)) * sd ** 2,
                           standard_errors=np.full(len(names), sd), residual_names=(),
                           residuals=np.zeros(0), modes=modes, n_starts=1, n_evaluations=0)


def test_the_cold_ensemble_samples_a_correlated_gaussian_exactly():
    names = ("a", "b", "c")
    mean = np.array([1.0, -2.0, 0.5])
    covariance = np.array([[1.0, 0.8, 0.0], [0.8, 1.0, -0.3], [0.0, -0.3, 0.36]])
    posterior = GaussianPosterior(_registry(names), mean, covariance)
    run = run_tempered(posterior, _fit(names, [mean], 0.5), seed=3, walkers=16,
                       max_steps=8000, ess_target=4000.0)
    assert run.converged
    draws = run.chain.reshape(-1, 3)
    np.testing.assert_allclose(draws.mean(axis=0), mean, atol=0.06)
    np.testing.assert_allclose(np.cov(draws, rowvar=False), covariance, atol=0.08)
    for j in range(3):  # thinned, the draws are about independent: KS on each marginal
        sd = np.sqrt(covariance[j, j])
        assert stats.kstest(draws[::4, j], "norm", args=(mean[j], sd)).pvalue > 1e-3
    tempering = run.tempering
    assert tempering["betas"][0] == 1.0 and len(tempering["betas"]) == 4
    assert all(0.0 < a < 1.0 for a in tempering["exchange_acceptance"])


def test_tempering_finds_a_mode_no_walker_started_in_and_weighs_both_right():
    posterior, fit = two_mode_problem()
    lonely = dataclasses.replace(fit, modes=fit.modes[:1])  # every walker starts in mode 1
    run = run_sampler(posterior, lonely, sampler="de+tempering", seed=2, walkers=32,
                      max_steps=6000, ess_target=2000.0)
    share = float(np.mean(run.chain[:, :, 0] > 0))  # mode 2 is at x0 = +3
    assert abs(share - WEIGHTS[1]) < 0.08, share
    # the differential-evolution ensemble, started so, never leaves mode 1
    plain = run_sampler(posterior, lonely, sampler="de", seed=2, walkers=32, max_steps=6000,
                        check_every=1000, ess_target=2000.0, progress=False)
    assert float(np.mean(plain.chain[:, :, 0] > 0)) < 0.01
    assert run.chain.shape[-1] == DIMENSIONS and len(NAMES) == DIMENSIONS


def test_tempered_runs_are_reproducible_for_a_seed():
    names = ("a", "b")
    posterior = GaussianPosterior(_registry(names), np.zeros(2), np.eye(2))
    fit = _fit(names, [np.zeros(2)], 1.0)
    first, second = (run_tempered(posterior, fit, seed=5, walkers=8, max_steps=200,
                                  check_every=200) for _ in range(2))
    np.testing.assert_array_equal(first.chain, second.chain)
    other = run_tempered(posterior, fit, seed=6, walkers=8, max_steps=200, check_every=200)
    assert not np.array_equal(first.chain, other.chain)


def test_a_fit_with_the_tempered_sampler_reports_its_ladder():
    case, truth = synthetic_separation_case(12)
    result = fit_case(case, FitSettings(method="mcmc", seed=0, max_steps=400, check_every=200,
                                        sampler="de+tempering", progress=False))
    settings = result.attrs["settings"]
    assert settings["sampler"] == "tempered ensembles" and settings["moves"] == "de+tempering"
    assert len(settings["tempering"]["betas"]) == 4
    s = result.summary_dict()["speed_1"]
    assert s["q05"] < truth[0] < s["q95"]
    labels = [label for label, _ in report_context(result)["sampler_rows"]]
    assert "tempering: acceptance of the exchanges, per neighbouring pair" in labels
