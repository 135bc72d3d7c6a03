"""The numpy batch kernel: Rosenbrock-W (ROS34PW2) throughout, vectorised over trajectories.

Each trajectory has its own step size; the batch is compacted as trajectories come to rest.
The Jacobian is analytic and covers the velocity block only (a W-method keeps its order with an
approximate Jacobian). This kernel also records paths, and runs where numba is not installed.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from crashfit.physics import tires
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
    accelerations,
    body_velocity,
    contact_jacobian,
    contact_slip,
    global_jacobian,
    implicit_inverse,
)
from crashfit.physics.runout.loads import consistent_acceleration
from crashfit.physics.runout.model import Model, prepare
from crashfit.physics.runout.results import RunoutPath
from crashfit.physics.runout.tableaux import (
    GAMMA_DIAG,
    N_STATE,
    N_VELOCITY,
    ROS_STAGES,
    ROS_TA,
    ROS_TC,
    ROS_TE,
    ROS_TM,
)


class Wheels(NamedTuple):
    """The numpy kernel's view of a model: wheels grouped by law, columns (wheel, 1)."""

    model: Model
    locked: np.ndarray  # wheel indices
    rolling: np.ndarray
    a_locked: np.ndarray
    b_locked: np.ndarray
    a_rolling: np.ndarray
    b_rolling: np.ndarray
    steered: bool
    eps2: float


def wheel_groups(model: Model):
    """(Wheels, sample): the per-trajectory tyre parameters in ``sample`` are (wheels, k) with
    k = 1 or one column per trajectory; ``sample["inv_decel"]`` is (1, k)."""
    locked = np.flatnonzero(model.locked)
    rolling = np.flatnonzero(~model.locked)
    mu, mu_long, mu_lat, kappa2, lambda2, cos_steer, sin_steer = model.tyres

    def cols(arr, idx):
        return np.ascontiguousarray(arr[:, idx].T)

    sample = {"mu": cols(mu, locked), "mu_long": cols(mu_long, rolling),
              "mu_lat": cols(mu_lat, rolling), "kappa2": cols(kappa2, rolling),
              "lambda2": cols(lambda2, rolling), "cos_steer": cols(cos_steer, rolling),
              "sin_steer": cols(sin_steer, rolling), "inv_decel": 1.0 / model.decel[None, :]}
    wheels = Wheels(model=model, locked=locked, rolling=rolling,
                    a_locked=model.a[locked, None], b_locked=model.b[locked, None],
                    a_rolling=model.a[rolling, None], b_rolling=model.b[rolling, None],
                    steered=bool(np.any(sample["sin_steer"] != 0.0)),
                    eps2=model.eps * model.eps)
    return wheels, sample


def unit_wheel_forces(u, v, r, wheels: Wheels, sample, jac):
    """Each wheel's body-frame force and dissipated power per newton of normal load.

    Returns (g_x, g_y, p), each (4, n) in the order LF, RF, LR, RR, and if ``jac`` the list
    of per-wheel derivatives (dg_x/dw_x, dg_x/dw_y, dg_y/dw_x, dg_y/dw_y) with respect to the
    contact slip velocity w (else None). Every tyre law is linear in its load at fixed slip.
    """
    shape = (4,) + np.shape(u)
    out = [np.empty(shape) for _ in range(7 if jac else 3)]
    uc, vc, rc = u[None, :], v[None, :], r[None, :]  # wheels on axis 0, samples on axis 1
    if wheels.locked.size:
        wx, wy = contact_slip(uc, vc, rc, wheels.a_locked, wheels.b_locked)
        values = tires.locked_force(wx, wy, sample["mu"], wheels.eps2, jac)
        for target, value in zip(out, values, strict=False):
            target[wheels.locked] = value
    if wheels.rolling.size:
        wx, wy = contact_slip(uc, vc, rc, wheels.a_rolling, wheels.b_rolling)
        args = (sample["mu_long"], sample["mu_lat"], sample["kappa2"], sample["lambda2"],
                wheels.eps2, jac)
        if wheels.steered:
            values = tires.rolling_wheel_force(wx, wy, sample["cos_steer"],
                                               sample["sin_steer"], *args)
        else:  # the wheel frame is the body frame
            values = tires.rolling_force(wx, wy, *args)
        for target, value in zip(out, values, strict=False):
            target[wheels.rolling] = value
    return out[0], out[1], out[2], (out[3:] if jac else None)


def consistent_loads(gx, gy, model: Model):
    """Normal loads (4, n) consistent with the acceleration they produce
    (:func:`~crashfit.physics.runout.loads.consistent_acceleration`)."""
    static = model.static_load[:, None]
    tx, ty = model.transfer_x[:, None], model.transfer_y[:, None]
    ax, ay = consistent_acceleration(
        model.mass, (static * gx).sum(axis=0), (static * gy).sum(axis=0),
        (tx * gx).sum(axis=0), (tx * gy).sum(axis=0), (ty * gx).sum(axis=0),
        (ty * gy).sum(axis=0))
    return static + tx * ax + ty * ay


def forces(u, v, r, wheels: Wheels, sample, jac=False):
    """Body-frame resultant (F_x, F_y, M_z), dissipated power, and the 3x3 force Jacobian.

    Loads are static, or with load transfer the consistent quasi-static loads. The cornering
    stiffness scales with the load (constant cornering coefficient C/N), so every wheel force
    is its load times a function of slip alone. The Jacobian is at fixed loads.
    """
    model = wheels.model
    gx, gy, unit_power, slope = unit_wheel_forces(u, v, r, wheels, sample, jac)
    if model.load_transfer:
        load = consistent_loads(gx, gy, model)
    else:
        load = model.static_load[:, None]
    a, b = model.a[:, None], model.b[:, None]
    fx, fy = load * gx, load * gy
    resultant = (fx.sum(axis=0), fy.sum(axis=0), (a * fy - b * fx).sum(axis=0),
                 (load * unit_power).sum(axis=0))
    if not jac:
        return (*resultant, None)
    per_wheel = contact_jacobian(*(load * j for j in slope), a, b)
    return (*resultant, [j.sum(axis=0) for j in per_wheel])


def body_forces(vehicle, conditions, body_velocity, yaw_rate):
    """Resultant tyre force (F_x, F_y) and yaw moment M_z in the body frame, and the power.

    ``body_velocity`` (N, 2) = (u, v) forward and leftward CG speed; ``yaw_rate`` (N,). For
    tests and diagnostics; unchecked.
    """
    body_velocity = np.atleast_2d(np.asarray(body_velocity, dtype=float))
    yaw_rate = np.atleast_1d(np.asarray(yaw_rate, dtype=float))
    wheels, sample = wheel_groups(prepare(vehicle, conditions))
    fx, fy, mz, power, _ = forces(body_velocity[:, 0], body_velocity[:, 1], yaw_rate, wheels,
                                  sample)
    return fx, fy, mz, power


def derivatives(state, wheels: Wheels, sample, jac=False):
    """Time derivatives of (V_x, V_y, r, heading, x, y, distance, work) and the Jacobian.

    The tyre forces are evaluated in the body frame and turned into the global frame. The
    Jacobian is d(dV_x, dV_y, dr)/d(V_x, V_y, r) at fixed heading, row-major (a W-method
    tolerates the omission of the rest).
    """
    vx, vy, r, psi = state[0], state[1], state[2], state[3]
    c, s = np.cos(psi), np.sin(psi)
    u, v = body_velocity(vx, vy, c, s)
    fx, fy, mz, power, jf = forces(u, v, r, wheels, sample, jac)
    inv_mass, inv_inertia = 1.0 / wheels.model.mass, 1.0 / wheels.model.inertia
    deriv = (*accelerations(fx, fy, mz, c, s, inv_mass, inv_inertia), r, vx, vy,
             np.sqrt(vx * vx + vy * vy), power)
    if not jac:
        return deriv, None
    return deriv, global_jacobian(*jf, c, s, inv_mass, inv_inertia)


def rosenbrock_step(y, h, wheels, sample, start=None):
    """One ROS34PW2 step for every trajectory. y: (8, n); ``start`` the derivative and
    Jacobian at y if known. Returns (y_new, error (6, n))."""
    f0, jac = derivatives(y, wheels, sample, jac=True) if start is None else start
    mi = implicit_inverse(h * GAMMA_DIAG, *jac)
    g = GAMMA_DIAG
    stages = np.empty((ROS_STAGES,) + y.shape)
    for i in range(ROS_STAGES):
        if i == 0:
            rhs = np.stack(f0)
        else:
            point = y + h * _combine(ROS_TA[i, :i], stages)
            f, _ = derivatives(point, wheels, sample)
            rhs = np.stack(f) + _combine(ROS_TC[i, :i], stages)
        r0, r1, r2 = rhs[0], rhs[1], rhs[2]
        stage = stages[i]
        stage[0] = g * (mi[0] * r0 + mi[1] * r1 + mi[2] * r2)
        stage[1] = g * (mi[3] * r0 + mi[4] * r1 + mi[5] * r2)
        stage[2] = g * (mi[6] * r0 + mi[7] * r1 + mi[8] * r2)
        np.multiply(rhs[N_VELOCITY:], g, out=stage[N_VELOCITY:])
    y_new = y + h * _combine(ROS_TM, stages)
    err = h * _combine(ROS_TE, stages[:, :6])
    return y_new, err


def _combine(weights, stages):
    """sum_j weights[j] * stages[j], skipping zero weights."""
    total = None
    for w, stage in zip(weights, stages, strict=False):
        if w == 0.0:
            continue
        total = w * stage if total is None else total + w * stage
    return total if total is not None else np.zeros_like(stages[0])


def run(model: Model, y0, rest_speed, rest_yaw_rate, tolerance, max_steps, max_step,
        record_path):
    """Integrate all trajectories to rest. y0: list of 8 arrays (n,). No checks.

    Returns (final states (8, n), times, at rest, RunoutPath or None).
    """
    wheels, sample = wheel_groups(model)
    n = y0[0].shape[0]
    out_state = np.zeros((N_STATE, n))
    out_time = np.zeros(n)
    out_rest = np.zeros(n, dtype=bool)
    index = np.arange(n)
    y = np.array(y0, dtype=float)
    t = np.zeros(n)
    h = np.full(n, min(0.02, max_step))
    inv_rest_speed, inv_rest_yaw = 1.0 / rest_speed, 1.0 / rest_yaw_rate
    inv_tol = 1.0 / tolerance
    records = []
    if record_path:
        records.append((index.copy(), t.copy(), y[4].copy(), y[5].copy(), y[3].copy()))

    def measure(state):
        return rest_measure(state[0], state[1], state[2], inv_rest_speed, inv_rest_yaw)

    done = measure(y) <= 0.0  # trajectories that start at rest
    steps = 0
    while True:
        if done.any():
            out_state[:, index[done]] = y[:, done]
            out_time[index[done]] = t[done]
            out_rest[index[done]] = True
            keep = ~done
            index = index[keep]
            y = y[:, keep]
            t, h = t[keep], h[keep]
            for key, arr in sample.items():
                if arr.shape[-1] > 1:
                    sample[key] = arr[:, keep]
        if index.size == 0 or steps >= max_steps:
            break
        steps += 1
        start = derivatives(y, wheels, sample, jac=True)
        g0 = measure(y)
        with np.errstate(divide="ignore", invalid="ignore"):  # no long step into the tail
            g0_rate = rest_measure_rate(y[0], y[1], y[2], start[0][0], start[0][1],
                                        start[0][2], inv_rest_speed, inv_rest_yaw)
            h = np.minimum(h, rest_step_limit(g0, rest_clock_rate(g0, g0_rate, rest_speed,
                                                                  model.eps),
                                              rest_speed, model.eps))
        y_new, err = rosenbrock_step(y, h, wheels, sample, start)
        speed = np.sqrt(y[0] * y[0] + y[1] * y[1])
        ratio = error_norm(*err, speed, sample["inv_decel"][0]) * inv_tol
        ok = ratio <= 1.0
        ok &= np.isfinite(ratio)
        factor = np.clip(0.9 * np.where(ratio > 0, ratio, 1e-12) ** (-1.0 / 3.0), 0.2, 4.0)
        factor = np.where(np.isfinite(factor), factor, 0.2)
        y_start, t_start = y, t
        if ok.all():
            y = y_new
            t = t + h
        else:
            y = np.where(ok, y_new, y)
            t = np.where(ok, t + h, t)
        g1 = measure(y)
        done = ok & (g1 <= 0.0)
        if done.any():
            # time of rest: the rest measure crossing, interpolated linearly within a step
            # of at most REST_TIME_RESOLUTION, else located by trial steps (locate_rest)
            theta = np.clip(g0 / np.maximum(g0 - g1, 1e-300), 0.0, 1.0)
            k = np.flatnonzero(done & (h > REST_TIME_RESOLUTION))
            if k.size:
                part = {key: (arr[:, k] if arr.shape[-1] > 1 else arr)
                        for key, arr in sample.items()}
                theta[k], rest_state = locate_rest(y_start[:, k], y[:, k], h[k], g0[k],
                                                   g0_rate[k], theta[k], wheels, part,
                                                   rest_speed, rest_yaw_rate)
                y = y.copy()
                y[:, k] = rest_state
            t = np.where(done, t_start + theta * h, t)
        if record_path:
            records.append((index[ok], t[ok], y[4][ok], y[5][ok], y[3][ok]))
        h = np.minimum(h * factor, max_step)

    if index.size:  # budget exhausted
        out_state[:, index] = y
        out_time[index] = t
    path = _assemble_path(records, n, out_state, out_time) if record_path else None
    return out_state, out_time, out_rest, path


def locate_rest(y0, y1, span, g0, g0_rate, linear, wheels: Wheels, sample, rest_speed,
                rest_yaw_rate):
    """The rest crossing within steps of length ``span`` from y0 (8, n) (rest measure g0 and
    its rate g0_rate at the start) to y1 (8, n), at rest: (fraction of the step, state there
    (8, n)).

    A long step's end state says little about when rest came: near rest the regularised slip
    law decays exponentially (time constant eps / (mu g)), which a long stiffly accurate step
    damps to nothing. The crossing is found by trial steps from the start on the rest clock
    (``control.rest_clock``, linear in time under the sliding law): a Newton step from the
    start's derivative, then secants through the trials inside the bracket they leave, to
    ``REST_TIME_RESOLUTION``: the next fraction with the last trial's state. A crossing not
    resolved in ``REST_LOCATION_TRIES`` trials is the bracket's upper end, the earliest trial
    at rest (y1 at fraction 1 before any), with its state: the state returned is at rest,
    and the fraction is its own. The compiled kernel runs the same iteration lane by lane."""
    eps = wheels.model.eps
    inv_rest_speed, inv_rest_yaw = 1.0 / rest_speed, 1.0 / rest_yaw_rate
    with np.errstate(divide="ignore", invalid="ignore"):
        clock_a = rest_clock(g0, rest_speed, eps)
        clock_rest = rest_clock(0.0, rest_speed, eps)
        rate = rest_clock_rate(g0, g0_rate, rest_speed, eps)
        theta = first_rest_fraction(clock_a, rate, clock_rest, span, linear)
        theta_a = np.zeros_like(theta)
        lo, hi = np.zeros_like(theta), np.ones_like(theta)
        hi_state = y1.copy()  # the state at hi
        fraction, state = theta.copy(), y1.copy()
        pending = np.ones(theta.shape, dtype=bool)
        for _ in range(REST_LOCATION_TRIES):
            trial, _ = rosenbrock_step(y0, theta * span, wheels, sample)
            g = rest_measure(trial[0], trial[1], trial[2], inv_rest_speed, inv_rest_yaw)
            clock = rest_clock(g, rest_speed, eps)
            below = g <= 0.0
            lo = np.where(below, lo, theta)
            hi = np.where(below, theta, hi)
            hi_state[:, below] = trial[:, below]
            following = next_rest_fraction(theta_a, clock_a, theta, clock, clock_rest, lo, hi)
            resolved = pending & (np.abs(following - theta) * span <= REST_TIME_RESOLUTION)
            state[:, resolved] = trial[:, resolved]
            fraction[resolved] = following[resolved]
            pending &= ~resolved
            if not pending.any():
                break
            theta_a, clock_a, theta = theta, clock, following
        fraction[pending] = hi[pending]  # not resolved: the earliest trial at rest
        state[:, pending] = hi_state[:, pending]
    return fraction, state


def _assemble_path(records, n, out_state, out_time):
    idx = np.concatenate([r[0] for r in records])
    cols = [np.concatenate([r[k] for r in records]) for k in range(1, 5)]
    order = np.argsort(idx, kind="stable")
    idx = idx[order]
    cols = [c[order] for c in cols]
    counts = np.bincount(idx, minlength=n)
    width = int(counts.max()) if counts.size else 0
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    pos = np.arange(idx.size) - starts[idx]
    time = np.repeat(out_time[:, None], width, axis=1)
    pose = np.repeat(np.stack([out_state[4], out_state[5], out_state[3]], axis=1)[:, None, :],
                     width, axis=1)
    time[idx, pos] = cols[0]
    pose[idx, pos, 0] = cols[1]
    pose[idx, pos, 1] = cols[2]
    pose[idx, pos, 2] = cols[3]
    # the last accepted sample of a trajectory is its rest pose at the rest time
    last = starts + counts - 1
    has = counts > 0
    time[np.nonzero(has)[0], pos[last[has]]] = out_time[has]
    return RunoutPath(time=time, pose=pose)
