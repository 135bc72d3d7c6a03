"""Least squares and MCMC on synthetic cases from known truth; reproducibility; the Result."""

import json

import numpy as np
import pytest
from synthetic_cases import separation_evidence, synthetic_separation_case, t_bone_case

from crashfit.inference.forward import ForwardModel
from crashfit.inference.likelihood import Posterior
from crashfit.inference.lsq import fit_least_squares
from crashfit.inference.pipeline import FitSettings, fit_case
from crashfit.inference.result import Result
from crashfit.inference.synthetic import synthetic_case


def test_noise_free_synthetic_case_is_recovered_exactly():
    base = t_bone_case(separation_evidence())
    truth = np.array([14.0, 3.0, 0.25, 0.1, 0.0])  # normal angle at its prior mean
    case = synthetic_case(base, truth, np.random.default_rng(0), noise=False)
    fit = fit_least_squares(Posterior(ForwardModel(case)), starts=4, seed=1)
    np.testing.assert_allclose(fit.best, truth, atol=1e-4)
    assert fit.cost < 1e-8


@pytest.mark.parametrize("seed", [11, 12, 13])
def test_least_squares_recovers_truth_within_three_standard_errors(seed):
    case, truth = synthetic_separation_case(seed)
    fit = fit_least_squares(Posterior(ForwardModel(case)), starts=6, seed=seed)
    z = (fit.best - truth) / fit.standard_errors
    assert np.all(np.abs(z) < 3), dict(zip(fit.names, z.round(2), strict=True))
    assert fit.residuals.shape == (7,)


def test_mcmc_intervals_contain_the_truth_and_the_result_round_trips(tmp_path):
    case, truth = synthetic_separation_case(11)
    settings = FitSettings(method="mcmc", seed=3, max_steps=3000, progress=False)
    result = fit_case(case, settings)
    summary = result.summary_dict()
    names = result.parameter_names
    for j, name in enumerate(names):
        s = summary[name]
        assert s["q05"] <= truth[j] <= s["q95"], (name, s, truth[j])
    dv_truth = case.truth["delta_v_1"]
    assert summary["delta_v_1"]["q05"] <= dv_truth <= summary["delta_v_1"]["q95"]
    # the saved result round-trips and its summary has every documented key
    nc, summary_path = result.save(tmp_path / "out")
    loaded = Result.load(nc)
    np.testing.assert_array_equal(loaded.samples("delta_v_2"), result.samples("delta_v_2"))
    assert loaded.attrs["case_sha256"] == case.sha256
    assert loaded.attrs["seed"] == 3
    document = json.loads(summary_path.read_text())
    entry = document["quantities"]["delta_v_1"]
    assert {"mean", "sd", "q05", "q50", "q95", "hdi90_low", "hdi90_high", "r_hat",
            "ess_bulk"} <= set(entry)
    assert not list(tmp_path.glob("out/*.tmp"))


def test_same_case_and_seed_give_identical_results():
    case, _ = synthetic_separation_case(13)
    settings = FitSettings(method="mcmc", seed=5, max_steps=300, check_every=300,
                           progress=False)
    first, second = fit_case(case, settings), fit_case(case, settings)
    for name in ("speed_1", "restitution_tangential", "delta_v_2"):
        np.testing.assert_array_equal(first.samples(name), second.samples(name))
    other = fit_case(case, FitSettings(method="mcmc", seed=6, max_steps=300, check_every=300,
                                       progress=False))
    assert not np.array_equal(first.samples("speed_1"), other.samples("speed_1"))


def test_linearised_method_gives_a_result_too():
    case, truth = synthetic_separation_case(12)
    result = fit_case(case, FitSettings(method="lsq", seed=0))
    s = result.summary_dict()["speed_1"]
    assert s["q05"] < truth[0] < s["q95"]
    assert any("linearised" in w for w in result.attrs["diagnostics"]["warnings"])


def test_rest_positions_alone_recover_the_speeds_through_the_run_out():
    import dataclasses

    from crashfit.case.model import Evidence, RunoutSpec

    rest = tuple(Evidence(name=f"rest_{i}", kind="rest_pose", vehicle=i, value=(0.0, 0.0, 0.0),
                          sd=(0.3, 0.3, np.radians(3.0)), source="test") for i in (1, 2))
    base = t_bone_case(rest + separation_evidence()[2:])
    locked = RunoutSpec(wheel_states=("locked",) * 4)  # skids: the fast, stiff-free run-out
    base = dataclasses.replace(base, vehicles=tuple(
        dataclasses.replace(v, runout=locked) for v in base.vehicles))
    truth = np.array([14.0, 3.0, 0.25, 0.1, 0.0])
    case = synthetic_case(base, truth, np.random.default_rng(4))
    posterior = Posterior(ForwardModel(case))
    assert posterior.forward.needs_runout
    fit = fit_least_squares(posterior, starts=3, seed=4)
    z = (fit.best - truth) / fit.standard_errors
    assert np.all(np.abs(z) < 3), dict(zip(fit.names, z.round(2), strict=True))
    assert fit.standard_errors[0] < 1.0  # rest positions pin the impact speed of vehicle 1


def test_result_of_a_large_thinned_ensemble_builds_without_a_transposition_warning():
    """A thinned ensemble keeps more chains (walkers) than draws; the arrays are (chain, draw)
    by construction, so arviz's guess that they were passed transposed must not reach the
    user, and the dims must stay as given."""
    import warnings

    draws = np.random.default_rng(0).normal(10.0, 1.0, size=(68, 21))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        result = Result.build(parameters={"speed_1": draws}, derived={"delta_v_1": draws / 2},
                              predictive={"rest_pose_1": np.zeros((68, 21, 3))},
                              observed={"rest_pose_1": np.zeros(3)}, attrs={"evidence": []})
    posterior = result.idata.posterior
    assert posterior.sizes["chain"] == 68 and posterior.sizes["draw"] == 21
    np.testing.assert_array_equal(posterior["speed_1"].values, draws)
