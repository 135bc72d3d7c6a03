"""Where a posterior call's time goes: the run-out kernel against everything around it.

Run: python benchmarks/posterior_call_profile.py [--case CASE.toml] [--scenario rest]
                                                  [--walkers 34] [--calls 60]
(default: the bundled RICSAC 6, scenario rest, calls of 34 states: the half-ensemble of the
default 68 walkers). The states are the best 200 of 4 000 prior draws, resampled per call, so
that the run-outs are those of plausible states rather than of the prior's tails.

Prints the wall time of a call, then under cProfile the share of the compiled kernels (the
run-out's batch kernels) and the functions of largest own time: the part of a call that a
faster kernel cannot remove.
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import time
from pathlib import Path

import numpy as np

from crashfit.case import load_case
from crashfit.inference.forward import ForwardModel
from crashfit.inference.likelihood import Posterior

ROOT = Path(__file__).resolve().parents[1]
KERNELS = ("batch_kernel", "batch_kernel_serial")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--case", default=str(ROOT / "src/crashfit/data/cases/ricsac-06.toml"))
    parser.add_argument("--scenario", default="rest")
    parser.add_argument("--walkers", type=int, default=34)
    parser.add_argument("--calls", type=int, default=60)
    args = parser.parse_args()

    posterior = Posterior(ForwardModel(load_case(args.case).with_scenario(args.scenario)))
    rng = np.random.default_rng(0)
    draws = posterior.registry.sample_prior(rng, 4000)
    best = draws[np.argsort(posterior.log_prob(draws))[-200:]]
    batches = [best[rng.integers(0, len(best), args.walkers)] for _ in range(args.calls)]
    posterior.log_prob(batches[0])  # the kernel loaded, the lanes' chooser timed

    start = time.perf_counter()
    for theta in batches:
        posterior.log_prob(theta)
    wall = (time.perf_counter() - start) / args.calls
    print(f"{Path(args.case).name} {args.scenario}: {1e3 * wall:.2f} ms a call of "
          f"{args.walkers} states ({args.walkers / wall:.0f} evaluations/s)")

    profile = cProfile.Profile()
    profile.enable()
    for theta in batches:
        posterior.log_prob(theta)
    profile.disable()
    stats = pstats.Stats(profile)
    total = stats.total_tt
    kernel = sum(own for (_, _, name), (_, _, own, _, _) in stats.stats.items()
                 if name in KERNELS)
    print(f"under cProfile: the run-out kernels {kernel / total:.0%} of the call, "
          f"everything else {1 - kernel / total:.0%}")
    print("largest own time outside the kernels:")
    rows = sorted(((own, calls, f"{Path(path).name}:{line} {name}")
                   for (path, line, name), (_, calls, own, _, _) in stats.stats.items()
                   if name not in KERNELS), reverse=True)
    for own, calls, label in rows[:12]:
        print(f"  {own / total:6.1%}  {calls / args.calls:6.1f} calls a call  {label}")


if __name__ == "__main__":
    main()
