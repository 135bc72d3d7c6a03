"""The forward chain and the likelihood with uncertain crush inputs: A and B per sample from the
Campbell prior, the crush-energy sd widened by the crush-depth error, and the Jacobian that
makes the crush-energy term the density of the measured profiles' scale."""

import dataclasses

import numpy as np
import pytest
from scipy import stats
from test_calibration_crush_inputs import campbell_case

from crashfit.case import load_case
from crashfit.case.bundled import bundled_case
from crashfit.inference.forward import CAMPBELL_QUANTITIES, ForwardModel
from crashfit.inference.likelihood import Posterior, crush_log_jacobian
from crashfit.inference.lsq import _Objective
from crashfit.physics.crush import (
    crush_energy_kernel,
    crush_energy_moments_under_depth_error,
    crush_moments,
    energy_scale_slope_from_moments,
    pdof_factor,
)


@pytest.fixture(scope="module")
def case():
    return load_case(bundled_case("ricsac-01")).with_scenario("crush")


def _draws(forward, n=64, seed=0):
    return forward.registry.sample_prior(np.random.default_rng(seed), n)


def test_each_sample_carries_its_own_stiffness(case):
    forward = ForwardModel(case)
    theta = _draws(forward)
    out = forward(theta)
    values = forward.registry.values(theta)
    assert set(CAMPBELL_QUANTITIES) <= set(out)
    for i in (1, 2):
        profile = case.vehicles[i - 1].crush
        a, b, b1 = profile.campbell.stiffness(values[f"campbell_b0_{i}"],
                                              values[f"campbell_b1_score_{i}"])
        np.testing.assert_allclose(out[f"crush_stiffness_a_{i}"], a, rtol=1e-12)
        np.testing.assert_allclose(out[f"crush_stiffness_b_{i}"], b, rtol=1e-12)
        np.testing.assert_allclose(out[f"campbell_b1_{i}"], b1, rtol=1e-12)
        # the energy is the CRASH3 energy of the fixed profile at this sample's A and B
        bare = crush_energy_kernel(np.asarray(profile.depths), profile.width, a, b).energy
        ratio = out[f"crush_energy_{i}"] / bare
        assert np.all((ratio >= 1 - 1e-12) & (ratio <= 2 + 1e-12))  # the PDOF factor
    assert np.ptp(out["crush_stiffness_a_1"]) > 0


def test_depth_sd_widens_the_crush_energy_term_by_its_exact_variance(case):
    forward = ForwardModel(case)
    theta = _draws(forward, 16, seed=1)
    out = forward(theta)
    total_variance = 0.0
    for i in (1, 2):
        profile = case.vehicles[i - 1].crush
        a, b = out[f"crush_stiffness_a_{i}"], out[f"crush_stiffness_b_{i}"]
        factor = out[f"crush_energy_{i}"] / crush_energy_kernel(
            np.asarray(profile.depths), profile.width, a, b).energy
        assert np.all(factor >= 1 - 1e-12) and np.all(factor <= pdof_factor(np.pi / 4) + 1e-9)
        _, variance = crush_energy_moments_under_depth_error(
            np.asarray(profile.depths), profile.width, a, b, profile.depth_sd, factor=factor)
        total_variance = total_variance + variance
    relative = np.sqrt(total_variance) / out["crush_energy_total"]
    np.testing.assert_allclose(out["crush_energy_total_relative_sd"], relative, rtol=1e-9)
    assert np.all((relative > 0) & (relative < 0.05))  # 1 cm on 10-40 cm of crush

    sd = case.evidence[0].sd[0]
    posterior = Posterior(forward)
    scale = np.sqrt(sd * sd + relative * relative)
    residual = np.log(out["energy_loss"] / out["crush_energy_total"]) / scale
    np.testing.assert_allclose(posterior.residuals(out)[:, 0], residual, rtol=1e-12)
    expected = (-0.5 * residual * residual - np.log(scale / sd)
                + np.log(out["crush_energy_total_log_slope"]))
    np.testing.assert_allclose(posterior.log_likelihood(out), expected, rtol=1e-12)


def test_no_depth_sd_leaves_the_soft_constraint_and_its_jacobian(case):
    exact = dataclasses.replace(case, vehicles=tuple(
        dataclasses.replace(v, crush=dataclasses.replace(v.crush, depth_sd=0.0))
        for v in case.vehicles))
    forward = ForwardModel(exact)
    theta = _draws(forward, 8, seed=2)
    out = forward(theta)
    assert "crush_energy_total_relative_sd" not in out
    sd = exact.evidence[0].sd[0]
    residual = np.log(out["energy_loss"] / out["crush_energy_total"]) / sd
    expected = -0.5 * residual ** 2 + np.log(out["crush_energy_total_log_slope"])
    np.testing.assert_allclose(Posterior(forward).log_likelihood(out), expected, rtol=1e-12)


def test_the_slope_is_each_sample_s_d_log_e_over_d_log_k(case):
    forward = ForwardModel(case)
    theta = _draws(forward, 32, seed=4)
    out = forward(theta)
    slope = 0.0
    for i in (1, 2):
        profile = case.vehicles[i - 1].crush
        a, b = out[f"crush_stiffness_a_{i}"], out[f"crush_stiffness_b_{i}"]
        factor = out[f"crush_energy_{i}"] / crush_energy_kernel(
            np.asarray(profile.depths), profile.width, a, b).energy
        moments = crush_moments(np.asarray(profile.depths), profile.width)
        slope = slope + energy_scale_slope_from_moments(moments, a, b, factor)
    np.testing.assert_allclose(out["crush_energy_total_log_slope"],
                               slope / out["crush_energy_total"], rtol=1e-12)
    # with the stiffness prior it varies between samples (a larger b0, a smaller slope)
    log_slope = crush_log_jacobian(out)
    assert np.ptp(log_slope) > 0.05
    assert stats.spearmanr(theta[:, forward.registry.index("campbell_b0_1")],
                           log_slope).statistic < 0


def test_the_crush_term_is_a_density_of_the_profiles_scale():
    # int exp(log-likelihood) d log k over the common scale k of the measured profiles is the
    # N(0, sd^2) mass of eps = log(E_L / E_crush(k)) over its range, eps < log(E_L / E_0), E_0
    # the no-damage energy: sd sqrt(2 pi) Phi(log(E_L / E_0) / sd), the same function of E_L
    # for every stiffness. Without the Jacobian it would depend on the stiffness.
    shapes = [np.asarray(v.crush.depths) for v in campbell_case(0.0).vehicles]
    base = campbell_case(0.0)
    forward = ForwardModel(base)
    theta = forward.registry.sample_prior(np.random.default_rng(5), 40)
    theta = theta[forward(theta)["feasible"]][:6]
    log_k = np.linspace(-9.0, 4.0, 1301)
    log_like = np.empty((log_k.size, theta.shape[0]))
    plain = np.empty_like(log_like)
    for j, lk in enumerate(log_k):
        scaled = campbell_case(0.0, [np.exp(lk) * c for c in shapes])
        posterior = Posterior(ForwardModel(scaled))
        out = posterior.forward(theta)
        log_like[j] = posterior.log_likelihood(out)
        plain[j] = log_like[j] - crush_log_jacobian(out)
    out = forward(theta)
    sd = next(e.sd[0] for e in base.evidence if e.kind == "crush_energy")
    no_damage = np.zeros_like(out["crush_energy_total"])
    for i in (1, 2):
        profile = base.vehicles[i - 1].crush
        a, b = out[f"crush_stiffness_a_{i}"], out[f"crush_stiffness_b_{i}"]
        factor = out[f"crush_energy_{i}"] / crush_energy_kernel(
            np.asarray(profile.depths), profile.width, a, b).energy
        no_damage = no_damage + factor * a * a / (2 * b) * profile.width
    separation = Posterior(forward).log_likelihood(out) - (
        -0.5 * np.log(out["energy_loss"] / out["crush_energy_total"]) ** 2 / sd ** 2
        + crush_log_jacobian(out))  # the separation-velocity terms, the same at every k
    mass = np.trapezoid(np.exp(log_like - separation), log_k, axis=0)
    expected = sd * np.sqrt(2 * np.pi) * stats.norm.cdf(np.log(out["energy_loss"] / no_damage)
                                                        / sd)
    np.testing.assert_allclose(mass, expected, rtol=1e-4)
    without = np.trapezoid(np.exp(plain - separation), log_k, axis=0)
    assert np.ptp(without / expected) > 0.05


def test_least_squares_carries_the_jacobian_as_a_pseudo_residual(case):
    forward = ForwardModel(case)
    theta = _draws(forward, 16, seed=6)
    out = forward(theta)
    posterior = Posterior(forward)
    extra = posterior.normaliser_residuals(out)
    assert extra.shape == (theta.shape[0], 1)
    # 0.5 r^2 = log 2 - log slope: minus the Jacobian's log density, up to a constant
    np.testing.assert_allclose(0.5 * extra[:, 0] ** 2, np.log(2.0) - crush_log_jacobian(out),
                               rtol=1e-12, atol=1e-12)
    assert _Objective(posterior).batch(theta).shape[1] == (
        posterior.residuals(out).shape[1] + 1
        + posterior.registry.prior_pseudo_residuals(theta).shape[1])


def test_a_slope_at_or_below_zero_is_infeasible(case):
    forward = ForwardModel(case)
    theta = _draws(forward, 4, seed=3)
    column = forward.registry.index("campbell_b1_score_1")
    theta[:, column] = -50.0  # b1 = mean - 50 sd x sqrt(1 - rho^2) < 0
    out = forward(theta)
    assert np.all(out["campbell_b1_1"] < 0)
    assert not out["feasible"].any()
