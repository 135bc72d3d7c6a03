"""The compiled batch kernel (numba): Dormand-Prince 5(4) above ``SWITCH_SPEED``, the
Rosenbrock-W scheme of the numpy kernel below it, with the same error norm and rest rule.

Trajectories run in lock step, ``LANES`` at a time, each lane with its own step size: every loop
of the force law and the step runs over the lanes, so it compiles to SIMD code. A lane whose
trajectory ends takes the next one. The tyre law, the rigid-body equations, the error norm and
the rest test are the plain-arithmetic functions the numpy kernel runs on arrays, inlined here
on scalars. The functions are module-level and cached on disk (:mod:`.kernel_cache`): only the
first run after installation compiles.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange
from numba.extending import overload, register_jitable

from crashfit.physics import tires
from crashfit.physics.runout import control, dynamics, loads
from crashfit.physics.runout.control import (
    REST_LOCATION_TRIES,
    REST_TIME_RESOLUTION,
    error_norm,
    first_rest_fraction,
    next_rest_fraction,
    rest_clock,
    rest_clock_rate,
    rest_measure,
    rest_measure_rate,
    rest_step_limit,
)
from crashfit.physics.runout.dynamics import (
    SERIES_TURN_LIMIT,
    accelerations,
    body_velocity,
    contact_jacobian,
    contact_slip,
    global_jacobian,
    implicit_inverse,
    turn_by_series,
)
from crashfit.physics.runout.loads import consistent_acceleration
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
from crashfit.physics.tires import locked_force, rolling_wheel_force

# error_model="numpy": IEEE division without a zero check, which would stop the lane loops from
# vectorising; FMA contraction is the only fast-math assumption
_OPTIONS = dict(error_model="numpy", fastmath={"contract"})
_INLINE = dict(_OPTIONS, inline="always")

# the shared plain-arithmetic functions, inlined wherever the kernel calls them
for _function in (tires.locked_force, tires.rolling_force, tires.rolling_wheel_force,
                  tires.to_wheel_frame, tires.to_body_frame, control.error_norm,
                  control.rest_measure, control.rest_measure_rate, control.rest_clock,
                  control.rest_clock_rate, control.first_rest_fraction,
                  control.next_rest_fraction, control.rest_step_limit,
                  dynamics.body_velocity, dynamics.contact_slip,
                  dynamics.accelerations, dynamics.contact_jacobian, dynamics.global_jacobian,
                  dynamics.implicit_inverse, dynamics.turn_by_series,
                  loads.consistent_acceleration):
    register_jitable(inline="always")(_function)



@overload(control.larger, inline="always")
def _larger(a, b):
    """``control.larger`` on scalars in compiled code: the builtin max."""
    return lambda a, b: max(a, b)


@overload(control.smaller, inline="always")
def _smaller(a, b):
    """``control.smaller`` on scalars in compiled code: the builtin min."""
    return lambda a, b: min(a, b)


@overload(control.choose, inline="always")
def _choose(condition, a, b):
    """``control.choose`` on scalars in compiled code: the conditional expression."""
    return lambda condition, a, b: a if condition else b


#: Rows of the wheel table (row, wheel, lane).
_ROW_A, _ROW_B, _ROW_MU, _ROW_MU_LONG, _ROW_MU_LAT, _ROW_KAPPA2, _ROW_COS, _ROW_SIN = range(8)
_ROW_STATIC, _ROW_TX, _ROW_TY, _ROW_LAMBDA2 = range(8, 12)
_TABLE_ROWS = 12
#: Rows of a chunk's per-lane vehicle (row, lane): the lanes of one chunk may hold trajectories
#: of different vehicles (whose wheels slide or roll alike).
_BODY_MASS, _BODY_INV_MASS, _BODY_INV_INERTIA, _BODY_EPS2, _BODY_EPS = range(5)
_BODY_REST_SPEED, _BODY_INV_REST_SPEED, _BODY_INV_REST_YAW, _BODY_CLOCK_REST = range(5, 9)
_BODY_ROWS = 9
_LOG_MIN_PREVIOUS = math.log(1e-4)




@njit(**_INLINE)
def _store(g, w, lane, law, jac):
    """One lane's tyre-law values (force, power, slip Jacobian) into g[:, w, lane]."""
    g[0, w, lane] = law[0]
    g[1, w, lane] = law[1]
    g[2, w, lane] = law[2]
    if jac:
        g[3, w, lane] = law[3]
        g[4, w, lane] = law[4]
        g[5, w, lane] = law[5]
        g[6, w, lane] = law[6]


@njit(**_INLINE)
def _unit_forces(u, v, r, table, w, locked_w, body, g, jac):
    """Wheel w's force per newton of load (g[0:2, w]) and power (g[2, w]) in every lane, and
    with ``jac`` d(g_x, g_y)/d(w_x, w_y) (g[3:7, w]), w the contact slip velocity."""
    if locked_w:
        for lane in range(LANES):
            wx, wy = contact_slip(u[lane], v[lane], r[lane], table[_ROW_A, w, lane],
                                  table[_ROW_B, w, lane])
            _store(g, w, lane, locked_force(wx, wy, table[_ROW_MU, w, lane],
                                            body[_BODY_EPS2, lane], jac), jac)
    else:  # rolling or braked, in the wheel frame
        for lane in range(LANES):
            wx, wy = contact_slip(u[lane], v[lane], r[lane], table[_ROW_A, w, lane],
                                  table[_ROW_B, w, lane])
            _store(g, w, lane, rolling_wheel_force(
                wx, wy, table[_ROW_COS, w, lane], table[_ROW_SIN, w, lane],
                table[_ROW_MU_LONG, w, lane], table[_ROW_MU_LAT, w, lane],
                table[_ROW_KAPPA2, w, lane], table[_ROW_LAMBDA2, w, lane],
                body[_BODY_EPS2, lane], jac), jac)


@njit(**_INLINE)
def _derivative(point, cs, table, locked, body, jac, transfer, k, jmat, work, g):
    """The state derivative (8, lanes) at ``point`` (8, lanes), heading cosine and sine ``cs``
    (2, lanes), into k; with ``jac`` the global velocity Jacobian (row-major) into jmat
    (9, lanes), at fixed (consistent) loads. ``body`` holds each lane's vehicle (rows
    ``_BODY_*``: mass, its inverse, the inverse yaw inertia, the squared slip width).
    ``work`` (8, lanes) and g (7, 4, lanes) are scratch. ``transfer`` (load transfer) is a
    constant at every call site."""
    u = work[0]
    v = work[1]
    for lane in range(LANES):
        u[lane], v[lane] = body_velocity(point[0, lane], point[1, lane], cs[0, lane],
                                         cs[1, lane])
    for w in range(4):
        _unit_forces(u, v, point[2], table, w, locked[w], body, g, jac)
    fx_t, fy_t, mz_t, power_t, accel_x, accel_y = work[2], work[3], work[4], work[5], \
        work[6], work[7]
    for lane in range(LANES):
        if transfer:
            # every resultant is c_0 + c_x a_x + c_y a_y for loads N_static + t_x a_x +
            # t_y a_y: one pass and a 2x2 solve give the consistent acceleration
            s0x = s0y = sxx = sxy = syx = syy = 0.0
            m0 = mx = my = p0 = px = py = 0.0
            for w in range(4):
                gx = g[0, w, lane]
                gy = g[1, w, lane]
                p = g[2, w, lane]
                n0 = table[_ROW_STATIC, w, lane]
                tx = table[_ROW_TX, w, lane]
                ty = table[_ROW_TY, w, lane]
                gm = table[_ROW_A, w, lane] * gy - table[_ROW_B, w, lane] * gx
                s0x += n0 * gx
                sxx += tx * gx
                syx += ty * gx
                s0y += n0 * gy
                sxy += tx * gy
                syy += ty * gy
                m0 += n0 * gm
                mx += tx * gm
                my += ty * gm
                p0 += n0 * p
                px += tx * p
                py += ty * p
            mass = body[_BODY_MASS, lane]
            bx, by = consistent_acceleration(mass, s0x, s0y, sxx, sxy, syx, syy)
            fx_t[lane] = mass * bx
            fy_t[lane] = mass * by
            mz_t[lane] = m0 + mx * bx + my * by
            power_t[lane] = p0 + px * bx + py * by
            accel_x[lane] = bx
            accel_y[lane] = by
        else:
            fx = fy = mz = power = 0.0
            for w in range(4):
                n0 = table[_ROW_STATIC, w, lane]
                gx = n0 * g[0, w, lane]
                gy = n0 * g[1, w, lane]
                fx += gx
                fy += gy
                mz += table[_ROW_A, w, lane] * gy - table[_ROW_B, w, lane] * gx
                power += n0 * g[2, w, lane]
            fx_t[lane] = fx
            fy_t[lane] = fy
            mz_t[lane] = mz
            power_t[lane] = power
    for lane in range(LANES):
        k[0, lane], k[1, lane], k[2, lane] = accelerations(
            fx_t[lane], fy_t[lane], mz_t[lane], cs[0, lane], cs[1, lane],
            body[_BODY_INV_MASS, lane], body[_BODY_INV_INERTIA, lane])
        k[3, lane] = point[2, lane]
        k[4, lane] = point[0, lane]
        k[5, lane] = point[1, lane]
        k[6, lane] = np.sqrt(point[0, lane] * point[0, lane] + point[1, lane] * point[1, lane])
        k[7, lane] = power_t[lane]
    if jac:
        for lane in range(LANES):
            j0 = j1 = j2 = j3 = j4 = j5 = j6 = j7 = j8 = 0.0
            for w in range(4):
                load = table[_ROW_STATIC, w, lane]
                if transfer:
                    load += (table[_ROW_TX, w, lane] * accel_x[lane]
                             + table[_ROW_TY, w, lane] * accel_y[lane])
                d0, d1, d2, d3, d4, d5, d6, d7, d8 = contact_jacobian(
                    load * g[3, w, lane], load * g[4, w, lane], load * g[5, w, lane],
                    load * g[6, w, lane], table[_ROW_A, w, lane], table[_ROW_B, w, lane])
                j0 += d0
                j1 += d1
                j2 += d2
                j3 += d3
                j4 += d4
                j5 += d5
                j6 += d6
                j7 += d7
                j8 += d8
            (jmat[0, lane], jmat[1, lane], jmat[2, lane], jmat[3, lane], jmat[4, lane],
             jmat[5, lane], jmat[6, lane], jmat[7, lane], jmat[8, lane]) = global_jacobian(
                j0, j1, j2, j3, j4, j5, j6, j7, j8, cs[0, lane], cs[1, lane],
                body[_BODY_INV_MASS, lane], body[_BODY_INV_INERTIA, lane])


@njit(**_INLINE)
def _stage_heading(point, y, cs0, cs):
    """(cos, sin) of the stage points' headings into cs, from those of the step's start (cs0):
    by series, and by the library functions beyond ``SERIES_TURN_LIMIT``."""
    far = False
    for lane in range(LANES):
        cs[0, lane], cs[1, lane] = turn_by_series(cs0[0, lane], cs0[1, lane],
                                                  point[3, lane] - y[3, lane])
        far |= abs(point[3, lane] - y[3, lane]) >= SERIES_TURN_LIMIT
    if far:  # (the lane loop above compiles to SIMD code; this one does not)
        for lane in range(LANES):
            if abs(point[3, lane] - y[3, lane]) >= SERIES_TURN_LIMIT:
                cs[0, lane] = math.cos(point[3, lane])
                cs[1, lane] = math.sin(point[3, lane])


@njit(**_INLINE)
def _stage_point(point, y, h, weights, stages, scale_by_h, rows):
    """point = y + sum_j weights[j] stages[j] (j < 6), times h per lane if ``scale_by_h``,
    in the state's first ``rows`` rows: 4 (velocity, yaw rate, heading: all the derivative
    reads) for a stage point, 8 for a new solution or a right-hand side.

    Each row is one expression per lane, its terms added in the order of j: written out for
    each number of terms, so that the lane loops compile to SIMD code (a sum accumulated in
    ``point`` term by term did not, the compiler not knowing that ``point`` is none of the
    arrays it reads), and so that no stage beyond the weights given is read. Zero weights are
    left out, as the term-by-term sum left them out (the one in these tableaux: b_2 of
    Dormand-Prince)."""
    n = weights.shape[0]
    w0 = weights[0] if n > 0 else 0.0
    w1 = weights[1] if n > 1 else 0.0
    w2 = weights[2] if n > 2 else 0.0
    w3 = weights[3] if n > 3 else 0.0
    w4 = weights[4] if n > 4 else 0.0
    w5 = weights[5] if n > 5 else 0.0
    for q in range(rows):
        if n == 0:
            for lane in range(LANES):
                point[q, lane] = y[q, lane]
        elif n == 1:
            for lane in range(LANES):
                hl = h[lane] if scale_by_h else 1.0
                point[q, lane] = y[q, lane] + (hl * w0) * stages[0, q, lane]
        elif n == 2:
            for lane in range(LANES):
                hl = h[lane] if scale_by_h else 1.0
                value = y[q, lane] + (hl * w0) * stages[0, q, lane]
                point[q, lane] = value + (hl * w1) * stages[1, q, lane]
        elif n == 3:
            for lane in range(LANES):
                hl = h[lane] if scale_by_h else 1.0
                value = y[q, lane] + (hl * w0) * stages[0, q, lane]
                value += (hl * w1) * stages[1, q, lane]
                point[q, lane] = value + (hl * w2) * stages[2, q, lane]
        elif n == 4:
            for lane in range(LANES):
                hl = h[lane] if scale_by_h else 1.0
                value = y[q, lane] + (hl * w0) * stages[0, q, lane]
                value += (hl * w1) * stages[1, q, lane]
                value += (hl * w2) * stages[2, q, lane]
                point[q, lane] = value + (hl * w3) * stages[3, q, lane]
        elif n == 5:
            for lane in range(LANES):
                hl = h[lane] if scale_by_h else 1.0
                value = y[q, lane] + (hl * w0) * stages[0, q, lane]
                value += (hl * w1) * stages[1, q, lane]
                value += (hl * w2) * stages[2, q, lane]
                value += (hl * w3) * stages[3, q, lane]
                point[q, lane] = value + (hl * w4) * stages[4, q, lane]
        elif w1 == 0.0:  # the new solution of Dormand-Prince (5th-order weights, b_2 = 0)
            for lane in range(LANES):
                hl = h[lane] if scale_by_h else 1.0
                value = y[q, lane] + (hl * w0) * stages[0, q, lane]
                value += (hl * w2) * stages[2, q, lane]
                value += (hl * w3) * stages[3, q, lane]
                value += (hl * w4) * stages[4, q, lane]
                point[q, lane] = value + (hl * w5) * stages[5, q, lane]
        else:
            for lane in range(LANES):
                hl = h[lane] if scale_by_h else 1.0
                value = y[q, lane] + (hl * w0) * stages[0, q, lane]
                value += (hl * w1) * stages[1, q, lane]
                value += (hl * w2) * stages[2, q, lane]
                value += (hl * w3) * stages[3, q, lane]
                value += (hl * w4) * stages[4, q, lane]
                point[q, lane] = value + (hl * w5) * stages[5, q, lane]


@njit(**_INLINE)
def _error_sum(w0, w1, w2, w3, w4, w5, w6, seven, stages, q, lane):
    """sum_i w_i stages[i, q, lane], over 7 weights (``seven``) or the first 4, term by term
    from zero in the order of i."""
    total = 0.0
    total += w0 * stages[0, q, lane]
    total += w1 * stages[1, q, lane]
    total += w2 * stages[2, q, lane]
    total += w3 * stages[3, q, lane]
    if seven:
        total += w4 * stages[4, q, lane]
        total += w5 * stages[5, q, lane]
        total += w6 * stages[6, q, lane]
    return total


@njit(**_INLINE)
def _error_lanes(w0, w1, w2, w3, w4, w5, w6, seven, stages, h, y, inv_decel, inv_tol, out):
    for lane in range(LANES):
        speed = np.sqrt(y[0, lane] * y[0, lane] + y[1, lane] * y[1, lane])
        out[lane] = h[lane] * error_norm(
            _error_sum(w0, w1, w2, w3, w4, w5, w6, seven, stages, 0, lane),
            _error_sum(w0, w1, w2, w3, w4, w5, w6, seven, stages, 1, lane),
            _error_sum(w0, w1, w2, w3, w4, w5, w6, seven, stages, 2, lane),
            _error_sum(w0, w1, w2, w3, w4, w5, w6, seven, stages, 3, lane),
            _error_sum(w0, w1, w2, w3, w4, w5, w6, seven, stages, 4, lane),
            _error_sum(w0, w1, w2, w3, w4, w5, w6, seven, stages, 5, lane), speed,
            inv_decel[lane]) * inv_tol


@njit(**_INLINE)
def _error_ratio(weights, stages, h, y, inv_decel, inv_tol, out):
    """The error norm of h sum_i weights[i] stages[i], over the tolerance, per lane (the 7
    weights of Dormand-Prince or the 4 of the Rosenbrock scheme). The sums are expressions
    per lane, not sums kept in an array, and the number of terms is fixed in each lane loop,
    so that the loop compiles to SIMD code."""
    w0, w1, w2, w3 = weights[0], weights[1], weights[2], weights[3]
    if weights.shape[0] > 4:
        _error_lanes(w0, w1, w2, w3, weights[4], weights[5], weights[6], True, stages, h, y,
                     inv_decel, inv_tol, out)
    else:
        _error_lanes(w0, w1, w2, w3, 0.0, 0.0, 0.0, False, stages, h, y, inv_decel, inv_tol,
                     out)


@njit(**_INLINE)
def _next_step(h, ratio, accept, log_previous, order, max_step):
    """PI control after an accepted step, plain shrink after a rejection:
    (new step, log of the error ratio to remember)."""
    if not np.isfinite(ratio):
        factor = 0.2
    elif accept:
        log_ratio = np.log(max(ratio, 1e-10))
        factor = 0.9 * np.exp((-0.7 * log_ratio + 0.4 * log_previous) / order)
        factor = min(max(factor, 0.2), 4.0)
        log_previous = max(log_ratio, _LOG_MIN_PREVIOUS)
    else:
        factor = max(0.9 * ratio ** (-1.0 / order), 0.2)
    return min(h * factor, max_step), log_previous


@njit(**_INLINE)
def _fill_lane(table, lane, i, mu, mu_long, mu_lat, kappa2, lambda2, cos_steer, sin_steer):
    """Trajectory i's per-sample wheel parameters into one lane of the table (rows of the
    inputs: one per trajectory, or a single shared row)."""
    for w in range(4):
        table[_ROW_MU, w, lane] = mu[i if mu.shape[0] > 1 else 0, w]
        table[_ROW_MU_LONG, w, lane] = mu_long[i if mu_long.shape[0] > 1 else 0, w]
        table[_ROW_MU_LAT, w, lane] = mu_lat[i if mu_lat.shape[0] > 1 else 0, w]
        table[_ROW_KAPPA2, w, lane] = kappa2[i if kappa2.shape[0] > 1 else 0, w]
        table[_ROW_LAMBDA2, w, lane] = lambda2[i if lambda2.shape[0] > 1 else 0, w]
        table[_ROW_COS, w, lane] = cos_steer[i if cos_steer.shape[0] > 1 else 0, w]
        table[_ROW_SIN, w, lane] = sin_steer[i if sin_steer.shape[0] > 1 else 0, w]


@njit(**_INLINE)
def _fill_vehicle(table, body, lane, o, a, b, static, tx, ty, mass, inertia, eps, rest_speed,
                  rest_yaw):
    """Vehicle o's wheel positions, static loads, load-transfer coefficients (rows (G, 4)) into
    one lane of the table, and its mass, inertia, slip width and rest thresholds (each (G,))
    into that lane of ``body``."""
    for w in range(4):
        table[_ROW_A, w, lane] = a[o, w]
        table[_ROW_B, w, lane] = b[o, w]
        table[_ROW_STATIC, w, lane] = static[o, w]
        table[_ROW_TX, w, lane] = tx[o, w]
        table[_ROW_TY, w, lane] = ty[o, w]
    body[_BODY_MASS, lane] = mass[o]
    body[_BODY_INV_MASS, lane] = 1.0 / mass[o]
    body[_BODY_INV_INERTIA, lane] = 1.0 / inertia[o]
    body[_BODY_EPS2, lane] = eps[o] * eps[o]
    body[_BODY_EPS, lane] = eps[o]
    body[_BODY_REST_SPEED, lane] = rest_speed[o]
    body[_BODY_INV_REST_SPEED, lane] = 1.0 / rest_speed[o]
    body[_BODY_INV_REST_YAW, lane] = 1.0 / rest_yaw[o]
    body[_BODY_CLOCK_REST, lane] = rest_clock(0.0, rest_speed[o], eps[o])


@njit(**_INLINE)
def _new_table(a, b, static, tx, ty):
    """A wheel table whose lanes all hold the shared rows and a harmless placeholder tyre
    (idle lanes keep computing)."""
    table = np.zeros((_TABLE_ROWS, 4, LANES))
    for w in range(4):
        for lane in range(LANES):
            table[_ROW_A, w, lane] = a[w]
            table[_ROW_B, w, lane] = b[w]
            table[_ROW_STATIC, w, lane] = static[w]
            table[_ROW_MU, w, lane] = 0.5
            table[_ROW_MU_LAT, w, lane] = 0.5
            table[_ROW_MU_LONG, w, lane] = 0.01
            table[_ROW_COS, w, lane] = 1.0
            table[_ROW_TX, w, lane] = tx[w]
            table[_ROW_TY, w, lane] = ty[w]
    return table


@njit(**_INLINE)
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
    table = _new_table(a[first_vehicle], b[first_vehicle], static[first_vehicle],
                       tx[first_vehicle], ty[first_vehicle])
    body = np.zeros((_BODY_ROWS, LANES))
    for lane in range(LANES):
        _fill_vehicle(table, body, lane, first_vehicle, a, b, static, tx, ty, mass, inertia,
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
    # locating the rest crossing within a step that reached rest: trial steps of a fraction
    # theta of its length span from its start, on the rest clock (control.rest_clock)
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
                _fill_lane(table, lane, i, mu, mu_long, mu_lat, kappa2, lambda2, cos_steer,
                           sin_steer)
                _fill_vehicle(table, body, lane, owner[i], a, b, static, tx, ty, mass, inertia,
                              eps_of, rest_speed_of, rest_yaw_of)
                active += 1
                break
        if active == 0:
            break
        sweeps[0 if explicit else 1] += 1
        for lane in range(LANES):
            g0[lane] = rest_measure(y[0, lane], y[1, lane], y[2, lane],
                                    body[_BODY_INV_REST_SPEED, lane],
                                    body[_BODY_INV_REST_YAW, lane])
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
                _stage_point(point, y, h, DP_A[st, :st], stages, True, 8 if st == 6 else 4)
                _stage_heading(point, y, cs0, cs)
                _derivative(point, cs, table, locked, body, False, transfer,
                            stages[st], jmat, work, g)
            _error_ratio(DP_E, stages, h, y, inv_decel, inv_tol, ratio)
        else:  # Rosenbrock-W (ROS34PW2)
            for st in range(4):
                _stage_point(point, y, h, ROS_TA[st, :st], stages, True, 4)
                if st == 0:
                    _derivative(point, cs0, table, locked, body, True, transfer,
                                f, jmat, work, g)
                    for lane in range(LANES):
                        rest_speed = body[_BODY_REST_SPEED, lane]
                        eps = body[_BODY_EPS, lane]
                        measure_rate[lane] = rest_measure_rate(
                            y[0, lane], y[1, lane], y[2, lane], f[0, lane], f[1, lane],
                            f[2, lane], body[_BODY_INV_REST_SPEED, lane],
                            body[_BODY_INV_REST_YAW, lane])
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
                    _stage_heading(point, y, cs0, cs)
                    _derivative(point, cs, table, locked, body, False,
                                transfer, f, jmat, work, g)
                _stage_point(point, f, h, ROS_TC[st, :st], stages, False, 8)  # right-hand side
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
            _error_ratio(ROS_TE, stages, h, y, inv_decel, inv_tol, ratio)
            _stage_point(point, y, h, ROS_TM, stages, True, 8)  # the new solution
            _stage_heading(point, y, cs0, cs)
        for lane in range(LANES):  # accept or reject, rest, next step size
            i = lane_id[lane]
            if i < 0:
                continue
            n_steps[lane] += 1
            rest_speed = body[_BODY_REST_SPEED, lane]
            eps = body[_BODY_EPS, lane]
            clock_rest = body[_BODY_CLOCK_REST, lane]
            g1 = rest_measure(point[0, lane], point[1, lane], point[2, lane],
                              body[_BODY_INV_REST_SPEED, lane], body[_BODY_INV_REST_YAW, lane])
            if locating[lane]:  # a trial step towards the rest crossing
                clock = rest_clock(g1, rest_speed, eps)
                if g1 <= 0.0:
                    theta_hi[lane] = theta[lane]
                    for q in range(8):
                        rest_y[q, lane] = point[q, lane]
                else:
                    theta_lo[lane] = theta[lane]
                following = next_rest_fraction(theta_a[lane], clock_a[lane], theta[lane],
                                               clock, clock_rest, theta_lo[lane],
                                               theta_hi[lane])
                tries[lane] += 1
                if abs(following - theta[lane]) * span[lane] <= REST_TIME_RESOLUTION:
                    for q in range(8):  # resolved: the next fraction, the last trial's state
                        y[q, lane] = point[q, lane]
                    cs0[0, lane] = cs[0, lane]
                    cs0[1, lane] = cs[1, lane]
                    t[lane] += following * span[lane]
                    h[lane] = span[lane]
                    locating[lane] = False
                    status[i] = 1
                elif tries[lane] >= REST_LOCATION_TRIES:
                    for q in range(8):  # not resolved: the earliest trial at rest
                        y[q, lane] = rest_y[q, lane]
                    cs0[0, lane] = math.cos(y[3, lane])
                    cs0[1, lane] = math.sin(y[3, lane])
                    t[lane] += theta_hi[lane] * span[lane]
                    h[lane] = span[lane]
                    locating[lane] = False
                    status[i] = 1
                else:
                    theta_a[lane] = theta[lane]
                    clock_a[lane] = clock
                    theta[lane] = following
                    h[lane] = following * span[lane]
                continue
            accept = ratio[lane] <= 1.0
            counts[i, (0 if explicit else 2) + (0 if accept else 1)] += 1
            if accept and g1 <= 0.0:
                if explicit:  # rest is located by the Rosenbrock phase: a shorter step
                    known[lane] = 1
                    h[lane] *= 0.5
                    continue
                linear = min(max(g0[lane] / max(g0[lane] - g1, 1e-300), 0.0), 1.0)
                if h[lane] > REST_TIME_RESOLUTION:  # locate the crossing by trial steps
                    clock0 = rest_clock(g0[lane], rest_speed, eps)
                    theta[lane] = first_rest_fraction(
                        clock0, rest_clock_rate(g0[lane], measure_rate[lane], rest_speed, eps),
                        clock_rest, h[lane], linear)
                    span[lane] = h[lane]
                    theta_a[lane] = 0.0
                    clock_a[lane] = clock0
                    theta_lo[lane] = 0.0
                    theta_hi[lane] = 1.0
                    for q in range(8):  # the full step's end state, at rest
                        rest_y[q, lane] = point[q, lane]
                    tries[lane] = 0
                    locating[lane] = True
                    h[lane] = theta[lane] * span[lane]
                    continue
                t[lane] += (linear - 1.0) * h[lane]  # a step within the resolution
                status[i] = 1
            if explicit:
                known[lane] = 2 if accept else 1
            if accept:  # (point and its heading's cos, sin: the new solution)
                for q in range(8):
                    y[q, lane] = point[q, lane]
                cs0[0, lane] = cs[0, lane]
                cs0[1, lane] = cs[1, lane]
                t[lane] += h[lane]
            h[lane], log_previous[lane] = _next_step(h[lane], ratio[lane], accept,
                                                     log_previous[lane], order, max_step)


@njit(**_OPTIONS)
def _phase_fixed_loads(ids, ys, ts, hs, logs, steps, status, counts, sweeps, wheels, decel,
                       owner, first_vehicle, tol, max_steps, max_step, switch_speed,
                       explicit_tol, explicit):
    """One phase with static loads (load transfer compiled out)."""
    _run_phase(ids, ys, ts, hs, logs, steps, status, counts, sweeps, wheels, decel, owner,
               first_vehicle, tol, max_steps, max_step, switch_speed, explicit_tol, explicit,
               False)


@njit(**_OPTIONS)
def _phase_load_transfer(ids, ys, ts, hs, logs, steps, status, counts, sweeps, wheels,
                         decel, owner, first_vehicle, tol, max_steps, max_step, switch_speed,
                         explicit_tol, explicit):
    """One phase with load transfer."""
    _run_phase(ids, ys, ts, hs, logs, steps, status, counts, sweeps, wheels, decel, owner,
               first_vehicle, tol, max_steps, max_step, switch_speed, explicit_tol, explicit,
               True)


@njit(**_INLINE)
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


@njit(**_INLINE)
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


@njit(**_OPTIONS)
def derivative_at(point, heading, i, wheels, mass, inertia, eps, jac, transfer):
    """Test hook: the kernel's state derivative at stage points (8, LANES) whose headings
    turned from ``heading`` (LANES,) by series or library, every lane with trajectory i's
    wheels (``jac`` and ``transfer`` at run time here, constants in the kernel). Returns the
    state derivative (8, LANES) and the velocity Jacobian (9, LANES)."""
    a, b, locked, mu, mu_long, mu_lat, kappa2, lambda2, cos_steer, sin_steer, static, tx, \
        ty = wheels
    table = _new_table(a, b, static, tx, ty)
    body = np.zeros((_BODY_ROWS, LANES))
    one = np.ones(1)
    for lane in range(LANES):
        _fill_lane(table, lane, i, mu, mu_long, mu_lat, kappa2, lambda2, cos_steer, sin_steer)
        _fill_vehicle(table, body, lane, 0, a.reshape(1, 4), b.reshape(1, 4),
                      static.reshape(1, 4), tx.reshape(1, 4), ty.reshape(1, 4), mass * one,
                      inertia * one, eps * one, one, one)
    start = np.zeros((8, LANES))
    cs0 = np.zeros((2, LANES))
    cs = np.zeros((2, LANES))
    for lane in range(LANES):
        start[3, lane] = heading[lane]
        cs0[0, lane] = math.cos(heading[lane])
        cs0[1, lane] = math.sin(heading[lane])
    _stage_heading(point, start, cs0, cs)
    k = np.zeros((8, LANES))
    jmat = np.zeros((9, LANES))
    _derivative(point, cs, table, locked, body, jac, transfer, k, jmat, np.zeros((8, LANES)),
                np.zeros((7, 4, LANES)))
    return k, jmat


#: The batch kernels, which take the same arguments: a cold cache is filled with both at once.
BATCH_KERNELS = (batch_kernel, batch_kernel_serial)


def wheel_inputs(model):
    """The kernel's wheel inputs: a, b, locked, the per-sample (k, 4) tyre parameters
    (``model.TYRE_FIELDS``), static loads, load transfer dN/da_x, dN/da_y."""
    return (model.a, model.b, np.ascontiguousarray(model.locked, dtype=np.bool_),
            *model.tyres, model.static_load, model.transfer_x, model.transfer_y)
