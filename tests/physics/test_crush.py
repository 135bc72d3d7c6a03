"""CRASH3 crush energy and Campbell stiffness: known answers, hand cases and identities."""

import csv
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import example, given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from crashfit.physics.crush import (
    PDOF_CAP,
    campbell_b1_from_barrier_test,
    campbell_from_stiffness,
    crush_energy,
    crush_energy_kernel,
    crush_energy_moments_under_depth_error,
    crush_moments,
    energy_from_moments,
    energy_scale_slope_from_moments,
    equivalent_barrier_speed,
    pdof_factor,
    stiffness_from_campbell,
    stiffness_log_jacobian,
    stiffness_prior_from_barrier_test,
    threshold_energy,
)

SOURCES = Path(__file__).resolve().parents[2] / "data" / "sources"  # see its README

depth_profiles = arrays(np.float64, st.integers(2, 8),
                        elements=st.floats(0.0, 1.2, allow_nan=False, allow_infinity=False))
widths = st.floats(0.2, 3.0)
stiffness_as = st.floats(1e4, 2e5)
stiffness_bs = st.floats(5e4, 3e6)


def crash3_six_point(depths, width, a, b):
    """The published CRASH3 6-point formula, written out term by term (independent check)."""
    c1, c2, c3, c4, c5, c6 = depths
    g = a * a / (2 * b)
    linear = a / 2 * (c1 + 2 * c2 + 2 * c3 + 2 * c4 + 2 * c5 + c6)
    square = b / 6 * (c1**2 + 2 * c2**2 + 2 * c3**2 + 2 * c4**2 + 2 * c5**2 + c6**2
                      + c1 * c2 + c2 * c3 + c3 * c4 + c4 * c5 + c5 * c6)
    return width / 5 * (linear + square + 5 * g)


# --- known answers --------------------------------------------------------------------------

def test_neades_ricsac_test8_worked_example():
    # Neades (2011) App. H worked example for RICSAC test 8, reproduced in his App. M:
    # inputs in cm, N/cm and N/cm^2 (shared/data/README.md).
    v1 = crush_energy(np.array([6.9, 7.34, 7.78, 8.22, 8.66, 9.1]) / 100, 1.854,
                      623.5 * 100, 23.3 * 1e4)
    v2 = crush_energy(np.array([15.7, 21.1, 23.4, 15.0, 11.2, 2.0]) / 100, 2.146,
                      250.5 * 100, 34.8 * 1e4)
    assert abs(v1.energy - 26105) < 1.0
    assert abs(v2.energy - 21200) < 1.0


def test_two_point_profile_by_hand():
    # C = 0.1 -> 0.3 m over L = 2 m, A = 40 kN/m, B = 200 kN/m^2.
    # A int C = 40000 * 2 * 0.2 = 16000 J
    # B int C^2/2 = 200000 * 2 * (0.01 + 0.03 + 0.09) / 6 = 8666.67 J
    # G L = 40000^2 / (2 * 200000) * 2 = 8000 J            -> 32666.67 J
    # trapezoid centroid from C1: L (c1 + 2 c2) / (3 (c1 + c2)) = 1.16667 m -> +0.16667 m
    # depth = int C^2/2 / int C = 0.043333 / 0.4 = 0.108333 m
    r = crush_energy([0.1, 0.3], 2.0, 40000.0, 200000.0)
    assert r.energy == pytest.approx(16000 + 8666.6667 + 8000, abs=1e-3)
    assert r.centroid_offset == pytest.approx(1.0 / 6.0)
    assert r.centroid_depth == pytest.approx(0.043333333 / 0.4)
    # alpha = 30 deg: factor 1 + tan^2 = 4/3, on all three terms
    r30 = crush_energy([0.1, 0.3], 2.0, 40000.0, 200000.0, pdof=math.radians(30))
    assert r30.energy == pytest.approx(32666.6667 * 4 / 3, abs=1e-3)
    assert r30.centroid_offset == pytest.approx(r.centroid_offset)


@given(arrays(np.float64, 6, elements=st.floats(0.0, 1.0)), widths, stiffness_as, stiffness_bs)
def test_matches_published_six_point_formula(depths, width, a, b):
    energy = crush_energy(depths, width, a, b).energy
    assert energy == pytest.approx(crash3_six_point(depths, width, a, b), rel=1e-12)


# --- properties -----------------------------------------------------------------------------

@given(depth_profiles, widths, stiffness_as, stiffness_bs)
def test_reversing_the_profile(depths, width, a, b):
    forward = crush_energy(depths, width, a, b)
    backward = crush_energy(depths[::-1], width, a, b)
    assert backward.energy == pytest.approx(forward.energy, rel=1e-12)
    assert backward.centroid_depth == pytest.approx(forward.centroid_depth, rel=1e-9, abs=1e-15)
    assert backward.centroid_offset == pytest.approx(-forward.centroid_offset, abs=1e-12)


@given(st.floats(0.0, 1.0), st.integers(2, 7), widths, st.floats(0.1, 10.0), stiffness_as,
       stiffness_bs)
@example(2.2e-313, 5, 1.0, 1.0, 3.0e4, 1.0e6)  # a subnormal depth: its moments lose their digits
def test_uniform_profile_linear_in_width(depth, n, width, scale, a, b):
    profile = np.full(n, depth)
    base = crush_energy(profile, width, a, b).energy
    assert crush_energy(profile, scale * width, a, b).energy == pytest.approx(scale * base,
                                                                               rel=1e-12)
    # a uniform profile: L (A C + B C^2/2 + G), centroid in the middle at half depth
    r = crush_energy(profile, width, a, b)
    assert base == pytest.approx(width * (a * depth + b * depth**2 / 2 + a * a / (2 * b)))
    assert r.centroid_offset == pytest.approx(0.0, abs=1e-12)
    assert r.centroid_depth == pytest.approx(depth / 2)


@given(depth_profiles, widths, stiffness_as, stiffness_bs, st.floats(1.0, 2.0))
def test_scale_slope_is_the_derivative_in_the_log_of_a_common_depth_factor(depths, width, a, b,
                                                                           factor):
    # E(k) = f (A k area + B k^2 half_square + G L): exact, so a central difference of the
    # quadratic in k is exact up to rounding
    h = 1e-4
    moments = crush_moments(depths, width)
    up = energy_from_moments(crush_moments((1 + h) * depths, width), a, b, factor)
    down = energy_from_moments(crush_moments((1 - h) * depths, width), a, b, factor)
    slope = energy_scale_slope_from_moments(moments, a, b, factor)
    assert slope == pytest.approx((up - down) / (2 * h), rel=1e-6, abs=1e-6)
    ratio = slope / energy_from_moments(moments, a, b, factor)
    assert 0.0 <= ratio <= 2.0
    if not np.any(depths):
        assert slope == 0.0  # no crush: nothing scales


@given(st.integers(2, 7), widths, stiffness_as, stiffness_bs)
def test_zero_crush_gives_threshold_energy(n, width, a, b):
    r = crush_energy(np.zeros(n), width, a, b)
    assert r.energy == pytest.approx(width * a * a / (2 * b), rel=1e-12)
    assert r.energy == pytest.approx(threshold_energy(width, a, b), rel=1e-12)
    assert r.centroid_offset == 0.0 and r.centroid_depth == 0.0


def test_pdof_factor_monotone_to_its_cap():
    alpha = np.linspace(0.0, math.radians(89), 400)
    capped = pdof_factor(alpha)
    below = alpha <= PDOF_CAP
    assert np.all(np.diff(capped[below]) > 0)
    assert np.all(capped[~below] == pytest.approx(2.0))
    assert capped[0] == 1.0
    assert pdof_factor(math.radians(30)) == pytest.approx(4 / 3)
    assert pdof_factor(PDOF_CAP) == pytest.approx(2.0)
    # even in alpha; uncapped keeps growing
    assert np.array_equal(pdof_factor(-alpha), capped)
    uncapped = pdof_factor(alpha, cap_pdof=False)
    assert np.all(np.diff(uncapped) > 0)
    assert uncapped[-1] > 100


@given(depth_profiles, widths, stiffness_as, stiffness_bs, st.data())
def test_inserting_a_station_on_a_segment_changes_nothing(depths, width, a, b, data):
    # a point inserted on the linear interpolation leaves the profile, so every result, as is
    stations = np.linspace(0.0, width, depths.size)
    j = data.draw(st.integers(0, depths.size - 2))
    t = data.draw(st.floats(0.05, 0.95))
    new_station = stations[j] + t * (stations[j + 1] - stations[j])
    new_depth = depths[j] + t * (depths[j + 1] - depths[j])
    stations2 = np.insert(stations, j + 1, new_station)
    depths2 = np.insert(depths, j + 1, new_depth)
    r1 = crush_energy(depths, width, a, b)
    r2 = crush_energy(depths2, width, a, b, stations=stations2)
    assert r2.energy == pytest.approx(r1.energy, rel=1e-10)
    assert r2.centroid_offset == pytest.approx(r1.centroid_offset, abs=1e-10)
    assert r2.centroid_depth == pytest.approx(r1.centroid_depth, rel=1e-9, abs=1e-12)


def test_uneven_stations_by_hand():
    # stations 0, 0.5, 2 m: C = 0, 0.2, 0.2 -> area 0.05 + 0.3 = 0.35 m^2,
    # int C^2/2 = 0.5 * 0.04 / 6 + 1.5 * 0.12 / 6 = 0.003333 + 0.03 = 0.033333 m^3
    r = crush_energy([0.0, 0.2, 0.2], 2.0, 10000.0, 100000.0, stations=[0.0, 0.5, 2.0])
    assert r.energy == pytest.approx(10000 * 0.35 + 100000 * 0.0333333333 + 500 * 2, rel=1e-9)
    # only relative spacing matters
    r_scaled = crush_energy([0.0, 0.2, 0.2], 2.0, 10000.0, 100000.0, stations=[0, 25, 100])
    assert r_scaled.energy == pytest.approx(r.energy)


def test_vectorized_over_samples_matches_scalar_calls():
    rng = np.random.default_rng(3)
    depths = rng.uniform(0, 0.5, size=(50, 6))
    width = rng.uniform(0.8, 2.0, size=50)
    a = rng.uniform(2e4, 9e4, size=50)
    b = rng.uniform(1e5, 1e6, size=50)
    pdof = rng.uniform(-1.2, 1.2, size=50)
    batch = crush_energy_kernel(depths, width, a, b, pdof=pdof)
    for i in range(50):
        one = crush_energy(depths[i], width[i], a[i], b[i], pdof=pdof[i])
        assert batch.energy[i] == pytest.approx(float(one.energy), rel=1e-12)
        assert batch.centroid_offset[i] == pytest.approx(float(one.centroid_offset), abs=1e-14)
    # a fixed profile with sampled stiffness: the precomputed-moments path agrees
    moments = crush_moments(depths[0], width[0])
    assert np.allclose(energy_from_moments(moments, a, b),
                       crush_energy(depths[0], width[0], a, b).energy, rtol=1e-12)


@pytest.mark.parametrize("kwargs, field", [
    (dict(depths=[0.1], width=1.0, stiffness_a=1.0, stiffness_b=1.0), "depths"),
    (dict(depths=[0.1, -0.2], width=1.0, stiffness_a=1.0, stiffness_b=1.0), "depths"),
    (dict(depths=[0.1, np.nan], width=1.0, stiffness_a=1.0, stiffness_b=1.0), "depths"),
    (dict(depths=[0.1, 0.2], width=-1.0, stiffness_a=1.0, stiffness_b=1.0), "width"),
    (dict(depths=[0.1, 0.2], width=1.0, stiffness_a=0.0, stiffness_b=1.0), "stiffness_a"),
    (dict(depths=[0.1, 0.2], width=1.0, stiffness_a=1.0, stiffness_b=-2.0), "stiffness_b"),
    (dict(depths=[0.1, 0.2], width=1.0, stiffness_a=1.0, stiffness_b=1.0,
          stations=[0.0, 0.0]), "stations"),
    (dict(depths=[0.1, 0.2], width=1.0, stiffness_a=1.0, stiffness_b=1.0,
          stations=[0.0, 0.5, 1.0]), "stations"),
    (dict(depths=[0.1, 0.2], width=1.0, stiffness_a=1.0, stiffness_b=1.0,
          pdof=2.0, cap_pdof=False), "pdof"),
])
def test_bad_input_names_the_field(kwargs, field):
    with pytest.raises(ValueError, match=f"^{field}:"):
        crush_energy(**kwargs)


@given(st.floats(0.0, 1e7), st.floats(100.0, 40000.0))
def test_equivalent_barrier_speed_returns_the_energy(energy, mass):
    ebs = equivalent_barrier_speed(energy, mass)
    assert 0.5 * mass * ebs**2 == pytest.approx(energy, rel=1e-12, abs=1e-9)


# --- stiffness ------------------------------------------------------------------------------

@given(st.floats(500.0, 40000.0), st.floats(0.3, 3.0), st.floats(0.1, 5.0),
       st.floats(5.0, 80.0))
def test_campbell_round_trip(mass, width, b0, b1):
    a, b = stiffness_from_campbell(mass, width, b0, b1)
    assert a == pytest.approx(mass * b0 * b1 / width)
    assert b == pytest.approx(mass * b1 * b1 / width)
    back_b0, back_b1 = campbell_from_stiffness(mass, width, a, b)
    assert back_b0 == pytest.approx(b0, rel=1e-12)
    assert back_b1 == pytest.approx(b1, rel=1e-12)
    # G L is the kinetic energy of the no-damage speed: 1/2 m b0^2
    assert threshold_energy(width, a, b) == pytest.approx(0.5 * mass * b0 * b0, rel=1e-12)


def test_log_jacobian_matches_finite_differences():
    mass, width, b0, b1 = 1500.0, 1.4, 2.2, 30.0
    h = 1e-6
    da_db0 = (np.subtract(*stiffness_from_campbell(mass, width, [b0 + h, b0 - h], b1)[0])
              / (2 * h))
    db_db0 = 0.0
    a_plus, b_plus = stiffness_from_campbell(mass, width, b0, b1 + h)
    a_minus, b_minus = stiffness_from_campbell(mass, width, b0, b1 - h)
    da_db1 = (a_plus - a_minus) / (2 * h)
    db_db1 = (b_plus - b_minus) / (2 * h)
    determinant = da_db0 * db_db1 - da_db1 * db_db0
    assert stiffness_log_jacobian(mass, width, b1) == pytest.approx(np.log(abs(determinant)),
                                                                     rel=1e-8)


@pytest.fixture(scope="module")
def nhtsa_10146():
    """NHTSA test 10146 (2018 Camry, NCAP full-width rigid barrier) from its vehicle record."""
    path = SOURCES / "nhtsa-10146" / "vehicle_summary.csv"
    with path.open() as handle:
        row = next(csv.DictReader(handle))
    depths = np.array([float(row[f"DPD{i}"]) for i in range(1, 7)]) / 1000.0
    record = dict(mass=float(row["VEHTWT"]), speed=float(row["VEHSPD"]) / 3.6,
                  width=float(row["LENCNT"]) / 1000.0, depths=depths)
    # the numbers in shared/data/README.md
    assert record["mass"] == 1719.0 and float(row["VEHSPD"]) == 57.09
    assert np.allclose(depths * 1000, [380, 466, 511, 518, 489, 370])
    assert record["width"] == 1.26
    return record


#: No-damage speed used for test 10146: 5 mph, the value conventionally used for frontal
#: barrier data since Campbell (SAE 740565). An assumption for this vehicle, not a measurement.
B0_FRONTAL = 5 * 0.44704


def test_nhtsa_10146_round_trip(nhtsa_10146):
    t = nhtsa_10146
    b1 = campbell_b1_from_barrier_test(t["mass"], t["width"], t["speed"], t["depths"],
                                       B0_FRONTAL)
    a, b = stiffness_from_campbell(t["mass"], t["width"], B0_FRONTAL, b1)
    moments = crush_moments(t["depths"], t["width"])
    mean_crush = moments.area / t["width"]
    kinetic = 0.5 * t["mass"] * t["speed"] ** 2
    # Campbell's line passes through the test: V = b0 + b1 C_mean
    assert B0_FRONTAL + b1 * mean_crush == pytest.approx(t["speed"], rel=1e-12)
    # a uniform profile at the mean depth absorbs exactly 1/2 m V^2 (G carries 1/2 m b0^2)
    uniform = crush_energy(np.full(6, mean_crush), t["width"], a, b).energy
    assert uniform == pytest.approx(kinetic, rel=1e-12)
    # the real profile absorbs more, by exactly (B/2) int (C - C_mean)^2 dx (A and G cancel)
    real = crush_energy(t["depths"], t["width"], a, b).energy
    spread = crush_moments(t["depths"] - mean_crush, t["width"])
    assert real - uniform == pytest.approx(b * spread.half_square, rel=1e-9)
    assert real > uniform
    # for this profile the excess is +0.62 % (1335 J), documented in docs/crush.md
    assert (real - uniform) / kinetic == pytest.approx(0.00618, abs=0.00005)


def test_energy_method_matches_the_real_profile(nhtsa_10146):
    t = nhtsa_10146
    b1 = campbell_b1_from_barrier_test(t["mass"], t["width"], t["speed"], t["depths"],
                                       B0_FRONTAL, method="energy")
    a, b = stiffness_from_campbell(t["mass"], t["width"], B0_FRONTAL, b1)
    real = crush_energy(t["depths"], t["width"], a, b).energy
    assert real == pytest.approx(0.5 * t["mass"] * t["speed"] ** 2, rel=1e-12)


def test_stiffness_prior_through_b0(nhtsa_10146):
    # uncertainty in b0 propagates to jointly distributed (A, B): every draw reproduces the test
    t = nhtsa_10146
    b0 = np.random.default_rng(1).uniform(1.0, 3.5, size=2000)
    a, b = stiffness_prior_from_barrier_test(t["mass"], t["width"], t["speed"], t["depths"], b0)
    assert a.shape == b.shape == b0.shape
    mean_crush = crush_moments(t["depths"], t["width"]).area / t["width"]
    energy = crush_energy_kernel(np.full((b0.size, 2), mean_crush), t["width"], a, b).energy
    assert np.allclose(energy, 0.5 * t["mass"] * t["speed"] ** 2, rtol=1e-12)
    # a larger b0 means a softer slope: B falls and A and B are strongly (negatively) linked
    assert np.corrcoef(b0, b)[0, 1] < -0.99


def test_barrier_test_rejects_impossible_inputs(nhtsa_10146):
    t = nhtsa_10146
    with pytest.raises(ValueError, match="^speed:"):
        campbell_b1_from_barrier_test(t["mass"], t["width"], 2.0, t["depths"], 2.2)
    with pytest.raises(ValueError, match="^depths:"):
        campbell_b1_from_barrier_test(t["mass"], t["width"], t["speed"], np.zeros(6), 2.2)
    with pytest.raises(ValueError, match="^method:"):
        campbell_b1_from_barrier_test(t["mass"], t["width"], t["speed"], t["depths"], 2.2,
                                      method="max")


# --- crush-depth measurement error --------------------------------------------------------

@pytest.mark.parametrize("stations", [None, [0.0, 0.1, 0.5, 0.7, 1.0, 1.17]])
def test_depth_error_moments_match_sampled_profiles(stations):
    """Exact moments against 400 000 perturbed profiles (RICSAC 1's Chevelle, sd 2 cm)."""
    depths = np.array([0.10, 0.14, 0.18, 0.26, 0.31, 0.38])
    width, a, b, sd, factor = 1.17, 62400.0, 230000.0, 0.02, 1.25
    rng = np.random.default_rng(0)
    perturbed = depths + sd * rng.standard_normal((400_000, depths.size))
    sampled = factor * crush_energy_kernel(perturbed, width, a, b, stations=stations).energy
    mean, variance = crush_energy_moments_under_depth_error(depths, width, a, b, sd,
                                                            stations=stations, factor=factor)
    standard_error = sampled.std() / math.sqrt(sampled.size)
    assert float(mean) == pytest.approx(sampled.mean(), abs=4 * standard_error)
    assert math.sqrt(float(variance)) == pytest.approx(sampled.std(), rel=0.01)


@given(depth_profiles, widths, stiffness_as, stiffness_bs, st.floats(0.001, 0.05))
def test_depth_error_moments_limits_and_scaling(depths, width, a, b, sd):
    energy = float(crush_energy_kernel(depths, width, a, b).energy)
    mean, variance = crush_energy_moments_under_depth_error(depths, width, a, b, 0.0)
    assert float(mean) == pytest.approx(energy, rel=1e-12) and float(variance) == 0.0
    mean, variance = crush_energy_moments_under_depth_error(depths, width, a, b, sd)
    assert float(mean) >= energy * (1 - 1e-12) and float(variance) > 0
    # a factor scales the energy, so the sd by the factor; twice the depth sd at least
    # doubles the sd (the quadratic term grows as sd^2)
    _, scaled = crush_energy_moments_under_depth_error(depths, width, a, b, sd, factor=1.7)
    assert float(scaled) == pytest.approx(1.7 ** 2 * float(variance), rel=1e-9)
    _, wider = crush_energy_moments_under_depth_error(depths, width, a, b, 2 * sd)
    assert math.sqrt(float(wider)) >= 2 * math.sqrt(float(variance)) * (1 - 1e-9)


def test_depth_error_moments_are_vectorized_over_stiffness_samples():
    depths = np.array([0.0, 0.3, 0.27, 0.3, 0.23, 0.1])
    a = np.array([2.0e4, 2.5e4, 3.0e4])
    b = np.array([3.0e5, 4.6e5, 6.0e5])
    factor = np.array([1.0, 1.3, 2.0])
    mean, variance = crush_energy_moments_under_depth_error(depths, 2.88, a, b, 0.01,
                                                            factor=factor)
    assert mean.shape == variance.shape == (3,)
    for k in range(3):
        one = crush_energy_moments_under_depth_error(depths, 2.88, a[k], b[k], 0.01,
                                                     factor=factor[k])
        assert float(one[0]) == pytest.approx(mean[k], rel=1e-12)
        assert float(one[1]) == pytest.approx(variance[k], rel=1e-12)
