"""Small dense linear algebra, one matrix at a time, compiled.

The Gram matrix :math:`J J^T` of the kept columns, its Cholesky solve, its
smallest eigenvalue (Householder tridiagonalisation, then implicit QL steps
with Wilkinson shifts), the Cholesky test against a floor, and the damped
least-squares step built from them; the kernels behind :mod:`ftp.linalg`.
``tests/test_kernels.py`` checks them against numpy's SVD and solver,
``tests/test_min_eig.py`` the eigenvalue against numpy's ``eigvalsh`` and the
cyclic Jacobi method it replaced.
"""

from __future__ import annotations

import math

import numpy as np

from .jit import inline, jit

__all__ = [
    "min_eig_sym",
    "dls_one",
    "dls_factored",
    "dls_kernel",
    "dls_inverse_kernel",
    "gram_sigma_kernel",
    "reduced_sigma_kernel",
    "reduced_above_kernel",
]


@inline
def min_eig_sym(g: np.ndarray, work: np.ndarray) -> float:  # pragma: no cover - compiled
    """Smallest eigenvalue of the symmetric (m, m) matrix ``g`` (not modified).

    Closed forms for m <= 2; otherwise (``work`` an (m, m) scratch array)
    :func:`_tridiagonal_min_eig`: a Householder reduction to a tridiagonal
    matrix, then root-free implicit QL steps with Wilkinson shifts on its
    eigenvalues only, until the smallest is known; accurate to rounding like
    LAPACK's ``syevd`` (absolute error a small multiple of
    :math:`\\epsilon \\|G\\|`), several times faster than the cyclic Jacobi
    sweeps used before (``bench/min_eig.py``). For m >= 3, NaN or infinite
    entries (in the lower triangle, the one read) give NaN; a zero result is
    +0.0 (the callers take :math:`\\sqrt{\\max(\\lambda, 0)}`).
    """
    m = g.shape[0]
    if m == 1:
        return g[0, 0]
    if m == 2:
        a, b, c = g[0, 0], g[0, 1], g[1, 1]
        half = 0.5 * (a - c)
        return 0.5 * (a + c) - math.sqrt(half * half + b * b)
    return _tridiagonal_min_eig(g, work)


#: Double precision's machine epsilon :math:`2^{-52}`, and its square.
_EPS = 2.0**-52
_EPS2 = _EPS * _EPS
#: The QL steps allowed per eigenvalue before giving up (LAPACK's ``MAXIT``).
_STEPS_PER_EIGENVALUE = 30


@jit
def _tridiagonal_min_eig(g: np.ndarray, work: np.ndarray) -> float:  # pragma: no cover - compiled
    """Smallest eigenvalue of a symmetric (m, m) ``g``, m >= 3 (its lower triangle is read).

    1. Scale by the power of two :math:`2^{-s}` that brings :math:`\\max |g_{ij}|`
       into :math:`[\\tfrac12, 1)` (exact: no rounding, no overflow or underflow
       in the squares below; applied as two powers of two, since :math:`2^{-s}`
       alone overflows for subnormal entries); the eigenvalue is scaled back by
       :math:`2^s`.
    2. Householder tridiagonalisation (LAPACK ``sytd2``, lower): for
       :math:`k = 0 \\dots m-3`, the reflector :math:`H = I - \\tau v v^T`,
       :math:`v_0 = 1`, maps :math:`x = A_{k+1:,k}` to :math:`\\beta e_0`,
       :math:`\\beta = -\\mathrm{sign}(x_0) \\|x\\|`, :math:`\\tau = (\\beta - x_0)/\\beta`,
       :math:`v_{1:} = x_{1:}/(x_0 - \\beta)`; the trailing block becomes
       :math:`H A_{22} H = A_{22} - v w^T - w v^T` with :math:`p = \\tau A_{22} v`,
       :math:`w = p - \\tfrac12 \\tau (p^T v) v`. An orthogonal similarity, so
       the tridiagonal :math:`T` (diagonal :math:`d`, off-diagonal :math:`e`) has
       the eigenvalues of :math:`G` up to a backward error :math:`O(\\epsilon \\|G\\|)`.
    3. Implicit QL on :math:`T` without eigenvectors, in the root-free form of
       Pal, Walker and Kahan on :math:`e_i^2` (LAPACK ``sterf``; Golub & Van
       Loan 8.3): :math:`e_i^2 \\le \\epsilon^2 (|d_i d_{i+1}| + \\tfrac14)`
       splits :math:`T` (a perturbation below :math:`\\epsilon \\|A\\|`, as
       :math:`\\|A\\| \\ge \\tfrac12`); a 1 x 1 block is an eigenvalue, a 2 x 2 block
       has the closed form :math:`\\lambda_{1,2} = \\tfrac12 (a + c \\pm \\sqrt{(a - c)^2 + 4 b^2})`
       (the smaller one as :math:`(ac - b^2)/\\lambda_{1}`, no cancellation);
       a larger unreduced block :math:`l..r` gets one QL step
       :math:`T - \\mu I = QL`, :math:`T \\leftarrow LQ + \\mu I` (an orthogonal
       similarity, a chain of Givens rotations chasing the bulge up from
       :math:`r`), with the Wilkinson shift :math:`\\mu` (the eigenvalue of the
       top 2 x 2 block nearer :math:`d_l`; cubic convergence of :math:`e_l`),
       except :math:`\\mu = 0` in the very first step: QL is inverse iteration
       at the top, so the eigenvalue of smallest magnitude (for a Gram matrix
       the smallest) tends to be the first one found. Only the smallest is
       wanted: once an eigenvalue :math:`\\lambda` is known, a block whose
       :math:`T_{l..r} - \\lambda I` has positive pivots :math:`q_l = d_l - \\lambda`,
       :math:`q_i = d_i - \\lambda - e_{i-1}^2 / q_{i-1}` (Sylvester's inertia:
       no eigenvalue below :math:`\\lambda`) is skipped, so that usually one
       eigenvalue is computed, not all m (on random Gram matrices, m = 5..7:
       under five QL steps in all on average, against 11 to 14 for all of them).

    At most :data:`_STEPS_PER_EIGENVALUE` steps per eigenvalue (for finite
    input never reached; then the result is Gershgorin's lower bound of what
    is left, :math:`\\min_i d_i - |e_{i-1}| - |e_i|`, on the safe side of every
    floor test, instead of LAPACK's failure flag). ``work``
    holds :math:`A` (lower triangle), :math:`v` in the row above it and
    :math:`p, w` in the column left of it, then :math:`d` and :math:`e^2` in its
    last two rows. Not inlined (a call, compiled once for every kernel): the
    loops outweigh the call, and inlined they were a large part of each
    kernel's compile time.
    """
    m = g.shape[0]
    largest = 0.0
    for i in range(m):
        for j in range(i + 1):
            a = abs(g[i, j])
            if a > largest:
                largest = a
            elif not a <= largest:  # NaN
                return math.nan
    if largest == 0.0:
        return 0.0
    if largest == math.inf:
        return math.nan
    exponent = math.frexp(largest)[1]
    half = -exponent // 2  # 2^-exponent in two exact factors: one overflows below 2^-1022
    scale_a, scale_b = math.ldexp(1.0, half), math.ldexp(1.0, -exponent - half)
    for i in range(m):
        for j in range(i + 1):
            work[i, j] = g[i, j] * scale_a * scale_b
    # 2. tridiagonalisation: d_k = work[k, k], e_k = work[k, k + 1]
    for k in range(m - 2):
        x0 = work[k + 1, k]
        tail = 0.0
        for i in range(k + 2, m):
            tail += work[i, k] * work[i, k]
        if tail == 0.0:
            work[k, k + 1] = x0
            continue
        norm = math.sqrt(x0 * x0 + tail)
        beta = -norm if x0 >= 0.0 else norm
        tau = (beta - x0) / beta
        inverse = 1.0 / (x0 - beta)
        work[k, k + 1] = 1.0  # v, with v_0 = 1
        for i in range(k + 2, m):
            work[k, i] = work[i, k] * inverse
        for i in range(k + 1, m):  # p = tau A22 v, from the lower triangle
            work[i, k] = 0.0
        for i in range(k + 1, m):
            vi = work[k, i]
            acc = work[i, i] * vi
            for j in range(k + 1, i):
                aij = work[i, j]
                acc += aij * work[k, j]
                work[j, k] += aij * vi
            work[i, k] += acc
        pv = 0.0
        for i in range(k + 1, m):
            work[i, k] *= tau
            pv += work[i, k] * work[k, i]
        half = -0.5 * tau * pv
        for i in range(k + 1, m):  # w = p - tau/2 (p.v) v
            work[i, k] += half * work[k, i]
        for i in range(k + 1, m):
            vi, wi = work[k, i], work[i, k]
            for j in range(k + 1, i + 1):
                work[i, j] -= vi * work[j, k] + wi * work[k, j]
        work[k, k + 1] = beta
    work[m - 2, m - 1] = work[m - 1, m - 2]
    for j in range(m - 1):  # d into the last row, e into the one before (after d_{m-2})
        work[m - 1, j] = work[j, j]
    for j in range(m - 1):
        work[m - 2, j] = work[j, j + 1]
    work[m - 2, m - 1] = 0.0
    d = work[m - 1]
    e = work[m - 2]
    # 3. root-free implicit QL on e_i^2; blocks that cannot hold a smaller eigenvalue skipped
    for j in range(m - 1):
        e[j] = e[j] * e[j]
    steps = 0
    smallest = math.inf
    tested = -1
    low = 0
    while low < m:
        high = low  # the unreduced block low..high
        while high < m - 1 and e[high] > _EPS2 * (abs(d[high] * d[high + 1]) + 0.25):
            high += 1
        if high == low:  # an eigenvalue
            smallest = min(smallest, d[low])
            low += 1
            continue
        if tested != low and smallest < math.inf:
            tested = low  # T_block - smallest I positive definite: nothing smaller in it
            pivot = d[low] - smallest
            i = low + 1
            while pivot > 0.0 and i <= high:
                pivot = d[i] - smallest - e[i - 1] / pivot
                i += 1
            if pivot > 0.0:
                low = high + 1
                continue
        if high == low + 1:  # a 2 x 2 block: its eigenvalues, the smaller one by the determinant
            a, c = d[low], d[low + 1]
            root = math.sqrt((a - c) * (a - c) + 4.0 * e[low])
            if a + c == 0.0:
                smallest = min(smallest, -0.5 * root)
            else:
                big = 0.5 * (a + c + root) if a + c > 0.0 else 0.5 * (a + c - root)
                smallest = min(smallest, big, (a * c - e[low]) / big)
            low += 2
            continue
        steps += 1
        if steps > _STEPS_PER_EIGENVALUE * m:  # (never seen): a Gershgorin bound of the rest
            for i in range(low, m):
                radius = math.sqrt(e[i - 1]) if i > low else 0.0
                if i < m - 1:
                    radius += math.sqrt(e[i])
                smallest = min(smallest, d[i] - radius)
            break
        if steps == 1 and low == 0:
            shift = 0.0  # a first unshifted step: the smallest |lambda| emerges at the top
        else:  # Wilkinson: the eigenvalue of the top 2 x 2 block nearer d_low
            root_e = math.sqrt(e[low])
            f = (d[low + 1] - d[low]) / (2.0 * root_e)
            r = math.sqrt(f * f + 1.0) if abs(f) < 1e150 else abs(f)
            shift = d[low] - root_e / (f + (r if f >= 0.0 else -r))
        c = 1.0
        s = 0.0
        gamma = d[high] - shift
        p = gamma * gamma
        for i in range(high - 1, low - 1, -1):  # the bulge chased up, e_i^2 and c^2, s^2 only
            bb = e[i]
            r = p + bb
            if i != high - 1:
                e[i + 1] = s * r
            old_c = c
            inverse = 1.0 / r
            c = p * inverse
            s = bb * inverse
            old_gamma = gamma
            gamma = c * (d[i] - shift) - s * old_gamma
            d[i + 1] = old_gamma + (d[i] - gamma)
            p = gamma * gamma / c if c != 0.0 else old_c * bb
        e[low] = s * p
        d[low] = shift + gamma
    return math.ldexp(smallest, exponent) + 0.0  # (+ 0.0: no -0.0)


@inline
def _gram(jac: np.ndarray, keep: np.ndarray, g: np.ndarray) -> None:  # pragma: no cover
    """``g = J diag(keep) J^T`` for one matrix ``jac`` (m, n)."""
    m, n = jac.shape
    for a in range(m):
        for b in range(a, m):
            acc = 0.0
            for k in range(n):
                if keep[k]:
                    acc += jac[a, k] * jac[b, k]
            g[a, b] = acc
            g[b, a] = acc


@inline
def _cholesky_factor(g: np.ndarray) -> None:  # pragma: no cover - compiled
    """Overwrite the lower triangle of an SPD (m, m) ``g`` by its Cholesky factor."""
    m = g.shape[0]
    for j in range(m):
        acc = g[j, j]
        for k in range(j):
            acc -= g[j, k] * g[j, k]
        d = math.sqrt(acc) if acc > 0.0 else 0.0
        g[j, j] = d
        for i in range(j + 1, m):
            acc = g[i, j]
            for k in range(j):
                acc -= g[i, k] * g[j, k]
            g[i, j] = acc / d


@inline
def _cholesky_substitute(g: np.ndarray, rhs: np.ndarray, x: np.ndarray) -> None:  # pragma: no cover
    """Solve ``L L^T x = rhs`` with the factor ``L`` of :func:`_cholesky_factor` in ``g``."""
    m = g.shape[0]
    for i in range(m):
        acc = rhs[i]
        for k in range(i):
            acc -= g[i, k] * x[k]
        x[i] = acc / g[i, i]
    for i in range(m - 1, -1, -1):
        acc = x[i]
        for k in range(i + 1, m):
            acc -= g[k, i] * x[k]
        x[i] = acc / g[i, i]


@inline
def _cholesky_solve(g: np.ndarray, rhs: np.ndarray, x: np.ndarray) -> None:  # pragma: no cover
    """Solve ``g x = rhs`` for an SPD (m, m) ``g``, overwritten by its Cholesky factor."""
    _cholesky_factor(g)
    _cholesky_substitute(g, rhs, x)


@inline
def _above(g: np.ndarray, shift2: float, work: np.ndarray) -> bool:  # pragma: no cover
    """Whether :math:`G - s^2 I` is positive definite, i.e. :math:`\\lambda_{min}(G) > s^2`.

    By a Cholesky factorisation into ``work`` (every pivot positive): far
    cheaper than the eigenvalue, and what a test against a floor needs.
    """
    m = g.shape[0]
    for j in range(m):
        acc = g[j, j] - shift2
        for k in range(j):
            acc -= work[j, k] * work[j, k]
        if not acc > 0.0:
            return False
        d = math.sqrt(acc)
        work[j, j] = d
        for i in range(j + 1, m):
            acc = g[i, j]
            for k in range(j):
                acc -= work[i, k] * work[j, k]
            work[i, j] = acc / d
    return True


@inline
def dls_one(
    jac: np.ndarray,
    rhs: np.ndarray,
    keep: np.ndarray,
    damping2: float,
    threshold2: float,
    constant2: float,
    want_sigma: bool,
    g: np.ndarray,
    work: np.ndarray,
    y: np.ndarray,
    out_x: np.ndarray,
) -> float:  # pragma: no cover - compiled
    """:math:`J^T (J J^T + \\lambda^2 I)^{-1} b` of one matrix (see :func:`dls_kernel`).

    Returns :math:`\\sigma_{min}`; 0 when neither wanted nor needed, and
    ``inf`` when not wanted and :math:`\\sigma_{min}^2 >` ``threshold2``
    (no damping then: a Cholesky test stands in for the eigenvalue).
    """
    m, n = jac.shape
    _gram(jac, keep, g)
    lam2 = constant2
    sigma = 0.0
    if not want_sigma and threshold2 > 0.0 and _above(g, threshold2, work):
        sigma = math.inf
    elif want_sigma or threshold2 > 0.0:
        sigma2 = min_eig_sym(g, work)
        if sigma2 < 0.0:
            sigma2 = 0.0
        sigma = math.sqrt(sigma2)
        if sigma2 < threshold2:
            lam2 += damping2 * (1.0 - sigma2 / threshold2)
    for a in range(m):
        g[a, a] += lam2
    _cholesky_solve(g, rhs, y)
    for k in range(n):
        acc = 0.0
        if keep[k]:
            for a in range(m):
                acc += jac[a, k] * y[a]
        out_x[k] = acc
    return sigma


@inline
def dls_factored(
    jac: np.ndarray,
    rhs: np.ndarray,
    keep: np.ndarray,
    g: np.ndarray,
    y: np.ndarray,
    out_x: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """:math:`J^T (J J^T + \\lambda^2 I)^{-1} b` again, from the factor :func:`dls_one` left.

    After :func:`dls_one` of the same ``jac`` and ``keep``, ``g`` holds the
    Cholesky factor of :math:`J J^T + \\lambda^2 I` (its lower triangle): a
    second right-hand side costs two substitutions, not a Gram matrix, an
    eigenvalue and a factorisation. The very :math:`\\lambda` of the first
    call, as :func:`dls_inverse_kernel` computes it when ``want_sigma`` was set.
    """
    m, n = jac.shape
    _cholesky_substitute(g, rhs, y)
    for k in range(n):
        acc = 0.0
        if keep[k]:
            for a in range(m):
                acc += jac[a, k] * y[a]
        out_x[k] = acc


@jit
def dls_kernel(
    start: int,
    stop: int,
    jac: np.ndarray,
    rhs: np.ndarray,
    keep: np.ndarray,
    damping2: float,
    threshold2: float,
    constant2: float,
    want_sigma: bool,
    out_x: np.ndarray,
    out_sigma: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """Damped least squares :math:`J^T (J J^T + \\lambda^2 I)^{-1} b` of rows ``start:stop``.

    Columns with ``keep[p, k]`` false are zeroed (locked joints) and get 0.
    :math:`\\lambda^2 = c + \\lambda_{max}^2 (1 - \\sigma^2/\\epsilon^2)` below the
    threshold :math:`\\epsilon` (``threshold2`` = :math:`\\epsilon^2`), else
    :math:`c` (``constant2``). ``out_sigma`` gets :math:`\\sigma_{min}` when
    ``want_sigma``; otherwise, with a threshold, ``inf`` where
    :math:`\\sigma_{min} > \\epsilon` (no damping: a Cholesky test) and
    :math:`\\sigma_{min}` below it; 0 without a threshold.
    """
    m = jac.shape[1]
    g = np.empty((m, m))
    work = np.empty((m, m))
    y = np.empty(m)
    for p in range(start, stop):
        out_sigma[p] = dls_one(
            jac[p],
            rhs[p],
            keep[p],
            damping2,
            threshold2,
            constant2,
            want_sigma,
            g,
            work,
            y,
            out_x[p],
        )


@jit
def dls_inverse_kernel(
    start: int,
    stop: int,
    jac: np.ndarray,
    damping2: float,
    threshold2: float,
    constant2: float,
    out_inverse: np.ndarray,
    out_sigma: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """Singularity-robust inverses :math:`J^T (J J^T + \\lambda^2 I)^{-1}` of rows ``start:stop``.

    Column ``a`` of ``out_inverse[p]`` (n, m) is :func:`dls_kernel`'s
    solution for the right-hand side :math:`e_a` with ``want_sigma`` and every
    column kept, the very same operations: the Gram matrix, its smallest
    eigenvalue and its Cholesky factor are computed once for the m
    right-hand sides instead of once each. ``out_sigma[p]`` gets
    :math:`\\sigma_{min}`.
    """
    m, n = jac.shape[1], jac.shape[2]
    g = np.empty((m, m))
    work = np.empty((m, m))
    y = np.empty(m)
    unit = np.zeros(m)
    keep = np.ones(n, dtype=np.bool_)
    for p in range(start, stop):
        _gram(jac[p], keep, g)
        lam2 = constant2
        sigma2 = min_eig_sym(g, work)
        if sigma2 < 0.0:
            sigma2 = 0.0
        out_sigma[p] = math.sqrt(sigma2)
        if sigma2 < threshold2:
            lam2 += damping2 * (1.0 - sigma2 / threshold2)
        for a in range(m):
            g[a, a] += lam2
        _cholesky_factor(g)
        for a in range(m):
            unit[:] = 0.0
            unit[a] = 1.0
            _cholesky_substitute(g, unit, y)
            for k in range(n):
                acc = 0.0
                for b in range(m):
                    acc += jac[p, b, k] * y[b]
                out_inverse[p, k, a] = acc


@jit
def gram_sigma_kernel(
    start: int, stop: int, jac: np.ndarray, keep: np.ndarray, out: np.ndarray
) -> None:  # pragma: no cover - compiled
    """:math:`\\sigma_{min}` of rows ``start:stop`` (kept columns only), m <= n."""
    m = jac.shape[1]
    g = np.empty((m, m))
    work = np.empty((m, m))
    for p in range(start, stop):
        _gram(jac[p], keep[p], g)
        sigma2 = min_eig_sym(g, work)
        out[p] = 0.0 if sigma2 < 0.0 else math.sqrt(sigma2)  # NaN stays NaN


@jit
def reduced_sigma_kernel(
    start: int, stop: int, jac: np.ndarray, out: np.ndarray
) -> None:  # pragma: no cover - compiled
    """:math:`\\sigma_{min}` of each row with column ``j`` removed, into ``out[j, p]``."""
    m, n = jac.shape[1], jac.shape[2]
    gj = np.empty((m, m))
    work = np.empty((m, m))
    for p in range(start, stop):
        for j in range(n):
            for a in range(m):
                for b in range(a, m):
                    acc = 0.0
                    for k in range(n):
                        if k != j:
                            acc += jac[p, a, k] * jac[p, b, k]
                    gj[a, b] = acc
                    gj[b, a] = acc
            sigma2 = min_eig_sym(gj, work)
            out[j, p] = 0.0 if sigma2 < 0.0 else math.sqrt(sigma2)  # NaN stays NaN


@jit
def reduced_above_kernel(
    start: int, stop: int, jac: np.ndarray, floor2: float, out: np.ndarray
) -> None:  # pragma: no cover - compiled
    """Whether :math:`\\sigma_{min}^2 >` ``floor2`` with column ``j`` removed, into ``out[j, p]``.

    The Cholesky test of :func:`_above`, not the eigenvalue.
    """
    m, n = jac.shape[1], jac.shape[2]
    gj = np.empty((m, m))
    work = np.empty((m, m))
    for p in range(start, stop):
        for j in range(n):
            for a in range(m):
                for b in range(a, m):
                    acc = 0.0
                    for k in range(n):
                        if k != j:
                            acc += jac[p, a, k] * jac[p, b, k]
                    gj[a, b] = acc
                    gj[b, a] = acc
            out[j, p] = _above(gj, floor2, work)
