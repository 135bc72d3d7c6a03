"""The compiled kernel's location of a rest crossing, lane by lane (docs/runout.md, "Rest").

The step that reaches rest is not taken. Trial steps of a fraction theta of its length (the
span) from its start locate the crossing on the rest clock (:func:`.control.rest_clock`): a
Newton step from the start's derivative, then secants through the trials, kept in the bracket
they leave, until the fraction moves by under ``REST_TIME_RESOLUTION``, at most
``REST_LOCATION_TRIES`` trials; unresolved, the bracket's upper end (the earliest trial at
rest, or the full step). The same iteration as :func:`.numpy_kernel.locate_rest`.

A lane's location state is ``crossing`` = (span, theta, theta_a, clock_a, theta_lo, theta_hi,
rest_y, tries), each (LANES,) but rest_y (8, LANES), the state at theta_hi; and ``locating``
(LANES,), whether a location is under way.
"""

from __future__ import annotations

import math

from numba import njit

from crashfit.physics.runout.control import (
    REST_LOCATION_TRIES,
    REST_TIME_RESOLUTION,
    first_rest_fraction,
    next_rest_fraction,
    rest_clock,
    rest_clock_rate,
)
from crashfit.physics.runout.inlining import INLINE
from crashfit.physics.runout.lanes import BODY_CLOCK_REST, BODY_EPS, BODY_REST_SPEED


@njit(**INLINE)
def begin_rest_location(lane, g0, g1, measure_rate, point, body, h, t, crossing, locating):
    """A step of lane ``lane`` from rest measure g0 (rate ``measure_rate``) to g1 <= 0 at
    ``point``: start locating its crossing (True, the lane's step set to the first trial), or,
    for a step within the resolution, advance the lane's time to the crossing by the rest
    measure's linear interpolation less the full step (False; the caller takes the step)."""
    span, theta, theta_a, clock_a, theta_lo, theta_hi, rest_y, tries = crossing
    rest_speed = body[BODY_REST_SPEED, lane]
    eps = body[BODY_EPS, lane]
    linear = min(max(g0 / max(g0 - g1, 1e-300), 0.0), 1.0)
    if h[lane] > REST_TIME_RESOLUTION:  # locate the crossing by trial steps
        clock0 = rest_clock(g0, rest_speed, eps)
        theta[lane] = first_rest_fraction(
            clock0, rest_clock_rate(g0, measure_rate, rest_speed, eps),
            body[BODY_CLOCK_REST, lane], h[lane], linear)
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
        return True
    t[lane] += (linear - 1.0) * h[lane]  # a step within the resolution
    return False


@njit(**INLINE)
def rest_trial(lane, g1, point, cs, y, cs0, t, h, body, crossing, locating):
    """Lane ``lane``'s trial step towards the rest crossing has reached ``point`` (rest
    measure g1, heading cosine and sine ``cs``): narrow the bracket and set the next trial;
    once resolved (or out of trials) put the rest state into y, cs0 and its time into t, and
    return True."""
    span, theta, theta_a, clock_a, theta_lo, theta_hi, rest_y, tries = crossing
    clock = rest_clock(g1, body[BODY_REST_SPEED, lane], body[BODY_EPS, lane])
    if g1 <= 0.0:
        theta_hi[lane] = theta[lane]
        for q in range(8):
            rest_y[q, lane] = point[q, lane]
    else:
        theta_lo[lane] = theta[lane]
    following = next_rest_fraction(theta_a[lane], clock_a[lane], theta[lane], clock,
                                   body[BODY_CLOCK_REST, lane], theta_lo[lane], theta_hi[lane])
    tries[lane] += 1
    if abs(following - theta[lane]) * span[lane] <= REST_TIME_RESOLUTION:
        for q in range(8):  # resolved: the next fraction, the last trial's state
            y[q, lane] = point[q, lane]
        cs0[0, lane] = cs[0, lane]
        cs0[1, lane] = cs[1, lane]
        t[lane] += following * span[lane]
        h[lane] = span[lane]
        locating[lane] = False
        return True
    if tries[lane] >= REST_LOCATION_TRIES:
        for q in range(8):  # not resolved: the earliest trial at rest
            y[q, lane] = rest_y[q, lane]
        cs0[0, lane] = math.cos(y[3, lane])
        cs0[1, lane] = math.sin(y[3, lane])
        t[lane] += theta_hi[lane] * span[lane]
        h[lane] = span[lane]
        locating[lane] = False
        return True
    theta_a[lane] = theta[lane]
    clock_a[lane] = clock
    theta[lane] = following
    h[lane] = following * span[lane]
    return False
