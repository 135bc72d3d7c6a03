"""The registry of unknowns: one order, one set of names, priors and supports."""

import numpy as np
import pytest
from synthetic_cases import t_bone_case

from crashfit.inference.parameters import ParameterRegistry, describe, input_dimension


def test_registry_follows_the_case_and_keeps_fixed_inputs():
    case = t_bone_case()
    registry = ParameterRegistry.from_case(case)
    assert registry.names == ("speed_1", "speed_2", "restitution_normal",
                              "restitution_tangential", "normal_angle")
    assert registry.fixed["mass_1"] == 1500.0
    theta = np.array([[10.0, 5.0, 0.2, 0.1, 0.01], [11.0, 6.0, 0.3, -0.1, -0.02]])
    values = registry.values(theta)
    np.testing.assert_array_equal(values["speed_2"], [5.0, 6.0])
    assert float(values["mass_2"]) == 1200.0
    np.testing.assert_array_equal(registry.lower[:4], [1.0, 0.0, -0.2, -0.8])
    assert registry.upper[4] == np.inf


def test_log_prior_is_the_sum_of_the_prior_densities():
    case = t_bone_case()
    registry = ParameterRegistry.from_case(case)
    theta = np.array([[10.0, 5.0, 0.2, 0.1, 0.01]])
    expected = sum(case.inputs[name].logpdf(theta[0, j]) for j, name in
                   enumerate(registry.names))
    assert registry.log_prior(theta)[0] == pytest.approx(float(expected))
    outside = theta.copy()
    outside[0, 2] = 0.9  # restitution_normal outside its uniform support
    assert registry.log_prior(outside)[0] == -np.inf
    assert not registry.in_support(outside)[0]


def test_prior_pseudo_residuals_whiten_normal_priors_only():
    registry = ParameterRegistry.from_case(t_bone_case())
    theta = np.array([[10.0, 5.0, 0.2, 0.1, np.radians(10.0)]])
    r = registry.prior_pseudo_residuals(theta)
    assert r.shape == (1, 1)  # only normal_angle has a normal prior
    assert r[0, 0] == pytest.approx(2.0)


def test_metadata_names_units_and_dimensions():
    assert describe("speed_2") == ("m/s", "km/h", 3.6, "impact speed, vehicle 2")
    assert input_dimension("normal_angle") == "angle"
    assert input_dimension("stiffness_b_1") == "stiffness_b"


def test_loguniform_enters_least_squares_as_box_bounds_only():
    """Flat in log x, a loguniform gives no pseudo-residual; its support bounds the solve, and
    the log prior the samplers use still carries its 1/x density."""
    from crashfit.case.priors import Prior

    prior = Prior("loguniform", (0.5, 40.0))
    registry = ParameterRegistry.from_case(t_bone_case(speed_1=prior))
    column = registry.index("speed_1")
    assert (registry.lower[column], registry.upper[column]) == (0.5, 40.0)
    theta = np.tile(registry.medians(), (3, 1))
    theta[:, column] = [0.5, 3.0, 39.9]
    assert registry.prior_pseudo_residuals(theta).shape == (3, 1)  # normal_angle only
    log_prior = registry.log_prior(theta)
    np.testing.assert_allclose(log_prior - log_prior[0], -np.log(theta[:, column] / 0.5))
