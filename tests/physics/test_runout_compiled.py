"""The compiled run-out kernel: agreement with the numpy kernel, and its disk cache."""

from __future__ import annotations

import dataclasses
import inspect
import json
import logging
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from runout_cases import LOCKED, MIXED, ONE_LOCKED, SEDAN, batch, pose_errors

from crashfit.physics import runout
from crashfit.physics.runout import numpy_kernel, simulate_runout
from crashfit.physics.runout.model import prepare
from crashfit.physics.vehicle import Vehicle


def test_compiled_kernel_matches_numpy_kernel():
    # two schemes (compiled: Dormand-Prince above SWITCH_SPEED, Rosenbrock below; numpy:
    # Rosenbrock throughout), each at its default tolerance: the same rest poses to 1 cm
    pytest.importorskip("numba")
    pose, vel, yaw = batch(40, seed=14)
    for conditions in (LOCKED, ONE_LOCKED, MIXED):
        a = simulate_runout(SEDAN, pose, vel, yaw, conditions, backend="numpy")
        b = simulate_runout(SEDAN, pose, vel, yaw, conditions, backend="numba")
        d_pos, d_head = pose_errors(a.rest_pose, b.rest_pose)
        assert d_pos.max() < 0.01 and np.degrees(d_head.max()) < 0.1
        assert np.allclose(a.energy_dissipated, b.energy_dissipated, rtol=1e-3)
        assert np.array_equal(a.reached_rest, b.reached_rest)


def test_compiled_right_hand_side_and_jacobian_match_the_numpy_ones():
    # the compiled force law, state derivative and velocity Jacobian, lane by lane, at stage
    # points turned from the step's heading by series and (|turn| >= 0.25) by the library
    # functions: a wrong Jacobian would only slow the Rosenbrock phase, so the run-out
    # comparisons cannot catch it
    pytest.importorskip("numba")
    rng = np.random.default_rng(5)
    from crashfit.physics.runout import compiled_kernel, kernel_cache

    lanes = runout.LANES
    for conditions in (LOCKED, ONE_LOCKED, MIXED):
        model = prepare(SEDAN, conditions)
        groups, sample = numpy_kernel.wheel_groups(model)
        wheels = compiled_kernel.wheel_inputs(model)
        for _ in range(4):
            speed = 10.0 ** rng.uniform(-2.0, 1.4, lanes)  # 0.01-25 m/s: near-zero slip too
            direction, start = rng.uniform(-math.pi, math.pi, (2, lanes))
            turn = rng.uniform(-0.6, 0.6, lanes)
            r = np.where(rng.random(lanes) < 0.2, 0.0, rng.uniform(-6.0, 6.0, lanes))
            state = [speed * np.cos(direction), speed * np.sin(direction), r, start + turn,
                     rng.normal(size=lanes), rng.normal(size=lanes), np.zeros(lanes),
                     np.zeros(lanes)]
            deriv, jac = numpy_kernel.derivatives(state, groups, sample, jac=True)
            expected, expected_jac = np.array(deriv), np.array(jac)
            point = np.ascontiguousarray(np.array(state))
            for with_jacobian in (False, True):  # the explicit and the Rosenbrock stages' path
                args = (point, start, 0, wheels, model.mass, model.inertia, model.eps,
                        with_jacobian, model.load_transfer)
                kernel_cache.ready(compiled_kernel.derivative_at, args)  # from the disk cache
                got, got_jac = compiled_kernel.derivative_at(*args)
                assert np.allclose(got, expected, rtol=1e-10, atol=1e-9)
            assert np.allclose(got_jac, expected_jac, rtol=1e-9,
                               atol=1e-12 * np.abs(expected_jac).max())


def test_the_compiled_kernel_leaves_an_unresolved_rest_crossing_at_rest():
    """Turning run-outs whose rest crossing is never resolved (no resolution reachable, all
    REST_LOCATION_TRIES trials taken), in the compiled kernel's code run interpreted (module
    constants are compile-time constants in compiled code): every final state at rest, its
    time the bracket's upper end, at or after the crossing the unpatched kernel locates; as in
    the numpy kernel (test_runout.py). Unpatched, the interpreted code gives the compiled
    kernel's rest times."""
    pytest.importorskip("numba")
    from runout_cases import interpreted_compiled_kernel

    from crashfit.physics.runout import simulate
    from crashfit.physics.runout.control import REST_TIME_RESOLUTION, rest_measure

    pose, vel, yaw = batch(6, seed=21, speed_max=6.0)
    y0 = simulate._initial(pose, vel, yaw)
    for name in ("ONE_LOCKED", "MIXED"):
        conditions = {"ONE_LOCKED": ONE_LOCKED, "MIXED": MIXED}[name]
        tolerance = runout.default_tolerance("numba")
        _, located, _ = interpreted_compiled_kernel(name, y0, tolerance)
        states, times, rest = interpreted_compiled_kernel(
            name, y0, tolerance, {"REST_TIME_RESOLUTION": -1.0})
        assert rest.all()
        assert np.all(rest_measure(states[0], states[1], states[2], 1.0 / conditions.rest_speed,
                                   1.0 / conditions.rest_yaw_rate) <= 0.0)
        # at or after the crossing; on these states the eight secant trials close the
        # bracket to within the resolution
        assert np.all(times >= located - REST_TIME_RESOLUTION)
        assert np.all(times <= located + REST_TIME_RESOLUTION)
        assert np.any(times != located)
        compiled = simulate_runout(SEDAN, pose, vel, yaw, conditions, backend="numba")
        np.testing.assert_allclose(compiled.time_to_rest, located, rtol=0, atol=1e-9)


# ------------------------------------------------------------------------------ disk cache

_PROCESS = """
import json
import numpy as np
from crashfit.physics.runout import compiled_kernel, kernel_cache, simulate
from crashfit.physics.runout.model import prepare
from runout_cases import LOCKED, MIXED, SEDAN, batch

pose, vel, yaw = batch(40, seed=1)
y0 = [vel[:, 0], vel[:, 1], yaw, pose[:, 2], pose[:, 0], pose[:, 1], np.zeros(40), np.zeros(40)]
args, _ = simulate.compiled_arguments([(prepare(SEDAN, MIXED), y0, MIXED)], 2e-4, 4000, 2.0)
kernels = compiled_kernel.BATCH_KERNELS
simulate.run_serially = lambda n, threads: n <= 16  # the 40-trajectory calls: parallel
warm = [kernel_cache.in_disk_cache(kernel, args) for kernel in kernels]
for conditions in (LOCKED, MIXED):
    for n in (3, 40):  # the serial and the parallel kernel
        simulate.simulate_runout(SEDAN, pose[:n], vel[:n], yaw[:n], conditions)
print(json.dumps({"warm_before": warm,
                  "kernels": [kernel_cache.statistics(kernel) for kernel in kernels]}))
"""


def _run_process():
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(Path(__file__).parent)] + sys.path))
    done = subprocess.run([sys.executable, "-c", _PROCESS], capture_output=True, text=True,
                          env=env, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1]), done.stderr


def test_a_fresh_process_loads_the_compiled_kernel_from_the_disk_cache():
    """A warm-up process (which compiles only if the cache is cold), then a second process:
    its first call finds the kernel in the cache, loads it and compiles nothing."""
    pytest.importorskip("numba")
    first, _ = _run_process()
    second, stderr = _run_process()
    assert second["warm_before"] == [True, True]
    for before, after in zip(first["kernels"], second["kernels"], strict=True):
        assert after["cache_dir"] is not None and after["cache_dir"] == before["cache_dir"]
        assert after["hits"] == 1 and after["misses"] == 0
        # the first process compiled, if at all, in a child and then loaded the kernel too
        assert before["hits"] == 1 and before["misses"] == 0
    assert "compiling" not in stderr


def _tiny(x):
    return x + 1.0


def _refuse(self):
    raise OSError("read-only file system")


def test_without_a_writable_cache_directory_the_kernel_compiles_in_process(monkeypatch,
                                                                           caplog):
    numba = pytest.importorskip("numba")
    from numba.core import caching

    from crashfit.physics.runout import kernel_cache

    monkeypatch.setattr(caching._CacheLocator, "ensure_cache_path", _refuse)
    dispatcher = numba.njit(_tiny)
    assert kernel_cache.enable(dispatcher) is None
    with caplog.at_level(logging.WARNING, logger="crashfit.physics.runout"):
        kernel_cache.ready(dispatcher, (1.0,))
    assert len(caplog.records) == 1
    assert "no writable cache directory" in caplog.text and "NUMBA_CACHE_DIR" in caplog.text
    assert dispatcher(1.0) == 2.0
    assert kernel_cache.statistics(dispatcher) == {"cache_dir": None, "hits": 0, "misses": 1}


def test_the_cache_falls_back_from_the_package_to_the_user_cache(monkeypatch, tmp_path):
    numba = pytest.importorskip("numba")
    from numba.core import caching, config

    from crashfit.physics.runout import kernel_cache

    monkeypatch.setattr(config, "CACHE_DIR", str(tmp_path / "chosen"))
    assert kernel_cache.enable(numba.njit(_tiny)).startswith(str(tmp_path / "chosen"))
    monkeypatch.setattr(config, "CACHE_DIR", "")
    monkeypatch.setattr(caching.InTreeCacheLocator, "ensure_cache_path", _refuse)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "user"))
    assert kernel_cache.enable(numba.njit(_tiny)).startswith(str(tmp_path / "user"))


def test_the_cache_stamp_covers_every_source_the_kernel_contains(monkeypatch, tmp_path):
    """An edit to any module whose code the kernel inlines makes the cached kernel stale."""
    pytest.importorskip("numba")
    from crashfit.physics.runout import compiled_kernel, kernel_cache

    sources = {path.resolve() for path in kernel_cache.source_files()}
    used = {inspect.getmodule(value) for value in vars(compiled_kernel).values()}
    used |= {value for value in vars(compiled_kernel).values() if inspect.ismodule(value)}
    for module in used:
        if module is not None and module.__name__.startswith("crashfit"):
            assert Path(module.__file__).resolve() in sources, module.__name__
    probe = tmp_path / "probe.py"
    probe.write_text("x = 1\n")
    monkeypatch.setattr(kernel_cache, "source_files", lambda: [probe])
    before = kernel_cache._source_stamp()
    probe.write_text("x = 2\n")
    assert kernel_cache._source_stamp() != before


# ------------------------------------------------------------ several vehicles in one call

#: A light hatchback beside the sedan: every per-vehicle input of the kernel differs.
HATCH = Vehicle(mass=1050.0, yaw_inertia=1400.0, length=3.9, width=1.7, cg_to_front=1.6,
                wheelbase=2.4, cg_to_front_axle=1.0, track=1.45, cg_height=0.5)


def _per_sample(conditions, n, seed):
    """These conditions with a friction and a rolling resistance per sample."""
    rng = np.random.default_rng(seed)
    return dataclasses.replace(conditions, friction=rng.uniform(0.5, 0.9, n),
                               rolling_resistance=rng.uniform(0.005, 0.03, n))


@settings(max_examples=12, deadline=None)
@given(sizes=st.lists(st.integers(0, 40), min_size=1, max_size=3),
       kinds=st.lists(st.sampled_from(["sedan-locked", "sedan-mixed", "hatch-one-locked",
                                       "hatch-per-sample", "sedan-one-locked"]),
                      min_size=3, max_size=3),
       serial=st.sampled_from([None, True, False]), seed=st.integers(0, 2**16))
def test_several_vehicles_in_one_call_equal_separate_calls(sizes, kinds, serial, seed):
    """simulate_runouts (one kernel call, on the calling thread or the vehicles' chunks in
    parallel, with the lanes of a chunk shared by consecutive vehicles whose wheels slide or
    roll alike) gives each run what simulate_runout gives it alone."""
    pytest.importorskip("numba")
    from crashfit.physics.runout import simulate

    runs = []
    for k, size in enumerate(sizes):
        pose, vel, yaw = batch(size, seed=seed + k)
        vehicle, conditions = {
            "sedan-locked": (SEDAN, LOCKED), "sedan-mixed": (SEDAN, MIXED),
            "hatch-one-locked": (HATCH, ONE_LOCKED), "sedan-one-locked": (SEDAN, ONE_LOCKED),
            "hatch-per-sample": (HATCH, _per_sample(ONE_LOCKED, size, seed + k))}[kinds[k]]
        runs.append((vehicle, pose, vel, yaw, conditions))
    chooser = simulate.run_serially
    try:
        if serial is not None:  # else as the kernels' timings decide
            simulate.run_serially = lambda n, threads: serial
        together = runout.simulate_runouts(runs)
    finally:
        simulate.run_serially = chooser
    for run, got in zip(runs, together, strict=True):
        alone = simulate_runout(*run)
        for field in ("rest_pose", "time_to_rest", "distance", "rotation",
                      "energy_dissipated", "initial_kinetic_energy"):
            np.testing.assert_allclose(getattr(got, field), getattr(alone, field),
                                       rtol=1e-12, atol=1e-12, err_msg=field)
        assert np.array_equal(got.reached_rest, alone.reached_rest)


@given(sizes=st.lists(st.integers(0, 500), min_size=1, max_size=4),
       kinds=st.lists(st.integers(0, 1), min_size=4, max_size=4),
       threads=st.integers(1, 8), serial=st.booleans())
def test_the_kernel_chunks_cover_every_trajectory_once_within_its_pack(sizes, kinds, threads,
                                                                      serial):
    """A chunk's rows lie within one pack of consecutive vehicles of one kind (the row naming
    its first vehicle), every trajectory in one chunk, every pack with a chunk, and on the
    calling thread one chunk per pack."""
    from crashfit.physics.runout.simulate import kernel_chunks

    kinds = kinds[:len(sizes)]
    chunks = kernel_chunks(sizes, threads, serial, kinds)
    starts = np.concatenate([[0], np.cumsum(sizes)])
    pack_of = np.zeros(len(sizes), dtype=int)  # the first vehicle of each vehicle's pack
    for v in range(1, len(sizes)):
        same = kinds[v] == kinds[v - 1] and sizes[v] > 0 and sizes[pack_of[v - 1]] > 0
        pack_of[v] = pack_of[v - 1] if same else v
    covered = np.zeros(starts[-1], dtype=int)
    for vehicle, first, end in chunks:
        assert pack_of[vehicle] == vehicle
        members = np.flatnonzero(pack_of == vehicle)
        assert starts[members[0]] <= first <= end <= starts[members[-1] + 1]
        covered[first:end] += 1
    assert np.all(covered == 1)
    per_pack = np.bincount(chunks[:, 0], minlength=len(sizes))[np.unique(pack_of)]
    assert np.all(per_pack >= 1)
    if serial:
        assert np.all(per_pack == 1)
    separate = kernel_chunks(sizes, threads, serial)  # no kinds: each vehicle on its own
    for vehicle, first, end in separate:
        assert starts[vehicle] <= first <= end <= starts[vehicle + 1]


def test_the_kernel_is_typed_once_per_argument_layout(monkeypatch):
    """After the first call with an argument layout, the readiness check does not type the
    arguments again (numba's typing cost more than a small batch's run-out)."""
    pytest.importorskip("numba")
    from crashfit.physics.runout import kernel_cache

    pose, vel, yaw = batch(5, seed=3)
    first = simulate_runout(SEDAN, pose, vel, yaw, LOCKED)
    typed = []
    original = kernel_cache._signature
    monkeypatch.setattr(kernel_cache, "_signature",
                        lambda *args: typed.append(1) or original(*args))
    again = simulate_runout(SEDAN, pose, vel, yaw, ONE_LOCKED)
    assert typed == []
    assert not np.array_equal(first.rest_pose, again.rest_pose)
    assert kernel_cache._layout((np.zeros(3), 1.0)) != kernel_cache._layout(
        (np.zeros((3, 1)), 1.0))
    assert kernel_cache._layout(np.zeros(3)) != kernel_cache._layout(np.zeros(6)[::2])


def test_the_kernel_choice_follows_the_measured_times(monkeypatch):
    """run_serially: small batches and a single thread on the calling thread; a size class
    tries both kernels, then takes the faster by its running time per trajectory, probes the
    slower at most once in PROBE_EVERY x (their ratio) calls, and turns when the times do."""
    from crashfit.physics.runout import simulate

    monkeypatch.setattr(simulate, "_timings", {})
    monkeypatch.setattr(simulate, "machine_busy", lambda threads: False)
    assert simulate.run_serially(simulate.SERIAL_LIMIT, 2)
    assert simulate.run_serially(10**6, 1)
    assert not simulate.run_serially(10**5, 2)  # untimed and large: parallel first
    monkeypatch.setattr(simulate, "machine_busy", lambda threads: True)
    assert simulate.run_serially(10**5, 2)
    n = 64
    assert simulate.run_serially(n, 2)  # untimed and small: the calling thread first
    simulate.record_kernel_time(n, True, 1e-3)
    assert not simulate.run_serially(n, 2)  # then the other
    simulate.record_kernel_time(n, False, 4e-3)  # the parallel kernel 4x slower
    calls = 640
    choices = [simulate.run_serially(n, 2) for _ in range(calls)]
    probes = choices.count(False)
    assert 1 <= probes <= calls // (simulate.PROBE_EVERY * 4) + 1
    assert simulate.run_serially(2 * n, 2)  # another size class is timed on its own
    for _ in range(12):  # the other core comes free: the parallel kernel now 4x faster
        simulate.record_kernel_time(n, False, 0.25e-3)
    choices = [simulate.run_serially(n, 2) for _ in range(calls)]
    assert choices.count(True) <= calls // (simulate.PROBE_EVERY * 4) + 1


@given(sizes=st.lists(st.integers(0, 120), min_size=1, max_size=3),
       kinds=st.lists(st.integers(0, 1), min_size=3, max_size=3),
       threads=st.integers(1, 4), serial=st.booleans(), seed=st.integers(0, 2**16))
def test_the_lane_order_keeps_each_chunk_its_pack_and_size_longest_first(sizes, kinds, threads,
                                                                         serial, seed):
    """lane_order permutes the trajectories within each pack of chunks, each chunk keeping its
    size and taking its trajectories in decreasing predicted cost, the pack's dealt in turn."""
    from crashfit.physics.runout.simulate import kernel_chunks, lane_order

    chunks = kernel_chunks(sizes, threads, serial, kinds[:len(sizes)])
    cost = np.random.default_rng(seed).random(sum(sizes))
    order = lane_order(cost, chunks)
    assert np.array_equal(np.sort(order), np.arange(sum(sizes)))
    for vehicle in np.unique(chunks[:, 0]):
        rows = chunks[chunks[:, 0] == vehicle]
        first, end = rows[:, 1].min(), rows[:, 2].max()
        assert np.array_equal(np.sort(order[first:end]), np.arange(first, end))
        firsts = np.sort([cost[order[f]] for _, f, e in rows if e > f])
        assert np.array_equal(firsts, np.sort(cost[first:end])[len(cost[first:end])
                                                                 - len(firsts):])
    for _, first, end in chunks:
        assert np.all(np.diff(cost[order[first:end]]) <= 0.0)


def test_the_kernel_tallies_its_steps_and_passes():
    """The compiled kernel's tallies (bench_runout_cost.py): every attempt of a trajectory is
    an accepted or rejected step of either scheme or a trial that locates rest, and every
    attempt took a lane of a pass."""
    pytest.importorskip("numba")
    from crashfit.physics.runout import compiled_kernel, kernel_cache, simulate

    pose, vel, yaw = batch(40, seed=3)
    y0 = [vel[:, 0], vel[:, 1], yaw, pose[:, 2], pose[:, 0], pose[:, 1], np.zeros(40),
          np.zeros(40)]
    args, _ = simulate.compiled_arguments([(prepare(SEDAN, ONE_LOCKED), y0, ONE_LOCKED)], 2e-4,
                                          4000, 2.0, serial=True)
    kernel = compiled_kernel.batch_kernel_serial
    kernel_cache.ready(kernel, args, group=compiled_kernel.BATCH_KERNELS)
    _, _, rest = kernel(*args)
    steps, counts, sweeps = args[-1]
    assert rest.all()
    located = steps - counts.sum(axis=1)
    fast = np.hypot(vel[:, 0], vel[:, 1]) > simulate.SWITCH_SPEED
    assert np.all(located >= 1) and np.all(counts[:, 2] > 0)
    assert np.all((counts[:, 0] > 0) == fast) and np.any(fast)
    assert steps.sum() <= sweeps.sum() * runout.LANES
    assert sweeps.sum() >= steps.max()
