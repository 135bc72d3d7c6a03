"""Wall time of full fits on a bundled RICSAC case, with convergence figures.

Run: python benchmarks/bench_fit.py [--case CASE.toml] [--scenario separation|rest|scene]
                                    [--synthetic] [--samplers de@500,pmc+independence]
(default case: the bundled RICSAC test 6). ``--synthetic`` replaces the scenario's evidence by
a forward run at the case's measured speeds (every other unknown at its prior median), with
seeded noise at the evidence's sds: a case whose model is known to hold the truth.

Prints the least-squares wall time, then per sampler the MCMC wall time, steps, forward
(walker) evaluations per second, R-hat and bulk ESS (the worst over every parameter and both
delta-Vs, as the stopping rule reads them) and the delta-V means; and the wall-time ratio of
each sampler to the first, measured in this run. ``de@500`` is the sampler of crashfit 0.x
before the independence move: differential evolution throughout, convergence checked every 500
steps, no ESS in the stopping rule; ``de`` is today's default (the same moves, checked every
50 steps, ESS >= 1000 in the rule); ``de+independence`` adds the independence move;
``pmc+independence`` is the batch sampler (crashfit.inference.batch_sampler: an adapted
proposal, then i-SIR chains whose proposals are evaluated in calls of thousands of states),
for which the importance ESS and Pareto k of its proposal are printed too; ``de+tempering``
the tempered ensembles (crashfit.inference.tempering), with their ladder and acceptances.
``NAME/wN`` runs
sampler NAME with N walkers (``--samplers de,de/w36``: the default walkers against 36).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from crashfit.case import load_case
from crashfit.inference._arviz import arviz as az
from crashfit.inference.convex_case import convex_start
from crashfit.inference.forward import ForwardModel
from crashfit.inference.likelihood import Posterior
from crashfit.inference.lsq import fit_least_squares
from crashfit.inference.pipeline import _delta_v  # the fit's own delta-V monitor
from crashfit.inference.samplers import run_sampler
from crashfit.inference.synthetic import synthetic_case

ROOT = Path(__file__).resolve().parents[1]

#: The samplers the benchmark can time: run_sampler keywords.
CONFIGURATIONS = {
    "de+independence": dict(sampler="de+independence"),
    "de+tempering": dict(sampler="de+tempering"),
    "pmc+independence": dict(sampler="pmc+independence"),
    "de": dict(sampler="de"),
    "de@500": dict(sampler="de", check_every=500, ess_target=0.0),
}


def configuration(name: str) -> dict | None:
    """run_sampler keywords of ``name``: a CONFIGURATIONS key, optionally with ``/wN`` for N
    walkers (e.g. ``de/w36``); None when it is neither."""
    base, _, walkers = name.partition("/w")
    if base not in CONFIGURATIONS or (walkers and not walkers.isdigit()):
        return None
    return {**CONFIGURATIONS[base], **({"walkers": int(walkers)} if walkers else {})}


def synthetic_at_measured_speeds(case, seed: int):
    """``case`` with its evidence simulated at the measured speeds (``case.truth``) and every
    other unknown at its prior median, with noise at the evidence's sds (seeded)."""
    forward = ForwardModel(case)
    names = forward.registry.names
    truth = forward.registry.medians().copy()
    for i in (1, 2):
        truth[names.index(f"speed_{i}")] = case.truth[f"speed_{i}"]
    try:
        return synthetic_case(case, truth, np.random.default_rng(seed))
    except ValueError as exc:
        raise SystemExit(f"no synthetic case at the measured speeds: {exc}") from None


def worst_diagnostics(posterior, run):
    """(largest R-hat, smallest bulk ESS) over the parameters and both delta-Vs; the
    delta-V means and sds."""
    chain = run.chain  # (walkers, draws, P)
    predictions = posterior.forward(chain.reshape(-1, chain.shape[-1]), runout=False)
    columns = [chain[:, :, j] for j in range(chain.shape[-1])]
    means = {}
    for i in (1, 2):
        draws = predictions[f"delta_v_{i}"].reshape(chain.shape[:2])
        columns.append(draws)
        means[i] = (float(draws.mean()), float(draws.std()))
    rhat = max(float(az.rhat(column)) for column in columns)
    ess = min(float(az.ess(column, method="bulk")) for column in columns)
    return rhat, ess, means


def posterior_call_times(posterior, sizes=(16, 64), rounds=30) -> dict:
    """Median wall time (ms) of a posterior call on prior draws, per batch size: on the
    calling thread, on every core, and as the run-out chooses by its timings
    (``simulate.run_serially``). The calls are interleaved, so that all see the same load."""
    from crashfit.physics.runout import simulate

    chooser = simulate.run_serially
    modes = {"single thread": lambda n, threads: True,
             "every core": lambda n, threads: n <= simulate.SERIAL_LIMIT, "chosen": chooser}
    rng = np.random.default_rng(1)
    out = {}
    try:
        for size in sizes:
            theta = posterior.registry.sample_prior(rng, size)
            times = {mode: [] for mode in modes}
            for _ in range(rounds):
                for mode, choice in modes.items():
                    simulate.run_serially = choice
                    t0 = time.perf_counter()
                    posterior.log_prob(theta)
                    times[mode].append(time.perf_counter() - t0)
            out[size] = {mode: 1e3 * float(np.median(t)) for mode, t in times.items()}
    finally:
        simulate.run_serially = chooser
    return out


def posterior_rates(posterior, sizes=(16, 64, 8192), seconds=3.0) -> dict:
    """Posterior evaluations per second in calls of each batch size, on prior draws (a new
    draw every call), as a fit makes them: about ``seconds`` of calls per size."""
    rng = np.random.default_rng(2)
    out = {}
    for size in sizes:
        thetas = [posterior.registry.sample_prior(rng, size) for _ in range(8)]
        calls = 0
        t0 = time.perf_counter()
        while time.perf_counter() - t0 < seconds or calls < 2:
            posterior.log_prob(thetas[calls % len(thetas)])
            calls += 1
        out[f"batch {size}"] = calls * size / (time.perf_counter() - t0)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--case", default=str(ROOT / "src/crashfit/data/cases/ricsac-06.toml"))
    parser.add_argument("--scenario", default="separation")
    parser.add_argument("--synthetic", action="store_true")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--samplers", default="de,de+independence,de@500",
                        help=f"comma-separated, from {', '.join(CONFIGURATIONS)}; NAME/wN "
                             f"runs NAME with N walkers")
    parser.add_argument("--max-steps", type=int, default=20000)
    parser.add_argument("--posterior-rates", action="store_true",
                        help="only time posterior calls at batch 16, 64 and 8192")
    parser.add_argument("--baseline", default=None,
                        help="with --posterior-rates: measure this commit's package first")
    parser.add_argument("--json", default=None, help="with --posterior-rates: write them")
    args = parser.parse_args()
    samplers = [name for name in args.samplers.split(",") if name]
    unknown = [name for name in samplers if configuration(name) is None]
    if unknown:
        parser.error(f"--samplers: unknown {', '.join(unknown)}")
    case = load_case(args.case).with_scenario(args.scenario)
    if args.synthetic:
        case = synthetic_at_measured_speeds(case, args.seed)
    if args.posterior_rates:
        return compare_posterior_rates(case, args)
    posterior = Posterior(ForwardModel(case))
    posterior.log_prob(posterior.registry.sample_prior(np.random.default_rng(0), 32))  # warm

    print(f"case: {case.name} [{args.scenario}], {posterior.registry.size} unknowns, load "
          f"average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    if args.synthetic:
        print("truth: " + ", ".join(f"{k} {v:.3f}" for k, v in case.truth.items()))
    if posterior.forward.needs_runout:
        for size, modes in posterior_call_times(posterior).items():
            best = min(modes["single thread"], modes["every core"])
            print(f"posterior call, {size} walkers: " + ", ".join(
                f"{mode} {ms:.2f} ms" for mode, ms in modes.items())
                  + f" (chosen / best of the two: {modes['chosen'] / best:.2f})")
    start = time.perf_counter()
    initial, convex = convex_start(case)
    convex_time = time.perf_counter() - start
    start = time.perf_counter()
    lsq = fit_least_squares(posterior, seed=args.seed, initial=initial)
    lsq_time = time.perf_counter() - start
    print(f"convex momentum solve and bounds: {convex_time:.2f} s ({convex.get('status')})")
    print(f"least squares ({lsq.n_starts} starts, {lsq.n_evaluations} forward evaluations, "
          f"{len(lsq.modes)} modes): {lsq_time:.2f} s")
    times, rates = {}, {}
    for name in samplers:
        start = time.perf_counter()
        run = run_sampler(posterior, lsq, seed=args.seed, progress=False,
                          max_steps=args.max_steps,
                          monitor=lambda theta: _delta_v(posterior.forward, theta),
                          **configuration(name))
        times[name] = wall = time.perf_counter() - start
        rates[name] = run.forward_evaluations / wall
        rhat, ess, means = worst_diagnostics(posterior, run)
        print(f"\nMCMC [{name}]: {wall:.1f} s wall, {run.walkers} walkers x "
              f"({run.warmup} warm-up + {run.steps}) steps, converged (>50 tau): "
              f"{run.converged}, max tau {np.max(run.autocorrelation):.1f} steps, acceptance "
              f"{np.mean(run.acceptance):.2f}, independence moves "
              f"{run.independence_share:.2f} of the kept chain's")
        print(f"  walker evaluations: {run.forward_evaluations:,} -> "
              f"{run.forward_evaluations / wall:,.0f} per second")
        print(f"  worst over parameters and delta-Vs: R-hat {rhat:.4f}, bulk ESS {ess:.0f}")
        if run.proposal:
            p = run.proposal
            print(f"  proposal: {p['components']} t components + {p['defensive_share']:.2f} "
                  f"prior, adapted over {p['adaptation_iterations']} iterations "
                  f"({p['adaptation_evaluations']:,} evaluations); on the chains' "
                  f"{p['draws']:,} proposals: importance ESS {p['importance_ess']:.0f} "
                  f"({100 * p['importance_ess_share']:.2f} %), Pareto k {p['pareto_k']:.2f}")
        if run.tempering:
            t = run.tempering
            print(f"  tempering: betas {', '.join(f'{b:.3g}' for b in t['betas'])}; move "
                  f"acceptance {', '.join(f'{a:.3f}' for a in t['acceptance'])}; exchange "
                  f"acceptance {', '.join(f'{a:.3f}' for a in t['exchange_acceptance'])}")
        print(f"  delta_v_1 mean {means[1][0]:.3f} sd {means[1][1]:.3f} m/s, delta_v_2 mean "
              f"{means[2][0]:.3f} sd {means[2][1]:.3f} m/s"
              + (f" (truth {case.truth['delta_v_1']:.2f}, {case.truth['delta_v_2']:.2f})"
                 if args.synthetic else ""))
    first = samplers[0]
    for name in samplers[1:]:
        print(f"\nwall time {name} / {first}: {times[name] / times[first]:.2f}; walker "
              f"evaluations per second {name} / {first}: {rates[name] / rates[first]:.2f}")


def compare_posterior_rates(case, args) -> None:
    """``--posterior-rates``: posterior evaluations per second at batch 16, 64 and 8192; with
    ``--baseline REF`` those of REF's package first (bench_runout.run_on_commit), and the
    ratios, in one run."""
    from bench_runout import run_on_commit, strip_option

    baseline = None
    if args.baseline:
        baseline = run_on_commit(args.baseline, __file__,
                                 strip_option(sys.argv[1:], "--baseline"))
    posterior = Posterior(ForwardModel(case))
    posterior.log_prob(posterior.registry.sample_prior(np.random.default_rng(0), 32))  # warm
    print(f"case: {case.name} [{args.scenario}], load average {os.getloadavg()[0]:.1f}")
    rates = posterior_rates(posterior)
    for key, rate in rates.items():
        per_call = 1e3 * int(key.split()[1]) / rate
        print(f"  posterior, {key}: {rate:9.0f} evaluations/s ({per_call:.1f} ms a call)")
    if args.json:
        Path(args.json).write_text(json.dumps({"rates": {"posterior": rates}}))
    if baseline is not None:
        old = baseline["rates"]["posterior"]
        print(f"posterior evaluations/s, {args.baseline} ({baseline['commit'][:10]}) -> this "
              "tree, measured in this run")
        for key, rate in rates.items():
            print(f"  {key:<11s} {old[key]:9.0f} -> {rate:9.0f}  x{rate / old[key]:.2f}")


if __name__ == "__main__":
    main()
