"""The linearised covariance of method "lsq": checked on its correlation matrix, repaired and
warned about in crashfit's own words (never numpy's "not symmetric positive-semidefinite").

numpy's own check reconstructs the matrix from its SVD and compares it with absolute and
relative tolerances of 1e-8; whether a matrix with columns on scales from 0.1 to 1e6 passes it
depends on the numpy and LAPACK build (earlier builds flagged the matrices below, numpy 2.4.6 does
not), so crashfit checks the correlation matrix itself and draws with numpy's check off."""

import warnings

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from crashfit.inference.pipeline import _sampling_covariance


def _covariance(seed: int, scales, rank: int | None = None) -> np.ndarray:
    """pinv(J^T J) of a random Jacobian with columns on very different scales."""
    rng = np.random.default_rng(seed)
    jac = rng.normal(size=(40, len(scales))) / np.asarray(scales)
    if rank is not None:  # make it rank-deficient: the evidence misses some directions
        u, s, vh = np.linalg.svd(jac, full_matrices=False)
        s[rank:] = 0.0
        jac = (u * s) @ vh
    return np.linalg.pinv(jac.T @ jac)


@settings(max_examples=30)
@given(st.integers(0, 10_000))
def test_mixed_scales_pass_unchanged_and_quietly(seed):
    cov = _covariance(seed, [1e6, 1.0, 0.5, 2.0, 1e3, 0.1])
    checked, notes = _sampling_covariance(cov)
    assert notes == [] and checked is cov  # the draws stay bit-identical
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        np.random.default_rng(0).multivariate_normal(np.zeros(6), checked, size=5,
                                                     method="svd", check_valid="ignore")


def test_an_indefinite_matrix_is_repaired_and_said():
    cov = np.diag([4.0, 1.0, 1e6])
    cov[0, 1] = cov[1, 0] = 3.0  # correlation 1.5: an eigenvalue of -0.5
    repaired, notes = _sampling_covariance(cov)
    assert len(notes) == 1 and "not positive semi-definite" in notes[0]
    assert "1 negative eigenvalue" in notes[0] and "--method mcmc" in notes[0]
    assert np.linalg.eigvalsh(repaired).min() > -1e-9 * np.abs(repaired).max()
    np.testing.assert_allclose(repaired, repaired.T)
    assert repaired[2, 2] == np.float64(1e6)  # the untouched direction keeps its variance


def test_undetermined_directions_are_said():
    cov = _covariance(3, [1e6, 1.0, 0.5, 2.0, 1e3, 0.1], rank=4)
    checked, notes = _sampling_covariance(cov)
    assert len(notes) == 1 and "singular in 2 direction(s)" in notes[0]
