"""Prior distributions: densities, quantiles, moments and scaling against scipy and identities."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import integrate, stats

from crashfit.case.priors import Prior

PRIORS = [
    Prior("uniform", (-0.3, 0.7)),
    Prior("normal", (0.75, 0.08)),
    Prior("truncnormal", (10.0, 4.0, 0.0, 12.0)),
    Prior("truncnormal", (0.0, 1.0, 3.0, math.inf)),
    Prior("truncnormal", (0.0, 1.0, -math.inf, math.inf)),
    Prior("lognormal", (4700.0, 0.2)),
    Prior("loguniform", (0.5, 40.0)),
    Prior("loguniform", (1e-3, 1e3)),
]


def _scipy(prior):
    p = prior.params
    if prior.kind == "uniform":
        return stats.uniform(p[0], p[1] - p[0])
    if prior.kind == "normal":
        return stats.norm(p[0], p[1])
    if prior.kind == "truncnormal":
        return stats.truncnorm((p[2] - p[0]) / p[1], (p[3] - p[0]) / p[1], p[0], p[1])
    if prior.kind == "loguniform":
        return stats.loguniform(p[0], p[1])
    return stats.lognorm(p[1], scale=p[0])


@pytest.mark.parametrize("prior", PRIORS, ids=str)
def test_matches_scipy(prior):
    reference = _scipy(prior)
    u = np.linspace(0.01, 0.99, 41)
    x = reference.ppf(u)
    np.testing.assert_allclose(prior.ppf(u), x, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(prior.logpdf(x), reference.logpdf(x), rtol=1e-9, atol=1e-9)
    assert prior.mean == pytest.approx(reference.mean(), rel=1e-9)
    assert prior.sd == pytest.approx(reference.std(), rel=1e-7)
    assert prior.median == pytest.approx(reference.median(), rel=1e-9, abs=1e-12)


@pytest.mark.parametrize("prior", PRIORS, ids=str)
def test_density_integrates_to_one(prior):
    lo, hi = prior.ppf(np.array([1e-12, 1 - 1e-12]))
    lo, hi = max(lo, prior.support[0]), min(hi, prior.support[1])
    total, _ = integrate.quad(lambda x: math.exp(prior.logpdf(x)), lo, hi, limit=200)
    assert total == pytest.approx(1.0, abs=1e-6)


@pytest.mark.parametrize("prior", PRIORS, ids=str)
def test_logpdf_never_nan_and_minus_inf_outside(prior):
    x = np.array([np.nan, -np.inf, np.inf, -1e300, 1e300, 0.0, -1.0])
    out = prior.logpdf(x)
    assert not np.any(np.isnan(out))
    lo, hi = prior.support
    assert out[0] == -np.inf
    outside = (x < lo) | (x > hi)
    assert np.all(out[outside] == -np.inf)


def test_far_tail_truncnormal_is_accurate():
    prior = Prior("truncnormal", (0.0, 1.0, 30.0, 31.0))  # Phi differences underflow naively
    assert np.isfinite(prior.logpdf(np.array([30.5])))[0]
    assert 30.0 <= prior.median <= 31.0
    assert prior.mean == pytest.approx(30.033, abs=2e-3)  # ~ lo + 1/lo for a far tail


def test_sample_reproducible_and_inside_support():
    prior = Prior("truncnormal", (10.0, 4.0, 0.0, 12.0))
    a = prior.sample(np.random.default_rng(3), 1000)
    b = prior.sample(np.random.default_rng(3), 1000)
    np.testing.assert_array_equal(a, b)
    assert a.shape == (1000,) and a.min() >= 0 and a.max() <= 12
    assert abs(a.mean() - prior.mean) < 4 * prior.sd / math.sqrt(1000)


@settings(max_examples=60)
@given(st.sampled_from(PRIORS), st.floats(min_value=1e-3, max_value=1e3))
def test_scaled_is_the_distribution_of_the_scaled_variable(prior, factor):
    scaled = prior.scaled(factor)
    u = np.array([0.1, 0.5, 0.9])
    np.testing.assert_allclose(scaled.ppf(u), factor * prior.ppf(u), rtol=1e-9)
    x = prior.ppf(u)
    # density transforms with the Jacobian 1/factor
    np.testing.assert_allclose(scaled.logpdf(factor * x), prior.logpdf(x) - math.log(factor),
                               rtol=1e-9, atol=1e-9)
    if prior.kind == "lognormal":
        assert scaled.params[1] == prior.params[1]


@pytest.mark.parametrize(("kind", "params", "fragment"), [
    ("uniform", (2.0, 1.0), "lo < hi"),
    ("uniform", (1.0, 1.0), "lo < hi"),
    ("uniform", (0.0, math.inf), "finite"),
    ("normal", (0.0, 0.0), "sd > 0"),
    ("normal", (0.0, -1.0), "sd > 0"),
    ("normal", (math.nan, 1.0), "NaN"),
    ("truncnormal", (0.0, 1.0, 1.0, 0.0), "lo < hi"),
    ("truncnormal", (0.0, 1e-3, 1e3, 1e3 + 1), "no probability mass"),
    ("lognormal", (0.0, 0.2), "median > 0"),
    ("lognormal", (1.0, 0.0), "sd_log > 0"),
    ("loguniform", (0.0, 40.0), "lo > 0"),
    ("loguniform", (-1.0, 40.0), "lo > 0"),
    ("loguniform", (40.0, 0.5), "lo < hi"),
    ("loguniform", (0.5, 0.5), "lo < hi"),
    ("loguniform", (0.5, math.inf), "finite"),
    ("loguniform", (0.5,), "takes 2 parameters"),
    ("normal", (1.0,), "takes 2 parameters"),
    ("beta", (1.0, 1.0), "unknown prior kind"),
    ("normal", ("a", 1.0), "must be numbers"),
])
def test_bad_parameters(kind, params, fragment):
    with pytest.raises(ValueError, match=fragment):
        Prior(kind, params)


def test_scaled_refuses_non_positive_factor():
    with pytest.raises(ValueError, match="> 0"):
        Prior("normal", (1.0, 1.0)).scaled(-1.0)


@pytest.mark.parametrize("prior", [p for p in PRIORS if p.kind != "normal"], ids=str)
def test_ppf_inverts_the_cdf(prior):
    """ppf(F(x)) = x, with F the integral of the density from the lower end of the support."""
    lo = max(prior.support[0], float(prior.ppf(np.array(1e-12))))
    x = prior.ppf(np.linspace(0.05, 0.95, 7))
    cdf = [integrate.quad(lambda t: math.exp(prior.logpdf(t)), lo, xi, limit=200)[0]
           for xi in x]
    np.testing.assert_allclose(prior.ppf(np.array(cdf)), x, rtol=1e-6, atol=1e-6 * prior.sd)


@settings(max_examples=60)
@given(lo=st.floats(min_value=1e-6, max_value=1e3),
       decades=st.floats(min_value=0.05, max_value=8.0),
       u=st.lists(st.floats(min_value=0.0, max_value=1.0), min_size=2, max_size=2))
def test_loguniform_is_flat_in_log(lo, decades, u):
    """The density of log x is 1 / log(hi/lo) everywhere in the support: p(x) x is constant,
    the ppf is linear in log x, and it carries the bounds at u = 0 and 1."""
    hi = lo * 10.0 ** decades
    prior = Prior("loguniform", (lo, hi))
    x = prior.ppf(np.array(u))
    log_density_of_log_x = prior.logpdf(x) + np.log(x)
    np.testing.assert_allclose(log_density_of_log_x, -math.log(math.log(hi / lo)), rtol=1e-9,
                               atol=1e-9)
    np.testing.assert_allclose(np.log(x), math.log(lo) + np.array(u) * math.log(hi / lo),
                               rtol=1e-9, atol=1e-9)
    assert prior.ppf(np.array(0.0)) == pytest.approx(lo, rel=1e-12)
    assert prior.ppf(np.array(1.0)) == pytest.approx(hi, rel=1e-12)
    assert prior.logpdf(np.array([lo * (1 - 1e-9), hi * (1 + 1e-9)])).max() == -np.inf


def test_loguniform_draws_are_flat_in_log():
    prior = Prior("loguniform", (0.5, 40.0))
    draws = prior.sample(np.random.default_rng(7), 20000)
    scaled = (np.log(draws) - math.log(0.5)) / math.log(80.0)
    assert stats.kstest(scaled, "uniform").pvalue > 0.01
