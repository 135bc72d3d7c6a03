"""Error norm and rest test of both kernels, as plain arithmetic (arrays or inlined scalars).

A local error counts by what it would do to the rest position: a position error as it is, a
heading error times the distance still to run (rolling tyres steer the car where it points), a
velocity error times the time still to run, and a yaw-rate error times a quarter second of that
distance (about the time the yaw mode takes to settle). Distance and time still to run are
those of a straight slide at the trajectory's deceleration scale (sum over locked wheels of
mu N and over the others of mu_l N, divided by the mass), at least 1 m and 0.25 s.
"""

from __future__ import annotations

import numpy as np

#: Floor of the error norm's deceleration scale (m/s^2).
MIN_DECELERATION = 0.1
#: The compiled kernel's explicit steps that start with every free-rolling wheel within its
#: cornering range (|tan alpha| < kappa, the side force below saturation) run at this multiple
#: of their tolerance: there the error estimate is that of the lateral velocity, a mode the
#: cornering stiffness damps within tens of milliseconds, and at 10 and 30 times the
#: tolerance the rest poses of the convergence study and of the RICSAC rest posteriors did not
#: move (docs/runout.md, "Where the explicit steps go").
CORNERING_TOLERANCE_SCALE = 10.0


def larger(a, b):
    """The elementwise larger of a and b: ``np.maximum`` on arrays; the compiled kernel
    inlines the scalar ``max(a, b)`` in its place."""
    return np.maximum(a, b)


def smaller(a, b):
    """The elementwise smaller of a and b (``np.minimum``; the scalar ``min`` when compiled)."""
    return np.minimum(a, b)


def choose(condition, a, b):
    """a where ``condition``, else b (``np.where``; the scalar conditional when compiled)."""
    return np.where(condition, a, b)


#: The rest time is located to this resolution (s) within the step that reaches rest.
REST_TIME_RESOLUTION = 1e-5
#: Largest number of trial steps that locate one rest crossing.
REST_LOCATION_TRIES = 8


def error_norm(e_vx, e_vy, e_yaw_rate, e_heading, e_x, e_y, speed, inv_decel):
    """A local error (components of V_x, V_y, r, heading, x, y) in rest-position terms (m),
    at CG speed ``speed`` and deceleration scale 1 / ``inv_decel``."""
    duration = speed * inv_decel
    distance = larger(0.5 * speed * duration, 1.0)
    duration = larger(duration, 0.25)
    position = np.sqrt(e_x * e_x + e_y * e_y)
    velocity = np.sqrt(e_vx * e_vx + e_vy * e_vy)
    return larger(larger(position, distance * np.abs(e_heading)),
                  larger(duration * velocity, 0.25 * distance * np.abs(e_yaw_rate)))


def rest_measure(vx, vy, yaw_rate, inv_rest_speed, inv_rest_yaw_rate):
    """At or below zero at rest: the larger of |V| / rest_speed and |r| / rest_yaw_rate,
    less 1. A vehicle is at rest once both are below their thresholds."""
    return larger(np.sqrt(vx * vx + vy * vy) * inv_rest_speed,
                  np.abs(yaw_rate) * inv_rest_yaw_rate) - 1.0


def rest_measure_rate(vx, vy, yaw_rate, dvx, dvy, dyaw_rate, inv_rest_speed,
                      inv_rest_yaw_rate):
    """Time derivative of the rest measure (of its larger term), from the state's velocity
    derivatives (dV_x, dV_y, dr)."""
    speed = np.sqrt(vx * vx + vy * vy)
    by_speed = speed * inv_rest_speed >= np.abs(yaw_rate) * inv_rest_yaw_rate
    speed_rate = (vx * dvx + vy * dvy) / larger(speed, 1e-300) * inv_rest_speed
    return choose(by_speed, speed_rate, np.sign(yaw_rate) * dyaw_rate * inv_rest_yaw_rate)


def rest_clock(measure, rest_speed, eps):
    """The rest clock of a state whose rest measure is ``measure``: with s = (measure + 1)
    rest_speed, Phi(s) = sqrt(s^2 + eps^2) - eps ln((eps + sqrt(s^2 + eps^2)) / s).

    Under the regularised Coulomb law of a sliding contact, ds/dt = -a s / sqrt(s^2 + eps^2),
    dPhi/dt = -a: Phi falls linearly in time both in the Coulomb regime (s >> eps, where
    Phi ~ s) and in the exponential one near rest (s << eps, Phi ~ eps ln s). A straight skid
    reaches rest at t = (Phi(v_0) - Phi(rest_speed)) / (mu g) exactly."""
    s = larger((measure + 1.0) * rest_speed, 1e-300)
    root = np.sqrt(s * s + eps * eps)
    return root - eps * np.log((eps + root) / s)


def rest_clock_rate(measure, measure_rate, rest_speed, eps):
    """dPhi/dt = sqrt(s^2 + eps^2) / s ds/dt (:func:`rest_clock`)."""
    s = larger((measure + 1.0) * rest_speed, 1e-300)
    return np.sqrt(s * s + eps * eps) / s * measure_rate * rest_speed


def rest_step_limit(measure, clock_rate, rest_speed, eps):
    """The largest step towards rest from a state with rest measure ``measure`` and rest clock
    rate ``clock_rate``: half the time still to rest on the rest clock, and at least the
    exponential regime's time constant eps / a (a = -dPhi/dt, the deceleration under the
    sliding law); unbounded while the measure does not fall. A step that ran from the Coulomb
    regime deep into the exponential one would misplace the rest time by milliseconds, though
    not the rest pose (docs/runout.md, "Rest")."""
    decel = -clock_rate
    left = rest_clock(measure, rest_speed, eps) - rest_clock(0.0, rest_speed, eps)
    return choose(decel > 0.0, larger(0.5 * left, eps) / larger(decel, 1e-300), np.inf)


def first_rest_fraction(clock0, clock_rate0, clock_rest, span, linear):
    """The first guess of the fraction of a step of length ``span`` at which the rest clock
    reaches ``clock_rest``: a Newton step from the step's start (clock ``clock0``, rate
    ``clock_rate0``), exact under the sliding law; ``linear`` (the rest measure's linear
    interpolation) where that is not within (0, 1)."""
    newton = (clock_rest - clock0) / (clock_rate0 * span)
    usable = (newton > 0.0) & (newton < 1.0)
    return choose(usable, newton, linear)


def next_rest_fraction(theta_a, clock_a, theta_b, clock_b, clock_rest, lo, hi):
    """The next trial fraction of the step: the secant through the last two trials (theta_a,
    clock_a) and (theta_b, clock_b) to ``clock_rest``, or the midpoint of the bracket (lo, hi)
    (the trials short of rest and at rest nearest the crossing) where the secant leaves it."""
    secant = theta_b + (clock_rest - clock_b) * (theta_b - theta_a) / (clock_b - clock_a)
    inside = (secant > lo) & (secant < hi)
    return choose(inside, secant, 0.5 * (lo + hi))
