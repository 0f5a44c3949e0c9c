"""The compiled smallest eigenvalue ``ftp.kernels.min_eig_sym`` against two oracles.

- numpy's ``eigvalsh`` (LAPACK ``syevd``) and the cyclic Jacobi method the
  kernel used before (re-implemented here in plain Python, :func:`jacobi_min_eig`),
  to :math:`10^{-13} \\max(1, \\|G\\|_2)`, on Gram matrices :math:`J J^T`
  (hypothesis over sizes and scales), symmetric indefinite matrices, and the
  special cases: diagonal, repeated eigenvalues, zero, exactly singular,
  graded scales, NaN and infinite entries, signed zeros;
- non-vacuity: the comparison rejects the second-smallest eigenvalue and a
  Jacobi method stopped after one sweep.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ftp import kernels
from ftp.linalg import reduced_smallest_singular_values, smallest_singular_values

#: The accepted error, relative to :math:`\max(1, \|G\|_2)`.
TOLERANCE = 1e-13


def jacobi_min_eig(g: np.ndarray, sweeps: int = 50) -> float:
    """Smallest eigenvalue of a symmetric ``g`` by cyclic Jacobi rotations (the old kernel).

    Sweeps (at most ``sweeps``) until the off-diagonal part is below
    ``1e-30`` of the squared Frobenius norm; each rotation
    :math:`t = \\mathrm{sign}(\\theta) / (|\\theta| + \\sqrt{\\theta^2 + 1})`,
    :math:`\\theta = (a_{jj} - a_{ii}) / (2 a_{ij})`, zeroes :math:`a_{ij}`.
    """
    work = np.array(g, dtype=float)
    m = work.shape[0]
    total = float((work**2).sum())
    for _sweep in range(sweeps):
        off = float((np.triu(work, 1) ** 2).sum())
        if off <= 1e-30 * total or off == 0.0:
            break
        for i in range(m - 1):
            for j in range(i + 1, m):
                gij = work[i, j]
                if gij == 0.0:
                    continue
                theta = (work[j, j] - work[i, i]) / (2.0 * gij)
                t = (1.0 if theta >= 0.0 else -1.0) / (abs(theta) + math.sqrt(theta * theta + 1.0))
                c = 1.0 / math.sqrt(t * t + 1.0)
                s = t * c
                col_i, col_j = work[:, i].copy(), work[:, j].copy()
                work[:, i], work[:, j] = c * col_i - s * col_j, s * col_i + c * col_j
                row_i, row_j = work[i, :].copy(), work[j, :].copy()
                work[i, :], work[j, :] = c * row_i - s * row_j, s * row_i + c * row_j
    return float(np.diag(work).min())


def kernel_min_eig(g: np.ndarray) -> float:
    """The compiled kernel on ``g``, checking that it leaves ``g`` as it was."""
    before = g.copy()
    got = kernels.min_eig_sym(g, np.full_like(g, np.nan))  # scratch: garbage in
    np.testing.assert_array_equal(g, before)
    return got


def agrees(got: float, g: np.ndarray, want: float) -> bool:
    """Whether ``got`` is within :data:`TOLERANCE` of ``want`` (scaled by ``g``'s norm)."""
    return abs(got - want) <= TOLERANCE * max(1.0, float(np.linalg.norm(g, 2)))


def assert_both_oracles(g: np.ndarray) -> float:
    """The kernel's value on ``g``, checked against ``eigvalsh`` and :func:`jacobi_min_eig`."""
    got = kernel_min_eig(g)
    want = float(np.linalg.eigvalsh(g)[0])
    assert agrees(got, g, want), (got, want)
    assert agrees(got, g, jacobi_min_eig(g)), (got, jacobi_min_eig(g))
    return got


def gram_matrices(rng: np.random.Generator, count: int, m: int, n: int) -> np.ndarray:
    """``count`` Gram matrices :math:`J J^T` of random (m, n) ``J`` of mixed scales."""
    jac = rng.normal(size=(count, m, n)) * 10.0 ** rng.uniform(-4.0, 1.0, (count, 1, 1))
    return jac @ jac.transpose(0, 2, 1)


@settings(max_examples=40, deadline=None)
@given(m=st.integers(3, 8), extra=st.integers(0, 5), seed=st.integers(0, 2**31 - 1))
def test_gram_matrices_match_eigvalsh_and_jacobi(m, extra, seed):
    n = min(m + extra, 8) if m < 8 else 8
    rng = np.random.default_rng(seed)
    for g in gram_matrices(rng, 8, m, n):
        assert_both_oracles(g)


@settings(max_examples=20, deadline=None)
@given(m=st.integers(1, 8), seed=st.integers(0, 2**31 - 1))
def test_symmetric_indefinite_matrices(m, seed):
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(m, m)) * 10.0 ** rng.uniform(-3.0, 2.0)
    assert_both_oracles(a + a.T)


@pytest.mark.parametrize("m", [3, 5, 6, 7, 8])
def test_special_matrices(m):
    rng = np.random.default_rng(m)
    basis, _ = np.linalg.qr(rng.normal(size=(m, m)))
    # diagonal, in any order: the eigenvalues exactly
    diagonal = rng.permutation(np.arange(1.0, m + 1.0))
    assert kernel_min_eig(np.diag(diagonal)) == 1.0
    assert kernel_min_eig(np.diag(diagonal - 3.0)) == -2.0
    # repeated eigenvalues (one of them the smallest), in a random basis
    values = np.repeat([0.5, 2.0, 3.0], m)[:m]
    assert assert_both_oracles(basis @ np.diag(values) @ basis.T) == pytest.approx(0.5, abs=1e-14)
    assert assert_both_oracles(np.eye(m) * 4.0 + 1.0) == pytest.approx(4.0, abs=1e-13)
    # zero and signed zeros: +0.0
    for zero in (np.zeros((m, m)), -np.zeros((m, m))):
        got = kernel_min_eig(zero)
        assert got == 0.0 and math.copysign(1.0, got) == 1.0
    # exactly singular Gram matrices: rank m - 1 and rank 1
    for rank in (m - 1, 1):
        jac = rng.normal(size=(m, rank))
        got = assert_both_oracles(jac @ jac.T)
        assert abs(got) < 1e-14 * np.linalg.norm(jac) ** 2
    # graded scales: entries from 1e-8 to 1e2
    grade = np.logspace(-4.0, 1.0, m)
    jac = rng.normal(size=(m, m + 1))
    graded = grade[:, None] * (jac @ jac.T) * grade[None, :]
    assert assert_both_oracles(graded) >= 0.0
    assert assert_both_oracles(graded[::-1, ::-1].copy()) >= 0.0
    # tiny and huge scales (the exact power-of-two scaling)
    for scale in (1e-150, 1e150):
        g = basis @ np.diag(np.arange(1.0, m + 1.0)) @ basis.T * scale
        assert kernel_min_eig(g) == pytest.approx(scale, rel=1e-13)


@pytest.mark.parametrize("m", [3, 6, 8])
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_entries_give_nan(m, bad):
    g = np.eye(m)
    g[m - 1, 1] = g[1, m - 1] = bad
    assert math.isnan(kernel_min_eig(g))
    g = np.full((m, m), math.nan)
    assert math.isnan(kernel_min_eig(g))


def test_the_sigma_kernels_clamp_tiny_negative_eigenvalues_and_keep_nan():
    rng = np.random.default_rng(5)
    # rank-deficient: sigma_min^2 is 0 up to rounding (either sign): sigma >= 0, small
    jac = rng.normal(size=(40, 6, 5))
    jac = np.concatenate([jac, jac[:, :, :1]], axis=2)  # n = 6, rank 5
    sigma = smallest_singular_values(jac)
    assert np.all(sigma >= 0.0) and np.all(sigma < 1e-6)
    reduced = reduced_smallest_singular_values(jac)
    assert np.all(reduced >= 0.0) and not np.isnan(reduced).any()
    jac[0, 2, 3] = math.nan
    assert math.isnan(smallest_singular_values(jac)[0])
    assert not np.isnan(smallest_singular_values(jac)[1:]).any()


def test_the_comparison_rejects_wrong_answers():
    rng = np.random.default_rng(9)
    for m in (3, 6, 7):
        for g in gram_matrices(rng, 5, m, m + 1):
            g = g / np.linalg.norm(g, 2)  # so that the gaps are not below the tolerance
            values = np.linalg.eigvalsh(g)
            assert agrees(kernel_min_eig(g), g, values[0])
            assert not agrees(values[1], g, values[0])  # the second-smallest eigenvalue
        g = gram_matrices(rng, 1, m, m)[0]
        g = g / np.linalg.norm(g, 2)
        assert not agrees(jacobi_min_eig(g, sweeps=1), g, np.linalg.eigvalsh(g)[0])


@pytest.mark.parametrize("sizes", [(3, 2), (2, 3), (1, 3, 2), (3, 3), (2, 2, 3), (4, 3), (3, 1, 3)])
@pytest.mark.parametrize("where", ["first", "last", "middle"])
def test_split_tridiagonal_blocks_each_may_hold_the_smallest(sizes, where):
    """A block-diagonal matrix tridiagonalises into split blocks (2 x 2 and larger).

    Each block is a dense Gram matrix; the one holding the smallest
    eigenvalue is the first, the last or a middle one, so the test that
    skips a block holding nothing smaller both passes and fails, and the 2 x
    2 closed form and the QL steps each find it.
    """
    rng = np.random.default_rng(sum(sizes) * 7 + len(where))
    blocks = []
    for size in sizes:
        jac = rng.normal(size=(size, size + 2))
        blocks.append(jac @ jac.T + 5.0 * np.eye(size))  # eigenvalues above 5
    index = {"first": 0, "last": len(sizes) - 1, "middle": len(sizes) // 2}[where]
    jac = rng.normal(size=(sizes[index], sizes[index]))
    low = jac @ jac.T
    blocks[index] = low / np.linalg.norm(low, 2) * 1e-3  # eigenvalues at most 1e-3
    m = sum(sizes)
    g = np.zeros((m, m))
    start = 0
    for block in blocks:
        g[start : start + len(block), start : start + len(block)] = block
        start += len(block)
    got = assert_both_oracles(g)
    assert got <= 1e-3


def test_subnormal_matrices_scale_without_overflow():
    """Entries below 2^-1022: the scaling by 2^-exponent in two factors stays finite."""
    rng = np.random.default_rng(3)
    jac = rng.normal(size=(4, 6))
    g = jac @ jac.T
    tiny = g * 2.0**-1060  # subnormal entries
    got = kernel_min_eig(tiny)
    want = float(np.linalg.eigvalsh(g)[0]) * 2.0**-1060
    assert math.isfinite(got)
    assert abs(got - want) <= 1e-13 * np.linalg.norm(g, 2) * 2.0**-1060 + 5e-324 * 64


def test_the_step_limit_returns_a_lower_bound(monkeypatch: pytest.MonkeyPatch) -> None:
    """With no QL step allowed, the Gershgorin bound of the tridiagonal matrix: below the answer.

    The branch never runs on finite input within the real limit; the Python
    function behind the kernel reads the limit from the module, so it can be
    set to 0 here.
    """
    from ftp.kernels import linalg

    monkeypatch.setattr(linalg, "_STEPS_PER_EIGENVALUE", 0)
    rng = np.random.default_rng(11)
    for m in (3, 5, 7):
        jac = rng.normal(size=(m, m + 1))
        g = jac @ jac.T
        bound = linalg._tridiagonal_min_eig.py_func(g, np.empty((m, m)))  # noqa: SLF001
        exact = float(np.linalg.eigvalsh(g)[0])
        assert math.isfinite(bound)
        assert bound <= exact + 1e-12 * np.linalg.norm(g, 2)
        # not vacuous: the real limit gives the eigenvalue itself, a bound does not
        monkeypatch.setattr(linalg, "_STEPS_PER_EIGENVALUE", 30)
        assert agrees(linalg._tridiagonal_min_eig.py_func(g, np.empty((m, m))), g, exact)  # noqa: SLF001
        monkeypatch.setattr(linalg, "_STEPS_PER_EIGENVALUE", 0)
        assert bound < exact - 1e-6
