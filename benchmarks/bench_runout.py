"""Benchmark: run-out trajectories to rest per second, against the solve_ivp reference.

Prints, for a batch of realistic separation states (speeds up to 30 m/s, yaw rates up to
6 rad/s) under three sets of tyre conditions, the batch rate of ``simulate_runout``, its rate
in the small batches an MCMC ensemble makes (16 and 64 trajectories a call, by default), the
rate of ``simulate_runout_reference`` measured in the same run, the ratio, and the largest rest
position and heading differences between the batch and the reference over the reference subset.

    python benchmarks/bench_runout.py [--n 10000] [--small 16,64] [--n-ref 20] [--tolerance T]
                                      [--backend B] [--baseline REF] [--json PATH]

``--baseline main`` first runs the same measurements on the package of another commit (a
temporary git worktree of it, its compiled kernel cached under ~/.cache/crashfit-bench), then
on this one, and prints the ratios of the rates: old against new in one invocation.

After the first calls (which fill a cold cache) it times a command's overhead before its
first run-out in a fresh process: the wall time from the interpreter's start to the end of a
first call (imports, the kernel loaded from the disk cache, one small batch), beside a fresh
process's time without the run-out call.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from crashfit.physics import runout
from crashfit.physics.runout import RunoutConditions, simulate_runout, simulate_runout_reference
from crashfit.physics.vehicle import Vehicle

# A mid-size sedan; assumption: round numbers of the right size, not a particular model.
VEHICLE = Vehicle(mass=1500.0, yaw_inertia=2500.0, length=4.7, width=1.8, cg_to_front=2.0,
                  wheelbase=2.7, cg_to_front_axle=1.2, track=1.55, cg_height=0.55)

SCENARIOS = {
    "all locked": RunoutConditions(friction=0.75),
    "RF locked, others rolling": RunoutConditions(
        friction=0.75, wheel_states=("rolling", "locked", "rolling", "rolling")),
    "front braked+steered, RR locked, load transfer": RunoutConditions(
        friction=0.75, wheel_states=("braked", "braked", "rolling", "locked"),
        brake_fraction=(0.3, 0.3, 0.0, 0.0), steer=(0.15, 0.15, 0.0, 0.0),
        friction_factor=(1.0, 1.0, 0.6, 1.0), load_transfer=True),
}


def separation_states(n, seed=2024):
    """Seeded separation states: speed U(1, 30) m/s in any direction, yaw rate U(-6, 6)."""
    rng = np.random.default_rng(seed)
    speed = rng.uniform(1.0, 30.0, n)
    direction = rng.uniform(-np.pi, np.pi, n)
    pose = np.zeros((n, 3))
    pose[:, 2] = direction + rng.normal(0.0, 0.6, n)  # heading near the direction of travel
    velocity = np.stack([speed * np.cos(direction), speed * np.sin(direction)], axis=1)
    return pose, velocity, rng.uniform(-6.0, 6.0, n)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=10_000)
    parser.add_argument("--n-ref", type=int, default=20)
    parser.add_argument("--small", default="16,64",
                        help="small batch sizes to time, comma-separated (e.g. '' for none)")
    parser.add_argument("--small-seconds", type=float, default=1.0,
                        help="wall time to spend on each small batch size")
    parser.add_argument("--tolerance", type=float, default=None,
                        help="integrator tolerance (m); default: runout.default_tolerance")
    parser.add_argument("--backend", default="auto", choices=("auto", "numpy", "numba"))
    parser.add_argument("--baseline", default=None,
                        help="a git commit or branch to measure first, in the same run")
    parser.add_argument("--json", default=None, help="write the rates to this file")
    args = parser.parse_args(argv)
    baseline = None
    if args.baseline:
        passed = list(argv if argv is not None else sys.argv[1:])
        baseline = run_on_commit(args.baseline, __file__, strip_option(passed, "--baseline"))
    results = measure(args)
    if args.json:
        Path(args.json).write_text(json.dumps(results))
    if baseline is not None:
        print(f"\nrates of this tree against {args.baseline} ({baseline['commit'][:10]}), "
              f"measured in this run (trajectories/s: {args.baseline} -> this tree, ratio)")
        for name, rates in results["rates"].items():
            old = baseline["rates"].get(name, {})
            print(f"  {name}")
            for key, rate in rates.items():
                if key in old:
                    print(f"    {key:<16s} {old[key]:10.0f} -> {rate:10.0f}  "
                          f"x{rate / old[key]:.2f}")


def strip_option(words, option):
    """``words`` without ``option`` and its value (``--option value`` or ``--option=value``)."""
    out, skip = [], False
    for word in words:
        if skip:
            skip = False
        elif word == option:
            skip = True
        elif not word.startswith(option + "="):
            out.append(word)
    return out


def run_on_commit(commit, script, words):
    """Run ``script`` with ``words`` (and ``--json``) on the package of ``commit``, checked
    out into a temporary git worktree, with its compiled kernel cached in
    ~/.cache/crashfit-bench/<commit>; returns the script's JSON, and the commit."""
    root = Path(script).resolve().parents[1]
    sha = subprocess.run(["git", "-C", str(root), "rev-parse", commit], capture_output=True,
                         text=True, check=True).stdout.strip()
    cache = Path.home() / ".cache" / "crashfit-bench" / sha
    cache.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as scratch:
        tree = Path(scratch) / "tree"
        subprocess.run(["git", "-C", str(root), "worktree", "add", "--detach", "--quiet",
                        str(tree), sha], check=True)
        try:
            out = Path(scratch) / "rates.json"
            env = dict(os.environ, PYTHONPATH=str(tree / "src"), NUMBA_CACHE_DIR=str(cache))
            print(f"--- {commit} ({sha[:10]}), this script on its package")
            sys.stdout.flush()
            subprocess.run([sys.executable, str(Path(script).resolve()), *words, "--json",
                            str(out)], env=env, check=True)
            result = json.loads(out.read_text())
        finally:
            subprocess.run(["git", "-C", str(root), "worktree", "remove", "--force",
                            str(tree)], check=False)
    print("--- this tree")
    result["commit"] = sha
    return result


def measure(args) -> dict:
    """The benchmark proper: prints as it goes; returns the rates (trajectories/s) per
    scenario, and the package it measured."""
    import crashfit

    results = {"package": str(Path(crashfit.__file__).parent), "rates": {}}
    pose, velocity, yaw = separation_states(args.n)
    small = [int(size) for size in args.small.split(",") if size]
    compiled = runout.HAVE_NUMBA and args.backend != "numpy"
    tol_text = "default" if args.tolerance is None else f"{args.tolerance:g} m"
    print(f"batch {args.n}, reference subset {args.n_ref}, tolerance {tol_text}, "
          f"kernel {'numba' if compiled else 'numpy'}, load average "
          f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    if compiled:
        t0 = time.perf_counter()
        for conditions in SCENARIOS.values():
            for size in (2, 64):  # the single-thread and the parallel kernel
                simulate_runout(VEHICLE, pose[:size], velocity[:size], yaw[:size], conditions)
        print(f"first calls (kernel loaded from the disk cache, or compiled): "
              f"{time.perf_counter() - t0:.1f} s (not in the rates)")
        # the cache is warm now: a fresh process loads the kernel
        fresh = fresh_process_overhead()
        print(f"fresh process, wall time to the end of its first run-out call: "
              f"{fresh['with_runout']:.2f} s (kernel load and first call "
              f"{fresh['first_call']:.2f} s); without the run-out call "
              f"{fresh['without_runout']:.2f} s")
    for name, conditions in SCENARIOS.items():
        t0, c0 = time.perf_counter(), time.process_time()
        fast = simulate_runout(VEHICLE, pose, velocity, yaw, conditions,
                               tolerance=args.tolerance, backend=args.backend)
        fast_time, fast_cpu = time.perf_counter() - t0, time.process_time() - c0
        t0, c0 = time.perf_counter(), time.process_time()
        refs = [simulate_runout_reference(VEHICLE, pose[i], velocity[i], yaw[i], conditions)
                for i in range(args.n_ref)]
        ref_time, ref_cpu = time.perf_counter() - t0, time.process_time() - c0
        ref_pose = np.array([r.rest_pose for r in refs])
        pos_err = np.hypot(*(fast.rest_pose[: args.n_ref, :2] - ref_pose[:, :2]).T)
        head_err = np.degrees(np.abs(fast.rest_pose[: args.n_ref, 2] - ref_pose[:, 2]))
        energy = np.abs(fast.energy_dissipated / fast.initial_kinetic_energy - 1.0)
        small_rates = [small_batch_rate(size, pose, velocity, yaw, conditions, args)
                       for size in small]
        fast_rate = args.n / fast_time
        ref_rate = args.n_ref / ref_time
        chosen = args.tolerance or runout.default_tolerance(args.backend)
        print(f"\n{name} (tolerance {chosen:g} m)")
        print(f"  simulate_runout:           {fast_rate:10.0f} trajectories/s "
              f"({fast.reached_rest.mean():.1%} at rest, mean time to rest "
              f"{fast.time_to_rest.mean():.1f} s)")
        for size, rate in zip(small, small_rates, strict=True):
            print(f"    in batches of {size:<5d}        {rate:10.0f} trajectories/s "
                  f"({rate / fast_rate:.2f} of the batch of {args.n})")
        print(f"  solve_ivp reference:       {ref_rate:10.2f} trajectories/s")
        print(f"  ratio:                     {fast_rate / ref_rate:10.0f}")
        print(f"  per CPU second (all cores): {args.n / fast_cpu:9.0f} fast, "
              f"{args.n_ref / ref_cpu:.2f} reference")
        print(f"  max |rest position| diff:  {pos_err.max() * 100:10.3f} cm "
              f"(median {np.median(pos_err) * 100:.4f})")
        print(f"  max |rest heading| diff:   {head_err.max():10.4f} deg")
        print(f"  max |energy/KE - 1|:       {energy.max():10.2e}")
        rates = {f"batch {args.n}": fast_rate}
        rates.update({f"batches of {size}": rate
                      for size, rate in zip(small, small_rates, strict=True)})
        results["rates"][name] = rates
    return results


_FRESH = """
import json, sys, time
started = time.perf_counter()
import numpy as np
from crashfit.physics.runout import RunoutConditions, simulate_runout
from crashfit.physics.vehicle import Vehicle
imported = time.perf_counter()
if sys.argv[1] == "run":
    vehicle = Vehicle(mass=1500.0, yaw_inertia=2500.0, length=4.7, width=1.8, cg_to_front=2.0,
                      wheelbase=2.7, cg_to_front_axle=1.2, track=1.55, cg_height=0.55)
    simulate_runout(vehicle, np.zeros((16, 3)), np.full((16, 2), 8.0), np.ones(16),
                    RunoutConditions(friction=0.7, wheel_states="rolling"))
print(json.dumps({"in_process": time.perf_counter() - started,
                  "first_call": time.perf_counter() - imported}))
"""


def fresh_process_overhead() -> dict:
    """Wall times (s) of a fresh interpreter that imports the run-out and makes one call
    (``with_runout``; ``first_call`` from the end of the imports), and of one that only
    imports (``without_runout``)."""
    out = {}
    for mode in ("run", "import"):
        t0 = time.perf_counter()
        done = subprocess.run([sys.executable, "-c", _FRESH, mode], capture_output=True,
                              text=True, check=True)
        wall = time.perf_counter() - t0
        inner = json.loads(done.stdout.strip().splitlines()[-1])
        if mode == "run":
            out["with_runout"], out["first_call"] = wall, inner["first_call"]
        else:
            out["without_runout"] = wall
    return out


def small_batch_rate(size, pose, velocity, yaw, conditions, args):
    """Trajectories per second in calls of ``size``, over successive slices of the states,
    for about ``args.small_seconds`` of wall time."""
    calls = done = 0
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < args.small_seconds or calls == 0:
        start = (calls * size) % max(1, args.n - size)
        part = slice(start, start + size)
        simulate_runout(VEHICLE, pose[part], velocity[part], yaw[part], conditions,
                        tolerance=args.tolerance, backend=args.backend)
        calls += 1
        done += size
    return done / (time.perf_counter() - t0)


if __name__ == "__main__":
    main()
