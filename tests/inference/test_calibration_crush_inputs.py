"""Simulation-based calibration through the uncertain crush inputs: the stiffness drawn from a
Campbell (b0, b1) prior and the crush depths measured with an error of ``depth_sd``.

Each synthetic case draws its truth from the priors: the impact state and, for both vehicles,
the Campbell line (b0, b1). The true crush profiles have the shapes of the T-bone case's
profiles, scaled by one common factor so that their CRASH3 energy at the true stiffness and
PDOF factor is the true energy loss times exp(-eps), eps ~ N(0, sd^2) with the crush-energy
item's sd (the likelihood's soft constraint, read as a generative model). The measured depths
are the true ones plus independent N(0, depth_sd^2) errors. The fit sees the measured depths,
the Campbell priors and the separation velocities, and must cover the true delta-V, b0 and b1
with its 90 % intervals about 90 % of the time, with ranks uniform, at the bundled cases'
depth_sd (1 cm) and at a stress of 5 cm. The fits are least squares (the linearised posterior),
about a second each; docs/inference.md ("Calibration") compares them with MCMC on 30 cases.

The fit's likelihood is this generator's density. With E_crush(theta, k) = sum_i f_i (A_i k
area_i + B_i k^2 half_square_i + G_i L_i) (CRASH3, the shapes' integrals, f_i the PDOF factors)
and eps = log E_L(theta) - log E_crush(theta, k), the draws (theta, eps) ~ prior x N(0, sd^2),
kept where a scale k > 0 exists, have in (theta, k) the density prior(theta) N(eps; 0, sd^2)
|d eps / dk| on k > 0 (change of variables). So given the profiles' scale the posterior is
prior(theta) N(eps; 0, sd^2) d log E_crush / d log k: the soft constraint times its Jacobian
(``crush_energy_total_log_slope``, ``likelihood.crush_log_jacobian``), as the fit computes it.
The redraws (E_L e^-eps below the no-damage energy f G L) need no term of their own: they are
this density's restriction to k > 0, which every observed profile satisfies. Without the
Jacobian, whose log varies across one case's posterior with a median sd of 0.075 and a
correlation of -0.85 with b0 of car 1, the ranks of that b0 were not uniform at 1 cm (chi-square
p 1.2e-4, docs/inference.md). With a depth error the fit compares E_L with the measured
profiles' energy at an sd widened by the depth error's exact relative variance, and takes the
Jacobian at the measured depths (their non-negative part): first order in the depth error.
"""

import dataclasses
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest
from scipy import stats
from synthetic_cases import separation_evidence, t_bone_case

from crashfit.case.model import CampbellStiffness, Evidence
from crashfit.case.priors import Prior
from crashfit.inference.forward import ForwardModel
from crashfit.inference.pipeline import FitSettings, fit_case
from crashfit.inference.synthetic import synthetic_case
from crashfit.physics.crush import crush_moments, energy_from_moments, stiffness_from_campbell

#: Campbell lines of the two cars: a frontal line through a 3 m/s no-damage speed and a softer
#: side line, each with the bundled cases' relative sds (b0 25 %, b1 15 %) and correlation -0.5
CAMPBELL = (CampbellStiffness(b0_mean=3.0, b0_sd=0.75, b1_mean=25.0, b1_sd=3.75,
                              correlation=-0.5, mass=1500.0, width=1.8, source="synthetic"),
            CampbellStiffness(b0_mean=1.5, b0_sd=0.375, b1_mean=25.0, b1_sd=3.75,
                              correlation=-0.5, mass=1200.0, width=1.8, source="synthetic"))

N_CASES = 100
RANK_DRAWS = 99
CHECKED = ("delta_v_1", "delta_v_2", "campbell_b0_1", "campbell_b0_2", "campbell_b1_1",
           "campbell_b1_2")

#: departure-direction sd (rad), the bundled cases' 10 deg
DEPARTURE_SD = np.radians(10.0)


def motion_evidence(basis: str):
    """Evidence of the motion: both separation velocities, or both departure directions."""
    if basis == "separation":
        return separation_evidence()
    crush = tuple(e for e in separation_evidence() if e.kind == "crush_energy")
    return tuple(Evidence(name=f"departure_{i}", kind="departure_direction", vehicle=i,
                          value=(0.0,), sd=(DEPARTURE_SD,), source="test")
                 for i in (1, 2)) + crush


def campbell_case(depth_sd: float, depths=None, basis: str = "separation"):
    """The T-bone case with Campbell stiffness priors and crush depths measured to ``depth_sd``;
    ``depths`` (two profiles) replaces the measured depths; ``basis`` chooses the motion
    evidence (:func:`motion_evidence`)."""
    base = t_bone_case(motion_evidence(basis))
    inputs = {k: v for k, v in base.inputs.items() if not k.startswith("stiffness_")}
    vehicles = []
    for i, (vehicle, campbell) in enumerate(zip(base.vehicles, CAMPBELL, strict=True), start=1):
        inputs[f"campbell_b0_{i}"] = Prior("truncnormal", (campbell.b0_mean, campbell.b0_sd,
                                                           0.0, np.inf))
        inputs[f"campbell_b1_score_{i}"] = Prior("normal", (0.0, 1.0))
        crush = dataclasses.replace(vehicle.crush, depth_sd=depth_sd, campbell=campbell)
        if depths is not None:
            crush = dataclasses.replace(crush, depths=tuple(float(c) for c in depths[i - 1]))
        vehicles.append(dataclasses.replace(vehicle, crush=crush))
    return dataclasses.replace(base, inputs=inputs, vehicles=tuple(vehicles))


def true_profile_scale(case, theta, eps):
    """The factor k on both profiles at which their CRASH3 energy at theta is E_L exp(-eps).

    Each profile's energy is f (A k area + B k^2 half_square + G L): a quadratic in k. None when
    the target is below the no-damage energy f G L (no crush can absorb so little).
    """
    forward = ForwardModel(case)
    out = forward(theta[None, :])
    if not out["feasible"][0]:
        return None
    values = forward.registry.values(theta[None, :])
    target = float(out["energy_loss"][0]) * np.exp(-eps)
    quadratic = linear = constant = 0.0
    for i, vehicle in enumerate(case.vehicles, start=1):
        profile = vehicle.crush
        a, b, _ = profile.campbell.stiffness(values[f"campbell_b0_{i}"],
                                             values[f"campbell_b1_score_{i}"])
        moments = crush_moments(np.asarray(profile.depths), profile.width)
        factor = float(out[f"crush_energy_{i}"][0] / energy_from_moments(moments, a, b)[0])
        quadratic += factor * float(b[0]) * float(moments.half_square)
        linear += factor * float(a[0]) * float(moments.area)
        constant += factor * float(a[0] ** 2 / (2 * b[0])) * profile.width
    if target <= constant:
        return None
    return (-linear + np.sqrt(linear ** 2 + 4 * quadratic * (target - constant))) / (2 * quadratic)


def synthetic_campbell_case(depth_sd: float, seed: int, basis: str = "separation"):
    """(case the fit sees, truth, generation record): truth from the priors, true profiles from
    the energy loss, measured depths with N(0, depth_sd^2) errors, motion evidence with noise.

    The record holds ``eps`` (the true log(E_L / E_crush)), ``true_depths`` and ``rejected``
    (prior draws whose energy loss no crush could absorb, redrawn).
    """
    prior_case = campbell_case(depth_sd, basis=basis)
    forward = ForwardModel(prior_case)
    rng = np.random.default_rng(3000 + seed)
    crush_sd = next(e.sd[0] for e in prior_case.evidence if e.kind == "crush_energy")
    rejected = 0
    while True:
        theta = forward.registry.sample_prior(rng, 1)[0]
        eps = crush_sd * rng.standard_normal()
        scale = true_profile_scale(prior_case, theta, eps)
        if scale is not None:
            break
        rejected += 1
    true_depths = [scale * np.asarray(v.crush.depths) for v in prior_case.vehicles]
    measured = [c + depth_sd * rng.standard_normal(c.shape) for c in true_depths]
    case = campbell_case(depth_sd, measured, basis)
    # the motion evidence with its noise, as the plain SBC simulates it; the crush-energy item
    # stays a comparison of E_L with the measured profiles' energy
    simulated = synthetic_case(case, theta, rng)
    evidence = tuple(item for item in simulated.evidence if item.kind != "energy_loss")
    evidence += tuple(item for item in case.evidence if item.kind == "crush_energy")
    out = ForwardModel(case)(theta[None, :])
    truth = dict(simulated.truth)
    for i in (1, 2):
        truth[f"campbell_b1_{i}"] = float(out[f"campbell_b1_{i}"][0])
    record = {"eps": float(eps), "true_depths": true_depths, "rejected": rejected}
    return dataclasses.replace(case, evidence=evidence, truth=truth), truth, record


def _one_case(args):
    """Fit one synthetic case; (rank of the truth among RANK_DRAWS draws, covered) per name."""
    depth_sd, seed, method, basis = args
    case, truth, record = synthetic_campbell_case(depth_sd, seed, basis)
    result = fit_case(case, FitSettings(method=method, seed=seed, max_steps=6000, scene=False,
                                        progress=False))
    out = {"rejected": record["rejected"]}
    for name in CHECKED:
        samples = result.samples(name)
        pick = np.random.default_rng(seed).choice(samples.size, RANK_DRAWS, replace=False)
        low, high = np.quantile(samples, [0.05, 0.95])
        out[name] = (int(np.sum(samples[pick] < truth[name])), bool(low <= truth[name] <= high))
    return out


def sbc_outcomes(depth_sd, method="lsq", cases=N_CASES, basis="separation"):
    """:func:`_one_case` over ``cases`` seeds, two processes."""
    with ProcessPoolExecutor(max_workers=2) as pool:
        return list(pool.map(_one_case, [(depth_sd, seed, method, basis)
                                         for seed in range(cases)]))


def test_exact_depths_reproduce_the_generated_crush_energy_error():
    case, truth, record = synthetic_campbell_case(0.0, seed=4)
    forward = ForwardModel(case)
    theta = np.array([[truth[name] for name in forward.registry.names]])
    out = forward(theta)
    log_ratio = np.log(out["energy_loss"][0] / out["crush_energy_total"][0])
    assert log_ratio == pytest.approx(record["eps"], abs=1e-9)
    assert "crush_energy_total_relative_sd" not in out
    for i, campbell in enumerate(CAMPBELL, start=1):
        a, b = stiffness_from_campbell(campbell.mass, campbell.width, truth[f"campbell_b0_{i}"],
                                       truth[f"campbell_b1_{i}"])
        np.testing.assert_allclose(out[f"crush_stiffness_a_{i}"][0], a, rtol=1e-12)
        np.testing.assert_allclose(out[f"crush_stiffness_b_{i}"][0], b, rtol=1e-12)
    # the true profiles keep the T-bone case's shapes
    shapes = [np.asarray(v.crush.depths) for v in t_bone_case().vehicles]
    ratios = np.concatenate([t / s for t, s in zip(record["true_depths"], shapes, strict=True)])
    np.testing.assert_allclose(ratios, ratios[0], rtol=1e-12)


def test_measured_depths_carry_the_stated_error():
    errors = []
    for seed in range(40):
        case, _, record = synthetic_campbell_case(0.02, seed)
        for vehicle, true in zip(case.vehicles, record["true_depths"], strict=True):
            errors.append((np.asarray(vehicle.crush.depths) - true) / 0.02)
            assert vehicle.crush.depth_sd == 0.02
    errors = np.concatenate(errors)
    assert stats.kstest(errors, "norm").pvalue > 0.01


@pytest.mark.slow
@pytest.mark.parametrize("depth_sd", [0.01, 0.05])
def test_simulation_based_calibration_through_campbell_and_depth_error(depth_sd):
    outcomes = sbc_outcomes(depth_sd)
    assert sum(o["rejected"] for o in outcomes) < 0.1 * N_CASES
    for name in CHECKED:
        coverage = np.mean([o[name][1] for o in outcomes])
        assert 0.84 <= coverage <= 0.96, (name, coverage)
        ranks = np.array([o[name][0] for o in outcomes])
        counts = np.bincount(ranks * 10 // (RANK_DRAWS + 1), minlength=10)
        p_value = stats.chisquare(counts).pvalue
        assert p_value > 0.01, (name, counts.tolist(), p_value)
