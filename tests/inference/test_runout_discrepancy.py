"""The run-out discrepancy on rest evidence: the combined sd, its normaliser, and where it acts.

The densities are checked against scipy.stats.norm.logpdf at the combined sd, computed here
from the forward model's predictions independently of the likelihood's code, so a factor error
(f instead of f^2, the measured path instead of the predicted one, a missing normaliser) fails.
"""

import functools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import norm

from crashfit.case import load_case
from crashfit.case.bundled import bundled_case
from crashfit.inference import forward as forward_module
from crashfit.inference.forward import ForwardModel
from crashfit.inference.likelihood import Posterior
from crashfit.inference.lsq import _Objective
from crashfit.inference.runout_discrepancy import (
    NO_RUNOUT_DISCREPANCY,
    RunoutDiscrepancy,
    case_runout_discrepancy,
    rest_log_normaliser,
    rest_normaliser_residuals,
    rest_scales,
)
from crashfit.physics.frames import wrap_angle
from crashfit.physics.runout import simulate_runouts

SIZE = RunoutDiscrepancy(path_fraction=0.2, heading=math.radians(12.0), heading_fraction=0.4,
                         source="test")


@settings(max_examples=60, deadline=None)
@given(st.floats(0.05, 2.0), st.floats(0.01, 0.5), st.floats(0.0, 60.0), st.floats(-8.0, 8.0),
       st.floats(0.0, 1.0), st.floats(0.0, 0.6), st.floats(0.0, 1.0),
       st.lists(st.floats(-5.0, 5.0), min_size=3, max_size=3))
def test_gaussian_at_the_combined_sd_matches_scipy(sd_xy, sd_heading, path, rotation, fraction,
                                                   heading, heading_fraction, miss):
    size = RunoutDiscrepancy(path_fraction=fraction, heading=heading,
                             heading_fraction=heading_fraction)
    sd = np.array([sd_xy, sd_xy, sd_heading])
    angles = np.array([False, False, True])
    scale = rest_scales(sd, angles, np.array([path]), np.array([rotation]), size)
    expected = np.array([math.hypot(sd_xy, fraction * path)] * 2
                        + [math.sqrt(sd_heading ** 2 + heading ** 2
                                     + (heading_fraction * rotation) ** 2)])
    np.testing.assert_allclose(scale[0], expected, rtol=1e-12)
    miss = np.array(miss)
    present = np.ones(3, dtype=bool)
    ours = -0.5 * np.sum((miss / scale[0]) ** 2) + rest_log_normaliser(sd, scale, present)[0]
    # relative to the density at the measurement sd at zero miss, as the likelihood drops
    # constants
    reference = np.sum(norm.logpdf(miss, scale=scale[0]) - norm.logpdf(0.0, scale=sd))
    assert ours == pytest.approx(reference, rel=1e-10, abs=1e-10)
    # the least-squares pseudo-residuals carry the same normaliser
    pseudo = rest_normaliser_residuals(sd, scale, present)
    assert 0.5 * np.sum(pseudo ** 2) == pytest.approx(-rest_log_normaliser(sd, scale, present)[0],
                                                      rel=1e-10, abs=1e-12)


def test_zero_size_is_the_measurement_sd_and_an_absent_component_adds_nothing():
    sd = np.array([0.7, 0.7, 0.2])
    angles = np.array([False, False, True])
    scale = rest_scales(sd, angles, np.array([10.0, 30.0]), np.array([1.0, -4.0]),
                        NO_RUNOUT_DISCREPANCY)
    assert np.array_equal(scale, np.broadcast_to(sd, (2, 3)))
    assert np.array_equal(rest_log_normaliser(sd, scale, np.ones(3, bool)), [0.0, 0.0])
    wide = rest_scales(sd, angles, np.array([10.0]), np.array([1.0]), SIZE)
    only_heading = rest_log_normaliser(sd, wide, np.array([False, False, True]))
    assert only_heading[0] == pytest.approx(-math.log(wide[0, 2] / sd[2]))


@pytest.mark.parametrize("field", ["path_fraction", "heading", "heading_fraction"])
@pytest.mark.parametrize("value", [-0.1, math.nan, math.inf])
def test_bad_sizes_are_refused(field, value):
    with pytest.raises(ValueError, match=field):
        RunoutDiscrepancy(**{field: value})


@pytest.fixture(scope="module")
def rest_case():
    return load_case(bundled_case("ricsac-10")).with_scenario("rest")


@pytest.fixture()
def numpy_runout(monkeypatch):
    monkeypatch.setattr(forward_module, "simulate_runouts",
                        functools.partial(simulate_runouts, backend="numpy"))


def _theta(forward, n=3, seed=1):
    rng = np.random.default_rng(seed)
    medians = forward.registry.medians()
    theta = np.repeat(medians[None, :], n, axis=0)
    for name in ("speed_1", "speed_2", "friction_1", "rolling_resistance_2"):
        j = forward.registry.index(name)
        theta[:, j] *= rng.uniform(0.85, 1.15, n)
    return theta


def test_the_likelihood_adds_exactly_the_combined_sd_density(rest_case, numpy_runout):
    """ll(with) - ll(without) = sum over the rest components of logpdf(miss; combined sd) -
    logpdf(miss; measurement sd), with the path and rotation taken from the predictions."""
    forward = ForwardModel(rest_case)
    theta = _theta(forward)
    out = forward(theta)
    plain = Posterior(forward, runout=NO_RUNOUT_DISCREPANCY).log_likelihood(out)
    wide = Posterior(forward, runout=SIZE).log_likelihood(out)
    expected = np.zeros(theta.shape[0])
    for item in rest_case.evidence:
        if item.kind not in ("rest_pose", "rest_obstacle"):
            continue
        i = item.vehicle
        start = np.column_stack([out[f"runout_start_x_{i}"], out[f"runout_start_y_{i}"]])
        predicted = np.asarray(out[item.name])
        path = np.hypot(predicted[:, 0] - start[:, 0], predicted[:, 1] - start[:, 1])
        for k, (value, sd) in enumerate(zip(item.value, item.sd, strict=True)):
            if not np.isfinite(value):
                continue
            if k < 2:
                miss = predicted[:, k] - value
                combined = np.sqrt(sd ** 2 + (SIZE.path_fraction * path) ** 2)
            else:
                miss = wrap_angle(predicted[:, k] - value)
                rotation = out[f"rest_heading_{i}"] - out[f"runout_start_heading_{i}"]
                combined = np.sqrt(sd ** 2 + SIZE.heading ** 2
                                   + (SIZE.heading_fraction * rotation) ** 2)
            expected += norm.logpdf(miss, scale=combined) - norm.logpdf(miss, scale=sd)
    np.testing.assert_allclose(wide - plain, expected, rtol=1e-9, atol=1e-9)
    # least squares: the term's share of 0.5 |r|^2 (evidence and normaliser pseudo-residuals)
    # is its share of -ll exactly (the crush-depth normaliser is left out of both alike)
    posterior = Posterior(forward, runout=SIZE)
    r = np.concatenate([posterior.residuals(out), posterior.normaliser_residuals(out)], axis=1)
    plain_posterior = Posterior(forward, runout=NO_RUNOUT_DISCREPANCY)
    r_plain = np.concatenate([plain_posterior.residuals(out),
                              plain_posterior.normaliser_residuals(out)], axis=1)
    np.testing.assert_allclose(0.5 * np.sum(r ** 2, axis=1) - 0.5 * np.sum(r_plain ** 2, axis=1),
                               plain - wide, rtol=1e-10)
    assert _Objective(posterior).batch(theta).shape[1] == r.shape[1] + len(
        posterior.registry.prior_pseudo_residuals(theta)[0])


def test_zero_size_recovers_todays_likelihood_exactly(rest_case, numpy_runout):
    forward = ForwardModel(rest_case)
    theta = _theta(forward)
    out = forward(theta)
    default = Posterior(forward)
    assert default.runout == NO_RUNOUT_DISCREPANCY  # the default (docs/inference.md)
    # only the crush-energy Jacobian's pseudo-residual, one per crush-energy item
    crush_items = sum(item.kind == "crush_energy" for item in rest_case.evidence)
    assert default.normaliser_residuals(out).shape == (theta.shape[0], crush_items)
    tiny = Posterior(forward, runout=RunoutDiscrepancy(path_fraction=1e-12, heading=1e-12))
    np.testing.assert_allclose(tiny.log_likelihood(out), default.log_likelihood(out),
                               rtol=1e-12)
    np.testing.assert_allclose(tiny.residuals(out), default.residuals(out), rtol=1e-12)


@pytest.mark.parametrize("scenario", ["separation", "departure", "crush"])
def test_scenarios_without_rest_evidence_are_untouched(scenario):
    case = load_case(bundled_case("ricsac-06")).with_scenario(scenario)
    forward = ForwardModel(case)
    theta = np.repeat(forward.registry.medians()[None, :], 2, axis=0)
    theta[1] *= 1.05
    huge = RunoutDiscrepancy(path_fraction=2.0, heading=1.0, heading_fraction=1.0)
    plain, wide = Posterior(forward), Posterior(forward, runout=huge)
    assert np.array_equal(plain.log_prob(theta), wide.log_prob(theta))
    np.testing.assert_array_equal(wide.normaliser_residuals(forward(theta)),
                                  plain.normaliser_residuals(forward(theta)))


def test_the_case_table_sets_the_size_and_an_override_wins(rest_case):
    assert case_runout_discrepancy(rest_case) == NO_RUNOUT_DISCREPANCY
    given_case = rest_case.__class__(**{**rest_case.__dict__, "runout_discrepancy": {
        "path_fraction": 0.3, "heading": 0.2, "heading_fraction": 0.0, "source": "a study"}})
    assert case_runout_discrepancy(given_case).path_fraction == 0.3
    assert Posterior(ForwardModel(given_case)).runout.heading == 0.2
    assert case_runout_discrepancy(given_case, SIZE) is SIZE
