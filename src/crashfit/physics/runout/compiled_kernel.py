"""The compiled batch kernel (numba): Dormand-Prince 5(4) above ``SWITCH_SPEED``, the
Rosenbrock-W scheme of the numpy kernel below it, with the same error norm and rest rule.

Trajectories run in lock step, ``LANES`` at a time, each lane with its own step size: every loop
of the force law and the step runs over the lanes, so it compiles to SIMD code. A lane whose
trajectory ends takes the next one. The tyre law, the rigid-body equations, the error norm and
the rest test are the plain-arithmetic functions the numpy kernel runs on arrays, inlined here
on scalars (:mod:`.inlining`). The lanes' layout and state derivative are :mod:`.lanes`, the
step arithmetic :mod:`.lane_steps`, the location of a rest crossing :mod:`.lane_rest`. The
functions are module-level and cached on disk (:mod:`.kernel_cache`): only the first run after
installation compiles.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from crashfit.physics.runout.control import (
    CORNERING_TOLERANCE_SCALE,
    rest_clock_rate,
    rest_measure,
    rest_measure_rate,
    rest_step_limit,
)
from crashfit.physics.runout.dynamics import implicit_inverse
from crashfit.physics.runout.inlining import INLINE, OPTIONS
from crashfit.physics.runout.lane_rest import begin_rest_location, rest_trial
from crashfit.physics.runout.lane_steps import error_ratio, next_step, stage_heading, stage_point
from crashfit.physics.runout.lanes import (
    BODY_EPS,
    BODY_INV_REST_SPEED,
    BODY_INV_REST_YAW,
    BODY_REST_SPEED,
    BODY_ROWS,
    derivative,
    fill_lane,
    fill_vehicle,
    new_table,
    scale_cornering_errors,
)
from crashfit.physics.runout.model import LANES
from crashfit.physics.runout.tableaux import (
    DP_A,
    DP_E,
    DP_ORDER,
    GAMMA_DIAG,
    ROS_ORDER,
    ROS_TA,
    ROS_TC,
    ROS_TE,
    ROS_TM,
)


@njit(**INLINE)
def _run_phase(ids, ys, ts, hs, logs, steps, status, counts, sweeps, wheels, decel, owner,
               first_vehicle, tol, max_steps, max_step, switch_speed, explicit_tol, explicit,
               transfer):
    """Carry the trajectories ``ids`` through one phase, LANES at a time: the explicit pair
    while above ``switch_speed`` (``explicit``), else the Rosenbrock scheme to rest.
    Per-trajectory state, read and written: ys (n, 8), time ts, step hs, controller memory
    logs, step count steps, status (0 moving, 1 at rest, 2 out of steps), and the tallies
    counts (n, 4) (accepted and rejected steps of the explicit pair, then of the Rosenbrock
    scheme; the steps that locate rest are the rest of ``steps``) and sweeps (2,) (passes
    over the lanes in the explicit and the Rosenbrock phase). Trajectory i is vehicle
    owner[i]'s; idle lanes hold ``first_vehicle``."""
    a, b, locked, mu, mu_long, mu_lat, kappa2, lambda2, cos_steer, sin_steer, static, tx, \
        ty, mass, inertia, eps_of, rest_speed_of, rest_yaw_of = wheels
    inv_tol = 1.0 / (explicit_tol if explicit else tol)
    order = DP_ORDER if explicit else ROS_ORDER
    table = new_table(a[first_vehicle], b[first_vehicle], static[first_vehicle],
                       tx[first_vehicle], ty[first_vehicle])
    body = np.zeros((BODY_ROWS, LANES))
    for lane in range(LANES):
        fill_vehicle(table, body, lane, first_vehicle, a, b, static, tx, ty, mass, inertia,
                      eps_of, rest_speed_of, rest_yaw_of)
    y = np.zeros((8, LANES))
    point = np.zeros((8, LANES))
    stages = np.zeros((7, 8, LANES))
    f = np.zeros((8, LANES))
    jmat = np.zeros((9, LANES))
    inv_m = np.zeros((9, LANES))
    work = np.zeros((8, LANES))
    g = np.zeros((7, 4, LANES))
    cs0 = np.zeros((2, LANES))
    cs = np.zeros((2, LANES))
    h = np.full(LANES, 0.01)
    t = np.zeros(LANES)
    log_previous = np.zeros(LANES)
    n_steps = np.zeros(LANES, dtype=np.int64)
    inv_decel = np.ones(LANES)
    ratio = np.zeros(LANES)
    g0 = np.zeros(LANES)
    lane_id = np.full(LANES, -1, dtype=np.int64)
    known = np.zeros(LANES, dtype=np.int64)  # f(y) held in stages[0] (1) or stages[6] (2)
    # locating the rest crossing within a step that reached rest (lane_rest): trial steps of a
    # fraction theta of its length span from its start, on the rest clock
    locating = np.zeros(LANES, dtype=np.bool_)
    measure_rate = np.zeros(LANES)
    span = np.zeros(LANES)
    theta = np.zeros(LANES)
    theta_a = np.zeros(LANES)
    clock_a = np.zeros(LANES)
    theta_lo = np.zeros(LANES)
    theta_hi = np.ones(LANES)
    rest_y = np.zeros((8, LANES))  # the state at theta_hi, the earliest trial at rest
    tries = np.zeros(LANES, dtype=np.int64)
    crossing = (span, theta, theta_a, clock_a, theta_lo, theta_hi, rest_y, tries)
    y[0, :] = 1.0  # idle lanes: a harmless moving state
    cs0[0, :] = 1.0  # the cosine and sine of each lane's heading
    taken = 0
    while True:
        active = 0
        for lane in range(LANES):  # retire finished trajectories, take new ones
            i = lane_id[lane]
            if i >= 0:
                switching = explicit and np.sqrt(
                    y[0, lane] ** 2 + y[1, lane] ** 2) <= switch_speed
                if not switching and status[i] == 0 and n_steps[lane] < max_steps:
                    active += 1
                    continue
                for q in range(8):
                    ys[i, q] = y[q, lane]
                ts[i] = t[lane]
                hs[i] = h[lane]
                logs[i] = log_previous[lane]
                steps[i] = n_steps[lane]
                if status[i] == 0 and n_steps[lane] >= max_steps:
                    status[i] = 2
                lane_id[lane] = -1
            while taken < ids.shape[0]:
                i = ids[taken]
                taken += 1
                if status[i] != 0 or (explicit and np.sqrt(
                        ys[i, 0] ** 2 + ys[i, 1] ** 2) <= switch_speed):
                    continue
                lane_id[lane] = i
                for q in range(8):
                    y[q, lane] = ys[i, q]
                t[lane] = ts[i]
                h[lane] = hs[i]
                log_previous[lane] = logs[i]
                n_steps[lane] = steps[i]
                known[lane] = 0
                locating[lane] = False
                cs0[0, lane] = math.cos(y[3, lane])
                cs0[1, lane] = math.sin(y[3, lane])
                inv_decel[lane] = 1.0 / decel[i if decel.shape[0] > 1 else 0]
                fill_lane(table, lane, i, mu, mu_long, mu_lat, kappa2, lambda2, cos_steer,
                           sin_steer)
                fill_vehicle(table, body, lane, owner[i], a, b, static, tx, ty, mass, inertia,
                              eps_of, rest_speed_of, rest_yaw_of)
                active += 1
                break
        if active == 0:
            break
        sweeps[0 if explicit else 1] += 1
        for lane in range(LANES):
            g0[lane] = rest_measure(y[0, lane], y[1, lane], y[2, lane],
                                    body[BODY_INV_REST_SPEED, lane],
                                    body[BODY_INV_REST_YAW, lane])
        if explicit:  # Dormand-Prince 5(4), first same as last
            first = 1
            for lane in range(LANES):
                if known[lane] == 0:
                    first = 0  # a new trajectory: the first stage again for every lane
            for q in range(8):
                for lane in range(LANES):
                    stages[0, q, lane] = (stages[6, q, lane] if known[lane] == 2
                                          else stages[0, q, lane])
            for st in range(first, 7):
                # the last stage point is the new solution, in every row
                stage_point(point, y, h, DP_A[st, :st], stages, True, 8 if st == 6 else 4)
                stage_heading(point, y, cs0, cs)
                derivative(point, cs, table, locked, body, False, transfer,
                            stages[st], jmat, work, g)
            error_ratio(DP_E, stages, h, y, inv_decel, inv_tol, ratio)
            scale_cornering_errors(y, cs0, table, locked, 1.0 / CORNERING_TOLERANCE_SCALE,
                                   ratio, work)
        else:  # Rosenbrock-W (ROS34PW2)
            for st in range(4):
                stage_point(point, y, h, ROS_TA[st, :st], stages, True, 4)
                if st == 0:
                    derivative(point, cs0, table, locked, body, True, transfer,
                                f, jmat, work, g)
                    for lane in range(LANES):
                        rest_speed = body[BODY_REST_SPEED, lane]
                        eps = body[BODY_EPS, lane]
                        measure_rate[lane] = rest_measure_rate(
                            y[0, lane], y[1, lane], y[2, lane], f[0, lane], f[1, lane],
                            f[2, lane], body[BODY_INV_REST_SPEED, lane],
                            body[BODY_INV_REST_YAW, lane])
                        if not locating[lane]:  # no long step into the exponential regime
                            h[lane] = min(h[lane], rest_step_limit(
                                g0[lane], rest_clock_rate(g0[lane], measure_rate[lane],
                                                          rest_speed, eps), rest_speed, eps))
                    for lane in range(LANES):  # (I - h gamma J)^-1
                        (inv_m[0, lane], inv_m[1, lane], inv_m[2, lane], inv_m[3, lane],
                         inv_m[4, lane], inv_m[5, lane], inv_m[6, lane], inv_m[7, lane],
                         inv_m[8, lane]) = implicit_inverse(
                            h[lane] * GAMMA_DIAG, jmat[0, lane], jmat[1, lane],
                            jmat[2, lane], jmat[3, lane], jmat[4, lane], jmat[5, lane],
                            jmat[6, lane], jmat[7, lane], jmat[8, lane])
                else:
                    stage_heading(point, y, cs0, cs)
                    derivative(point, cs, table, locked, body, False,
                                transfer, f, jmat, work, g)
                stage_point(point, f, h, ROS_TC[st, :st], stages, False, 8)  # right-hand side
                for lane in range(LANES):
                    r0 = point[0, lane]
                    r1 = point[1, lane]
                    r2 = point[2, lane]
                    stages[st, 0, lane] = GAMMA_DIAG * (
                        inv_m[0, lane] * r0 + inv_m[1, lane] * r1 + inv_m[2, lane] * r2)
                    stages[st, 1, lane] = GAMMA_DIAG * (
                        inv_m[3, lane] * r0 + inv_m[4, lane] * r1 + inv_m[5, lane] * r2)
                    stages[st, 2, lane] = GAMMA_DIAG * (
                        inv_m[6, lane] * r0 + inv_m[7, lane] * r1 + inv_m[8, lane] * r2)
                for q in range(3, 8):
                    for lane in range(LANES):
                        stages[st, q, lane] = GAMMA_DIAG * point[q, lane]
            error_ratio(ROS_TE, stages, h, y, inv_decel, inv_tol, ratio)
            stage_point(point, y, h, ROS_TM, stages, True, 8)  # the new solution
            stage_heading(point, y, cs0, cs)
        for lane in range(LANES):  # accept or reject, rest, next step size
            i = lane_id[lane]
            if i < 0:
                continue
            n_steps[lane] += 1
            g1 = rest_measure(point[0, lane], point[1, lane], point[2, lane],
                              body[BODY_INV_REST_SPEED, lane], body[BODY_INV_REST_YAW, lane])
            if locating[lane]:  # a trial step towards the rest crossing
                if rest_trial(lane, g1, point, cs, y, cs0, t, h, body, crossing, locating):
                    status[i] = 1
                continue
            accept = ratio[lane] <= 1.0
            counts[i, (0 if explicit else 2) + (0 if accept else 1)] += 1
            if accept and g1 <= 0.0:
                if explicit:  # rest is located by the Rosenbrock phase: a shorter step
                    known[lane] = 1
                    h[lane] *= 0.5
                    continue
                if begin_rest_location(lane, g0[lane], g1, measure_rate[lane], point, body, h,
                                       t, crossing, locating):
                    continue
                status[i] = 1
            if explicit:
                known[lane] = 2 if accept else 1
            if accept:  # (point and its heading's cos, sin: the new solution)
                for q in range(8):
                    y[q, lane] = point[q, lane]
                cs0[0, lane] = cs[0, lane]
                cs0[1, lane] = cs[1, lane]
                t[lane] += h[lane]
            h[lane], log_previous[lane] = next_step(h[lane], ratio[lane], accept,
                                                    log_previous[lane], order, max_step)


@njit(**OPTIONS)
def _phase_fixed_loads(ids, ys, ts, hs, logs, steps, status, counts, sweeps, wheels, decel,
                       owner, first_vehicle, tol, max_steps, max_step, switch_speed,
                       explicit_tol, explicit):
    """One phase with static loads (load transfer compiled out)."""
    _run_phase(ids, ys, ts, hs, logs, steps, status, counts, sweeps, wheels, decel, owner,
               first_vehicle, tol, max_steps, max_step, switch_speed, explicit_tol, explicit,
               False)


@njit(**OPTIONS)
def _phase_load_transfer(ids, ys, ts, hs, logs, steps, status, counts, sweeps, wheels,
                         decel, owner, first_vehicle, tol, max_steps, max_step, switch_speed,
                         explicit_tol, explicit):
    """One phase with load transfer."""
    _run_phase(ids, ys, ts, hs, logs, steps, status, counts, sweeps, wheels, decel, owner,
               first_vehicle, tol, max_steps, max_step, switch_speed, explicit_tol, explicit,
               True)


@njit(**INLINE)
def _initial_state(y0, owner, rest_speed, rest_yaw, max_step):
    """Per-trajectory state (ys, ts, hs, logs, steps, status) before the first step; each
    trajectory takes its vehicle's rest thresholds."""
    n = y0.shape[0]
    ys = y0.copy()
    ts = np.zeros(n)
    hs = np.full(n, min(0.02, max_step))
    logs = np.zeros(n)
    steps = np.zeros(n, dtype=np.int64)
    status = np.zeros(n, dtype=np.int64)
    for i in range(n):
        o = owner[i]
        if rest_measure(y0[i, 0], y0[i, 1], y0[i, 2], 1.0 / rest_speed[o],
                        1.0 / rest_yaw[o]) <= 0.0:
            status[i] = 1
    return ys, ts, hs, logs, steps, status


@njit(**INLINE)
def _run_chunk(c, chunks, ys, ts, hs, logs, steps, status, counts, sweeps, vehicles, tyres,
               decel, owner, tol, max_steps, max_step, switch_speed, explicit_tol):
    """Chunk c's trajectories (rows ``chunks[c, 1]`` to ``chunks[c, 2]``, of vehicles whose
    wheels slide or roll and whose loads transfer as those of vehicle ``chunks[c, 0]``)
    through the explicit phase, then the Rosenbrock phase (a trajectory does not go back to
    the explicit pair). Each phase is compiled with and without load transfer, so that
    neither pays for the other."""
    a, b, locked, static, tx, ty, mass, inertia, eps, rest_speed, rest_yaw, transfer = \
        vehicles
    mu, mu_long, mu_lat, kappa2, lambda2, cos_steer, sin_steer = tyres
    g = chunks[c, 0]
    ids = np.arange(chunks[c, 1], chunks[c, 2])
    wheels = (a, b, locked[g], mu, mu_long, mu_lat, kappa2, lambda2, cos_steer, sin_steer,
              static, tx, ty, mass, inertia, eps, rest_speed, rest_yaw)
    for explicit in (True, False):
        if transfer[g]:
            _phase_load_transfer(ids, ys, ts, hs, logs, steps, status, counts, sweeps[c],
                                 wheels, decel, owner, g, tol, max_steps, max_step,
                                 switch_speed, explicit_tol, explicit)
        else:
            _phase_fixed_loads(ids, ys, ts, hs, logs, steps, status, counts, sweeps[c],
                               wheels, decel, owner, g, tol, max_steps, max_step,
                               switch_speed, explicit_tol, explicit)


@njit(parallel=True)
def batch_kernel(y0, vehicles, tyres, decel, owner, chunks, tol, max_steps, max_step,
                 switch_speed, explicit_tol, tallies):
    """All trajectories y0 (n, 8) to rest: (final states, times, at rest). It fills the
    ``tallies`` (zeros on entry), for the benchmarks (``bench_runout_cost.py``): the step
    attempts per trajectory (n,), their kinds (n, 4: accepted and rejected explicit steps,
    accepted and rejected Rosenbrock steps; the attempts left over located rest) and the
    passes over the lanes per chunk (C, 2: explicit, Rosenbrock).

    The trajectories of several vehicles run in one call: ``vehicles`` holds one row per
    vehicle (wheel positions, locked flags, static loads, load-transfer coefficients (each
    (G, 4)); mass, yaw inertia, slip width, rest thresholds, load transfer (each (G,))),
    ``tyres`` the per-trajectory tyre parameters (``model.TYRE_FIELDS``, each (n, 4), or (1, 4)
    shared), ``decel`` (n,) or (1,), and ``owner`` (n,) each trajectory's vehicle. ``chunks``
    (C, 3) rows are (vehicle, first, end): the chunks run in parallel, each over vehicles
    whose wheels slide or roll alike.
    """
    ys, ts, hs, logs, steps, status = _initial_state(y0, owner, vehicles[9], vehicles[10],
                                                     max_step)
    attempts, counts, sweeps = tallies
    for c in prange(chunks.shape[0]):
        _run_chunk(c, chunks, ys, ts, hs, logs, steps, status, counts, sweeps, vehicles, tyres,
                   decel, owner, tol, max_steps, max_step, switch_speed, explicit_tol)
    attempts[:] = steps
    return ys, ts, status == 1


@njit
def batch_kernel_serial(y0, vehicles, tyres, decel, owner, chunks, tol, max_steps, max_step,
                        switch_speed, explicit_tol, tallies):
    """:func:`batch_kernel` on the calling thread, chunk after chunk: for batches where a
    parallel region only adds its start-up and, on a busy machine, its waiting."""
    ys, ts, hs, logs, steps, status = _initial_state(y0, owner, vehicles[9], vehicles[10],
                                                     max_step)
    attempts, counts, sweeps = tallies
    for c in range(chunks.shape[0]):
        _run_chunk(c, chunks, ys, ts, hs, logs, steps, status, counts, sweeps, vehicles, tyres,
                   decel, owner, tol, max_steps, max_step, switch_speed, explicit_tol)
    attempts[:] = steps
    return ys, ts, status == 1


@njit(**OPTIONS)
def derivative_at(point, heading, i, wheels, mass, inertia, eps, jac, transfer):
    """Test hook: the kernel's state derivative at stage points (8, LANES) whose headings
    turned from ``heading`` (LANES,) by series or library, every lane with trajectory i's
    wheels (``jac`` and ``transfer`` at run time here, constants in the kernel). Returns the
    state derivative (8, LANES) and the velocity Jacobian (9, LANES)."""
    a, b, locked, mu, mu_long, mu_lat, kappa2, lambda2, cos_steer, sin_steer, static, tx, \
        ty = wheels
    table = new_table(a, b, static, tx, ty)
    body = np.zeros((BODY_ROWS, LANES))
    one = np.ones(1)
    for lane in range(LANES):
        fill_lane(table, lane, i, mu, mu_long, mu_lat, kappa2, lambda2, cos_steer, sin_steer)
        fill_vehicle(table, body, lane, 0, a.reshape(1, 4), b.reshape(1, 4),
                      static.reshape(1, 4), tx.reshape(1, 4), ty.reshape(1, 4), mass * one,
                      inertia * one, eps * one, one, one)
    start = np.zeros((8, LANES))
    cs0 = np.zeros((2, LANES))
    cs = np.zeros((2, LANES))
    for lane in range(LANES):
        start[3, lane] = heading[lane]
        cs0[0, lane] = math.cos(heading[lane])
        cs0[1, lane] = math.sin(heading[lane])
    stage_heading(point, start, cs0, cs)
    k = np.zeros((8, LANES))
    jmat = np.zeros((9, LANES))
    derivative(point, cs, table, locked, body, jac, transfer, k, jmat, np.zeros((8, LANES)),
                np.zeros((7, 4, LANES)))
    return k, jmat


#: The batch kernels, which take the same arguments: a cold cache is filled with both at once.
BATCH_KERNELS = (batch_kernel, batch_kernel_serial)


def wheel_inputs(model):
    """The kernel's wheel inputs: a, b, locked, the per-sample (k, 4) tyre parameters
    (``model.TYRE_FIELDS``), static loads, load transfer dN/da_x, dN/da_y."""
    return (model.a, model.b, np.ascontiguousarray(model.locked, dtype=np.bool_),
            *model.tyres, model.static_load, model.transfer_x, model.transfer_y)
