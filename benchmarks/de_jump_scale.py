"""The differential-evolution jump scale on a bundled rest posterior: acceptance, integrated
autocorrelation and the log-density's autocorrelation, per move set, in one run.

Run: python benchmarks/de_jump_scale.py [--case CASE.toml] [--scenario rest] [--steps 4000]
                                        [--variants default,half,mix]

Every variant starts from the same ensemble: the default sampler's walkers after a 1 000-step
warm-up from the least-squares start (crashfit.inference.mcmc.initial_walkers, seed 0), so
the figures compare the moves at stationarity, not their burn-in. ``default`` is the fit's
move set (differential evolution with gamma = 2.38 / sqrt(2 d), 80 %, and snooker, 20 %);
``half`` halves gamma; ``mix`` splits the differential-evolution share in three, at gamma,
gamma / 2 and gamma / 4. A mixture of moves that each leave the posterior invariant leaves it
invariant, so each variant samples the same exact posterior.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import emcee
import numpy as np

from crashfit.case import load_case
from crashfit.inference import mcmc
from crashfit.inference.convex_case import convex_start
from crashfit.inference.forward import ForwardModel
from crashfit.inference.likelihood import Posterior
from crashfit.inference.lsq import fit_least_squares

ROOT = Path(__file__).resolve().parents[1]
WARMUP = 1000


def move_sets(ndim: int) -> dict:
    gamma = 2.38 / np.sqrt(2 * ndim)
    snooker = (emcee.moves.DESnookerMove(), 0.2)
    return {
        "default": mcmc._de_moves(False),
        "half": [(emcee.moves.DEMove(gamma0=0.5 * gamma), 0.8), snooker],
        "mix": [(emcee.moves.DEMove(gamma0=f * gamma), 0.8 / 3) for f in (1.0, 0.5, 0.25)]
        + [snooker],
    }


def log_density_autocorrelation(log_prob: np.ndarray, lag: int) -> float:
    """Mean over the walkers of the lag-``lag`` autocorrelation of log p (steps, walkers)."""
    x = log_prob - log_prob.mean(axis=0)
    return float(np.mean(np.sum(x[lag:] * x[:-lag], axis=0) / np.sum(x * x, axis=0)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--case", default=str(ROOT / "src/crashfit/data/cases/ricsac-06.toml"))
    parser.add_argument("--scenario", default="rest")
    parser.add_argument("--steps", type=int, default=4000)
    parser.add_argument("--variants", default="default,half,mix")
    args = parser.parse_args()
    case = load_case(args.case).with_scenario(args.scenario)
    posterior = Posterior(ForwardModel(case))
    ndim = posterior.registry.size
    sets = move_sets(ndim)
    variants = args.variants.split(",")
    unknown = [v for v in variants if v not in sets]
    if unknown:
        parser.error(f"--variants: unknown {', '.join(unknown)}; expected {', '.join(sets)}")
    initial, _ = convex_start(case)
    lsq = fit_least_squares(posterior, seed=0, initial=initial)
    walkers = mcmc.sampler_walkers(ndim, None, args.steps)
    start = mcmc.initial_walkers(posterior, lsq, walkers, np.random.default_rng(0))
    warm = emcee.EnsembleSampler(walkers, ndim, posterior.log_prob, vectorize=True,
                                 moves=sets["default"])
    warm.run_mcmc(start, WARMUP, progress=False)
    start = warm.get_chain()[-1]
    print(f"case: {case.name} [{args.scenario}], {ndim} unknowns, {walkers} walkers, "
          f"{args.steps} steps after a {WARMUP}-step warm-up")
    for name in variants:
        sampler = emcee.EnsembleSampler(walkers, ndim, posterior.log_prob, vectorize=True,
                                        moves=sets[name])
        t0 = time.perf_counter()
        sampler.run_mcmc(start, args.steps, progress=False)
        wall = time.perf_counter() - t0
        tau = emcee.autocorr.integrated_time(sampler.get_chain(), tol=0)
        log_prob = sampler.get_log_prob()
        print(f"{name}: {wall:.0f} s, acceptance {sampler.acceptance_fraction.mean():.3f}, "
              f"integrated autocorrelation max {tau.max():.0f} mean {tau.mean():.0f} steps, "
              f"log p autocorrelation at lag 50 "
              f"{log_density_autocorrelation(log_prob, 50):.2f}, at lag 200 "
              f"{log_density_autocorrelation(log_prob, 200):.2f}", flush=True)


if __name__ == "__main__":
    main()
