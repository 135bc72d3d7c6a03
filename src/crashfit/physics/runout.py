"""Post-impact run-out: a planar rigid vehicle on four tyres, from separation to rest.

Model (see ``docs/runout.md``): body-frame velocities (u, v, r) obey

    m (du/dt - v r) = sum F_x,   m (dv/dt + u r) = sum F_y,   I dr/dt = sum (a_i F_y,i - b_i F_x,i)

with the tyre forces of :mod:`crashfit.physics.tires` acting at the wheel positions (a_i, b_i)
(LF, RF, LR, RR; a forward of the CG, b to the left). The pose (x, y, heading) follows by
kinematics. Normal loads are static, optionally with quasi-static longitudinal and lateral load
transfer from the CG height. The vehicle is at rest, exactly and for good, once the CG speed and
the yaw rate are both below the rest thresholds.

:func:`simulate_runout` is the one entry point: it validates once and then runs a batch kernel
with no checks. The numpy kernel is a Rosenbrock-W method (Rang & Angermann 2005, ROS34PW2:
order 3, embedded order 2, stiffly accurate, A-stable) with an analytic Jacobian of the velocity
block, a step size per trajectory, and the batch compacted as trajectories come to rest. The
compiled (numba) kernel uses the explicit Dormand-Prince 5(4) pair until the speed falls to
``SWITCH_SPEED``, and the same Rosenbrock scheme from there, where the tyre slip dynamics are
stiff; it runs trajectories in lock step, ``LANES`` per thread, so that its loops compile to
SIMD code. Both measure local errors by their effect on the rest position (see
``MIN_DECELERATION``).
:func:`simulate_runout_reference` integrates one trajectory with ``scipy.integrate.solve_ivp``
at tight tolerance, with a terminal rest event. :func:`separation_velocity_from_rest` inverts
the run-out by multi-start least squares.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from crashfit.physics.tires import CORNERING_COEFFICIENT_PER_RAD, friction_circle_split
from crashfit.physics.vehicle import Vehicle

__all__ = [
    "GRAVITY",
    "WHEEL_NAMES",
    "WHEEL_STATES",
    "RunoutConditions",
    "RunoutPath",
    "RunoutResult",
    "InverseRunoutResult",
    "check_runout_inputs",
    "simulate_runout",
    "simulate_runout_reference",
    "separation_velocity_from_rest",
    "wheel_positions",
    "default_tolerance",
    "DEFAULT_TOLERANCE",
    "DEFAULT_TOLERANCE_NUMPY",
    "static_wheel_loads",
    "wheel_loads",
    "body_forces",
]

#: Standard gravity (m/s^2), ISO 80000-3.
GRAVITY = 9.80665
WHEEL_NAMES = ("LF", "RF", "LR", "RR")
WHEEL_STATES = ("rolling", "braked", "locked")


@dataclass(frozen=True, eq=False)
class RunoutConditions:
    """Tyre-road conditions of one vehicle's run-out (SI).

    friction : tyre-road friction coefficient mu. A scalar (per vehicle), shape (N,) (one per
        sample, e.g. uncertain), or shape (1, 4) / (N, 4) (per wheel). A 1-D array is always
        per sample.
    wheel_states : one name per wheel, order LF, RF, LR, RR, from ``WHEEL_STATES``; a single
        name applies to all four. "locked" slides with Coulomb friction opposite to the
        contact-patch slip; "rolling" has rolling resistance and cornering; "braked" is rolling
        with a brake force ``brake_fraction * mu * N`` on the friction circle.
    brake_fraction : per wheel, in [0, 1], shape () / (4,) / (N, 4); used by "braked" wheels.
    steer : fixed steer angle per wheel (rad, counter-clockwise positive), () / (4,) / (N, 4).
    friction_factor : multiplies mu per wheel (deflated or damaged tyre), in (0, 1].
    rolling_resistance : rolling-resistance coefficient f_r (>= 0) of rolling/braked wheels.
    cornering_stiffness : N/rad per tyre at its static load, () / (4,); ``None`` uses 0.15
        per degree of the static wheel load (``tires.CORNERING_COEFFICIENT_PER_RAD``). Under
        load transfer it scales with the tyre's load.
    load_transfer : add quasi-static load transfer from the CG height, with loads consistent
        with the acceleration; refused where a wheel could lift (``_check_no_wheel_lift``).
    cg_height : CG height for load transfer (m); ``None`` uses ``vehicle.cg_height``.
    slip_speed_width : regularisation width eps of the friction laws near zero slip (m/s).
    rest_speed, rest_yaw_rate : the vehicle is at rest once |v_CG| < rest_speed and
        |r| < rest_yaw_rate.
    """

    friction: float | np.ndarray = 0.7
    wheel_states: tuple[str, ...] | str = ("locked", "locked", "locked", "locked")
    brake_fraction: float | np.ndarray = 0.0
    steer: float | np.ndarray = 0.0
    friction_factor: float | np.ndarray = 1.0
    #: Assumption: 0.015 is a common value for passenger-car tyres on dry asphalt; no
    #: measured value is given for a particular case.
    rolling_resistance: float = 0.015
    cornering_stiffness: float | np.ndarray | None = None
    load_transfer: bool = False
    cg_height: float | None = None
    slip_speed_width: float = 0.02
    rest_speed: float = 0.01
    rest_yaw_rate: float = 0.01

    @property
    def states(self) -> tuple[str, str, str, str]:
        """Wheel states expanded to four names (LF, RF, LR, RR)."""
        if isinstance(self.wheel_states, str):
            return (self.wheel_states,) * 4
        return tuple(self.wheel_states)


class RunoutPath(NamedTuple):
    """Sampled trajectory for plotting, padded with the rest pose after rest."""

    time: np.ndarray  #: (N, K) s
    pose: np.ndarray  #: (N, K, 3) x, y, heading


class RunoutResult(NamedTuple):
    """Run-out to rest; leading axis N (dropped for a single trajectory)."""

    rest_pose: np.ndarray  #: (N, 3) x, y (m), heading (rad, unwrapped: start + rotation)
    time_to_rest: np.ndarray  #: (N,) s
    distance: np.ndarray  #: (N,) arc length travelled by the CG (m)
    rotation: np.ndarray  #: (N,) signed heading change (rad)
    energy_dissipated: np.ndarray  #: (N,) integrated tyre friction work + KE left at rest (J)
    initial_kinetic_energy: np.ndarray  #: (N,) J
    reached_rest: np.ndarray  #: (N,) bool; False if the step budget ran out
    path: RunoutPath | None = None


class InverseRunoutResult(NamedTuple):
    """Separation velocity that runs out to a measured rest pose."""

    velocity: np.ndarray  #: (2,) global CG velocity at separation (m/s)
    yaw_rate: float  #: rad/s
    residual: np.ndarray  #: (3,) (rest_sim - rest_measured) / rest_sd
    unique: bool  #: no other solution fits within the tolerance
    alternatives: np.ndarray  #: (K, 3) other solutions (vx, vy, yaw rate) that fit
    reachable: bool  #: the best fit reaches the rest pose within the tolerance
    rest_pose: np.ndarray  #: (3,) simulated rest pose of the best solution


# --------------------------------------------------------------------------------------------
# Geometry and loads


def wheel_positions(vehicle: Vehicle) -> tuple[np.ndarray, np.ndarray]:
    """Wheel contact points (a, b) in the body frame, order LF, RF, LR, RR (m)."""
    front = vehicle.cg_to_front_axle
    rear = vehicle.wheelbase - vehicle.cg_to_front_axle
    half = 0.5 * vehicle.track
    return np.array([front, front, -rear, -rear]), np.array([half, -half, half, -half])


def static_wheel_loads(vehicle: Vehicle) -> np.ndarray:
    """Static normal loads (N) LF, RF, LR, RR: axle loads from the CG position, split evenly."""
    weight = vehicle.mass * GRAVITY
    front = vehicle.cg_to_front_axle
    rear = vehicle.wheelbase - front
    axle_front = weight * rear / vehicle.wheelbase
    axle_rear = weight * front / vehicle.wheelbase
    return np.array([axle_front, axle_front, axle_rear, axle_rear]) / 2.0


def wheel_loads(vehicle: Vehicle, accel_x, accel_y, cg_height=None) -> np.ndarray:
    """Quasi-static normal loads (..., 4) under body-frame CG acceleration (accel_x, accel_y).

    Pitch and roll moment balance about the CG: sum N_i a_i = -h m a_x and
    sum N_i b_i = -h m a_y, with sum N_i = m g. Longitudinal transfer is split evenly left and
    right; lateral transfer is split between the axles in proportion to their static loads
    (assumption: no roll-stiffness data). Loads are clipped at zero (wheel lift); the run-out
    itself refuses conditions under which a wheel could lift (``_check_no_wheel_lift``).
    """
    height = vehicle.cg_height if cg_height is None else cg_height
    accel_x = np.asarray(accel_x, dtype=float)[..., None]
    accel_y = np.asarray(accel_y, dtype=float)[..., None]
    per_ax, per_ay = _transfer_matrix(vehicle, height)
    return np.maximum(static_wheel_loads(vehicle) + per_ax * accel_x + per_ay * accel_y, 0.0)


def _transfer_matrix(vehicle: Vehicle, height: float) -> tuple[np.ndarray, np.ndarray]:
    wheelbase = vehicle.wheelbase
    front = vehicle.cg_to_front_axle
    rear = wheelbase - front
    long = vehicle.mass * height / (2.0 * wheelbase)
    lat = vehicle.mass * height / vehicle.track
    per_ax = np.array([-long, -long, long, long])
    per_ay = lat * np.array([-rear, rear, -front, front]) / wheelbase
    return per_ax, per_ay


# --------------------------------------------------------------------------------------------
# Prepared model: everything the kernel needs, as arrays (leading axis n or 1)


class _Model(NamedTuple):
    mass: float
    inertia: float
    eps: float
    locked: np.ndarray  # wheel indices
    rolling: np.ndarray
    a_locked: np.ndarray
    b_locked: np.ndarray
    a_rolling: np.ndarray
    b_rolling: np.ndarray
    steered: bool
    load_transfer: bool
    static_load: np.ndarray  # (4,)
    transfer_x: np.ndarray  # (4,) dN/da_x
    transfer_y: np.ndarray  # (4,) dN/da_y
    a_full: np.ndarray  # (4,)
    b_full: np.ndarray  # (4,)
    full: tuple  # per-wheel (k, 4) mu, mu_long, mu_lat, kappa, lambda, cos, sin (compiled)
    decel: np.ndarray  # (k,) deceleration scale of the error norm (m/s^2)


def _prepare(vehicle: Vehicle, conditions: RunoutConditions, n: int):
    states = conditions.states
    locked = np.array([i for i, s in enumerate(states) if s == "locked"], dtype=int)
    rolling = np.array([i for i, s in enumerate(states) if s != "locked"], dtype=int)
    a, b = wheel_positions(vehicle)
    static = static_wheel_loads(vehicle)

    friction = np.asarray(conditions.friction, dtype=float)
    if friction.ndim == 0:
        friction = friction.reshape(1, 1)
    elif friction.ndim == 1:
        friction = friction[:, None]
    mu = friction * _per_wheel(conditions.friction_factor)
    brake = _per_wheel(conditions.brake_fraction)
    steer = _per_wheel(conditions.steer)
    braked_mask = np.array([s == "braked" for s in states])
    brake = np.where(braked_mask, brake, 0.0)
    mu_long, mu_lat = friction_circle_split(mu, brake, conditions.rolling_resistance)
    if conditions.cornering_stiffness is None:
        stiffness = CORNERING_COEFFICIENT_PER_RAD * static[None, :]
    else:
        stiffness = _per_wheel(conditions.cornering_stiffness)
    # kappa = mu_s N / C and lambda = mu_l N / C are load-independent: the stiffness scales
    # with the load (see _forces)
    kappa = mu_lat * static / stiffness
    lam = mu_long * static / stiffness
    height = vehicle.cg_height if conditions.cg_height is None else conditions.cg_height
    tx, ty = _transfer_matrix(vehicle, height)

    def cols(arr, idx):  # -> (wheels, samples or 1)
        arr = np.atleast_2d(np.asarray(arr, dtype=float))
        return np.ascontiguousarray(arr[:, idx].T)

    sample = {
        "mu_locked": cols(mu, locked),
        "mu_long": cols(mu_long, rolling),
        "mu_lat": cols(mu_lat, rolling),
        "kappa": cols(kappa, rolling),
        "lambda": cols(lam, rolling),
        "cos_steer": cols(np.cos(steer), rolling),
        "sin_steer": cols(np.sin(steer), rolling),
    }
    steered = bool(np.any(sample["sin_steer"] != 0.0))
    locked_mask = np.array([s == "locked" for s in states])
    retarding = np.where(locked_mask, mu, mu_long) * static  # (k, 4): straight-line drag (N)
    decel = np.maximum(retarding.sum(axis=-1) / vehicle.mass, MIN_DECELERATION)
    sample["decel"] = decel[None, :]
    model = _Model(
        mass=float(vehicle.mass), inertia=float(vehicle.yaw_inertia),
        eps=float(conditions.slip_speed_width), locked=locked, rolling=rolling,
        a_locked=a[locked], b_locked=b[locked], a_rolling=a[rolling], b_rolling=b[rolling],
        steered=steered, load_transfer=bool(conditions.load_transfer), static_load=static,
        transfer_x=tx, transfer_y=ty, a_full=a, b_full=b,
        full=tuple(np.ascontiguousarray(np.atleast_2d(np.asarray(arr, dtype=float)))
                   for arr in (mu, mu_long, mu_lat, kappa, lam, np.cos(steer), np.sin(steer))),
        decel=np.ascontiguousarray(decel),
    )
    return model, sample


def _per_wheel(value) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim < 2:
        arr = np.broadcast_to(arr, (4,))[None, :]
    return arr


# --------------------------------------------------------------------------------------------
# Forces, right-hand side and Jacobian (hot path: no checks)


def _unit_wheel_forces(u, v, r, model, sample, jac):
    """Each wheel's body-frame force and dissipated power per newton of normal load.

    Returns (g_x, g_y, p), each (4, n) in the order LF, RF, LR, RR, and if ``jac`` the
    per-wheel derivatives (dg_x/dw_x, dg_x/dw_y, dg_y/dw_x, dg_y/dw_y) with respect to the
    contact slip velocity w. Every tyre law is linear in its load N at fixed slip.
    """
    shape = (4,) + np.shape(u)
    gx, gy, power = np.empty(shape), np.empty(shape), np.empty(shape)
    slope = [np.empty(shape) for _ in range(4)] if jac else None
    eps2 = model.eps * model.eps
    uc, vc, rc = u[None, :], v[None, :], r[None, :]  # wheels on axis 0, samples on axis 1

    if model.locked.size:
        idx = model.locked
        wx = uc - rc * model.b_locked[:, None]
        wy = vc + rc * model.a_locked[:, None]
        d2 = wx * wx + wy * wy + eps2
        gain = sample["mu_locked"] / np.sqrt(d2)
        gx[idx] = -gain * wx
        gy[idx] = -gain * wy
        power[idx] = gain * (d2 - eps2)
        if jac:
            q = gain / d2
            slope[0][idx] = q * wx * wx - gain
            slope[1][idx] = slope[2][idx] = q * wx * wy
            slope[3][idx] = q * wy * wy - gain

    if model.rolling.size:
        idx = model.rolling
        wx = uc - rc * model.b_rolling[:, None]
        wy = vc + rc * model.a_rolling[:, None]
        c, s = sample["cos_steer"], sample["sin_steer"]
        if model.steered:
            vl = c * wx + s * wy
            vs = c * wy - s * wx
        else:
            vl, vs = wx, wy
        kappa2 = sample["kappa"] ** 2
        lambda2 = sample["lambda"] ** 2
        vl2, vs2 = vl * vl, vs * vs
        dl2 = vl2 + lambda2 * vs2 + eps2
        gl = sample["mu_long"] / np.sqrt(dl2)
        ds2 = vs2 + kappa2 * vl2 + eps2
        gs = sample["mu_lat"] / np.sqrt(ds2)
        fl = -gl * vl
        fs = -gs * vs
        power[idx] = gl * vl2 + gs * vs2
        if model.steered:
            gx[idx] = c * fl - s * fs
            gy[idx] = s * fl + c * fs
        else:
            gx[idx], gy[idx] = fl, fs
        if jac:
            # wheel-frame Jacobian [[jll, jls], [jsl, jss]], turned to the body: R J R^T
            jll = -gl * (lambda2 * vs2 + eps2) / dl2
            jls = gl * vl * lambda2 * vs / dl2
            jss = -gs * (kappa2 * vl2 + eps2) / ds2
            jsl = gs * vs * kappa2 * vl / ds2
            if model.steered:
                cc, ss, cs = c * c, s * s, c * s
                slope[0][idx] = cc * jll - cs * (jsl + jls) + ss * jss
                slope[1][idx] = cs * (jll - jss) + cc * jls - ss * jsl
                slope[2][idx] = cs * (jll - jss) + cc * jsl - ss * jls
                slope[3][idx] = ss * jll + cs * (jsl + jls) + cc * jss
            else:
                slope[0][idx], slope[1][idx], slope[2][idx], slope[3][idx] = (
                    jll, jls, jsl, jss)
    return gx, gy, power, slope


def _consistent_loads(gx, gy, model):
    """Normal loads (4, n) consistent with the acceleration they produce.

    N = N_static + t_x a_x + t_y a_y with m (a_x, a_y) = sum N_i (g_x,i, g_y,i): linear in
    (a_x, a_y), so solved exactly, a 2x2 system per sample. ``check_runout_inputs`` admits
    only conditions under which this map is a contraction with every load positive (no wheel
    lift; see ``_check_no_wheel_lift``).
    """
    static = model.static_load[:, None]
    tx, ty = model.transfer_x[:, None], model.transfer_y[:, None]
    m00 = model.mass - (tx * gx).sum(axis=0)
    m01 = -(ty * gx).sum(axis=0)
    m10 = -(tx * gy).sum(axis=0)
    m11 = model.mass - (ty * gy).sum(axis=0)
    r0, r1 = (static * gx).sum(axis=0), (static * gy).sum(axis=0)
    det = m00 * m11 - m01 * m10
    ax = (m11 * r0 - m01 * r1) / det
    ay = (m00 * r1 - m10 * r0) / det
    return static + tx * ax + ty * ay


def _forces(u, v, r, model, sample, jac=False):
    """Body-frame resultant (F_x, F_y, M_z), dissipated power, and the 3x3 force Jacobian.

    Loads are static, or with load transfer the consistent quasi-static loads. The cornering
    stiffness scales with the load (constant cornering coefficient C/N), so every wheel force
    is its load times a function of slip alone. The Jacobian is at fixed loads.
    """
    gx, gy, unit_power, slope = _unit_wheel_forces(u, v, r, model, sample, jac)
    if model.load_transfer:
        load = _consistent_loads(gx, gy, model)
    else:
        load = model.static_load[:, None]
    a, b = model.a_full[:, None], model.b_full[:, None]
    fx, fy = load * gx, load * gy
    resultant = (fx.sum(axis=0), fy.sum(axis=0), (a * fy - b * fx).sum(axis=0),
                 (load * unit_power).sum(axis=0))
    if not jac:
        return (*resultant, None)
    jxx, jxy, jyx, jyy = (load * j for j in slope)
    # contact velocity w = B (u, v, r) with B = [[1, 0, -b], [0, 1, a]]; J_F = sum B^T J_w B
    jur = a * jxy - b * jxx
    jvr = a * jyy - b * jyx
    jacobian = [jxx, jxy, jur, jyx, jyy, jvr, a * jyx - b * jxx, a * jyy - b * jxy,
                a * jvr - b * jur]
    return (*resultant, [j.sum(axis=0) for j in jacobian])


def body_forces(vehicle, conditions, body_velocity, yaw_rate):
    """Resultant tyre force (F_x, F_y) and yaw moment M_z in the body frame, and the power.

    ``body_velocity`` (N, 2) = (u, v) forward and leftward CG speed; ``yaw_rate`` (N,). For
    tests and diagnostics; unchecked.
    """
    body_velocity = np.atleast_2d(np.asarray(body_velocity, dtype=float))
    yaw_rate = np.atleast_1d(np.asarray(yaw_rate, dtype=float))
    model, sample = _prepare(vehicle, conditions, body_velocity.shape[0])
    fx, fy, mz, power, _ = _forces(body_velocity[:, 0], body_velocity[:, 1], yaw_rate,
                                   model, sample)
    return fx, fy, mz, power


def _derivatives(state, model, sample, jac=False):
    """Time derivatives of (V_x, V_y, r, heading, x, y, distance, work) and the Jacobian.

    The velocity states are the global CG velocity (V_x, V_y) and the yaw rate r; the tyre
    forces are evaluated in the body frame and turned into the global frame. The Jacobian is
    d(dV_x, dV_y, dr)/d(V_x, V_y, r) at fixed heading (a W-method tolerates the omission).
    """
    vx, vy, r, psi = state[0], state[1], state[2], state[3]
    c, s = np.cos(psi), np.sin(psi)
    u = c * vx + s * vy
    v = c * vy - s * vx
    fx, fy, mz, power, jf = _forces(u, v, r, model, sample, jac)
    m, inertia = model.mass, model.inertia
    deriv = ((c * fx - s * fy) / m, (s * fx + c * fy) / m, mz / inertia, r, vx, vy,
             np.sqrt(vx * vx + vy * vy), power)
    if not jac:
        return deriv, None
    return deriv, _global_jacobian(jf, c, s, m, inertia)


def _global_jacobian(jf, c, s, m, inertia):
    # body Jacobian J (w.r.t. u, v, r) -> global: R J_uv R^T, R J_ur, J_ru R^T, J_rr
    j0, j1, j2, j3, j4, j5, j6, j7, j8 = jf
    p0 = c * j0 - s * j3
    p1 = c * j1 - s * j4
    p2 = s * j0 + c * j3
    p3 = s * j1 + c * j4
    return ((p0 * c - p1 * s) / m, (p0 * s + p1 * c) / m, (c * j2 - s * j5) / m,
            (p2 * c - p3 * s) / m, (p2 * s + p3 * c) / m, (s * j2 + c * j5) / m,
            (j6 * c - j7 * s) / inertia, (j6 * s + j7 * c) / inertia, j8 / inertia)


# --------------------------------------------------------------------------------------------
# Rosenbrock-W tableau ROS34PW2 (Rang & Angermann, BIT 45, 2005), coefficients as tabulated in
# PETSc's TSROSWRA34PW2, transformed to the Hairer-Wanner form (Solving ODEs II, IV.7).

_GAMMA_DIAG = 4.3586652150845900e-01
_A = np.array([
    [0.0, 0.0, 0.0, 0.0],
    [8.7173304301691801e-01, 0.0, 0.0, 0.0],
    [8.4457060015369423e-01, -1.1299064236484185e-01, 0.0, 0.0],
    [0.0, 0.0, 1.0, 0.0],
])
_G = np.array([
    [_GAMMA_DIAG, 0.0, 0.0, 0.0],
    [-8.7173304301691801e-01, _GAMMA_DIAG, 0.0, 0.0],
    [-9.0338057013044082e-01, 5.4180672388095326e-02, _GAMMA_DIAG, 0.0],
    [2.4212380706095346e-01, -1.2232505839045147e+00, 5.4526025533510214e-01, _GAMMA_DIAG],
])
_B = np.array([2.4212380706095346e-01, -1.2232505839045147e+00, 1.5452602553351020e+00,
               4.3586652150845900e-01])
_B_EMBEDDED = np.array([3.7810903145819369e-01, -9.6042292212423178e-02, 0.5,
                        2.1793326075422950e-01])
_G_INV = np.linalg.inv(_G)
_TA = _A @ _G_INV  # stage points: Y_i = y + h sum_j TA_ij U_j
_TC = np.diag(1.0 / np.diag(_G)) - _G_INV  # U_i = gamma M^-1 (f(Y_i) + sum_j TC_ij U_j)
_TM = _B @ _G_INV  # y1 = y + h sum_i TM_i U_i
_TE = (_B - _B_EMBEDDED) @ _G_INV  # error estimate h sum_i TE_i U_i
_STAGES = 4
_N_VEL = 3

# Dormand-Prince 5(4) (Hairer, Norsett & Wanner, Solving ODEs I, II.5, Table 5.2): row 6 of
# _DP_A holds the 5th-order weights, so the 7th stage point is the new solution (FSAL).
_DP_A = np.zeros((7, 7))
_DP_A[1, :1] = [1 / 5]
_DP_A[2, :2] = [3 / 40, 9 / 40]
_DP_A[3, :3] = [44 / 45, -56 / 15, 32 / 9]
_DP_A[4, :4] = [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729]
_DP_A[5, :5] = [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656]
_DP_A[6, :6] = [35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84]
_DP_B_EMBEDDED = np.array([5179 / 57600, 0.0, 7571 / 16695, 393 / 640, -92097 / 339200,
                           187 / 2100, 1 / 40])
_DP_E = np.append(_DP_A[6, :6], 0.0) - _DP_B_EMBEDDED  # error estimate h sum_i E_i k_i
_DP_ORDER = 5.0
_N_STATE = 8


def _invert3(m):
    a, b, c, d, e, f, g, h, i = m
    c0 = e * i - f * h
    c1 = f * g - d * i
    c2 = d * h - e * g
    inv_det = 1.0 / (a * c0 + b * c1 + c * c2)
    return (c0 * inv_det, (c * h - b * i) * inv_det, (b * f - c * e) * inv_det,
            c1 * inv_det, (a * i - c * g) * inv_det, (c * d - a * f) * inv_det,
            c2 * inv_det, (b * g - a * h) * inv_det, (a * e - b * d) * inv_det)


def _rosenbrock_step(y, h, model, sample):
    """One ROS34PW2 step for every trajectory. y: (8, n). Returns (y_new, error (6, n))."""
    f0, jac = _derivatives(y, model, sample, jac=True)
    hg = h * _GAMMA_DIAG
    mat = (1.0 - hg * jac[0], -hg * jac[1], -hg * jac[2],
           -hg * jac[3], 1.0 - hg * jac[4], -hg * jac[5],
           -hg * jac[6], -hg * jac[7], 1.0 - hg * jac[8])
    mi = _invert3(mat)
    g = _GAMMA_DIAG
    stages = np.empty((_STAGES,) + y.shape)
    for i in range(_STAGES):
        if i == 0:
            rhs = np.stack(f0)
        else:
            point = y + h * _combine(_TA[i, :i], stages)
            f, _ = _derivatives(point, model, sample)
            rhs = np.stack(f) + _combine(_TC[i, :i], stages)
        r0, r1, r2 = rhs[0], rhs[1], rhs[2]
        stage = stages[i]
        stage[0] = g * (mi[0] * r0 + mi[1] * r1 + mi[2] * r2)
        stage[1] = g * (mi[3] * r0 + mi[4] * r1 + mi[5] * r2)
        stage[2] = g * (mi[6] * r0 + mi[7] * r1 + mi[8] * r2)
        np.multiply(rhs[_N_VEL:], g, out=stage[_N_VEL:])
    y_new = y + h * _combine(_TM, stages)
    err = h * _combine(_TE, stages[:, :6])
    return y_new, err


def _combine(weights, stages):
    """sum_j weights[j] * stages[j], skipping zero weights."""
    total = None
    for w, stage in zip(weights, stages, strict=False):
        if w == 0.0:
            continue
        total = w * stage if total is None else total + w * stage
    return total if total is not None else np.zeros_like(stages[0])


#: Error norm of both kernels. A local error counts by what it would do to the rest position:
#: a position error as it is, a heading error times the distance still to run (rolling tyres
#: steer the car where it points), a velocity error times the time still to run, and a
#: yaw-rate error times a quarter second of that distance (about the time the yaw mode takes to
#: settle). Distance and time still to run are those of a straight slide at the trajectory's
#: deceleration scale (sum over locked wheels of mu N and over the others of mu_l N, divided by
#: the mass), at least 1 m and 0.25 s. ``MIN_DECELERATION`` (m/s^2) floors that scale.
MIN_DECELERATION = 0.1

#: The compiled kernel switches from its explicit Dormand-Prince 5(4) scheme to the Rosenbrock
#: scheme once the CG speed is at or below this (m/s), where the tyre slip dynamics turn stiff,
#: and keeps the Rosenbrock scheme to rest.
SWITCH_SPEED = 2.0
#: Its explicit steps run at this fraction of the tolerance: their embedded error estimate
#: understated the global error by about that much in the convergence study (docs/runout.md).
EXPLICIT_TOLERANCE_FACTOR = 0.01

#: Default local error tolerances (m, in the error norm above), from the convergence study in
#: docs/runout.md: the largest that keep 2 000 benchmark rest poses within 1 cm and 0.1 deg of
#: the converged answer, for speeds up to 30 m/s and yaw rates up to 6 rad/s, all four wheels
#: locked or not. Compiled kernel (Dormand-Prince above SWITCH_SPEED, Rosenbrock below):
DEFAULT_TOLERANCE = 2e-4
#: numpy kernel (Rosenbrock throughout):
DEFAULT_TOLERANCE_NUMPY = 1e-5
DEFAULT_MAX_STEPS = 4000
DEFAULT_MAX_STEP = 2.0


def _error_norm(err, y, decel):
    """Local error (6, n) in rest-position terms (m); see ``MIN_DECELERATION``."""
    speed = np.sqrt(y[0] * y[0] + y[1] * y[1])
    distance = np.maximum(speed * speed / (2.0 * decel), 1.0)
    duration = np.maximum(speed / decel, 0.25)
    e = np.sqrt(err[4] * err[4] + err[5] * err[5])
    e = np.maximum(e, distance * np.abs(err[3]))
    e = np.maximum(e, duration * np.sqrt(err[0] * err[0] + err[1] * err[1]))
    return np.maximum(e, 0.25 * distance * np.abs(err[2]))


def _runout_kernel(model, sample, y0, rest_speed, rest_yaw_rate, tolerance, max_steps,
                   max_step, record_path):
    """Integrate all trajectories to rest. y0: list of 8 arrays (n,). No checks."""
    n = y0[0].shape[0]
    out_state = np.zeros((_N_STATE, n))
    out_time = np.zeros(n)
    out_rest = np.zeros(n, dtype=bool)
    index = np.arange(n)
    y = np.array(y0, dtype=float)
    t = np.zeros(n)
    h = np.full(n, min(0.02, max_step))
    sample = dict(sample)
    speed2_lim = rest_speed * rest_speed
    inv_tol = 1.0 / tolerance
    records = []
    if record_path:
        records.append((index.copy(), t.copy(), y[4].copy(), y[5].copy(), y[3].copy()))

    def rest_measure(state):
        speed = np.sqrt(state[0] * state[0] + state[1] * state[1])
        return np.maximum(speed / rest_speed, np.abs(state[2]) / rest_yaw_rate) - 1.0

    # trajectories that start at rest
    done = (y[0] ** 2 + y[1] ** 2 < speed2_lim) & (np.abs(y[2]) < rest_yaw_rate)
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
        y_new, err = _rosenbrock_step(y, h, model, sample)
        ratio = _error_norm(err, y, sample["decel"][0]) * inv_tol
        ok = ratio <= 1.0
        ok &= np.isfinite(ratio)
        factor = np.clip(0.9 * np.where(ratio > 0, ratio, 1e-12) ** (-1.0 / 3.0), 0.2, 4.0)
        factor = np.where(np.isfinite(factor), factor, 0.2)
        g0 = rest_measure(y)
        if ok.all():
            y = y_new
            t = t + h
        else:
            y = np.where(ok, y_new, y)
            t = np.where(ok, t + h, t)
        g1 = rest_measure(y)
        done = ok & (g1 <= 0.0)
        if done.any():
            # time of rest: the rest measure crossing, interpolated linearly within the step
            theta = np.clip(g0 / np.maximum(g0 - g1, 1e-300), 0.0, 1.0)
            t = np.where(done, t - h + theta * h, t)
        if record_path:
            records.append((index[ok], t[ok], y[4][ok], y[5][ok], y[3][ok]))
        h = np.minimum(h * factor, max_step)

    if index.size:  # budget exhausted
        out_state[:, index] = y
        out_time[index] = t
    path = _assemble_path(records, n, out_state, out_time) if record_path else None
    return out_state, out_time, out_rest, path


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


# --------------------------------------------------------------------------------------------
# Checked entry point


def check_runout_inputs(vehicle, start_pose, start_velocity, start_yaw_rate, conditions):
    """Validate run-out inputs once; raise ``ValueError`` naming the field.

    Returns ``(n, single)``: the number of trajectories and whether a single unbatched
    trajectory was given.
    """
    if not isinstance(vehicle, Vehicle):
        raise ValueError(f"vehicle: must be a crashfit Vehicle, got {type(vehicle).__name__}")
    for name in ("wheelbase", "mass", "yaw_inertia", "track"):
        value = getattr(vehicle, name)
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"vehicle.{name}: must be a finite number > 0, got {value!r}")
    if not isinstance(conditions, RunoutConditions):
        raise ValueError("conditions: must be a RunoutConditions, got "
                         f"{type(conditions).__name__}")
    pose = np.asarray(start_pose, dtype=float)
    vel = np.asarray(start_velocity, dtype=float)
    yaw = np.asarray(start_yaw_rate, dtype=float)
    single = pose.ndim == 1
    if single:
        if pose.shape != (3,) or vel.shape != (2,) or yaw.shape != ():
            raise ValueError("start_pose, start_velocity, start_yaw_rate: a single trajectory "
                             f"needs shapes (3,), (2,), (); got {pose.shape}, {vel.shape}, "
                             f"{yaw.shape}")
        n = 1
    else:
        if pose.ndim != 2 or pose.shape[1] != 3:
            raise ValueError(f"start_pose: must have shape (N, 3), got {pose.shape}")
        n = pose.shape[0]
        if vel.shape != (n, 2):
            raise ValueError(f"start_velocity: must have shape ({n}, 2), got {vel.shape}")
        if yaw.shape != (n,):
            raise ValueError(f"start_yaw_rate: must have shape ({n},), got {yaw.shape}")
    for name, arr in (("start_pose", pose), ("start_velocity", vel),
                      ("start_yaw_rate", yaw)):
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name}: must be finite, got {arr[~np.isfinite(arr)].flat[0]}")

    states = conditions.states
    if len(states) != 4:
        raise ValueError("conditions.wheel_states: must name 4 wheels (LF, RF, LR, RR), "
                         f"got {len(states)}")
    for wheel, state in zip(WHEEL_NAMES, states, strict=True):
        if state not in WHEEL_STATES:
            raise ValueError(f"conditions.wheel_states.{wheel}: must be one of "
                             f"{', '.join(WHEEL_STATES)}, got {state!r}")

    friction = np.asarray(conditions.friction, dtype=float)
    valid = {0: (), 1: (n,), 2: None}
    if friction.ndim not in valid or (friction.ndim == 1 and friction.shape != (n,)) or (
            friction.ndim == 2 and (friction.shape[1] != 4 or friction.shape[0] not in (1, n))):
        raise ValueError(f"conditions.friction: must be a scalar, shape ({n},) or ({n}, 4), "
                         f"got shape {friction.shape}")
    _check_positive("conditions.friction", friction)
    for name in ("brake_fraction", "steer", "friction_factor", "cornering_stiffness"):
        value = getattr(conditions, name)
        if value is None:
            continue
        arr = np.asarray(value, dtype=float)
        if not (arr.ndim == 0 or arr.shape == (4,) or (arr.ndim == 2 and arr.shape[1] == 4
                                                         and arr.shape[0] in (1, n))):
            raise ValueError(f"conditions.{name}: must be a scalar, shape (4,) or ({n}, 4), "
                             f"got shape {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"conditions.{name}: must be finite")
    brake = np.asarray(conditions.brake_fraction, dtype=float)
    if np.any((brake < 0) | (brake > 1)):
        raise ValueError("conditions.brake_fraction: must be in [0, 1]")
    not_braked = np.array([s != "braked" for s in states])
    if np.any(np.broadcast_to(brake, np.broadcast_shapes(brake.shape, (4,)))[..., not_braked]):
        raise ValueError("conditions.brake_fraction: must be 0 on wheels that are not "
                         "'braked'; set the wheel state to 'braked'")
    factor = np.asarray(conditions.friction_factor, dtype=float)
    if np.any((factor <= 0) | (factor > 1)):
        raise ValueError("conditions.friction_factor: must be in (0, 1]")
    if np.any(np.abs(np.asarray(conditions.steer, dtype=float)) >= math.pi / 2):
        raise ValueError("conditions.steer: must be within (-pi/2, pi/2) rad")
    if conditions.cornering_stiffness is not None:
        _check_positive("conditions.cornering_stiffness", conditions.cornering_stiffness)
    rr = conditions.rolling_resistance
    if not (math.isfinite(rr) and 0 <= rr < 1):
        raise ValueError(f"conditions.rolling_resistance: must be in [0, 1), got {rr!r}")
    for name in ("slip_speed_width", "rest_speed", "rest_yaw_rate"):
        _check_positive(f"conditions.{name}", getattr(conditions, name))
    if conditions.cg_height is not None:
        _check_positive("conditions.cg_height", conditions.cg_height)
    if conditions.load_transfer:
        _check_no_wheel_lift(vehicle, conditions, friction, factor)
    return n, single


def _check_no_wheel_lift(vehicle, conditions, friction, factor):
    """Load transfer is modelled only where no wheel can lift: mu_max g |t_i| < N_static,i.

    The tyre forces bound the acceleration by mu_max g, so under this condition every load
    N_i = N_static,i + t_i . a stays positive, and the consistent loads are the unique fixed
    point of a contraction (sum_i mu_max |t_i| < m). Beyond it the vehicle would be tipping,
    which the planar model does not describe.
    """
    field = "conditions.cg_height" if conditions.cg_height is not None else "vehicle.cg_height"
    height = vehicle.cg_height if conditions.cg_height is None else conditions.cg_height
    if not (math.isfinite(height) and height > 0):
        raise ValueError(f"{field}: must be a finite number > 0 for load transfer, "
                         f"got {height!r}")
    per_sample = friction.reshape(-1, 1) if friction.ndim < 2 else friction
    mu_max = float(np.max(per_sample * _per_wheel(factor)))
    tx, ty = _transfer_matrix(vehicle, height)
    margin = static_wheel_loads(vehicle) - mu_max * GRAVITY * np.hypot(tx, ty)
    if np.any(margin <= 0):
        wheel = WHEEL_NAMES[int(np.argmin(margin))]
        raise ValueError(f"{field}: load transfer with a CG height of {height:g} m and friction "
                         f"up to {mu_max:g} can lift the {wheel} wheel; the planar model needs "
                         "every wheel loaded (lower the CG height or the friction, or turn "
                         "load transfer off)")


def default_tolerance(backend: str = "auto", record_path: bool = False) -> float:
    """The tolerance :func:`simulate_runout` uses by default with this backend."""
    compiled = HAVE_NUMBA and backend != "numpy" and not record_path
    return DEFAULT_TOLERANCE if compiled else DEFAULT_TOLERANCE_NUMPY


def _check_positive(name, value):
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: must be finite, got {arr[~np.isfinite(arr)].flat[0]}")
    if not np.all(arr > 0):
        raise ValueError(f"{name}: must be > 0, got {arr[~(arr > 0)].flat[0]}")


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
    recording always uses the numpy kernel.
    """
    if backend not in ("auto", "numpy", "numba"):
        raise ValueError(f"backend: must be 'auto', 'numpy' or 'numba', got {backend!r}")
    if backend == "numba" and not HAVE_NUMBA:
        raise ValueError("backend: 'numba' requested but numba is not installed")
    n, single = check_runout_inputs(vehicle, start_pose, start_velocity, start_yaw_rate,
                                    conditions)
    pose = np.asarray(start_pose, dtype=float).reshape(n, 3)
    vel = np.asarray(start_velocity, dtype=float).reshape(n, 2)
    yaw = np.asarray(start_yaw_rate, dtype=float).reshape(n)
    model, sample = _prepare(vehicle, conditions, n)
    if tolerance is None:
        tolerance = default_tolerance(backend, record_path)
    elif not (math.isfinite(tolerance) and tolerance > 0):
        raise ValueError(f"tolerance: must be a finite number > 0 m, got {tolerance!r}")
    if record_path:
        max_step = min(max_step, path_interval)
    compiled = HAVE_NUMBA and backend != "numpy" and not record_path
    result = _simulate(model, sample, pose, vel, yaw, conditions, tolerance, max_steps,
                       max_step, record_path, compiled)
    if single:
        path = result.path
        if path is not None:
            path = RunoutPath(time=path.time[0], pose=path.pose[0])
        result = RunoutResult(*(np.asarray(f)[0] for f in result[:-1]), path=path)
    return result


def _simulate(model, sample, pose, vel, yaw, conditions, tolerance, max_steps, max_step,
              record_path, compiled=False):
    psi0 = pose[:, 2]
    zeros = np.zeros(pose.shape[0])
    y0 = [vel[:, 0].copy(), vel[:, 1].copy(), yaw.copy(), psi0, pose[:, 0], pose[:, 1], zeros,
          zeros]
    if compiled:
        state, time, rest = _numba_runout(model, y0, conditions.rest_speed,
                                          conditions.rest_yaw_rate, tolerance, max_steps,
                                          max_step)
        path = None
    else:
        state, time, rest, path = _runout_kernel(
            model, sample, y0, conditions.rest_speed, conditions.rest_yaw_rate, tolerance,
            max_steps, max_step, record_path)
    ke0 = 0.5 * model.mass * (vel[:, 0] ** 2 + vel[:, 1] ** 2) + 0.5 * model.inertia * yaw**2
    ke_left = 0.5 * model.mass * (state[0] ** 2 + state[1] ** 2) + 0.5 * model.inertia * state[
        2] ** 2
    # at rest the kinetic energy left below the thresholds is taken up by static friction
    dissipated = state[7] + np.where(rest, ke_left, 0.0)
    rest_pose = np.stack([state[4], state[5], state[3]], axis=1)
    return RunoutResult(rest_pose=rest_pose, time_to_rest=time, distance=state[6],
                        rotation=state[3] - psi0, energy_dissipated=dissipated,
                        initial_kinetic_energy=ke0, reached_rest=rest, path=path)


# --------------------------------------------------------------------------------------------
# Reference path: one trajectory with scipy's solve_ivp


def simulate_runout_reference(vehicle, start_pose, start_velocity, start_yaw_rate, conditions,
                              *, rtol=1e-10, atol=1e-10, method="DOP853", max_time=600.0):
    """One trajectory to rest with ``scipy.integrate.solve_ivp`` and a terminal rest event.

    Same force model as :func:`simulate_runout`; independent integrator. Returns a single
    (unbatched) :class:`RunoutResult`; ``reached_rest`` is False if ``max_time`` passes first.
    """
    from scipy.integrate import solve_ivp

    n, single = check_runout_inputs(vehicle, start_pose, start_velocity, start_yaw_rate,
                                    conditions)
    if not single:
        raise ValueError("start_pose: the reference path takes one trajectory, shape (3,)")
    model, sample = _prepare(vehicle, conditions, 1)
    x0, y0, psi0 = (float(p) for p in start_pose)
    vx, vy = (float(p) for p in start_velocity)
    yaw = float(start_yaw_rate)
    rest_speed, rest_yaw = conditions.rest_speed, conditions.rest_yaw_rate

    def rhs(_t, state):
        deriv, _ = _derivatives([np.array([value]) for value in state], model, sample)
        return np.array([d[0] for d in deriv])

    def at_rest(_t, state):
        return max(math.hypot(state[0], state[1]) / rest_speed,
                   abs(state[2]) / rest_yaw) - 1.0

    at_rest.terminal = True
    at_rest.direction = -1
    start = np.array([vx, vy, yaw, psi0, x0, y0, 0.0, 0.0])
    ke0 = 0.5 * vehicle.mass * (vx * vx + vy * vy) + 0.5 * vehicle.yaw_inertia * yaw * yaw
    if at_rest(0.0, start) <= 0:
        final, t_rest, reached = start, 0.0, True
    else:
        sol = solve_ivp(rhs, (0.0, max_time), start, method=method, rtol=rtol, atol=atol,
                        events=at_rest)
        reached = sol.status == 1
        if reached:
            final, t_rest = sol.y_events[0][0], float(sol.t_events[0][0])
        else:
            final, t_rest = sol.y[:, -1], float(sol.t[-1])
    ke_left = 0.5 * vehicle.mass * (final[0] ** 2 + final[1] ** 2) \
        + 0.5 * vehicle.yaw_inertia * final[2] ** 2
    return RunoutResult(
        rest_pose=np.array([final[4], final[5], final[3]]), time_to_rest=np.float64(t_rest),
        distance=np.float64(final[6]), rotation=np.float64(final[3] - psi0),
        energy_dissipated=np.float64(final[7] + (ke_left if reached else 0.0)),
        initial_kinetic_energy=np.float64(ke0), reached_rest=np.bool_(reached), path=None)


# --------------------------------------------------------------------------------------------
# Compiled batch kernel (numba, optional): the Rosenbrock scheme below SWITCH_SPEED and the
# Dormand-Prince pair above it, the numpy kernel's error norm and rest rule. Trajectories run
# in lock step, LANES at a time, each lane with its own step size: every loop of the force law
# and the step runs over the lanes, so it compiles to SIMD code. A lane whose trajectory ends
# takes the next one. Compiled on first use (no on-disk cache). Without numba the numpy kernel
# runs.

try:  # pragma: no cover - exercised in both configurations by the tests
    import numba as _numba
except ImportError:  # pragma: no cover
    _numba = None

HAVE_NUMBA = _numba is not None

#: Trajectories integrated in lock step by one thread of the compiled kernel.
LANES = 16

#: Rows of the compiled kernel's wheel table (row, wheel, lane).
_ROW_A, _ROW_B, _ROW_MU, _ROW_MU_LONG, _ROW_MU_LAT, _ROW_KAPPA2, _ROW_COS, _ROW_SIN = range(8)
_ROW_STATIC, _ROW_TX, _ROW_TY, _ROW_LAMBDA2 = range(8, 12)
_TABLE_ROWS = 12


def _turn_by_series(cos0, sin0, delta):
    """(cos, sin) of heading0 + delta from (cos0, sin0) of heading0, by Taylor series: to
    machine precision for |delta| < 0.25 (truncation below 3e-18). Pure; compiled into the
    kernel, which turns the heading of a step's start to each stage point with it, so it makes
    one pair of trigonometric calls per step rather than one per stage."""
    d2 = delta * delta
    cd = 1.0 - d2 * 0.5 * (1.0 - d2 * (1 / 12) * (1.0 - d2 * (1 / 30) * (
        1.0 - d2 * (1 / 56) * (1.0 - d2 * (1 / 90) * (1.0 - d2 * (1 / 132))))))
    sd = delta * (1.0 - d2 * (1 / 6) * (1.0 - d2 * (1 / 20) * (1.0 - d2 * (1 / 42) * (
        1.0 - d2 * (1 / 72) * (1.0 - d2 * (1 / 110))))))
    return cos0 * cd - sin0 * sd, sin0 * cd + cos0 * sd


#: Largest heading change a stage point takes by series; beyond it, the library functions.
SERIES_TURN_LIMIT = 0.25


def _make_numba_kernel(transfer: bool):
    """The compiled kernel, specialised on load transfer (a compile-time constant)."""
    njit, prange = _numba.njit, _numba.prange
    # error_model="numpy": IEEE division without a zero check, which would stop the lane loops
    # from vectorising; FMA contraction is the only fast-math assumption
    opts = dict(cache=False, error_model="numpy", fastmath={"contract"})
    inline = dict(opts, inline="always")
    turn_by_series = njit(**inline)(_turn_by_series)
    dp_a, dp_e, ros_a, ros_c, ros_m, ros_e = _DP_A, _DP_E, _TA, _TC, _TM, _TE
    gamma = _GAMMA_DIAG
    log_min_previous = math.log(1e-4)

    @njit(**inline)
    def unit_forces(u, v, r, table, w, locked_w, eps2, g, jac):
        """Wheel w's force per newton of load (g[0:2, w]) and power (g[2, w]) in every lane,
        and with ``jac`` d(g_x, g_y)/d(w_x, w_y) (g[3:7, w]), w the contact slip velocity."""
        if locked_w:
            for lane in range(LANES):
                wx = u[lane] - r[lane] * table[_ROW_B, w, lane]
                wy = v[lane] + r[lane] * table[_ROW_A, w, lane]
                d2 = wx * wx + wy * wy + eps2
                gain = table[_ROW_MU, w, lane] / np.sqrt(d2)
                g[0, w, lane] = -gain * wx
                g[1, w, lane] = -gain * wy
                g[2, w, lane] = gain * (d2 - eps2)
                if jac:
                    q = gain / d2
                    g[3, w, lane] = q * wx * wx - gain
                    g[4, w, lane] = q * wx * wy
                    g[5, w, lane] = q * wx * wy
                    g[6, w, lane] = q * wy * wy - gain
        else:  # rolling or braked, in the wheel frame
            for lane in range(LANES):
                wx = u[lane] - r[lane] * table[_ROW_B, w, lane]
                wy = v[lane] + r[lane] * table[_ROW_A, w, lane]
                c = table[_ROW_COS, w, lane]
                s = table[_ROW_SIN, w, lane]
                lam2 = table[_ROW_LAMBDA2, w, lane]
                kappa2 = table[_ROW_KAPPA2, w, lane]
                vl = c * wx + s * wy
                vs = c * wy - s * wx
                vl2 = vl * vl
                vs2 = vs * vs
                dl2 = vl2 + lam2 * vs2 + eps2
                ds2 = vs2 + kappa2 * vl2 + eps2
                gl = table[_ROW_MU_LONG, w, lane] / np.sqrt(dl2)
                gs = table[_ROW_MU_LAT, w, lane] / np.sqrt(ds2)
                fl = -gl * vl
                fs = -gs * vs
                g[0, w, lane] = c * fl - s * fs
                g[1, w, lane] = s * fl + c * fs
                g[2, w, lane] = gl * vl2 + gs * vs2
                if jac:
                    jll = -gl * (lam2 * vs2 + eps2) / dl2
                    jls = gl * vl * lam2 * vs / dl2
                    jss = -gs * (kappa2 * vl2 + eps2) / ds2
                    jsl = gs * vs * kappa2 * vl / ds2
                    g[3, w, lane] = c * c * jll - c * s * (jsl + jls) + s * s * jss
                    g[4, w, lane] = c * s * (jll - jss) + c * c * jls - s * s * jsl
                    g[5, w, lane] = c * s * (jll - jss) + c * c * jsl - s * s * jls
                    g[6, w, lane] = s * s * jll + c * s * (jsl + jls) + c * c * jss

    @njit(**inline)
    def derivative(point, cs, table, locked, eps2, mass, inertia, jac, k, jmat, work, g):
        """The state derivative (8, lanes) at ``point`` (8, lanes), heading cosine and sine
        ``cs`` (2, lanes), into k; with ``jac`` the global velocity Jacobian (row-major, as
        ``_global_jacobian``) into jmat (9, lanes), at fixed (consistent) loads. ``work``
        (8, lanes) and g (7, 4, lanes) are scratch."""
        u = work[0]
        v = work[1]
        for lane in range(LANES):
            c = cs[0, lane]
            s = cs[1, lane]
            u[lane] = c * point[0, lane] + s * point[1, lane]
            v[lane] = c * point[1, lane] - s * point[0, lane]
        for w in range(4):
            unit_forces(u, v, point[2], table, w, locked[w], eps2, g, jac)
        fx_t, fy_t, mz_t, power_t, accel_x, accel_y = work[2], work[3], work[4], work[5], \
            work[6], work[7]
        for lane in range(LANES):
            if transfer:
                # every resultant is c_0 + c_x a_x + c_y a_y for loads N_static + t_x a_x +
                # t_y a_y: one pass and a 2x2 solve give the consistent acceleration (as the
                # numpy kernel's _consistent_loads)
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
                m00 = mass - sxx
                m11 = mass - syy
                idet = 1.0 / (m00 * m11 - syx * sxy)
                bx = (m11 * s0x + syx * s0y) * idet
                by = (m00 * s0y + sxy * s0x) * idet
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
        inv_mass = 1.0 / mass
        inv_inertia = 1.0 / inertia
        for lane in range(LANES):
            c = cs[0, lane]
            s = cs[1, lane]
            k[0, lane] = (c * fx_t[lane] - s * fy_t[lane]) * inv_mass
            k[1, lane] = (s * fx_t[lane] + c * fy_t[lane]) * inv_mass
            k[2, lane] = mz_t[lane] * inv_inertia
            k[3, lane] = point[2, lane]
            k[4, lane] = point[0, lane]
            k[5, lane] = point[1, lane]
            k[6, lane] = np.sqrt(point[0, lane] * point[0, lane] + point[1, lane] * point[1, lane])
            k[7, lane] = power_t[lane]
        if jac:  # contact velocity w = B (u, v, r), B = [[1, 0, -b], [0, 1, a]]: J += B^T J_w B
            for lane in range(LANES):
                j0 = j1 = j2 = j3 = j4 = j5 = j6 = j7 = j8 = 0.0
                for w in range(4):
                    a = table[_ROW_A, w, lane]
                    b = table[_ROW_B, w, lane]
                    load = table[_ROW_STATIC, w, lane]
                    if transfer:
                        load += (table[_ROW_TX, w, lane] * accel_x[lane]
                                 + table[_ROW_TY, w, lane] * accel_y[lane])
                    jxx = load * g[3, w, lane]
                    jxy = load * g[4, w, lane]
                    jyx = load * g[5, w, lane]
                    jyy = load * g[6, w, lane]
                    jur = a * jxy - b * jxx
                    jvr = a * jyy - b * jyx
                    j0 += jxx
                    j1 += jxy
                    j2 += jur
                    j3 += jyx
                    j4 += jyy
                    j5 += jvr
                    j6 += a * jyx - b * jxx
                    j7 += a * jyy - b * jxy
                    j8 += a * jvr - b * jur
                c = cs[0, lane]
                s = cs[1, lane]
                p0 = c * j0 - s * j3
                p1 = c * j1 - s * j4
                p2 = s * j0 + c * j3
                p3 = s * j1 + c * j4
                jmat[0, lane] = (p0 * c - p1 * s) * inv_mass
                jmat[1, lane] = (p0 * s + p1 * c) * inv_mass
                jmat[2, lane] = (c * j2 - s * j5) * inv_mass
                jmat[3, lane] = (p2 * c - p3 * s) * inv_mass
                jmat[4, lane] = (p2 * s + p3 * c) * inv_mass
                jmat[5, lane] = (s * j2 + c * j5) * inv_mass
                jmat[6, lane] = (j6 * c - j7 * s) * inv_inertia
                jmat[7, lane] = (j6 * s + j7 * c) * inv_inertia
                jmat[8, lane] = j8 * inv_inertia

    @njit(**inline)
    def stage_heading(point, y, cs0, cs):
        """(cos, sin) of the stage points' headings into cs, from those of the step's start
        (cs0): by series, and by the library functions beyond ``SERIES_TURN_LIMIT``."""
        for lane in range(LANES):
            cs[0, lane], cs[1, lane] = turn_by_series(cs0[0, lane], cs0[1, lane],
                                                      point[3, lane] - y[3, lane])
        for lane in range(LANES):
            if abs(point[3, lane] - y[3, lane]) >= SERIES_TURN_LIMIT:
                cs[0, lane] = math.cos(point[3, lane])
                cs[1, lane] = math.sin(point[3, lane])

    @njit(**inline)
    def stage_point(point, y, h, weights, stages, scale_by_h):
        """point = y + sum_j weights[j] stages[j], times h per lane if ``scale_by_h``."""
        for q in range(8):
            for lane in range(LANES):
                point[q, lane] = y[q, lane]
        for j in range(weights.shape[0]):
            coef = weights[j]
            if coef != 0.0:
                for q in range(8):
                    for lane in range(LANES):
                        point[q, lane] += (h[lane] * coef if scale_by_h else coef) * stages[
                            j, q, lane]

    @njit(**inline)
    def error_ratio(weights, stages, h, y, inv_decel, inv_tol, out):
        """The numpy kernel's _error_norm of h sum_i weights[i] stages[i], over the
        tolerance, per lane (inv_decel: reciprocal of the deceleration scale)."""
        for lane in range(LANES):
            e0 = e1 = e2 = e3 = e4 = e5 = 0.0
            for st in range(weights.shape[0]):
                wt = weights[st]
                e0 += wt * stages[st, 0, lane]
                e1 += wt * stages[st, 1, lane]
                e2 += wt * stages[st, 2, lane]
                e3 += wt * stages[st, 3, lane]
                e4 += wt * stages[st, 4, lane]
                e5 += wt * stages[st, 5, lane]
            speed = np.sqrt(y[0, lane] * y[0, lane] + y[1, lane] * y[1, lane])
            duration = speed * inv_decel[lane]
            distance = max(0.5 * speed * duration, 1.0)
            duration = max(duration, 0.25)
            norm = max(np.sqrt(e4 * e4 + e5 * e5), distance * abs(e3),
                       duration * np.sqrt(e0 * e0 + e1 * e1), 0.25 * distance * abs(e2))
            out[lane] = h[lane] * norm * inv_tol

    @njit(**inline)
    def rest_measure(y, i, inv_rest_speed, inv_rest_yaw):
        """Below zero at rest: the larger of speed and yaw rate over their thresholds, less 1.
        ``y`` is a state (8, ...) and i its index on the last axis."""
        return max(np.sqrt(y[0, i] * y[0, i] + y[1, i] * y[1, i]) * inv_rest_speed,
                   abs(y[2, i]) * inv_rest_yaw) - 1.0

    @njit(**inline)
    def next_step(h, ratio, accept, log_previous, order, max_step):
        """PI control after an accepted step, plain shrink after a rejection:
        (new step, log of the error ratio to remember)."""
        if not np.isfinite(ratio):
            factor = 0.2
        elif accept:
            log_ratio = np.log(max(ratio, 1e-10))
            factor = 0.9 * np.exp((-0.7 * log_ratio + 0.4 * log_previous) / order)
            factor = min(max(factor, 0.2), 4.0)
            log_previous = max(log_ratio, log_min_previous)
        else:
            factor = max(0.9 * ratio ** (-1.0 / order), 0.2)
        return min(h * factor, max_step), log_previous

    @njit(**inline)
    def fill_lane(table, lane, i, mu, mu_long, mu_lat, kappa, lam, cos_steer, sin_steer):
        """Trajectory i's per-sample wheel parameters into one lane of the table (rows of the
        inputs: one per trajectory, or a single shared row)."""
        for w in range(4):
            table[_ROW_MU, w, lane] = mu[i if mu.shape[0] > 1 else 0, w]
            table[_ROW_MU_LONG, w, lane] = mu_long[i if mu_long.shape[0] > 1 else 0, w]
            table[_ROW_MU_LAT, w, lane] = mu_lat[i if mu_lat.shape[0] > 1 else 0, w]
            table[_ROW_KAPPA2, w, lane] = kappa[i if kappa.shape[0] > 1 else 0, w] ** 2
            table[_ROW_LAMBDA2, w, lane] = lam[i if lam.shape[0] > 1 else 0, w] ** 2
            table[_ROW_COS, w, lane] = cos_steer[i if cos_steer.shape[0] > 1 else 0, w]
            table[_ROW_SIN, w, lane] = sin_steer[i if sin_steer.shape[0] > 1 else 0, w]

    @njit(**inline)
    def new_table(a, b, static, tx, ty):
        """A wheel table whose lanes all hold the shared rows and a harmless placeholder
        tyre (idle lanes keep computing)."""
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
                if transfer:
                    table[_ROW_TX, w, lane] = tx[w]
                    table[_ROW_TY, w, lane] = ty[w]
        return table

    @njit(**opts)
    def run_phase(ids, ys, ts, hs, logs, steps, status, wheels, decel, mass, inertia, eps2,
                  rest_speed, rest_yaw, tol, max_steps, max_step, switch_speed, explicit_tol,
                  explicit):
        """Carry the trajectories ``ids`` through one phase, LANES at a time: the explicit
        pair while above ``switch_speed`` (``explicit``), else the Rosenbrock scheme to rest.
        Per-trajectory state, read and written: ys (n, 8), time ts, step hs, controller memory
        logs, step count steps, status (0 moving, 1 at rest, 2 out of steps)."""
        a, b, locked, mu, mu_long, mu_lat, kappa, lam, cos_steer, sin_steer, static, tx, \
            ty = wheels
        inv_rest_speed = 1.0 / rest_speed
        inv_rest_yaw = 1.0 / rest_yaw
        inv_tol = 1.0 / (explicit_tol if explicit else tol)
        order = _DP_ORDER if explicit else 3.0
        table = new_table(a, b, static, tx, ty)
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
                    cs0[0, lane] = math.cos(y[3, lane])
                    cs0[1, lane] = math.sin(y[3, lane])
                    inv_decel[lane] = 1.0 / decel[i if decel.shape[0] > 1 else 0]
                    fill_lane(table, lane, i, mu, mu_long, mu_lat, kappa, lam, cos_steer,
                              sin_steer)
                    active += 1
                    break
            if active == 0:
                break
            for lane in range(LANES):
                g0[lane] = rest_measure(y, lane, inv_rest_speed, inv_rest_yaw)
            if explicit:  # Dormand-Prince 5(4), first same as last
                first = 1
                for lane in range(LANES):
                    if known[lane] == 2:
                        for q in range(8):
                            stages[0, q, lane] = stages[6, q, lane]
                    elif known[lane] == 0:
                        first = 0  # a new trajectory: the first stage again for every lane
                for st in range(first, 7):
                    stage_point(point, y, h, dp_a[st, :st], stages, True)
                    stage_heading(point, y, cs0, cs)
                    derivative(point, cs, table, locked, eps2, mass, inertia, False,
                               stages[st], jmat, work, g)
                error_ratio(dp_e, stages, h, y, inv_decel, inv_tol, ratio)
                # the last stage point is the new solution
            else:  # Rosenbrock-W (ROS34PW2)
                for st in range(4):
                    stage_point(point, y, h, ros_a[st, :st], stages, True)
                    if st == 0:
                        derivative(point, cs0, table, locked, eps2, mass, inertia, True, f,
                                   jmat, work, g)
                        for lane in range(LANES):  # (I - h gamma J)^-1
                            hg = h[lane] * gamma
                            m0 = 1.0 - hg * jmat[0, lane]
                            m1 = -hg * jmat[1, lane]
                            m2 = -hg * jmat[2, lane]
                            m3 = -hg * jmat[3, lane]
                            m4 = 1.0 - hg * jmat[4, lane]
                            m5 = -hg * jmat[5, lane]
                            m6 = -hg * jmat[6, lane]
                            m7 = -hg * jmat[7, lane]
                            m8 = 1.0 - hg * jmat[8, lane]
                            c0 = m4 * m8 - m5 * m7
                            c1 = m5 * m6 - m3 * m8
                            c2 = m3 * m7 - m4 * m6
                            idet = 1.0 / (m0 * c0 + m1 * c1 + m2 * c2)
                            inv_m[0, lane] = c0 * idet
                            inv_m[1, lane] = (m2 * m7 - m1 * m8) * idet
                            inv_m[2, lane] = (m1 * m5 - m2 * m4) * idet
                            inv_m[3, lane] = c1 * idet
                            inv_m[4, lane] = (m0 * m8 - m2 * m6) * idet
                            inv_m[5, lane] = (m2 * m3 - m0 * m5) * idet
                            inv_m[6, lane] = c2 * idet
                            inv_m[7, lane] = (m1 * m6 - m0 * m7) * idet
                            inv_m[8, lane] = (m0 * m4 - m1 * m3) * idet
                    else:
                        stage_heading(point, y, cs0, cs)
                        derivative(point, cs, table, locked, eps2, mass, inertia, False, f,
                                   jmat, work, g)
                    stage_point(point, f, h, ros_c[st, :st], stages, False)  # right-hand side
                    for lane in range(LANES):
                        r0 = point[0, lane]
                        r1 = point[1, lane]
                        r2 = point[2, lane]
                        stages[st, 0, lane] = gamma * (inv_m[0, lane] * r0 + inv_m[1, lane] * r1
                                                       + inv_m[2, lane] * r2)
                        stages[st, 1, lane] = gamma * (inv_m[3, lane] * r0 + inv_m[4, lane] * r1
                                                       + inv_m[5, lane] * r2)
                        stages[st, 2, lane] = gamma * (inv_m[6, lane] * r0 + inv_m[7, lane] * r1
                                                       + inv_m[8, lane] * r2)
                    for q in range(3, 8):
                        for lane in range(LANES):
                            stages[st, q, lane] = gamma * point[q, lane]
                error_ratio(ros_e, stages, h, y, inv_decel, inv_tol, ratio)
                stage_point(point, y, h, ros_m, stages, True)  # the new solution
                stage_heading(point, y, cs0, cs)
            for lane in range(LANES):  # accept or reject, rest, next step size
                i = lane_id[lane]
                if i < 0:
                    continue
                accept = ratio[lane] <= 1.0
                n_steps[lane] += 1
                if explicit:
                    known[lane] = 2 if accept else 1
                if accept:  # (point and its heading's cos, sin: the new solution)
                    for q in range(8):
                        y[q, lane] = point[q, lane]
                    cs0[0, lane] = cs[0, lane]
                    cs0[1, lane] = cs[1, lane]
                    t[lane] += h[lane]
                    g1 = rest_measure(y, lane, inv_rest_speed, inv_rest_yaw)
                    if g1 <= 0.0:  # rest time by linear interpolation of the rest measure
                        theta = min(max(g0[lane] / max(g0[lane] - g1, 1e-300), 0.0), 1.0)
                        t[lane] += (theta - 1.0) * h[lane]
                        status[i] = 1
                h[lane], log_previous[lane] = next_step(h[lane], ratio[lane], accept,
                                                        log_previous[lane], order, max_step)

    @njit(cache=False, parallel=True)
    def kernel(y0, wheels, decel, mass, inertia, eps, rest_speed, rest_yaw, tol, max_steps,
               max_step, switch_speed, explicit_tol, n_chunks):
        """All trajectories y0 (n, 8) to rest: (final states, times, at rest). The batch is cut
        into n_chunks, run in parallel; each runs its explicit phase, then its Rosenbrock
        phase (a trajectory does not go back to the explicit pair)."""
        n = y0.shape[0]
        ys = y0.copy()
        ts = np.zeros(n)
        hs = np.full(n, min(0.02, max_step))
        logs = np.zeros(n)
        steps = np.zeros(n, dtype=np.int64)
        status = np.zeros(n, dtype=np.int64)
        for i in range(n):
            if max(np.sqrt(y0[i, 0] ** 2 + y0[i, 1] ** 2) / rest_speed,
                   abs(y0[i, 2]) / rest_yaw) <= 1.0:
                status[i] = 1
        eps2 = eps * eps
        for chunk in prange(n_chunks):
            ids = np.arange(chunk * n // n_chunks, (chunk + 1) * n // n_chunks)
            for explicit in (True, False):
                run_phase(ids, ys, ts, hs, logs, steps, status, wheels, decel, mass, inertia,
                          eps2, rest_speed, rest_yaw, tol, max_steps, max_step, switch_speed,
                          explicit_tol, explicit)
        return ys, ts, status == 1

    @njit(**opts)
    def derivative_at(point, heading, i, wheels, mass, inertia, eps, jac):
        """Test hook: ``derivative`` at stage points (8, LANES) whose headings turned from
        ``heading`` (LANES,) by series or library, every lane with trajectory i's wheels.
        Returns the state derivative (8, LANES) and the velocity Jacobian (9, LANES)."""
        a, b, locked, mu, mu_long, mu_lat, kappa, lam, cos_steer, sin_steer, static, tx, \
            ty = wheels
        table = new_table(a, b, static, tx, ty)
        for lane in range(LANES):
            fill_lane(table, lane, i, mu, mu_long, mu_lat, kappa, lam, cos_steer, sin_steer)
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
        derivative(point, cs, table, locked, eps * eps, mass, inertia, jac, k, jmat,
                   np.zeros((8, LANES)), np.zeros((7, 4, LANES)))
        return k, jmat

    return _CompiledKernel(run=kernel, derivative_at=derivative_at)


class _CompiledKernel(NamedTuple):
    run: object  # the batch kernel
    derivative_at: object  # the compiled right-hand side, for tests


_NUMBA_KERNELS: dict[bool, _CompiledKernel] = {}


def _compiled_kernel(transfer: bool) -> _CompiledKernel:
    """The compiled kernel with or without load transfer, built on first use."""
    if transfer not in _NUMBA_KERNELS:
        _NUMBA_KERNELS[transfer] = _make_numba_kernel(transfer)
    return _NUMBA_KERNELS[transfer]


def _wheel_inputs(model):
    """The compiled kernel's wheel inputs: a, b, locked, the per-sample (k, 4) mu, mu_l, mu_s,
    kappa, lambda, steer cosine and sine, static loads, load transfer dN/da_x, dN/da_y."""
    locked = np.zeros(4, dtype=np.bool_)
    locked[model.locked] = True
    return (model.a_full, model.b_full, locked, *model.full, model.static_load,
            model.transfer_x, model.transfer_y)


def _numba_runout(model, y0, rest_speed, rest_yaw_rate, tolerance, max_steps, max_step):
    y = np.ascontiguousarray(np.stack(y0, axis=1))
    n = y.shape[0]
    # a few chunks per thread balance the load; each chunk wants several lanes' worth of work,
    # but every thread gets one while there are trajectories for it
    threads = _numba.get_num_threads()
    n_chunks = max(1, min(n, max(threads, min(4 * threads, n // (4 * LANES)))))
    out, time, rest = _compiled_kernel(model.load_transfer).run(
        y, _wheel_inputs(model), model.decel, model.mass, model.inertia, model.eps,
        rest_speed, rest_yaw_rate, tolerance, int(max_steps), max_step, SWITCH_SPEED,
        tolerance * EXPLICIT_TOLERANCE_FACTOR, n_chunks)
    return out.T, time, rest

# --------------------------------------------------------------------------------------------
# Inverse helper: separation velocity from a measured rest pose

#: Normalised residual norm below which a rest pose counts as reached: sqrt of the 95 %
#: quantile of chi-square with 3 degrees of freedom (7.815).
REACH_THRESHOLD = math.sqrt(7.814727903251178)


#: Default rest-pose uncertainty: 0.1 m in x and y, 2 degrees in heading (assumption: a
#: typical scene-survey accuracy; pass the case's own values).
DEFAULT_REST_SD = (0.1, 0.1, math.radians(2.0))


def _wrap(angle):
    return (np.asarray(angle) + np.pi) % (2.0 * np.pi) - np.pi


def separation_velocity_from_rest(vehicle, start_pose, rest_pose, conditions, *,
                                  rest_sd=DEFAULT_REST_SD, speed_max=45.0,
                                  yaw_rate_max=8.0, n_candidates=3000, n_starts=4, seed=0,
                                  tolerance=None, distinct_speed=0.5,
                                  distinct_yaw_rate=0.3, max_nfev=60) -> InverseRunoutResult:
    """Separation velocity (V_x, V_y, r) whose run-out ends at ``rest_pose``.

    Least squares on the residual (rest_sim - rest_pose) / rest_sd (heading difference
    wrapped to (-pi, pi]), started from the best ``n_starts`` mutually distinct points of a
    seeded random scan of ``n_candidates`` separation states with speed <= ``speed_max`` and
    |r| <= ``yaw_rate_max``. Solutions are distinct if they differ by more than
    ``distinct_speed`` (m/s) in velocity or ``distinct_yaw_rate`` (rad/s) in yaw rate; the
    result is unique when only one distinct solution reaches the rest pose
    (``REACH_THRESHOLD``). ``reachable`` is False when no solution does, e.g. a rest pose
    too far away for the friction.
    """
    from scipy.optimize import least_squares

    start = np.asarray(start_pose, dtype=float)
    target = np.asarray(rest_pose, dtype=float)
    sd = np.asarray(rest_sd, dtype=float)
    if start.shape != (3,) or not np.all(np.isfinite(start)):
        raise ValueError(f"start_pose: must be 3 finite numbers (x, y, heading), got {start}")
    if target.shape != (3,) or not np.all(np.isfinite(target)):
        raise ValueError(f"rest_pose: must be 3 finite numbers (x, y, heading), got {target}")
    if sd.shape != (3,) or not np.all(np.isfinite(sd) & (sd > 0)):
        raise ValueError(f"rest_sd: must be 3 finite numbers > 0, got {sd}")
    if np.ndim(conditions.friction) == 1:
        raise ValueError("conditions.friction: the inverse takes one friction value (scalar or "
                         "per wheel (1, 4)), not one per sample")
    check_runout_inputs(vehicle, start, np.zeros(2), 0.0, conditions)

    def residuals(states):
        states = np.atleast_2d(states)
        n = states.shape[0]
        res = simulate_runout(vehicle, np.broadcast_to(start, (n, 3)), states[:, :2],
                              states[:, 2], conditions, tolerance=tolerance)
        out = np.empty((n, 3))
        out[:, :2] = (res.rest_pose[:, :2] - target[:2]) / sd[:2]
        out[:, 2] = _wrap(res.rest_pose[:, 2] - target[2]) / sd[2]
        return out, res.rest_pose

    rng = np.random.default_rng(seed)
    speed = speed_max * np.sqrt(rng.uniform(size=n_candidates))
    direction = rng.uniform(-np.pi, np.pi, size=n_candidates)
    cand = np.stack([speed * np.cos(direction), speed * np.sin(direction),
                     rng.uniform(-yaw_rate_max, yaw_rate_max, size=n_candidates)], axis=1)
    cand[0] = 0.0
    res0, _ = residuals(cand)
    cost0 = np.sum(res0**2, axis=1)
    starts = []
    for k in np.argsort(cost0):
        if not np.isfinite(cost0[k]):
            continue
        if all(not _same_solution(cand[k], s, distinct_speed, distinct_yaw_rate)
               for s in starts):
            starts.append(cand[k])
        if len(starts) >= n_starts:
            break

    lower = np.array([-speed_max, -speed_max, -yaw_rate_max])
    upper = -lower
    cache = {}
    steps = np.array([1e-3, 1e-3, 1e-3])

    def fun(x):
        key = x.tobytes()
        if key not in cache:
            cache.clear()
            cache[key] = residuals(x)[0][0]
        return cache[key]

    def jac(x):
        # forward differences, the three perturbed run-outs in one batch
        base = fun(x)
        pert = x + np.diag(steps)
        pert = np.where(pert > upper, x - np.diag(steps), pert)
        res, _ = residuals(pert)
        return ((res - base) / (pert - x).sum(axis=1)[:, None]).T

    solutions = []
    for x0 in starts:
        fit = least_squares(fun, np.clip(x0, lower, upper), jac=jac, bounds=(lower, upper),
                            x_scale=[5.0, 5.0, 1.0], xtol=1e-10, ftol=1e-10, gtol=1e-10,
                            max_nfev=max_nfev)
        solutions.append((float(np.linalg.norm(fit.fun)), fit.x, fit.fun))
        if len(solutions) >= 2 and min(sol[0] for sol in solutions) > REACH_THRESHOLD:
            break  # the two best scan points both fail: the rest pose is out of reach
    solutions.sort(key=lambda item: item[0])
    best_norm, best_x, best_res = solutions[0]
    good = [sol for sol in solutions if sol[0] <= REACH_THRESHOLD]
    distinct = []
    for sol in good:
        if all(not _same_solution(sol[1], d[1], distinct_speed, distinct_yaw_rate)
               for d in distinct):
            distinct.append(sol)
    alternatives = np.array([d[1] for d in distinct[1:]]).reshape(-1, 3)
    _, best_rest = residuals(best_x)
    return InverseRunoutResult(
        velocity=np.array(best_x[:2]), yaw_rate=float(best_x[2]), residual=np.array(best_res),
        unique=len(distinct) <= 1, alternatives=alternatives,
        reachable=bool(best_norm <= REACH_THRESHOLD), rest_pose=best_rest[0])


def _same_solution(x, y, distinct_speed, distinct_yaw_rate):
    return (math.hypot(x[0] - y[0], x[1] - y[1]) <= distinct_speed
            and abs(x[2] - y[2]) <= distinct_yaw_rate)
