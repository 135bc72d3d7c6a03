"""The compiled kernel's lanes: the wheel table and the per-lane vehicle rows, how a lane is
filled with a trajectory, and the state derivative over all lanes.

Each lane has its column of one wheel table (row, wheel, lane): position, mu, mu_l, mu_s,
kappa^2, lambda^2, steer cosine and sine, static load, load-transfer coefficients; and its
column of the per-lane vehicle rows (row, lane): mass, its inverse, the inverse yaw inertia,
the slip width and its square, the rest thresholds. The lanes of one chunk may hold
trajectories of different vehicles whose wheels slide or roll alike (docs/runout.md,
"Performance"). Every loop here runs over the lanes, so that it compiles to SIMD code.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from crashfit.physics.runout.control import rest_clock
from crashfit.physics.runout.dynamics import (
    accelerations,
    body_velocity,
    contact_jacobian,
    contact_slip,
    global_jacobian,
)
from crashfit.physics.runout.inlining import INLINE
from crashfit.physics.runout.loads import consistent_acceleration
from crashfit.physics.runout.model import LANES
from crashfit.physics.tires import locked_force, rolling_wheel_force, to_wheel_frame

#: Rows of the wheel table (row, wheel, lane).
ROW_A, ROW_B, ROW_MU, ROW_MU_LONG, ROW_MU_LAT, ROW_KAPPA2, ROW_COS, ROW_SIN = range(8)
ROW_STATIC, ROW_TX, ROW_TY, ROW_LAMBDA2 = range(8, 12)
TABLE_ROWS = 12
#: Rows of a chunk's per-lane vehicle (row, lane): the lanes of one chunk may hold trajectories
#: of different vehicles (whose wheels slide or roll alike).
BODY_MASS, BODY_INV_MASS, BODY_INV_INERTIA, BODY_EPS2, BODY_EPS = range(5)
BODY_REST_SPEED, BODY_INV_REST_SPEED, BODY_INV_REST_YAW, BODY_CLOCK_REST = range(5, 9)
BODY_ROWS = 9


@njit(**INLINE)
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


@njit(**INLINE)
def _unit_forces(u, v, r, table, w, locked_w, body, g, jac):
    """Wheel w's force per newton of load (g[0:2, w]) and power (g[2, w]) in every lane, and
    with ``jac`` d(g_x, g_y)/d(w_x, w_y) (g[3:7, w]), w the contact slip velocity."""
    if locked_w:
        for lane in range(LANES):
            wx, wy = contact_slip(u[lane], v[lane], r[lane], table[ROW_A, w, lane],
                                  table[ROW_B, w, lane])
            _store(g, w, lane, locked_force(wx, wy, table[ROW_MU, w, lane],
                                            body[BODY_EPS2, lane], jac), jac)
    else:  # rolling or braked, in the wheel frame
        for lane in range(LANES):
            wx, wy = contact_slip(u[lane], v[lane], r[lane], table[ROW_A, w, lane],
                                  table[ROW_B, w, lane])
            _store(g, w, lane, rolling_wheel_force(
                wx, wy, table[ROW_COS, w, lane], table[ROW_SIN, w, lane],
                table[ROW_MU_LONG, w, lane], table[ROW_MU_LAT, w, lane],
                table[ROW_KAPPA2, w, lane], table[ROW_LAMBDA2, w, lane],
                body[BODY_EPS2, lane], jac), jac)


@njit(**INLINE)
def derivative(point, cs, table, locked, body, jac, transfer, k, jmat, work, g):
    """The state derivative (8, lanes) at ``point`` (8, lanes), heading cosine and sine ``cs``
    (2, lanes), into k; with ``jac`` the global velocity Jacobian (row-major) into jmat
    (9, lanes), at fixed (consistent) loads. ``body`` holds each lane's vehicle (rows
    ``BODY_*``: mass, its inverse, the inverse yaw inertia, the squared slip width).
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
                n0 = table[ROW_STATIC, w, lane]
                tx = table[ROW_TX, w, lane]
                ty = table[ROW_TY, w, lane]
                gm = table[ROW_A, w, lane] * gy - table[ROW_B, w, lane] * gx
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
            mass = body[BODY_MASS, lane]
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
                n0 = table[ROW_STATIC, w, lane]
                gx = n0 * g[0, w, lane]
                gy = n0 * g[1, w, lane]
                fx += gx
                fy += gy
                mz += table[ROW_A, w, lane] * gy - table[ROW_B, w, lane] * gx
                power += n0 * g[2, w, lane]
            fx_t[lane] = fx
            fy_t[lane] = fy
            mz_t[lane] = mz
            power_t[lane] = power
    for lane in range(LANES):
        k[0, lane], k[1, lane], k[2, lane] = accelerations(
            fx_t[lane], fy_t[lane], mz_t[lane], cs[0, lane], cs[1, lane],
            body[BODY_INV_MASS, lane], body[BODY_INV_INERTIA, lane])
        k[3, lane] = point[2, lane]
        k[4, lane] = point[0, lane]
        k[5, lane] = point[1, lane]
        k[6, lane] = np.sqrt(point[0, lane] * point[0, lane] + point[1, lane] * point[1, lane])
        k[7, lane] = power_t[lane]
    if jac:
        for lane in range(LANES):
            j0 = j1 = j2 = j3 = j4 = j5 = j6 = j7 = j8 = 0.0
            for w in range(4):
                load = table[ROW_STATIC, w, lane]
                if transfer:
                    load += (table[ROW_TX, w, lane] * accel_x[lane]
                             + table[ROW_TY, w, lane] * accel_y[lane])
                d0, d1, d2, d3, d4, d5, d6, d7, d8 = contact_jacobian(
                    load * g[3, w, lane], load * g[4, w, lane], load * g[5, w, lane],
                    load * g[6, w, lane], table[ROW_A, w, lane], table[ROW_B, w, lane])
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
                body[BODY_INV_MASS, lane], body[BODY_INV_INERTIA, lane])



@njit(**INLINE)
def fill_lane(table, lane, i, mu, mu_long, mu_lat, kappa2, lambda2, cos_steer, sin_steer):
    """Trajectory i's per-sample wheel parameters into one lane of the table (rows of the
    inputs: one per trajectory, or a single shared row)."""
    for w in range(4):
        table[ROW_MU, w, lane] = mu[i if mu.shape[0] > 1 else 0, w]
        table[ROW_MU_LONG, w, lane] = mu_long[i if mu_long.shape[0] > 1 else 0, w]
        table[ROW_MU_LAT, w, lane] = mu_lat[i if mu_lat.shape[0] > 1 else 0, w]
        table[ROW_KAPPA2, w, lane] = kappa2[i if kappa2.shape[0] > 1 else 0, w]
        table[ROW_LAMBDA2, w, lane] = lambda2[i if lambda2.shape[0] > 1 else 0, w]
        table[ROW_COS, w, lane] = cos_steer[i if cos_steer.shape[0] > 1 else 0, w]
        table[ROW_SIN, w, lane] = sin_steer[i if sin_steer.shape[0] > 1 else 0, w]


@njit(**INLINE)
def fill_vehicle(table, body, lane, o, a, b, static, tx, ty, mass, inertia, eps, rest_speed,
                  rest_yaw):
    """Vehicle o's wheel positions, static loads, load-transfer coefficients (rows (G, 4)) into
    one lane of the table, and its mass, inertia, slip width and rest thresholds (each (G,))
    into that lane of ``body``."""
    for w in range(4):
        table[ROW_A, w, lane] = a[o, w]
        table[ROW_B, w, lane] = b[o, w]
        table[ROW_STATIC, w, lane] = static[o, w]
        table[ROW_TX, w, lane] = tx[o, w]
        table[ROW_TY, w, lane] = ty[o, w]
    body[BODY_MASS, lane] = mass[o]
    body[BODY_INV_MASS, lane] = 1.0 / mass[o]
    body[BODY_INV_INERTIA, lane] = 1.0 / inertia[o]
    body[BODY_EPS2, lane] = eps[o] * eps[o]
    body[BODY_EPS, lane] = eps[o]
    body[BODY_REST_SPEED, lane] = rest_speed[o]
    body[BODY_INV_REST_SPEED, lane] = 1.0 / rest_speed[o]
    body[BODY_INV_REST_YAW, lane] = 1.0 / rest_yaw[o]
    body[BODY_CLOCK_REST, lane] = rest_clock(0.0, rest_speed[o], eps[o])


@njit(**INLINE)
def new_table(a, b, static, tx, ty):
    """A wheel table whose lanes all hold the shared rows and a harmless placeholder tyre
    (idle lanes keep computing)."""
    table = np.zeros((TABLE_ROWS, 4, LANES))
    for w in range(4):
        for lane in range(LANES):
            table[ROW_A, w, lane] = a[w]
            table[ROW_B, w, lane] = b[w]
            table[ROW_STATIC, w, lane] = static[w]
            table[ROW_MU, w, lane] = 0.5
            table[ROW_MU_LAT, w, lane] = 0.5
            table[ROW_MU_LONG, w, lane] = 0.01
            table[ROW_COS, w, lane] = 1.0
            table[ROW_TX, w, lane] = tx[w]
            table[ROW_TY, w, lane] = ty[w]
    return table


@njit(**INLINE)
def scale_cornering_errors(y, cs, table, locked, scale, ratio, work):
    """Multiply the error ratio by ``scale`` in the lanes whose free-rolling wheels (at least
    one) all run within their cornering range at the state y (heading cosine and sine cs):
    |v_s| < kappa |v_l| in the wheel's frame, the side force below saturation
    (``control.CORNERING_TOLERANCE_SCALE``). ``work`` (3, lanes) is scratch; every lane loop
    compiles to SIMD code."""
    free = False
    for w in range(4):
        if not locked[w]:
            free = True
    if not free:
        return
    u = work[0]
    v = work[1]
    margin = work[2]  # the least of kappa^2 v_l^2 - v_s^2 over the free wheels
    for lane in range(LANES):
        u[lane], v[lane] = body_velocity(y[0, lane], y[1, lane], cs[0, lane], cs[1, lane])
        margin[lane] = np.inf
    for w in range(4):
        if not locked[w]:
            for lane in range(LANES):
                wx, wy = contact_slip(u[lane], v[lane], y[2, lane], table[ROW_A, w, lane],
                                      table[ROW_B, w, lane])
                v_long, v_lat = to_wheel_frame(wx, wy, table[ROW_COS, w, lane],
                                               table[ROW_SIN, w, lane])
                margin[lane] = min(margin[lane], table[ROW_KAPPA2, w, lane]
                                   * (v_long * v_long) - v_lat * v_lat)
    for lane in range(LANES):
        ratio[lane] = ratio[lane] * scale if margin[lane] > 0.0 else ratio[lane]
