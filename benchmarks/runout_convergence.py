"""Convergence study of the run-out integrator: rest poses against the converged answer.

For each tyre scenario of ``bench_runout`` and each tolerance, prints the largest and the 99th
percentile rest-position difference (cm) and the largest rest-heading difference (deg) from the
same kernel at tolerance 1e-10, over a batch of seeded separation states; and, once per
scenario, how far that converged answer is from the solve_ivp reference on the first states.
With ``--cases ricsac-06,ricsac-10`` it does the same on the run-outs (both cars) of those
cases' rest posteriors, at draws around their least-squares modes and at prior draws (as
``bench_runout_cost.py`` builds them), and prints how many rest poses are over 1 cm off.

    python benchmarks/runout_convergence.py [--n 2000] [--backend numba|numpy] [--tolerances ...]
                                            [--cases ricsac-06,ricsac-10] [--n-cases 500]
"""

from __future__ import annotations

import argparse

import numpy as np
from bench_runout import SCENARIOS, VEHICLE, separation_states

from crashfit.physics.runout import simulate_runout, simulate_runout_reference


def rest_differences(a, b):
    position = np.hypot(*(a[..., :2] - b[..., :2]).T)
    heading = np.degrees(np.abs(a[..., 2] - b[..., 2]))
    return position, heading


def posterior_convergence(case, n, tolerances, backend):
    """The study on the run-outs a rest posterior asks for (both cars in one call)."""
    from bench_runout_cost import CASES, posterior_runs

    from crashfit.physics.runout import simulate_runouts

    for around in (True, False):
        runs, kept = posterior_runs(CASES[case], n, around)

        def rest(runs=runs, **keywords):
            return np.concatenate([r.rest_pose for r in simulate_runouts(runs, backend=backend,
                                                                        **keywords)])

        converged = rest(tolerance=1e-10, max_steps=10**6)
        where = "draws around the least-squares modes" if around else "prior draws"
        print(f"\n{case} rest posterior, {where}: {converged.shape[0]} run-outs "
              f"({kept} draws, both cars)")
        print("  tolerance   max (cm)   p99 (cm)   max (deg)   over 1 cm")
        for tol in tolerances:
            position, heading = rest_differences(rest(tolerance=tol), converged)
            print(f"  {tol:9.1e}  {position.max() * 100:9.3f}  "
                  f"{np.quantile(position, 0.99) * 100:9.3f}  {heading.max():10.4f}  "
                  f"{int((position > 0.01).sum()):9d}")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=2000)
    parser.add_argument("--n-ref", type=int, default=5)
    parser.add_argument("--backend", default="numba", choices=("numpy", "numba"))
    parser.add_argument("--tolerances", default="1e-3,5e-4,2e-4,1e-4,5e-5")
    parser.add_argument("--cases", default="",
                        help="rest posteriors to study too, e.g. ricsac-06,ricsac-10")
    parser.add_argument("--n-cases", type=int, default=500,
                        help="draws of each case's posterior, around its modes and prior")
    parser.add_argument("--skip-scenarios", action="store_true")
    args = parser.parse_args(argv)
    tolerances = [float(t) for t in args.tolerances.split(",")]
    for case in filter(None, args.cases.split(",")):
        posterior_convergence(case, args.n_cases, tolerances, args.backend)
    if args.skip_scenarios:
        return
    pose, velocity, yaw = separation_states(args.n)
    print(f"{args.n} states, {args.backend} kernel; differences from the same kernel at 1e-10")
    for name, conditions in SCENARIOS.items():
        converged = simulate_runout(VEHICLE, pose, velocity, yaw, conditions, tolerance=1e-10,
                                    max_steps=10**6, backend=args.backend)
        refs = np.array([simulate_runout_reference(VEHICLE, pose[i], velocity[i], yaw[i],
                                                   conditions).rest_pose
                         for i in range(args.n_ref)])
        position, heading = rest_differences(converged.rest_pose[: args.n_ref], refs)
        print(f"\n{name}: converged vs solve_ivp on {args.n_ref} states: "
              f"{position.max() * 100:.5f} cm, {heading.max():.6f} deg")
        print("  tolerance   max (cm)   p99 (cm)   max (deg)")
        for tol in tolerances:
            run = simulate_runout(VEHICLE, pose, velocity, yaw, conditions, tolerance=tol,
                                  backend=args.backend)
            position, heading = rest_differences(run.rest_pose, converged.rest_pose)
            print(f"  {tol:9.1e}  {position.max() * 100:9.3f}  "
                  f"{np.quantile(position, 0.99) * 100:9.3f}  {heading.max():10.4f}")


if __name__ == "__main__":
    main()
