"""Benchmark: where the compiled run-out kernel's time goes.

For sets of separation states (the benchmark's scenarios, and the run-outs the RICSAC rest
posteriors ask for at prior draws and at draws around their least-squares modes) it prints,
per trajectory, the step attempts of each kind (explicit Dormand-Prince steps accepted and
rejected, Rosenbrock steps accepted and rejected, trial steps that locate rest), the derivative
and Jacobian evaluations and 3x3 solves they cost, the lanes' occupancy (attempts over passes
times ``LANES``) in one batch and in calls of a few walkers, and with ``--phases`` the wall
time of each phase, per pass over the lanes and per derivative evaluation; with
``--evaluation`` the time of one derivative evaluation alone, per lane.

    python benchmarks/bench_runout_cost.py [--n 4000] [--walkers 16,34] [--phases]
                                           [--evaluation] [--as-given]
                                           [--sets rolling,locked,mixed,ricsac-06,ricsac-10]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_runout import SCENARIOS, VEHICLE, separation_states  # noqa: E402

from crashfit.physics.runout import compiled_kernel, kernel_cache, lanes, simulate  # noqa: E402
from crashfit.physics.runout.model import LANES, prepare  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
CASES = {"ricsac-06": ROOT / "src/crashfit/data/cases/ricsac-06.toml",
         "ricsac-10": ROOT / "src/crashfit/data/cases/ricsac-10.toml"}

#: Derivative evaluations per attempt: Dormand-Prince 6 (first same as last), Rosenbrock 4
#: (the first with the velocity Jacobian and one 3x3 inverse).
EXPLICIT_EVALUATIONS = 6
ROSENBROCK_EVALUATIONS = 4
#: Run the trajectories in the order given rather than in ``simulate.lane_order`` (--as-given).
ORDER_AS_GIVEN = False


def benchmark_runs(name, n):
    """The benchmark's run for scenario ``name``: [(vehicle, pose, velocity, yaw, conditions)]."""
    pose, velocity, yaw = separation_states(n)
    return [(VEHICLE, pose, velocity, yaw, SCENARIOS[name])]


def posterior_runs(path, n, around_modes, seed=0):
    """The run-outs (both cars, one list of runs) the rest posterior of case ``path`` asks for
    at ``n`` prior draws, or (``around_modes``) at draws from the least-squares modes'
    linearised normal, kept where the posterior is finite."""
    from crashfit.case import load_case
    from crashfit.inference import forward
    from crashfit.inference.forward import ForwardModel
    from crashfit.inference.likelihood import Posterior

    posterior = Posterior(ForwardModel(load_case(path).with_scenario("rest")))
    registry = posterior.registry
    rng = np.random.default_rng(seed)
    if around_modes:
        from crashfit.inference.lsq import fit_least_squares

        fit = fit_least_squares(posterior, seed=seed)
        cov = fit.covariance + 1e-12 * np.eye(registry.size)
        chol = np.linalg.cholesky(0.5 * (cov + cov.T))
        modes = [m.x for m in fit.modes]
        theta = np.concatenate([m + rng.standard_normal((n, registry.size)) @ chol.T
                                for m in modes])
        theta = theta[registry.in_support(theta)]
        theta = theta[rng.permutation(len(theta))[:n]]
    else:
        theta = registry.sample_prior(rng, n)
    captured = []
    original = forward.simulate_runouts

    def capture(runs, **keywords):
        captured.append(list(runs))
        return original(runs, **keywords)

    forward.simulate_runouts = capture
    try:
        logp = posterior.log_prob(theta)
    finally:
        forward.simulate_runouts = original
    keep = np.isfinite(logp)
    runs = [(vehicle, pose[keep], velocity[keep], yaw[keep], _subset(conditions, keep))
            for vehicle, pose, velocity, yaw, conditions in captured[0]]
    return runs, int(keep.sum())


def _subset(conditions, keep):
    """Per-sample fields of RunoutConditions restricted to the samples ``keep``."""
    import dataclasses

    n = keep.shape[0]
    changes = {}
    for field in dataclasses.fields(conditions):
        value = getattr(conditions, field.name)
        if isinstance(value, np.ndarray) and value.ndim >= 1 and value.shape[0] == n and n > 1:
            changes[field.name] = value[keep]
    return dataclasses.replace(conditions, **changes)


def slice_runs(runs, start, stop):
    """The runs of samples start:stop (per-sample conditions sliced too)."""
    out = []
    for vehicle, pose, velocity, yaw, conditions in runs:
        n = pose.shape[0]
        keep = np.zeros(n, dtype=bool)
        keep[start:stop] = True
        out.append((vehicle, pose[keep], velocity[keep], yaw[keep], _subset(conditions, keep)))
    return out


def kernel_arguments(runs, serial=True):
    batches = [(prepare(vehicle, conditions), simulate._initial(pose, velocity, yaw),
                conditions) for vehicle, pose, velocity, yaw, conditions in runs]
    args, _ = simulate.compiled_arguments(batches, simulate.DEFAULT_TOLERANCE,
                                          simulate.DEFAULT_MAX_STEPS,
                                          simulate.DEFAULT_MAX_STEP, serial=serial)
    if hasattr(simulate, "ordered_arguments") and not ORDER_AS_GIVEN:  # as compiled_run runs
        args, _ = simulate.ordered_arguments(args)
    return args


def tallies(runs, serial=True):
    """(wall time, steps (n,), counts (n, 4), sweeps (C, 2)) of one kernel call on ``runs``."""
    args = kernel_arguments(runs, serial)
    kernel = compiled_kernel.batch_kernel_serial if serial else compiled_kernel.batch_kernel
    kernel_cache.ready(kernel, args, group=compiled_kernel.BATCH_KERNELS)
    started = time.perf_counter()
    kernel(*args)
    wall = time.perf_counter() - started
    steps, counts, sweeps = args[-1]
    return wall, steps, counts, sweeps


def phase_times(runs, repeats=3):
    """Wall time (s) of the explicit and the Rosenbrock phase of one serial call on ``runs``
    (the phases called one after the other, as ``_run_chunk`` calls them), best of
    ``repeats``, and the passes over the lanes of each."""
    y0, vehicles, tyres, decel, owner, chunks, tol, max_steps, max_step, switch, explicit_tol, \
        _ = kernel_arguments(runs, serial=True)
    a, b, locked, static, tx, ty, mass, inertia, eps, rest_speed, rest_yaw, transfer = vehicles
    best = [np.inf, np.inf]
    sweeps_out = None
    for _ in range(repeats):
        n = y0.shape[0]
        state = [y0.copy(), np.zeros(n), np.full(n, min(0.02, max_step)), np.zeros(n),
                 np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64),
                 np.zeros((n, 4), dtype=np.int64)]
        sweeps = np.zeros((chunks.shape[0], 2), dtype=np.int64)
        for k, explicit in enumerate((True, False)):
            started = time.perf_counter()
            for c in range(chunks.shape[0]):
                g = chunks[c, 0]
                ids = np.arange(chunks[c, 1], chunks[c, 2])
                wheels = (a, b, locked[g], *tyres, static, tx, ty, mass, inertia, eps,
                          rest_speed, rest_yaw)
                phase = (compiled_kernel._phase_load_transfer if transfer[g]
                         else compiled_kernel._phase_fixed_loads)
                phase(ids, *state, sweeps[c], wheels, decel, owner, g, tol, max_steps,
                      max_step, switch, explicit_tol, explicit)
            best[k] = min(best[k], time.perf_counter() - started)
        sweeps_out = sweeps.sum(axis=0)
    return best, sweeps_out


def evaluation_time(conditions, repeats=200_000):
    """Wall time (s) of one derivative evaluation per lane (``lanes.derivative``, no
    Jacobian, static loads) on the benchmark vehicle under ``conditions``, by a small compiled
    loop (compiled in process, some 20 s), best of five."""
    import math

    from numba import njit

    model = prepare(VEHICLE, conditions)
    a, b, locked, mu, ml, ms, k2, l2, cos_s, sin_s, static, tx, ty = \
        compiled_kernel.wheel_inputs(model)

    @njit(error_model="numpy", fastmath={"contract"})
    def run(reps, a, b, locked, mu, ml, ms, k2, l2, cos_s, sin_s, static, tx, ty, mass,
            inertia, eps):
        table = lanes.new_table(a, b, static, tx, ty)
        body = np.zeros((lanes.BODY_ROWS, LANES))
        one = np.ones(1)
        for lane in range(LANES):
            lanes.fill_lane(table, lane, 0, mu, ml, ms, k2, l2, cos_s, sin_s)
            lanes.fill_vehicle(table, body, lane, 0, a.reshape(1, 4), b.reshape(1, 4),
                             static.reshape(1, 4), tx.reshape(1, 4), ty.reshape(1, 4),
                             mass * one, inertia * one, eps * one, one, one)
        point = np.zeros((8, LANES))
        cs = np.zeros((2, LANES))
        for lane in range(LANES):  # a spinning slide, a different one in each lane
            point[0, lane] = 10.0 + lane
            point[1, lane] = 3.0 - lane
            point[2, lane] = 0.5 + 0.1 * lane
            cs[0, lane] = math.cos(0.3 * lane)
            cs[1, lane] = math.sin(0.3 * lane)
        k = np.zeros((8, LANES))
        jmat = np.zeros((9, LANES))
        work = np.zeros((8, LANES))
        g = np.zeros((7, 4, LANES))
        total = 0.0
        for r in range(reps):
            point[0, r % LANES] += 1e-9
            lanes.derivative(point, cs, table, locked, body, False, False, k, jmat, work, g)
            total += k[0, 0]
        return total

    inputs = (a, b, locked, mu, ml, ms, k2, l2, cos_s, sin_s, static, tx, ty,
              float(model.mass), float(model.inertia), float(model.eps))
    run(10, *inputs)
    best = np.inf
    for _ in range(5):
        started = time.perf_counter()
        run(repeats, *inputs)
        best = min(best, time.perf_counter() - started)
    return best / repeats / LANES


def describe(name, runs, args):
    n = sum(run[1].shape[0] for run in runs)
    wall, steps, counts, sweeps = tallies(runs)
    wall = min(wall, *(tallies(runs)[0] for _ in range(2)))
    explicit = counts[:, 0] + counts[:, 1]
    rosen = counts[:, 2] + counts[:, 3]
    locate = steps - explicit - rosen
    evaluations = EXPLICIT_EVALUATIONS * explicit + ROSENBROCK_EVALUATIONS * (rosen + locate)
    print(f"\n{name}: {n} trajectories, one serial call {wall * 1e3:.1f} ms "
          f"({n / wall:.0f} trajectories/s, {wall / max(steps.sum(), 1) * 1e6:.3f} us a "
          "step attempt)")
    print("  per trajectory, mean / median / 99th pct / max:")
    for label, values in (("attempts", steps), ("explicit accepted", counts[:, 0]),
                          ("explicit rejected", counts[:, 1]),
                          ("Rosenbrock accepted", counts[:, 2]),
                          ("Rosenbrock rejected", counts[:, 3]),
                          ("rest location trials", locate),
                          ("derivative evaluations", evaluations),
                          ("Jacobians (and 3x3 solves)", rosen + locate)):
        print(f"    {label:<27s} {values.mean():8.1f} {np.median(values):7.0f} "
              f"{np.percentile(values, 99):8.0f} {values.max():7d}")
    share_explicit = EXPLICIT_EVALUATIONS * explicit.sum() / max(evaluations.sum(), 1)
    print(f"  evaluations in the explicit phase: {share_explicit:.1%}; rejected attempts: "
          f"{(counts[:, 1].sum() + counts[:, 3].sum()) / max(steps.sum(), 1):.1%}")
    occupancy_explicit = explicit.sum() / max(sweeps[:, 0].sum() * LANES, 1)
    occupancy_rosenbrock = (rosen + locate).sum() / max(sweeps[:, 1].sum() * LANES, 1)
    print(f"  lane occupancy, one call of {n}: explicit {occupancy_explicit:.2f}, "
          f"Rosenbrock {occupancy_rosenbrock:.2f}")
    for walkers in args.walkers:
        per_run = runs[0][1].shape[0]
        used = lanes = 0
        spent = 0.0
        calls = 0
        for start in range(0, per_run - walkers + 1, walkers):
            part = slice_runs(runs, start, start + walkers)
            wall_c, steps_c, _, sweeps_c = tallies(part)
            used += steps_c.sum()
            lanes += sweeps_c.sum() * LANES
            spent += wall_c
            calls += 1
            if calls >= args.calls:
                break
        m = walkers * len(runs)
        print(f"  calls of {walkers} samples ({m} trajectories), {calls} calls: lane occupancy "
              f"{used / max(lanes, 1):.2f}, {spent / calls * 1e3:.2f} ms a call, "
              f"{m * calls / spent:.0f} trajectories/s")
    if args.phases:
        (t_explicit, t_rosen), sweeps_p = phase_times(runs)
        per_e = t_explicit / max(sweeps_p[0], 1)
        per_r = t_rosen / max(sweeps_p[1], 1)
        print(f"  phases, one serial call: explicit {t_explicit * 1e3:.1f} ms "
              f"({t_explicit / (t_explicit + t_rosen):.0%}), Rosenbrock {t_rosen * 1e3:.1f} ms; "
              f"a pass over the lanes {per_e * 1e6:.2f} us explicit "
              f"({per_e / EXPLICIT_EVALUATIONS / LANES * 1e9:.1f} ns per lane-evaluation), "
              f"{per_r * 1e6:.2f} us Rosenbrock "
              f"({per_r / ROSENBROCK_EVALUATIONS / LANES * 1e9:.1f} ns per lane-evaluation)")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=4000)
    parser.add_argument("--walkers", default="16,34")
    parser.add_argument("--calls", type=int, default=40)
    parser.add_argument("--sets", default="rolling,locked,ricsac-06,ricsac-10")
    parser.add_argument("--phases", action="store_true",
                        help="time each phase (compiles the two phase functions in process)")
    parser.add_argument("--as-given", action="store_true",
                        help="the lanes take the trajectories in the order given")
    parser.add_argument("--evaluation", action="store_true",
                        help="time one derivative evaluation per lane (compiles a small loop)")
    args = parser.parse_args(argv)
    global ORDER_AS_GIVEN
    ORDER_AS_GIVEN = args.as_given
    args.walkers = [int(w) for w in args.walkers.split(",") if w]
    print(f"LANES {LANES}, tolerance {simulate.DEFAULT_TOLERANCE:g} m, load average "
          f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    if args.evaluation:
        for name in ("all locked", "RF locked, others rolling"):
            print(f"one derivative evaluation, {name}: "
                  f"{evaluation_time(SCENARIOS[name]) * 1e9:.1f} ns per lane")
    for name in args.sets.split(","):
        if name == "rolling":
            describe("RF locked, others rolling (bench_runout)",
                     benchmark_runs("RF locked, others rolling", args.n), args)
        elif name == "locked":
            describe("all locked (bench_runout)", benchmark_runs("all locked", args.n), args)
        elif name == "mixed":
            key = [k for k in SCENARIOS if "load transfer" in k][0]
            describe(key + " (bench_runout)", benchmark_runs(key, args.n), args)
        elif name in CASES:
            for around in (False, True):
                runs, kept = posterior_runs(CASES[name], args.n // 2, around)
                describe(f"{name} rest posterior, both cars, "
                         f"{'draws around the least-squares modes' if around else 'prior draws'}"
                         f" ({kept} finite)", runs, args)
        else:
            raise SystemExit(f"--sets: unknown {name}")


if __name__ == "__main__":
    main()
