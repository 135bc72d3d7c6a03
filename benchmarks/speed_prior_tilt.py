"""Why an uncertain stiffness moves the departure-scenario delta-V up: the speed priors' tilt.

For each bundled case with truth, the posterior of one scenario is computed by importance
sampling from the prior (weights = likelihood; the departure and crush posteriors are broad
enough for this, effective sample sizes in the thousands), once per variant family
(``--variants``): with the case's own priors ("campbell", its Campbell stiffness prior), with A
and B fixed at the prior means ("fixed", App. D's class values), and the speed variants below.
Each is also reweighted to remove the tilt that the priors put on the energy loss: the weights are
divided by the density of log E_L under prior x likelihood-without-the-crush-energy (a
weighted histogram), which makes that density flat, so that the crush energy alone places E_L.
(In the separation scenario the separation velocities constrain E_L themselves, so there the
"tilt removed" weights divide out evidence, not a prior, and effective sample sizes are in the
hundreds.)
It prints, per case, the error of the posterior-mean delta-V of both vehicles (% of measured),
the posterior median of log E_L and the effective sample size, the tilt slope (d log density /
d log E_L of prior x likelihood-without-the-crush-energy, over the central 80 % of the
posterior's log E_L), and per variant the median absolute error over the vehicles.

The "uniform speeds" and "loguniform speeds" variants keep the Campbell prior and give every
unknown impact speed the prior uniform(0, 40) or loguniform(0.5, 40) m/s, whatever the case
file gives (the bundled cases give the uniform one): independent log-uniform speeds are
flat along the overall speed scale, and E_L scales as its square at fixed restitution and
geometry, so log E_L is then nearly flat (no tilt to divide out) within the bounds. Bounds,
chosen before this benchmark was run: 40 m/s is the upper bound the cases already have
(144 km/h, above every staged test); 0.5 m/s (1.8 km/h, about 1 mph) is the slowest speed at
which a car counts as moving, below walking pace and an automatic's idle creep.

    python benchmarks/speed_prior_tilt.py [--scenario departure] [--draws 400000]
        [--variants fixed,campbell,uniform,loguniform]
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics

import numpy as np

from crashfit.case import load_case
from crashfit.case.bundled import bundled_cases
from crashfit.case.priors import Prior
from crashfit.inference.forward import ForwardModel
from crashfit.inference.likelihood import Posterior

FAMILIES = ("fixed", "campbell", "uniform speeds", "loguniform speeds")
#: bounds of the log-uniform speed prior (m/s), set before any run: see the module docstring
LOGUNIFORM_SPEEDS = (0.5, 40.0)


def fixed_stiffness(case):
    """``case`` with each Campbell prior replaced by A and B at its means."""
    inputs = {k: v for k, v in case.inputs.items() if not k.startswith("campbell_")}
    vehicles = []
    for i, vehicle in enumerate(case.vehicles, start=1):
        campbell = vehicle.crush.campbell
        if campbell is None:
            vehicles.append(vehicle)
            continue
        a, b, _ = campbell.stiffness(campbell.b0_mean, 0.0)
        inputs[f"stiffness_a_{i}"], inputs[f"stiffness_b_{i}"] = float(a), float(b)
        vehicles.append(dataclasses.replace(
            vehicle, crush=dataclasses.replace(vehicle.crush, campbell=None)))
    return dataclasses.replace(case, inputs=inputs, vehicles=tuple(vehicles))


def with_speed_prior(case, prior):
    """``case`` with every unknown impact speed given ``prior``."""
    return case.with_values(**{name: prior for name in case.unknowns()
                               if name.startswith("speed_")})


def family_case(base, family):
    """The case of one variant family: "fixed" stiffness, the case's own priors ("campbell"),
    or the Campbell prior with uniform(0, 40) or loguniform(0.5, 40) m/s speeds."""
    if family == "fixed":
        return fixed_stiffness(base)
    if family == "uniform speeds":
        return with_speed_prior(base, Prior("uniform", (0.0, 40.0)))
    if family == "loguniform speeds":
        return with_speed_prior(base, Prior("loguniform", LOGUNIFORM_SPEEDS))
    return base


def weighted_median(x, w):
    order = np.argsort(x)
    cumulative = np.cumsum(w[order])
    return float(np.interp(0.5 * cumulative[-1], cumulative, x[order]))


def importance_draws(case, draws: int, seed: int = 1, chunk: int = 20000):
    """Log likelihood with and without the crush energy, both delta-Vs and log E_L of prior
    draws."""
    forward = ForwardModel(case)
    posterior = Posterior(forward)
    without = dataclasses.replace(case, evidence=tuple(
        e for e in case.evidence if e.kind != "crush_energy"))
    posterior_without = Posterior(ForwardModel(without, registry=forward.registry))
    rng = np.random.default_rng(seed)
    parts = []
    for _ in range(max(1, draws // chunk)):
        theta = forward.registry.sample_prior(rng, chunk)
        out = forward(theta)
        feasible = out["feasible"]
        with np.errstate(all="ignore"):
            parts.append((np.where(feasible, posterior.log_likelihood(out), -np.inf),
                          np.where(feasible, posterior_without.log_likelihood(out), -np.inf),
                          np.column_stack([out["delta_v_1"], out["delta_v_2"]]),
                          np.log(np.maximum(out["energy_loss"], 1e-9))))
    return tuple(np.concatenate(p) for p in zip(*parts, strict=True))


def variant_weights(log_likelihood, log_likelihood_without, log_energy):
    """(plain weights, weights with the prior's tilt in log E_L removed)."""
    weights = np.exp(log_likelihood - np.max(log_likelihood))
    others = np.exp(log_likelihood_without - np.max(log_likelihood_without))
    inside = others > 0
    edges = np.linspace(*np.quantile(log_energy[inside], [0.001, 0.999]), 41)
    density, _ = np.histogram(log_energy, edges, weights=others, density=True)
    index = np.clip(np.digitize(log_energy, edges) - 1, 0, density.size - 1)
    return weights, np.where(weights > 0, weights / np.maximum(density[index], 1e-12), 0.0)


def tilt_slope(log_energy, log_likelihood, log_likelihood_without):
    """Slope of the log density of log E_L under prior x likelihood-without-the-crush-energy,
    fitted over the central 80 % of the posterior's log E_L: the tilt the crush energy meets."""
    weights = np.exp(log_likelihood - np.max(log_likelihood))
    others = np.exp(log_likelihood_without - np.max(log_likelihood_without))
    order = np.argsort(log_energy)
    cumulative = np.cumsum(weights[order])
    low, high = np.interp([0.1 * cumulative[-1], 0.9 * cumulative[-1]], cumulative,
                          log_energy[order])
    edges = np.linspace(low, high, 9)
    density, _ = np.histogram(log_energy, edges, weights=others, density=True)
    middle = 0.5 * (edges[1:] + edges[:-1])
    keep = density > 0
    return float(np.polyfit(middle[keep], np.log(density[keep]), 1)[0])


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="departure")
    parser.add_argument("--draws", type=int, default=400000)
    parser.add_argument("--variants", default="fixed,campbell,uniform,loguniform",
                        help="comma-separated families: fixed, campbell, uniform, loguniform")
    args = parser.parse_args(argv)
    families = [f for f in FAMILIES if f.split()[0] in args.variants.split(",")]
    errors = {name: [] for f in families for name in (f, f"{f}, tilt removed")}
    for path in bundled_cases():
        base = load_case(path)
        if not base.truth or args.scenario not in base.scenarios:
            continue
        base = base.with_scenario(args.scenario)
        measured = np.array([base.truth["delta_v_1"], base.truth["delta_v_2"]])
        cells = []
        for label in families:
            case = family_case(base, label)
            log_l, log_l_without, delta_v, log_energy = importance_draws(case, args.draws)
            plain, flat = variant_weights(log_l, log_l_without, log_energy)
            cells.append(f"{label} tilt slope {tilt_slope(log_energy, log_l, log_l_without):.2f}")
            for name, w in ((label, plain), (f"{label}, tilt removed", flat)):
                error = 100 * ((w[:, None] * delta_v).sum(0) / w.sum() / measured - 1)
                errors[name].extend(np.abs(error).tolist())
                ess = w.sum() ** 2 / np.sum(w * w)
                cells.append(f"{name}: {error[0]:+.1f} {error[1]:+.1f} % (log E_L "
                             f"{weighted_median(log_energy, w):.3f}, ESS {ess:.0f})")
        print(base.name.split(":")[0] + ": " + "; ".join(cells), flush=True)
    print("median abs. delta-V error: " + ", ".join(
        f"{name} {statistics.median(values):.1f} %" for name, values in errors.items()))


if __name__ == "__main__":
    main()
