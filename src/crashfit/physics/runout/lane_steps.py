"""The compiled kernel's step arithmetic over the lanes: stage points and their headings, the
error ratio, and the step-size control.

Each lane loop has a number of terms fixed at compile time (written out for each number of
stages), so that it compiles to SIMD code: a sum kept in an array, term by term, did not.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from crashfit.physics.runout.control import error_norm
from crashfit.physics.runout.dynamics import SERIES_TURN_LIMIT, turn_by_series
from crashfit.physics.runout.inlining import INLINE
from crashfit.physics.runout.model import LANES

_LOG_MIN_PREVIOUS = math.log(1e-4)


@njit(**INLINE)
def stage_heading(point, y, cs0, cs):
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


@njit(**INLINE)
def stage_point(point, y, h, weights, stages, scale_by_h, rows):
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


@njit(**INLINE)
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


@njit(**INLINE)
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


@njit(**INLINE)
def error_ratio(weights, stages, h, y, inv_decel, inv_tol, out):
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


@njit(**INLINE)
def next_step(h, ratio, accept, log_previous, order, max_step):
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
