"""Tyre contact forces for the run-out model: regularised Coulomb friction and saturating slip.

This is the one statement of the tyre law. Its functions are plain arithmetic: numpy runs them
on arrays of any shape, and the compiled run-out kernel inlines them on scalars. Velocities and
forces are in the vehicle body frame (x forward, y left); the wheel frame is the body frame
turned by the steer angle (counter-clockwise positive).

Force laws, with ``eps`` the slip-speed regularisation width (m/s):

* locked (sliding) wheel, isotropic Coulomb friction opposite to the contact-patch slip
  velocity w = (w_x, w_y):  F = -mu N w / sqrt(|w|^2 + eps^2)
* rolling or braked wheel, in its own frame (longitudinal l, lateral s):
    F_l = -mu_l N v_l / sqrt(v_l^2 + lambda^2 v_s^2 + eps^2),  lambda = mu_l N / C
          (rolling resistance + brake fraction)
    F_s = -mu_s N v_s / sqrt(v_s^2 + kappa^2 v_l^2 + eps^2),   kappa = mu_s N / C
  where C is the cornering stiffness (N/rad). For small slip at speed this is
  F_s = -C v_s / |v_l| = -C tan(alpha), it saturates at mu_s N on the friction circle, and at
  v_l -> 0 it becomes the same regularised Coulomb law as a sliding wheel. The longitudinal
  law mirrors it about a slip angle of 90 degrees: a wheel sliding sideways (v_l -> 0) builds
  its rolling or brake force with the same tread stiffness C (assumption: isotropic tread, as
  in the brush model with equal stiffness both ways), so the force reverses over
  |90 deg - alpha| < lambda rad instead of within the width eps of the slip speed.
  The friction circle splits mu between the two directions: mu_l = min(f_r + beta mu, mu),
  mu_s = sqrt(mu^2 - mu_l^2), with f_r the rolling-resistance coefficient and beta the brake
  fraction. The side force has what the longitudinal force leaves of the circle: with
  g_l = |F_l| / (mu_l N) = |v_l| / sqrt(v_l^2 + lambda^2 v_s^2 + eps^2), its limit is
    mu_s' N = sqrt(mu^2 - (g_l mu_l)^2) N   (kappa' = mu_s' N / C in the law above),
  which is mu_s N for a wheel rolling forward with its brake force developed (g_l -> 1) and
  the full mu N for a wheel sliding sideways (v_l -> 0), as a braked or rolling tyre sliding
  sideways develops (assumption: the same isotropic tread as above). |F| <= mu N throughout.

The ``limit`` arguments are mu N (N) for forces in newtons, or mu for forces per newton of
load, which is how the run-out kernels use them (every law is linear in N at fixed slip, and
kappa, lambda are load-independent when C scales with N). Each law returns the force, the
power it dissipates, -F . w >= 0, and with ``jacobian`` its derivatives with respect to the
slip velocity (zeros otherwise).
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "locked_force",
    "rolling_force",
    "rolling_wheel_force",
    "to_wheel_frame",
    "to_body_frame",
    "friction_circle_split",
    "CORNERING_COEFFICIENT_PER_RAD",
]

#: Cornering stiffness per unit tyre load (1/rad). Radial passenger tyres: about 15 % of the
#: load per degree of slip (range 11-19 %), Gillespie, *Fundamentals of Vehicle Dynamics*
#: (SAE 1992) pp. 347-355, as quoted by McHenry Software's SMAC notes. 0.15/deg = 8.59/rad.
CORNERING_COEFFICIENT_PER_RAD = 0.15 * 180.0 / np.pi


def friction_circle_split(friction, brake_fraction, rolling_resistance):
    """Longitudinal and lateral friction coefficients (mu_l, mu_s) of a rolling/braked wheel.

    mu_l = min(f_r + beta mu, mu) and mu_s = sqrt(mu^2 - mu_l^2) (Kamm friction circle).
    """
    friction = np.asarray(friction, dtype=float)
    mu_long = np.minimum(rolling_resistance + brake_fraction * friction, friction)
    mu_lat = np.sqrt(np.maximum(friction**2 - mu_long**2, 0.0))
    return mu_long, mu_lat


def locked_force(slip_x, slip_y, limit, eps2, jacobian=False):
    """Sliding wheel: (F_x, F_y, power, dF_x/dw_x, dF_x/dw_y, dF_y/dw_x, dF_y/dw_y).

    F = -limit w / sqrt(|w|^2 + eps^2) for slip velocity w = (slip_x, slip_y); ``eps2`` is
    eps^2. The magnitude stays below ``limit``.
    """
    d2 = slip_x * slip_x + slip_y * slip_y + eps2
    gain = limit / np.sqrt(d2)
    force_x = -gain * slip_x
    force_y = -gain * slip_y
    power = gain * (d2 - eps2)
    if jacobian:
        q = gain / d2
        cross = q * slip_x * slip_y
        return (force_x, force_y, power, q * slip_x * slip_x - gain, cross, cross,
                q * slip_y * slip_y - gain)
    return force_x, force_y, power, 0.0, 0.0, 0.0, 0.0


def rolling_force(v_long, v_lat, limit_long, limit_lat, kappa2, lambda2, eps2, jacobian=False):
    """Rolling/braked wheel in its own frame: (F_l, F_s, power, dF_l/dv_l, dF_l/dv_s,
    dF_s/dv_l, dF_s/dv_s).

    ``limit_long`` = mu_l N, ``limit_lat`` = mu_s N (mu_l^2 + mu_s^2 = mu^2);
    ``kappa2`` = (mu_s N / C)^2, ``lambda2`` = (mu_l N / C)^2 and ``eps2`` = eps^2. The side
    force's limit is what the developed longitudinal force leaves of the friction circle
    (module docstring): A = (mu_s' N)^2 = (mu_s N)^2 + (mu_l N)^2 (lambda^2 v_s^2 + eps^2) / d_l^2
    with d_l^2 = v_l^2 + lambda^2 v_s^2 + eps^2, and kappa'^2 = A (N / C)^2.
    """
    vl2 = v_long * v_long
    vs2 = v_lat * v_lat
    ll2 = limit_long * limit_long
    lat2 = limit_lat * limit_lat
    rest2 = lambda2 * vs2 + eps2
    dl2 = vl2 + rest2
    # with A = (mu_s' N)^2 = lat2 + ll2 rest2 / dl2, ds2 = v_s^2 + eps^2 + (N / C)^2 A v_l^2
    # and (N / C)^2 = (kappa^2 + lambda^2) / (mu N)^2: gain_long = limit_long / sqrt(dl2) and
    # gain_lat = sqrt(A / ds2) = sqrt(a_dl mu2 / d_dl), free of 1 / dl2, a_dl = A dl2 and
    # d_dl = mu2 ds2 dl2; both from one square root of dl2 and one division
    mu2 = ll2 + lat2
    a_dl = lat2 * dl2 + ll2 * rest2
    d_dl = (mu2 * (vs2 + eps2)) * dl2 + (kappa2 + lambda2) * a_dl * vl2
    root_dl = np.sqrt(dl2)
    inv = 1.0 / (root_dl * d_dl)
    gain_long = limit_long * d_dl * inv
    gain_lat = np.sqrt(a_dl * mu2 * root_dl * inv)
    force_long = -gain_long * v_long
    force_lat = -gain_lat * v_lat
    power = gain_long * vl2 + gain_lat * vs2
    if jacobian:
        per_limit2 = (kappa2 + lambda2) / mu2  # (N / C)^2
        left2 = a_dl / dl2
        left = np.sqrt(left2)
        ds2 = vs2 + per_limit2 * left2 * vl2 + eps2
        # dA/dv_l and dA/dv_s, then dF_s/dv = -(v_s / sqrt(ds2)) (A' / (2 sqrt A)
        # - sqrt(A) ds2' / (2 ds2)) - [v = v_s] sqrt(A) / sqrt(ds2)
        q = 2.0 * ll2 / (dl2 * dl2)
        da_l = -q * rest2 * v_long
        da_s = q * lambda2 * vl2 * v_lat
        dd_l = per_limit2 * (da_l * vl2 + 2.0 * left2 * v_long)
        dd_s = 2.0 * v_lat + per_limit2 * vl2 * da_s
        root = np.sqrt(ds2)
        scale = v_lat / root
        half = 0.5 / left
        return (force_long, force_lat, power,
                -gain_long * rest2 / dl2,
                gain_long * v_long * lambda2 * v_lat / dl2,
                -scale * (da_l * half - 0.5 * left * dd_l / ds2),
                -scale * (da_s * half - 0.5 * left * dd_s / ds2) - left / root)
    return force_long, force_lat, power, 0.0, 0.0, 0.0, 0.0


def to_wheel_frame(x, y, cos_steer, sin_steer):
    """A body-frame vector (x, y) in the frame of a wheel steered by the angle given."""
    return cos_steer * x + sin_steer * y, cos_steer * y - sin_steer * x


def to_body_frame(long, lat, cos_steer, sin_steer):
    """A wheel-frame vector (long, lat) in the body frame."""
    return cos_steer * long - sin_steer * lat, sin_steer * long + cos_steer * lat


def rolling_wheel_force(slip_x, slip_y, cos_steer, sin_steer, limit_long, limit_lat, kappa2,
                        lambda2, eps2, jacobian=False):
    """:func:`rolling_force` of a steered wheel, in body-frame terms: slip velocity, force and
    Jacobian (R J R^T, R the steer rotation) in the body frame."""
    v_long, v_lat = to_wheel_frame(slip_x, slip_y, cos_steer, sin_steer)
    fl, fs, power, jll, jls, jsl, jss = rolling_force(v_long, v_lat, limit_long, limit_lat,
                                                      kappa2, lambda2, eps2, jacobian)
    force_x, force_y = to_body_frame(fl, fs, cos_steer, sin_steer)
    if jacobian:
        cc = cos_steer * cos_steer
        ss = sin_steer * sin_steer
        cs = cos_steer * sin_steer
        return (force_x, force_y, power,
                cc * jll - cs * (jsl + jls) + ss * jss,
                cs * (jll - jss) + cc * jls - ss * jsl,
                cs * (jll - jss) + cc * jsl - ss * jls,
                ss * jll + cs * (jsl + jls) + cc * jss)
    return force_x, force_y, power, 0.0, 0.0, 0.0, 0.0
