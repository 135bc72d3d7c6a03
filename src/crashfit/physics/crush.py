"""CRASH3 / Campbell crush energy and stiffness, pure and vectorized over samples.

Conventions (see ``docs/crush.md``):

* Energy absorbed per unit crush width is ``A C + B C^2 / 2 + G`` with ``G = A^2 / (2 B)``
  (Campbell's linear force-crush model as used by CRASH3). ``G`` is **included**: a profile of
  zero crush absorbs ``L G``, the threshold energy of the no-damage speed.
* The crush depths ``C_1..C_n`` are linearly interpolated between stations, evenly spaced over
  the crush width ``L`` unless ``stations`` says otherwise, and integrated exactly.
* The PDOF correction multiplies the whole energy by ``1 + tan^2(alpha)``, where alpha is the
  angle between the PDOF and the normal to the damaged surface. By default alpha is capped at
  +/-45 deg (factor <= 2); ``cap_pdof=False`` lifts the cap (then |alpha| < 90 deg).
* The damage centroid is the centroid of the crush area (the region between the undeformed
  and the crushed surface). ``centroid_offset`` is measured along the crush width from its
  midpoint, positive toward the ``C_n`` end; ``centroid_depth`` is measured inward from the
  undeformed surface.

Shapes: ``depths`` is ``(..., n)``; ``width``, ``stiffness_a``, ``stiffness_b`` and ``pdof``
broadcast against the leading shape ``(...)``. ``stations`` is ``(n,)``. Everything is SI:
m, kg, m/s, N/m (A), N/m^2 (B), J, rad.

Functions ending in ``_kernel`` do no checks (hot path). The others check their inputs once and
raise ``ValueError`` naming the argument.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = [
    "CrushEnergy",
    "CrushMoments",
    "PDOF_CAP",
    "crush_moments",
    "crush_energy",
    "crush_energy_kernel",
    "crush_energy_moments_under_depth_error",
    "energy_from_moments",
    "energy_scale_slope_from_moments",
    "pdof_factor",
    "threshold_energy",
    "equivalent_barrier_speed",
    "stiffness_from_campbell",
    "campbell_from_stiffness",
    "campbell_b1_from_barrier_test",
    "stiffness_prior_from_barrier_test",
    "stiffness_log_jacobian",
]

#: cap on the PDOF angle alpha used in the 1 + tan^2(alpha) factor (rad): 45 deg, factor 2
PDOF_CAP = np.pi / 4.0


class CrushMoments(NamedTuple):
    """Geometric integrals of a crush profile over its width (all arrays of the leading shape).

    With ``C(x)`` the interpolated crush and ``x`` measured from the midpoint of the width:
    ``area = int C dx``, ``half_square = int C^2 / 2 dx``, ``first_moment = int x C dx``.
    """

    width: np.ndarray  #: L (m)
    area: np.ndarray  #: int C dx (m^2)
    half_square: np.ndarray  #: int C^2/2 dx (m^3)
    first_moment: np.ndarray  #: int x C dx about the midpoint, x positive toward C_n (m^3)


class CrushEnergy(NamedTuple):
    """CRASH3 crush energy and damage centroid (arrays of the leading shape)."""

    energy: np.ndarray  #: absorbed energy (J), including L G and the PDOF factor
    centroid_offset: np.ndarray  #: from the midpoint of the crush width, + toward C_n (m)
    centroid_depth: np.ndarray  #: depth of the crush-area centroid below the surface (m)


def _fractions(stations, n: int) -> np.ndarray:
    """Station positions as fractions of the width, from 0 (C_1) to 1 (C_n)."""
    if stations is None:
        return np.linspace(0.0, 1.0, n)
    stations = np.asarray(stations, dtype=float)
    return (stations - stations[0]) / (stations[-1] - stations[0])


def crush_moments(depths, width, stations=None) -> CrushMoments:
    """Exact integrals of the piecewise-linear crush profile (unchecked, vectorized).

    ``stations`` gives the positions of the n measurements in any consistent unit; only their
    relative spacing is used, the first at the C_1 end and the last at the C_n end of ``width``.
    """
    depths = np.asarray(depths, dtype=float)
    width = np.asarray(width, dtype=float)
    fractions = _fractions(stations, depths.shape[-1])
    c0 = depths[..., :-1]
    c1 = depths[..., 1:]
    span = np.diff(fractions)  # (n-1,) segment lengths as fractions of L
    start = fractions[:-1] - 0.5  # segment starts, from the midpoint, as fractions of L
    area_unit = np.sum(span * (c0 + c1), axis=-1) * 0.5
    half_square_unit = np.sum(span * (c0 * c0 + c0 * c1 + c1 * c1), axis=-1) / 6.0
    # int over a segment of (x0 + s) C(s) ds = x0 h (c0 + c1)/2 + h^2 (c0 + 2 c1)/6
    moment_unit = np.sum(start * span * (c0 + c1) * 0.5 + span * span * (c0 + 2.0 * c1) / 6.0,
                         axis=-1)
    return CrushMoments(
        width=width * np.ones_like(area_unit),
        area=width * area_unit,
        half_square=width * half_square_unit,
        first_moment=width * width * moment_unit,
    )


def threshold_energy(width, stiffness_a, stiffness_b):
    """``L G = L A^2 / (2 B)``: the energy of a zero-crush profile (the no-damage threshold)."""
    return width * stiffness_a * stiffness_a / (2.0 * stiffness_b)


def pdof_factor(pdof, cap_pdof: bool = True):
    """CRASH3 PDOF correction ``1 + tan^2(alpha)``; alpha (rad) capped at +/-45 deg by default.

    The factor is even in alpha and grows monotonically with |alpha| up to the cap, where it is 2.
    """
    alpha = np.abs(np.asarray(pdof, dtype=float))
    if cap_pdof:
        alpha = np.minimum(alpha, PDOF_CAP)
    tangent = np.tan(alpha)
    return 1.0 + tangent * tangent


def energy_from_moments(moments: CrushMoments, stiffness_a, stiffness_b, factor=1.0):
    """``factor * (A area + B half_square + G L)``: energy from precomputed profile integrals.

    Use this in the hot path when the profile is fixed and only the stiffness is sampled.
    """
    g = stiffness_a * stiffness_a / (2.0 * stiffness_b)
    return factor * (stiffness_a * moments.area + stiffness_b * moments.half_square
                     + g * moments.width)


def energy_scale_slope_from_moments(moments: CrushMoments, stiffness_a, stiffness_b,
                                    factor=1.0):
    """``factor * (A area + 2 B half_square)``: the derivative ``dE / d log k`` of the CRASH3
    energy when every depth is scaled by one factor k (at k = 1).

    Area is linear and half_square quadratic in the depths, and ``G L`` does not depend on
    them, so ``E(k) = f (A k area + B k^2 half_square + G L)``; divided by the energy it gives
    ``d log E / d log k``, which lies in [0, 2] for A, B >= 0 (0 for an uncrushed profile).
    """
    return factor * (stiffness_a * moments.area + 2.0 * stiffness_b * moments.half_square)


def _depth_weights(depths: np.ndarray, width, stations=None):
    """Gradient ``g`` (..., n) of int C dx and Hessian ``H`` (n, n) / L of int C^2/2 dx in C_k.

    Both integrals are exact for the piecewise-linear profile, so ``int C dx = g . C`` and
    ``int C^2/2 dx = C^T H C / 2`` hold exactly (``H`` scaled by ``width``).
    """
    n = depths.shape[-1]
    span = np.diff(_fractions(stations, n))  # (n-1,)
    area = np.zeros(n)
    area[:-1] += 0.5 * span
    area[1:] += 0.5 * span
    hessian = np.zeros((n, n))
    index = np.arange(n - 1)
    hessian[index, index] += span / 3.0
    hessian[index + 1, index + 1] += span / 3.0
    hessian[index, index + 1] += span / 6.0
    hessian[index + 1, index] += span / 6.0
    return area, hessian


def crush_energy_moments_under_depth_error(depths, width, stiffness_a, stiffness_b, depth_sd,
                                           stations=None, factor=1.0):
    """Mean and variance (J, J^2) of the CRASH3 energy when each measured depth C_k is off by an
    independent N(0, depth_sd^2) error (vectorized over stiffness and factor samples).

    The energy ``f (A int C dx + B int C^2/2 dx + G L)`` is quadratic in the depths, so for
    Gaussian errors both moments are exact: with ``a`` the gradient of ``int C dx`` and ``H``
    the Hessian of ``int C^2/2 dx`` (both constant), ``E[E] = E(C) + f B s^2 tr(H) / 2`` and
    ``Var E = f^2 (s^2 |A a + B H C|^2 + B^2 s^4 tr(H^2) / 2)``. Depths are the profile's
    (n,), unchecked; a depth error does not change ``G L``.
    """
    depths = np.asarray(depths, dtype=float)
    width = float(width)
    stiffness_a = np.asarray(stiffness_a, dtype=float)
    stiffness_b = np.asarray(stiffness_b, dtype=float)
    variance_unit = float(depth_sd) ** 2
    area, hessian = _depth_weights(depths, width, stations)
    area, hessian = width * area, width * hessian
    slope = hessian @ depths  # gradient of int C^2/2 dx
    # |A a + B H C|^2 = A^2 a.a + 2 A B a.HC + B^2 |HC|^2, vectorized over (A, B)
    linear = (stiffness_a * stiffness_a * (area @ area) + 2.0 * stiffness_a * stiffness_b
              * (area @ slope) + stiffness_b * stiffness_b * (slope @ slope))
    quadratic = 0.5 * stiffness_b * stiffness_b * np.trace(hessian @ hessian) * variance_unit
    factor = np.asarray(factor, dtype=float)
    moments = crush_moments(depths, width, stations)
    energy = energy_from_moments(moments, stiffness_a, stiffness_b, factor)
    mean = energy + factor * 0.5 * stiffness_b * variance_unit * np.trace(hessian)
    variance = factor * factor * variance_unit * (linear + quadratic)
    return mean, variance


#: Smallest crush area (m^2) whose centroid ratios are computed: the smallest normal double.
#: Below it the moments are subnormal and their ratio has lost its digits (a profile of depth
#: 2e-313 m gave an offset of 4e-11 m); such a profile is treated as uncrushed.
_SMALLEST_AREA = float(np.finfo(float).tiny)


def _centroid(moments: CrushMoments):
    has_area = moments.area >= _SMALLEST_AREA
    safe = np.where(has_area, moments.area, 1.0)
    offset = np.where(has_area, moments.first_moment / safe, 0.0)
    depth = np.where(has_area, moments.half_square / safe, 0.0)
    return offset, depth


def crush_energy_kernel(depths, width, stiffness_a, stiffness_b, stations=None, pdof=None,
                        cap_pdof: bool = True) -> CrushEnergy:
    """Unchecked :func:`crush_energy` for the hot path (same arguments and result)."""
    moments = crush_moments(depths, width, stations)
    factor = 1.0 if pdof is None else pdof_factor(pdof, cap_pdof)
    energy = energy_from_moments(moments, np.asarray(stiffness_a, dtype=float),
                                 np.asarray(stiffness_b, dtype=float), factor)
    offset, depth = _centroid(moments)
    energy, offset, depth = np.broadcast_arrays(energy, offset, depth)
    return CrushEnergy(energy=energy, centroid_offset=offset, centroid_depth=depth)


def crush_energy(depths, width, stiffness_a, stiffness_b, stations=None, pdof=None,
                 cap_pdof: bool = True) -> CrushEnergy:
    """CRASH3 crush energy (J) and damage centroid of a crush profile, with checked inputs.

    ``depths`` (..., n >= 2) are the crush depths C_1..C_n (m, >= 0) over the crush width L
    (``width``, m); ``stiffness_a`` A (N/m) and ``stiffness_b`` B (N/m^2) are Campbell/CRASH3
    stiffness coefficients; ``stations`` (n,) optional, strictly increasing positions of the
    measurements (relative spacing only); ``pdof`` is alpha (rad), the angle between the PDOF
    and the normal to the damaged surface, for the ``1 + tan^2(alpha)`` factor, capped at 45 deg
    unless ``cap_pdof`` is False. Energy per unit width ``A C + B C^2/2 + A^2/(2B)`` (CRASH3,
    G included).
    """
    depths_array = np.asarray(depths, dtype=float)
    if depths_array.ndim == 0 or depths_array.shape[-1] < 2:
        raise ValueError(f"depths: need at least 2 crush depths on the last axis, got shape "
                         f"{depths_array.shape}")
    _check(np.isfinite(depths_array) & (depths_array >= 0), "depths",
           "must be finite and >= 0 m", depths_array)
    for name, value in (("width", width), ("stiffness_a", stiffness_a),
                        ("stiffness_b", stiffness_b)):
        value = np.asarray(value, dtype=float)
        _check(np.isfinite(value) & (value > 0), name, "must be finite and > 0", value)
    if stations is not None:
        stations = np.asarray(stations, dtype=float)
        if stations.shape != (depths_array.shape[-1],):
            raise ValueError(f"stations: need one position per depth, shape "
                             f"({depths_array.shape[-1]},), got {stations.shape}")
        _check(np.isfinite(stations), "stations", "must be finite", stations)
        if not np.all(np.diff(stations) > 0):
            raise ValueError(f"stations: must be strictly increasing, got {stations.tolist()}")
    if pdof is not None:
        pdof = np.asarray(pdof, dtype=float)
        _check(np.isfinite(pdof), "pdof", "must be finite (rad)", pdof)
        if not cap_pdof:
            _check(np.abs(pdof) < np.pi / 2, "pdof",
                   "must lie strictly within +/-90 deg when the cap is off (rad)", pdof)
    return crush_energy_kernel(depths_array, width, stiffness_a, stiffness_b, stations, pdof,
                               cap_pdof)


def _check(ok, name: str, expected: str, value) -> None:
    ok = np.asarray(ok)
    if not np.all(ok):
        bad = np.ravel(np.broadcast_to(value, ok.shape))[~np.ravel(ok)][0]
        raise ValueError(f"{name}: {expected}, got {float(bad)!r}")


def equivalent_barrier_speed(energy, mass):
    """EBS = sqrt(2 E / m) (m/s): the rigid-barrier speed that dissipates ``energy`` (J)."""
    return np.sqrt(2.0 * np.asarray(energy, dtype=float) / np.asarray(mass, dtype=float))


def stiffness_from_campbell(mass, width, b0, b1):
    """CRASH3 stiffness from Campbell's line V = b0 + b1 C: ``A = m b0 b1 / L``, ``B = m b1^2/L``.

    ``b0`` (m/s) is the no-damage speed, ``b1`` (1/s) the slope of barrier speed against crush,
    ``mass`` (kg) the test mass and ``width`` (m) the crush width of the test. Pure and
    vectorized: sampled (b0, b1) arrays map to jointly distributed (A, B) arrays, which carries
    the strong A-B correlation into a prior.
    """
    mass_per_width = np.asarray(mass, dtype=float) / np.asarray(width, dtype=float)
    b1 = np.asarray(b1, dtype=float)
    return mass_per_width * np.asarray(b0, dtype=float) * b1, mass_per_width * b1 * b1


def campbell_from_stiffness(mass, width, stiffness_a, stiffness_b):
    """Inverse of :func:`stiffness_from_campbell`: ``b1 = sqrt(B L / m)``, ``b0 = A b1 / B``."""
    b1 = np.sqrt(np.asarray(stiffness_b, dtype=float) * np.asarray(width, dtype=float)
                 / np.asarray(mass, dtype=float))
    return np.asarray(stiffness_a, dtype=float) * b1 / np.asarray(stiffness_b, dtype=float), b1


def stiffness_log_jacobian(mass, width, b1):
    """``log |d(A, B) / d(b0, b1)| = log(2 m^2 b1^2 / L^2)``, to move a density between the two.

    ``p_AB(A, B) = p_b(b0, b1) / |J|`` with (b0, b1) from :func:`campbell_from_stiffness`.
    """
    mass_per_width = np.asarray(mass, dtype=float) / np.asarray(width, dtype=float)
    return np.log(2.0 * mass_per_width * mass_per_width * np.asarray(b1, dtype=float) ** 2)


def campbell_b1_from_barrier_test(mass, width, speed, depths, b0, stations=None,
                                  method: str = "mean"):
    """Campbell slope b1 (1/s) from one rigid-barrier test, given its no-damage speed b0.

    ``method="mean"`` (the usual one): ``b1 = (V - b0) / C_mean`` with ``C_mean`` the
    width-average of the interpolated profile (area / L); then a uniform profile at ``C_mean``
    absorbs exactly ``m V^2 / 2`` with the derived A and B. ``method="energy"``: the b1 for which
    the *measured* profile absorbs exactly ``m V^2 / 2``, from
    ``<C^2> b1^2 + 2 b0 <C> b1 + b0^2 - V^2 = 0``.

    The slope does not depend on ``mass`` (A and B do); it is checked and kept in the signature
    so the call reads like the test record. Vectorized over ``b0`` (and the rest), so a prior on
    b0 maps to a prior on b1. Raises ``ValueError`` if V <= b0, the mean crush is zero, or an
    input is not finite.
    """
    mass = np.asarray(mass, dtype=float)
    _check(np.isfinite(mass) & (mass > 0), "mass", "must be finite and > 0 kg", mass)
    width = np.asarray(width, dtype=float)
    _check(np.isfinite(width) & (width > 0), "width", "must be finite and > 0 m", width)
    depths = np.asarray(depths, dtype=float)
    speed = np.asarray(speed, dtype=float)
    b0 = np.asarray(b0, dtype=float)
    _check(np.isfinite(b0) & (b0 > 0), "b0", "must be finite and > 0 m/s", b0)
    _check(np.isfinite(speed) & (speed > b0), "speed",
           "must be finite and greater than the no-damage speed b0 (m/s)", speed)
    if depths.ndim == 0 or depths.shape[-1] < 2:
        raise ValueError(f"depths: need at least 2 crush depths, got shape {depths.shape}")
    _check(np.isfinite(depths) & (depths >= 0), "depths", "must be finite and >= 0 m", depths)
    moments = crush_moments(depths, width, stations)
    mean_crush = moments.area / moments.width
    _check(mean_crush > 0, "depths", "need a mean crush > 0 m", mean_crush)
    if method == "mean":
        return (speed - b0) / mean_crush
    if method == "energy":
        mean_square = 2.0 * moments.half_square / moments.width
        root = np.sqrt(b0 * b0 * mean_crush * mean_crush + mean_square * (speed * speed - b0 * b0))
        return (root - b0 * mean_crush) / mean_square
    raise ValueError(f"method: must be 'mean' or 'energy', got {method!r}")


def stiffness_prior_from_barrier_test(mass, width, speed, depths, b0, stations=None,
                                      method: str = "mean"):
    """Joint (A, B) samples from samples of b0, through one barrier test (b0 -> b1 -> A, B).

    The usual way to make stiffness uncertain: sample the no-damage speed b0, derive b1 from the
    test with :func:`campbell_b1_from_barrier_test`, then A and B with
    :func:`stiffness_from_campbell`. Returns ``(A, B)`` of the broadcast shape of ``b0``.
    """
    b1 = campbell_b1_from_barrier_test(mass, width, speed, depths, b0, stations, method)
    return stiffness_from_campbell(mass, width, b0, b1)
