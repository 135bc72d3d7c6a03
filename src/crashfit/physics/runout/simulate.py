"""The one run-out entry point: check once, prepare the arrays, run a batch kernel."""

from __future__ import annotations

import importlib.util
import math
import os
import time

import numpy as np

from crashfit.physics.runout import numpy_kernel
from crashfit.physics.runout.conditions import check_runout_inputs
from crashfit.physics.runout.model import LANES, TYRE_FIELDS, Model, prepare
from crashfit.physics.runout.results import RunoutPath, RunoutResult

#: numba is installed: the compiled kernel is available.
HAVE_NUMBA = importlib.util.find_spec("numba") is not None

#: The compiled kernel switches from its explicit Dormand-Prince 5(4) scheme to the Rosenbrock
#: scheme once the CG speed is at or below this (m/s), where the tyre slip dynamics turn stiff,
#: and keeps the Rosenbrock scheme to rest.
SWITCH_SPEED = 2.0
#: Its explicit steps run at this fraction of the tolerance: their embedded error estimate
#: understated the global error by about that much in the convergence study (docs/runout.md).
EXPLICIT_TOLERANCE_FACTOR = 0.01

#: Default local error tolerances (m, in the error norm of ``control``), from the convergence
#: study in docs/runout.md: the largest that keep 2 000 benchmark rest poses within 1 cm and
#: 0.1 deg of the converged answer, for speeds up to 30 m/s and yaw rates up to 6 rad/s, all
#: four wheels locked or not. Compiled kernel (Dormand-Prince above SWITCH_SPEED, Rosenbrock
#: below):
DEFAULT_TOLERANCE = 2e-4
#: numpy kernel (Rosenbrock throughout):
DEFAULT_TOLERANCE_NUMPY = 1e-5
DEFAULT_MAX_STEPS = 4000
DEFAULT_MAX_STEP = 2.0


def default_tolerance(backend: str = "auto", record_path: bool = False) -> float:
    """The tolerance :func:`simulate_runout` uses by default with this backend."""
    compiled = HAVE_NUMBA and backend != "numpy" and not record_path
    return DEFAULT_TOLERANCE if compiled else DEFAULT_TOLERANCE_NUMPY


def simulate_runout(vehicle, start_pose, start_velocity, start_yaw_rate, conditions, *,
                    record_path=False, tolerance=None,
                    max_steps=DEFAULT_MAX_STEPS, max_step=DEFAULT_MAX_STEP,
                    path_interval=0.05, backend="auto") -> RunoutResult:
    """Run each separation state out to rest (the one run-out entry point).

    start_pose (N, 3): x, y (m), heading (rad, CCW from +x); start_velocity (N, 2): global CG
    velocity (m/s); start_yaw_rate (N,) rad/s. A single trajectory may be given with shapes
    (3,), (2,), () and returns unbatched fields. ``tolerance`` is the local error tolerance
    (m, in rest-position terms), by default :func:`default_tolerance`; ``max_steps`` is the step
    budget (trajectories still moving then have ``reached_rest=False``). With
    ``record_path`` the step is capped at ``path_interval`` (s) and the accepted steps are
    returned as :class:`RunoutPath`. ``backend`` is "auto"
    (compiled kernel when numba is installed, numpy otherwise), "numpy" or "numba"; path
    recording always uses the numpy kernel. :func:`simulate_runouts` runs several vehicles'
    batches in one kernel call.
    """
    return simulate_runouts([(vehicle, start_pose, start_velocity, start_yaw_rate, conditions)],
                            record_path=record_path, tolerance=tolerance, max_steps=max_steps,
                            max_step=max_step, path_interval=path_interval,
                            backend=backend)[0]


def simulate_runouts(runs, *, record_path=False, tolerance=None,
                     max_steps=DEFAULT_MAX_STEPS, max_step=DEFAULT_MAX_STEP,
                     path_interval=0.05, backend="auto") -> list[RunoutResult]:
    """:func:`simulate_runout` for several vehicles at once: ``runs`` is a sequence of
    (vehicle, start_pose, start_velocity, start_yaw_rate, conditions), each checked as
    :func:`simulate_runout` checks its inputs; one :class:`RunoutResult` per run, equal to
    what :func:`simulate_runout` returns for it. The compiled kernel integrates every run's
    trajectories in one call, the vehicles' chunks in parallel (:func:`kernel_chunks`).
    """
    if backend not in ("auto", "numpy", "numba"):
        raise ValueError(f"backend: must be 'auto', 'numpy' or 'numba', got {backend!r}")
    if backend == "numba" and not HAVE_NUMBA:
        raise ValueError("backend: 'numba' requested but numba is not installed")
    batches = []
    for vehicle, start_pose, start_velocity, start_yaw_rate, conditions in runs:
        n, single = check_runout_inputs(vehicle, start_pose, start_velocity, start_yaw_rate,
                                        conditions)
        pose = np.asarray(start_pose, dtype=float).reshape(n, 3)
        vel = np.asarray(start_velocity, dtype=float).reshape(n, 2)
        yaw = np.asarray(start_yaw_rate, dtype=float).reshape(n)
        batches.append((prepare(vehicle, conditions), pose, vel, yaw, conditions, single))
    if tolerance is None:
        tolerance = default_tolerance(backend, record_path)
    elif not (math.isfinite(tolerance) and tolerance > 0):
        raise ValueError(f"tolerance: must be a finite number > 0 m, got {tolerance!r}")
    if record_path:
        max_step = min(max_step, path_interval)
    compiled = HAVE_NUMBA and backend != "numpy" and not record_path
    if compiled:
        finals = compiled_run([(model, _initial(pose, vel, yaw), conditions)
                               for model, pose, vel, yaw, conditions, _ in batches],
                              tolerance, max_steps, max_step)
    else:
        finals = [numpy_kernel.run(model, _initial(pose, vel, yaw), conditions.rest_speed,
                                   conditions.rest_yaw_rate, tolerance, max_steps, max_step,
                                   record_path)
                  for model, pose, vel, yaw, conditions, _ in batches]
    results = []
    for (model, pose, vel, yaw, _, single), final in zip(batches, finals, strict=True):
        result = _result(model, pose, vel, yaw, *final)
        if single:
            path = result.path
            if path is not None:
                path = RunoutPath(time=path.time[0], pose=path.pose[0])
            result = RunoutResult(*(np.asarray(f)[0] for f in result[:-1]), path=path)
        results.append(result)
    return results


def _initial(pose, vel, yaw):
    """The kernels' initial state: 8 arrays (n,)."""
    zeros = np.zeros(pose.shape[0])
    return [vel[:, 0].copy(), vel[:, 1].copy(), yaw.copy(), pose[:, 2], pose[:, 0],
            pose[:, 1], zeros, zeros]


def _result(model: Model, pose, vel, yaw, state, time, rest, path=None) -> RunoutResult:
    """The run-out result from a kernel's final states (8, n), times and rest flags."""
    psi0 = pose[:, 2]
    ke0 = 0.5 * model.mass * (vel[:, 0] ** 2 + vel[:, 1] ** 2) + 0.5 * model.inertia * yaw**2
    ke_left = 0.5 * model.mass * (state[0] ** 2 + state[1] ** 2) + 0.5 * model.inertia * state[
        2] ** 2
    # at rest the kinetic energy left below the thresholds is taken up by static friction
    dissipated = state[7] + np.where(rest, ke_left, 0.0)
    rest_pose = np.stack([state[4], state[5], state[3]], axis=1)
    return RunoutResult(rest_pose=rest_pose, time_to_rest=time, distance=state[6],
                        rotation=state[3] - psi0, energy_dissipated=dissipated,
                        initial_kinetic_energy=ke0, reached_rest=rest, path=path)


#: Batches of at most this many trajectories (all vehicles together) run on the calling
#: thread: below it a parallel region's start-up and, on a busy machine, its waiting cost more
#: than the second core gives (bench_runout.py, docs/runout.md).
SERIAL_LIMIT = LANES


def machine_busy(threads: int) -> bool:
    """Whether the other cores look taken: the 1-minute load average (this process included)
    above ``threads + 1``. Only the first guess for a size class of batch not yet timed
    (``run_serially``): the load average does not tell whether a parallel region will wait for
    its threads (docs/runout.md). False where the load average is not available."""
    try:
        return os.getloadavg()[0] > threads + 1.0
    except (AttributeError, OSError):
        return False


#: The slower kernel of a size class is timed again once every this many calls, times its
#: ratio to the faster one (so that probing it costs at most about 1/16 of the time).
PROBE_EVERY = 16
#: Weight of a new timing in a size class's running figure.
TIMING_WEIGHT = 0.3
#: Per size class of batch (the bit length of its trajectory count), the running seconds per
#: trajectory of the single-thread and the parallel kernel in this process, and when to probe.
_timings: dict = {}


def _size_class(n: int) -> dict:
    return _timings.setdefault(int(n).bit_length(), {False: None, True: None, "calls": 0,
                                                     "probe": 0})


def run_serially(n: int, threads: int) -> bool:
    """Whether a batch of ``n`` trajectories runs on the calling thread rather than in
    parallel, by what each kernel measured in this process on batches of its size class.

    A parallel region waits for all its threads, and on a machine whose other cores are busy
    with other work that wait can cost more than the second core gives (4x for the rest
    posterior's 32-trajectory calls at load 2.5, docs/runout.md), while on an idle machine the
    parallel kernel is up to twice as fast: the load average alone does not tell which. So the
    first call of a size class takes the single-thread kernel (the parallel one for batches of
    over ``64 LANES`` while the machine is not busy, ``machine_busy``), the second the other,
    and later calls the faster by its running time per trajectory; the slower is timed again
    now and then (``PROBE_EVERY``) to follow the machine's load. Results do not depend on the
    choice. Batches of at most ``SERIAL_LIMIT`` and a single thread always run serially."""
    if n <= SERIAL_LIMIT or threads == 1:
        return True
    entry = _size_class(n)
    serial, parallel = entry[False], entry[True]
    if serial is None and parallel is None:
        return n <= 64 * LANES or machine_busy(threads)
    if serial is None or parallel is None:
        return serial is None
    entry["calls"] += 1
    faster_serial = serial <= parallel
    if entry["calls"] >= entry["probe"]:
        ratio = max(serial, parallel) / max(min(serial, parallel), 1e-12)
        entry["probe"] = entry["calls"] + PROBE_EVERY * math.ceil(min(ratio, 64.0))
        return not faster_serial
    return faster_serial


def record_kernel_time(n: int, serial: bool, seconds: float) -> None:
    """Add a kernel call's wall time to its size class's running figure (``run_serially``)."""
    if n <= SERIAL_LIMIT:
        return
    entry = _size_class(n)
    key = not serial
    per = seconds / n
    entry[key] = per if entry[key] is None else (
        (1.0 - TIMING_WEIGHT) * entry[key] + TIMING_WEIGHT * per)


def kernel_chunks(sizes, threads: int, serial: bool, kinds=None) -> np.ndarray:
    """The kernel's chunks (C, 3): rows (vehicle, first, end) over batches of these sizes,
    laid end to end. Consecutive vehicles of the same kind (``kinds``, one hashable per
    vehicle: which wheels slide, whether loads transfer; all different if None) share
    chunks, whose lanes then take either vehicle's trajectories: the row's vehicle is the
    first of its pack. On the calling thread one chunk per pack; in parallel a few chunks per
    thread (at least one per thread while there are trajectories for it), shared among the
    packs by their sizes, each chunk wanting several lanes' worth of work."""
    kinds = list(range(len(sizes))) if kinds is None else list(kinds)
    packs = []  # (first vehicle, first row, size)
    first = 0
    for vehicle, size in enumerate(sizes):
        if packs and kinds[vehicle] == kinds[packs[-1][0]] and packs[-1][2] > 0 and size > 0:
            packs[-1] = (packs[-1][0], packs[-1][1], packs[-1][2] + size)
        else:
            packs.append((vehicle, first, size))
        first += size
    n = sum(sizes)
    target = max(threads, min(4 * threads, n // (4 * LANES)))
    rows = []
    for vehicle, start, size in packs:
        count = 1 if serial else max(1, min(size, round(target * size / max(n, 1))))
        for k in range(count):
            rows.append((vehicle, start + k * size // count, start + (k + 1) * size // count))
    return np.array(rows, dtype=np.int64).reshape(-1, 3)


def compiled_arguments(batches, tolerance, max_steps, max_step, serial=None):
    """The compiled batch kernel's arguments for ``batches``, a sequence of (model, y0 (8
    arrays (n,)), conditions), and whether the batch runs on the calling thread."""
    import numba


    y = np.ascontiguousarray(np.concatenate([np.stack(y0, axis=1).reshape(-1, 8)
                                             for _, y0, _ in batches]))
    sizes = [len(y0[0]) for _, y0, _ in batches]
    threads = numba.get_num_threads()
    if serial is None:
        serial = run_serially(y.shape[0], threads)
    models = [model for model, _, _ in batches]
    if len(models) == 1:
        tyres, decel = models[0].tyres, models[0].decel
    else:  # one row per trajectory
        tyres = tuple(np.ascontiguousarray(np.concatenate(
            [np.broadcast_to(model.tyres[f], (size, 4)) for model, size in zip(
                models, sizes, strict=True)])) for f in range(len(TYRE_FIELDS)))
        decel = np.ascontiguousarray(np.concatenate(
            [np.broadcast_to(model.decel, (size,)) for model, size in zip(
                models, sizes, strict=True)]))

    def rows(field, dtype=float):
        return np.ascontiguousarray(np.array([getattr(model, field) for model in models],
                                             dtype=dtype))

    vehicles = (rows("a"), rows("b"), rows("locked", np.bool_), rows("static_load"),
                rows("transfer_x"), rows("transfer_y"), rows("mass"), rows("inertia"),
                rows("eps"),
                np.array([float(conditions.rest_speed) for _, _, conditions in batches]),
                np.array([float(conditions.rest_yaw_rate) for _, _, conditions in batches]),
                rows("load_transfer", np.bool_))
    kinds = [(tuple(bool(x) for x in model.locked), bool(model.load_transfer))
             for model in models]
    chunks = kernel_chunks(sizes, threads, serial, kinds)
    owner = np.repeat(np.arange(len(sizes), dtype=np.int64), sizes)
    n = y.shape[0]
    tallies = (np.zeros(n, dtype=np.int64), np.zeros((n, 4), dtype=np.int64),
               np.zeros((chunks.shape[0], 2), dtype=np.int64))
    args = (y, vehicles, tyres, decel, owner, chunks, float(tolerance), int(max_steps),
            float(max_step), SWITCH_SPEED, float(tolerance) * EXPLICIT_TOLERANCE_FACTOR,
            tallies)
    return args, serial


def predicted_cost(y, decel):
    """A trajectory's predicted share of the kernel's work, for the order of its lanes
    (``lane_order``): its straight-line run time at the error norm's deceleration scale,
    speed / decel. On the RICSAC 6 and 10 rest posteriors (prior draws and draws around the
    least-squares modes) its rank correlation with the measured step attempts was 0.5-0.8,
    and ordered by it the lanes of calls of 34 walkers were busy 0.80-0.90 of the time against
    0.59-0.70 in the order given (``benchmarks/bench_runout_cost.py``); the speed alone, or
    times 1 + |r|, did less well there."""
    speed = np.hypot(y[:, 0], y[:, 1])
    return speed / np.broadcast_to(decel, speed.shape)


def lane_order(cost, chunks) -> np.ndarray:
    """A permutation of the trajectories (rows) such that each chunk takes its trajectories
    in decreasing ``cost`` and the trajectories of a pack (the chunks naming one vehicle)
    are dealt among its chunks in turn, each chunk keeping its size.

    A chunk runs until its slowest lane is done; lanes that take the longest trajectories
    first and the short ones last finish together (longest processing time first), so a
    small batch leaves fewer lanes idle at its end. Results do not depend on the order: each
    lane's arithmetic is its own."""
    order = np.arange(len(cost))
    for vehicle in np.unique(chunks[:, 0]):
        rows = chunks[chunks[:, 0] == vehicle]
        rows = rows[np.argsort(rows[:, 1], kind="stable")]
        first, end = rows[0, 1], rows[-1, 2]
        ranked = first + np.argsort(-cost[first:end], kind="stable")
        capacity = rows[:, 2] - rows[:, 1]
        chunk = np.repeat(np.arange(len(rows)), capacity)  # every place of every chunk
        place = np.arange(end - first) - np.repeat(rows[:, 1] - first, capacity)
        dealt = np.lexsort((chunk, place))  # place 0 of each chunk in turn, then place 1, ...
        order[rows[chunk[dealt], 1] + place[dealt]] = ranked
    return order


def ordered_arguments(args):
    """The kernel's arguments with its trajectories in ``lane_order`` (the per-trajectory
    rows of the states, tyres, error scales and owners permuted), and the order."""
    y, vehicles, tyres, decel, owner, chunks, *rest = args
    n = y.shape[0]
    order = lane_order(predicted_cost(y, decel), chunks)

    def permuted(rows):
        return np.ascontiguousarray(rows[order]) if rows.shape[0] == n and n > 1 else rows

    return (permuted(y), vehicles, tuple(permuted(t) for t in tyres), permuted(decel),
            permuted(owner), chunks, *rest), order


def compiled_run(batches, tolerance, max_steps, max_step):
    """The compiled kernel on ``batches`` ((model, y0, conditions) each), in one call: per
    batch (final states (8, n), times, at rest)."""
    from crashfit.physics.runout import compiled_kernel, kernel_cache

    args, serial = compiled_arguments(batches, tolerance, max_steps, max_step)
    args, order = ordered_arguments(args)
    kernel = compiled_kernel.batch_kernel_serial if serial else compiled_kernel.batch_kernel
    kernel_cache.ready(kernel, args, group=compiled_kernel.BATCH_KERNELS)
    started = time.perf_counter()
    ordered_out, ordered_times, ordered_rest = kernel(*args)
    record_kernel_time(len(ordered_times), serial, time.perf_counter() - started)
    out = np.empty_like(ordered_out)
    times = np.empty_like(ordered_times)
    rest = np.empty_like(ordered_rest)
    out[order] = ordered_out
    times[order] = ordered_times
    rest[order] = ordered_rest
    finals = []
    first = 0
    for _, y0, _ in batches:
        end = first + len(y0[0])
        finals.append((out[first:end].T, times[first:end], rest[first:end]))
        first = end
    return finals


def warm_up() -> dict:
    """Load both batch kernels from the disk cache, compiling them first if it is cold, for the
    argument layout every run-out call uses. Returns the cache directory (None without one),
    whether anything compiled, and the wall time (s)."""
    from crashfit.physics.runout import compiled_kernel, kernel_cache
    from crashfit.physics.runout.conditions import RunoutConditions
    from crashfit.physics.vehicle import Vehicle

    started = time.perf_counter()
    vehicle = Vehicle(mass=1500.0, yaw_inertia=2500.0, length=4.7, width=1.8, cg_to_front=2.0,
                      wheelbase=2.7, cg_to_front_axle=1.2, track=1.55, cg_height=0.55)
    conditions = RunoutConditions()
    y0 = [np.ones(2), np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2),
          np.zeros(2), np.zeros(2)]
    args, _ = compiled_arguments([(prepare(vehicle, conditions), y0, conditions)],
                                 DEFAULT_TOLERANCE, DEFAULT_MAX_STEPS, DEFAULT_MAX_STEP)
    kernels = compiled_kernel.BATCH_KERNELS
    cold = [not kernel_cache.in_disk_cache(kernel, args) for kernel in kernels]
    for kernel in kernels:
        kernel_cache.ready(kernel, args, group=kernels)
    return {"cache_dir": kernel_cache.enable(kernels[0]), "compiled": any(cold),
            "seconds": time.perf_counter() - started}
