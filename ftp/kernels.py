"""Compiled loops of the hot path (numba), one posture or matrix at a time.

The planner and the verifier evaluate the kinematics and the damped
least-squares law of thousands of postures per path step, each with matrices
of at most 6 x 7 entries. numpy's batched routines carry a per-matrix
overhead far larger than the arithmetic for such sizes, and Pinocchio
evaluates one posture per Python call. These kernels loop over the batch in
machine code instead; each row is independent, so :func:`run_rows` splits
large batches over threads (the kernels release the GIL).

Every kernel writes into arrays its caller allocates; the callers are
:class:`ftp.model.kinematics.SerialChain` and the functions of :mod:`ftp.linalg`,
which keep the numpy-facing API. Pinocchio stays the reference:
``tests/test_kinematics.py`` checks the chain kernel against it to 1e-12 on
every shipped arm; ``tests/test_kernels.py`` checks the linear algebra
against numpy's SVD and solver, the log map against scipy, whole alternate
trajectories against a re-implementation with Pinocchio and numpy, and the
mesh kernels against the numpy code they replace.

Compiled code is cached on disk (``cache=True``, numba's ``__pycache__``
beside this file or ``NUMBA_CACHE_DIR``): the first run on a machine (or
after this file changes) compiles the kernels once, about 25 s on a 2-core
machine; later processes load them in well under a second.

The number of threads is ``FTP_THREADS`` when set (``1`` runs everything on
the calling thread), else the cores this process may use.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numba as nb
import numpy as np

from .exceptions import InvalidSetting

__all__ = [
    "PARALLEL_ROWS",
    "KIND_POSITION",
    "KIND_POSE",
    "KIND_AXIS",
    "thread_count",
    "run_rows",
    "chain_kernel",
    "rotvec_kernel",
    "min_eig_sym",
    "dls_kernel",
    "gram_sigma_kernel",
    "reduced_sigma_kernel",
    "reduced_above_kernel",
    "alternate_kernel",
    "newton_kernel",
    "project_kernel",
    "level_kernel",
    "group_argmin",
    "ladder_kernel",
]

#: Rows below which a batch stays on the calling thread.
PARALLEL_ROWS = 256

_jit = nb.njit(cache=True, nogil=True, fastmath=False, error_model="numpy")
#: Helpers of the kernels, inlined into them: half the time of a call (arrays passed
#: as arguments cost more than the arithmetic here), at twice the first compile.
_inline = nb.njit(cache=True, nogil=True, fastmath=False, error_model="numpy", inline="always")
_pool: ThreadPoolExecutor | None = None
_pool_pid = -1


def thread_count() -> int:
    """Threads the kernels use: ``FTP_THREADS``, else the usable cores.

    Raises:
        InvalidSetting: If ``FTP_THREADS`` is not a positive integer.
    """
    text = os.environ.get("FTP_THREADS")
    if text is None or text == "":
        try:
            return max(1, len(os.sched_getaffinity(0)))
        except AttributeError:  # pragma: no cover - not Linux
            return max(1, os.cpu_count() or 1)
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise InvalidSetting("FTP_THREADS", text, "must be a positive integer (1: no threads)")
    return value


def run_rows(kernel: Callable[..., None], rows: int, *arrays: Any) -> None:
    """Run ``kernel(start, stop, *arrays)`` over ``range(rows)`` in contiguous blocks.

    One block per thread (:func:`thread_count`) when the batch has at least
    :data:`PARALLEL_ROWS` rows, else one call on this thread. The kernels
    write disjoint rows of their outputs, so the blocks do not interact.
    """
    threads = 1 if rows < 2 * PARALLEL_ROWS else min(thread_count(), rows // PARALLEL_ROWS)
    if threads <= 1:
        kernel(0, rows, *arrays)
        return
    global _pool, _pool_pid
    # a forked child inherits the pool but not its threads: it makes its own
    if _pool is None or _pool_pid != os.getpid() or _pool._max_workers < threads:  # noqa: SLF001
        _pool = ThreadPoolExecutor(max_workers=threads, thread_name_prefix="ftp-kernel")
        _pool_pid = os.getpid()
    bounds = np.linspace(0, rows, threads + 1).astype(int)
    futures = [
        _pool.submit(kernel, int(a), int(b), *arrays) for a, b in zip(bounds[:-1], bounds[1:])
    ]
    for future in futures:
        future.result()


# -- kinematics ---------------------------------------------------------------


@_inline
def _chain_one(
    q: np.ndarray,
    rot0: np.ndarray,
    trans0: np.ndarray,
    tip_rot: np.ndarray,
    tip_trans: np.ndarray,
    want_jacobian: bool,
    want_rotation: bool,
    rot: np.ndarray,
    nxt: np.ndarray,
    origins: np.ndarray,
    axes: np.ndarray,
    out_rot: np.ndarray,
    out_pos: np.ndarray,
    out_jac: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """Tip pose and world-aligned Jacobian (6, n) of one posture ``q`` (n,).

    ``rot``, ``nxt`` (3, 3), ``origins``, ``axes`` (n, 3) are scratch.
    """
    n = q.shape[0]
    pos0 = 0.0
    pos1 = 0.0
    pos2 = 0.0
    for a in range(3):
        for b in range(3):
            rot[a, b] = 1.0 if a == b else 0.0
    for i in range(n):
        t0, t1, t2 = trans0[i, 0], trans0[i, 1], trans0[i, 2]
        pos0 += rot[0, 0] * t0 + rot[0, 1] * t1 + rot[0, 2] * t2
        pos1 += rot[1, 0] * t0 + rot[1, 1] * t1 + rot[1, 2] * t2
        pos2 += rot[2, 0] * t0 + rot[2, 1] * t1 + rot[2, 2] * t2
        for a in range(3):
            r0, r1, r2 = rot[a, 0], rot[a, 1], rot[a, 2]
            for b in range(3):
                nxt[a, b] = r0 * rot0[i, 0, b] + r1 * rot0[i, 1, b] + r2 * rot0[i, 2, b]
        c = math.cos(q[i])
        s = math.sin(q[i])
        origins[i, 0] = pos0
        origins[i, 1] = pos1
        origins[i, 2] = pos2
        for a in range(3):
            axes[i, a] = nxt[a, 2]
            x = nxt[a, 0]
            y = nxt[a, 1]
            rot[a, 0] = c * x + s * y
            rot[a, 1] = c * y - s * x
            rot[a, 2] = nxt[a, 2]
    t0, t1, t2 = tip_trans[0], tip_trans[1], tip_trans[2]
    out_pos[0] = pos0 + rot[0, 0] * t0 + rot[0, 1] * t1 + rot[0, 2] * t2
    out_pos[1] = pos1 + rot[1, 0] * t0 + rot[1, 1] * t1 + rot[1, 2] * t2
    out_pos[2] = pos2 + rot[2, 0] * t0 + rot[2, 1] * t1 + rot[2, 2] * t2
    if want_rotation:
        for a in range(3):
            for b in range(3):
                out_rot[a, b] = (
                    rot[a, 0] * tip_rot[0, b]
                    + rot[a, 1] * tip_rot[1, b]
                    + rot[a, 2] * tip_rot[2, b]
                )
    if want_jacobian:
        for i in range(n):
            lx = out_pos[0] - origins[i, 0]
            ly = out_pos[1] - origins[i, 1]
            lz = out_pos[2] - origins[i, 2]
            zx, zy, zz = axes[i, 0], axes[i, 1], axes[i, 2]
            out_jac[0, i] = zy * lz - zz * ly
            out_jac[1, i] = zz * lx - zx * lz
            out_jac[2, i] = zx * ly - zy * lx
            if want_rotation:
                out_jac[3, i] = zx
                out_jac[4, i] = zy
                out_jac[5, i] = zz


@_jit
def chain_kernel(
    start: int,
    stop: int,
    q: np.ndarray,
    rot0: np.ndarray,
    trans0: np.ndarray,
    tip_rot: np.ndarray,
    tip_trans: np.ndarray,
    want_jacobian: bool,
    want_rotation: bool,
    out_rot: np.ndarray,
    out_pos: np.ndarray,
    out_jac: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """Tip poses (N, 3, 3), positions (N, 3), Jacobians (N, 6, n) of rows ``start:stop``.

    See :class:`ftp.model.kinematics.SerialChain` for the recursion. ``out_rot``
    is only written when ``want_rotation`` (it may then be (1, 3, 3)).
    """
    n = q.shape[1]
    rot = np.empty((3, 3))
    nxt = np.empty((3, 3))
    origins = np.empty((n, 3))
    axes = np.empty((n, 3))
    for p in range(start, stop):
        _chain_one(
            q[p],
            rot0,
            trans0,
            tip_rot,
            tip_trans,
            want_jacobian,
            want_rotation,
            rot,
            nxt,
            origins,
            axes,
            out_rot[p if want_rotation else 0],
            out_pos[p],
            out_jac[p],
        )


@_inline
def _rotvec_one(rel: np.ndarray, out: np.ndarray) -> None:  # pragma: no cover - compiled
    """Rotation vector :math:`\\log(R)^\\vee` (3,) of one rotation ``rel`` (3, 3).

    The unit quaternion by Shepperd's method (the largest of the four
    candidates, as scipy does), made to have ``w >= 0``, then
    :math:`\\phi = \\vartheta\\, v / \\sin(\\vartheta / 2)` with
    :math:`\\vartheta = 2\\,\\operatorname{atan2}(|v|, w)`, by its series
    :math:`2 + \\vartheta^2/12 + 7\\vartheta^4/2880` for
    :math:`\\vartheta \\le 10^{-3}` (scipy's ``Rotation.as_rotvec``).
    """
    m00, m01, m02 = rel[0, 0], rel[0, 1], rel[0, 2]
    m10, m11, m12 = rel[1, 0], rel[1, 1], rel[1, 2]
    m20, m21, m22 = rel[2, 0], rel[2, 1], rel[2, 2]
    trace = m00 + m11 + m22
    best = 0  # argmax of (m00, m11, m22, trace), first on ties as scipy's
    value = m00
    if m11 > value:
        best, value = 1, m11
    if m22 > value:
        best, value = 2, m22
    if trace > value:
        best, value = 3, trace
    if best == 3:
        x = m21 - m12
        y = m02 - m20
        z = m10 - m01
        w = 1.0 + trace
    elif best == 0:
        x = 1.0 + m00 - m11 - m22
        y = m01 + m10
        z = m02 + m20
        w = m21 - m12
    elif best == 1:
        x = m01 + m10
        y = 1.0 - m00 + m11 - m22
        z = m12 + m21
        w = m02 - m20
    else:
        x = m02 + m20
        y = m12 + m21
        z = 1.0 - m00 - m11 + m22
        w = m10 - m01
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x / norm, y / norm, z / norm, w / norm
    if w < 0.0:
        x, y, z, w = -x, -y, -z, -w
    vnorm = math.sqrt(x * x + y * y + z * z)
    angle = 2.0 * math.atan2(vnorm, w)
    if angle <= 1e-3:
        a2 = angle * angle
        scale = 2.0 + a2 / 12.0 + 7.0 * a2 * a2 / 2880.0
    else:
        scale = angle / math.sin(angle / 2.0)
    out[0] = scale * x
    out[1] = scale * y
    out[2] = scale * z


@_jit
def rotvec_kernel(
    start: int, stop: int, rel: np.ndarray, out: np.ndarray
) -> None:  # pragma: no cover - compiled
    """Rotation vectors (N, 3) of rows ``start:stop`` of ``rel`` (N, 3, 3) (:func:`_rotvec_one`)."""
    for p in range(start, stop):
        _rotvec_one(rel[p], out[p])


# -- small symmetric matrices -------------------------------------------------


@_inline
def min_eig_sym(g: np.ndarray, work: np.ndarray) -> float:  # pragma: no cover - compiled
    """Smallest eigenvalue of the symmetric (m, m) matrix ``g`` (not modified).

    Closed forms for m <= 2; cyclic Jacobi rotations otherwise (``work`` is
    an (m, m) scratch array), swept until the off-diagonal part is below
    ``1e-30`` of the matrix's squared Frobenius norm: for these sizes a few
    sweeps, accurate to rounding like LAPACK's ``syevd``.
    """
    m = g.shape[0]
    if m == 1:
        return g[0, 0]
    if m == 2:
        a, b, c = g[0, 0], g[0, 1], g[1, 1]
        half = 0.5 * (a - c)
        return 0.5 * (a + c) - math.sqrt(half * half + b * b)
    total = 0.0
    for i in range(m):
        for j in range(m):
            work[i, j] = g[i, j]
            total += g[i, j] * g[i, j]
    for _sweep in range(50):
        off = 0.0
        for i in range(m):
            for j in range(i + 1, m):
                off += work[i, j] * work[i, j]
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
                for k in range(m):
                    wki = work[k, i]
                    wkj = work[k, j]
                    work[k, i] = c * wki - s * wkj
                    work[k, j] = s * wki + c * wkj
                for k in range(m):
                    wik = work[i, k]
                    wjk = work[j, k]
                    work[i, k] = c * wik - s * wjk
                    work[j, k] = s * wik + c * wjk
    smallest = work[0, 0]
    for i in range(1, m):
        if work[i, i] < smallest:
            smallest = work[i, i]
    return smallest


@_inline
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


@_inline
def _cholesky_solve(g: np.ndarray, rhs: np.ndarray, x: np.ndarray) -> None:  # pragma: no cover
    """Solve ``g x = rhs`` for an SPD (m, m) ``g``, overwritten by its Cholesky factor."""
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


@_inline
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


@_inline
def _dls_one(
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


@_jit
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
        out_sigma[p] = _dls_one(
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


@_jit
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


@_jit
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


# -- alternate trajectories ---------------------------------------------------

#: Task-space kinds the alternate-trajectory kernel evaluates itself
#: (:attr:`ftp.model.task_space.TaskSpace.kernel_kind`).
KIND_POSITION = 0  # the first position_dim coordinates of the tip position
KIND_POSE = 1  # position, then log(R_d R^T) with the angular Jacobian rows
KIND_AXIS = 2  # position, then the tool axis's direction error (ftp.model.task_space.ToolAxis)


@_inline
def _angle_over_sine(s: float, c: float) -> float:  # pragma: no cover - compiled
    """:math:`\\operatorname{atan2}(s, c) / s`, by its series near s = 0, c > 0 (ToolAxis)."""
    if s < 1e-4 and c > 0.0:
        q = (s / c) ** 2
        return (1.0 - q / 3.0 + q * q / 5.0) / c
    return math.atan2(s, c) / max(s, 1e-300)


@_inline
def _gain_slope(s: float, c: float) -> float:  # pragma: no cover - compiled
    """:math:`(c s / (s^2 + c^2) - \\vartheta) / s^3`, by its series near s = 0, c > 0."""
    if s < 1e-4 and c > 0.0:
        return -2.0 / (3.0 * c**3) + 0.8 * s * s / c**5
    s_safe = max(s, 1e-100)
    return (c * s_safe / (s_safe * s_safe + c * c) - math.atan2(s_safe, c)) / s_safe**3


@_inline
def _task_one(
    kind: int,
    position_dim: int,
    rotation_goal: np.ndarray,
    target: np.ndarray,
    tip_rot: np.ndarray,
    tip_pos: np.ndarray,
    jac6: np.ndarray,
    rel: np.ndarray,
    err: np.ndarray,
    task_jac: np.ndarray,
) -> float:  # pragma: no cover - compiled
    """Task error and Jacobian of one posture (see :mod:`ftp.model.task_space`); returns |e|."""
    n = jac6.shape[1]
    norm2 = 0.0
    for a in range(position_dim):
        err[a] = target[a] - tip_pos[a]
        norm2 += err[a] * err[a]
        for k in range(n):
            task_jac[a, k] = jac6[a, k]
    if kind == KIND_POSE:
        for a in range(3):
            for b in range(3):
                rel[a, b] = (
                    rotation_goal[a, 0] * tip_rot[b, 0]
                    + rotation_goal[a, 1] * tip_rot[b, 1]
                    + rotation_goal[a, 2] * tip_rot[b, 2]
                )
        _rotvec_one(rel, err[position_dim:])
        for a in range(3):
            e = err[position_dim + a]
            norm2 += e * e
            for k in range(n):
                task_jac[position_dim + a, k] = jac6[3 + a, k]
    elif kind == KIND_AXIS:
        # rotation_goal rows: the tool axis t (tip frame), u, v, d (world; u x v = d)
        ax = tip_rot[0, 0] * rotation_goal[0, 0] + tip_rot[0, 1] * rotation_goal[0, 1]
        ax += tip_rot[0, 2] * rotation_goal[0, 2]
        ay = tip_rot[1, 0] * rotation_goal[0, 0] + tip_rot[1, 1] * rotation_goal[0, 1]
        ay += tip_rot[1, 2] * rotation_goal[0, 2]
        az = tip_rot[2, 0] * rotation_goal[0, 0] + tip_rot[2, 1] * rotation_goal[0, 1]
        az += tip_rot[2, 2] * rotation_goal[0, 2]
        ux, uy, uz = rotation_goal[1, 0], rotation_goal[1, 1], rotation_goal[1, 2]
        vx, vy, vz = rotation_goal[2, 0], rotation_goal[2, 1], rotation_goal[2, 2]
        dx, dy, dz = rotation_goal[3, 0], rotation_goal[3, 1], rotation_goal[3, 2]
        along_u = ax * ux + ay * uy + az * uz
        along_v = ax * vx + ay * vy + az * vz
        w0, w1 = along_v, -along_u  # (u, v) components of a x d
        sine = math.hypot(along_u, along_v)
        cosine = ax * dx + ay * dy + az * dz
        flipped = sine < 1e-300 and cosine <= 0.0
        gain = _angle_over_sine(sine, cosine)
        if flipped:
            err[position_dim], err[position_dim + 1] = math.pi, 0.0
        else:
            err[position_dim], err[position_dim + 1] = gain * w0, gain * w1
        norm2 += err[position_dim] ** 2 + err[position_dim + 1] ** 2
        curvature = _gain_slope(sine, cosine)
        radius2 = sine * sine + cosine * cosine
        for k in range(n):
            if flipped:
                task_jac[position_dim, k] = 0.0
                task_jac[position_dim + 1, k] = 0.0
                continue
            ox, oy, oz = jac6[3, k], jac6[4, k], jac6[5, k]
            # a' = omega_k x a
            bx = oy * az - oz * ay
            by = oz * ax - ox * az
            bz = ox * ay - oy * ax
            wd0 = vx * bx + vy * by + vz * bz
            wd1 = -(ux * bx + uy * by + uz * bz)
            cd = dx * bx + dy * by + dz * bz
            wwd = w0 * wd0 + w1 * wd1
            common = curvature * wwd - cd / radius2
            task_jac[position_dim, k] = -(gain * wd0 + w0 * common)
            task_jac[position_dim + 1, k] = -(gain * wd1 + w1 * common)
    return math.sqrt(norm2)


@_inline
def _scratch(n: int, dim: int) -> tuple[np.ndarray, ...]:  # pragma: no cover - compiled
    """Work arrays of :func:`_evaluate` and :func:`_dls_one` for n joints, task dimension dim.

    ``(rot, nxt, origins, axes, tip_rot, tip_pos, jac6, rel, err, task_jac, g, work, y)``.
    """
    return (
        np.empty((3, 3)),
        np.empty((3, 3)),
        np.empty((n, 3)),
        np.empty((n, 3)),
        np.empty((3, 3)),
        np.empty(3),
        np.zeros((6, n)),
        np.empty((3, 3)),
        np.empty(dim),
        np.empty((dim, n)),
        np.empty((dim, dim)),
        np.empty((dim, dim)),
        np.empty(dim),
    )


@_inline
def _evaluate(
    q: np.ndarray,
    target: np.ndarray,
    want_jacobian: bool,
    chain: tuple[np.ndarray, ...],
    kind: int,
    position_dim: int,
    rotation_goal: np.ndarray,
    s: tuple[np.ndarray, ...],
) -> float:  # pragma: no cover - compiled
    """Task error ``s[8]`` and Jacobian ``s[9]`` of one posture; returns |e|.

    ``chain`` is ``(rot0, trans0, tip_rot, tip_trans)``, ``s`` from :func:`_scratch`.
    """
    _chain_one(
        q, chain[0], chain[1], chain[2], chain[3], want_jacobian, kind != KIND_POSITION,
        s[0], s[1], s[2], s[3], s[4], s[5], s[6],
    )  # fmt: skip
    return _task_one(kind, position_dim, rotation_goal, target, s[4], s[5], s[6], s[7], s[8], s[9])


@_inline
def _advance(q: np.ndarray, dq: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> bool:
    """``q += dq``; whether every joint is then within ``[lower, upper]`` (NaN is not)."""
    inside = True
    for k in range(q.shape[0]):
        q[k] += dq[k]
        if not (q[k] >= lower[k] and q[k] <= upper[k]):
            inside = False
    return inside


@_jit
def alternate_kernel(
    start: int,
    stop: int,
    q_start: np.ndarray,
    keep: np.ndarray,
    targets: np.ndarray,
    first: int,
    extra: int,
    rot0: np.ndarray,
    trans0: np.ndarray,
    tip_rot: np.ndarray,
    tip_trans: np.ndarray,
    kind: int,
    position_dim: int,
    dim: int,
    rotation_goal: np.ndarray,
    damping2: float,
    threshold2: float,
    sigma_floor: float,
    lower: np.ndarray,
    upper: np.ndarray,
    landing_tolerance: float,
    out_q: np.ndarray,
    out_flags: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """Alternate trajectories of rows ``start:stop`` (see ``trace_alternate_causes``).

    Row ``p`` starts at ``q_start[p]`` with the joints where ``keep[p]`` is
    false locked; it takes one damped least-squares step toward each of the
    ``S`` sub-step targets ``targets[:S]`` and ``first`` steps toward the goal
    ``targets[S]`` (``targets`` has ``S + 1`` rows), then up to ``extra``
    more while it is within limits and above the floor and farther than
    ``landing_tolerance`` from the goal. ``out_q[p]`` gets the end posture,
    ``out_flags[p]`` (in limits, above floor, landed). ``lower``/``upper``
    are the limits with the margin already applied.
    """
    n = q_start.shape[1]
    steps = targets.shape[0] - 1
    w = _scratch(n, dim)
    err, task_jac, g, work, y = w[8], w[9], w[10], w[11], w[12]
    dq = np.empty(n)
    goal = targets[steps]
    chain = (rot0, trans0, tip_rot, tip_trans)
    # sigma_min itself only where the floor is above the damping threshold
    # (else sigma^2 > threshold^2, a Cholesky test, settles both)
    exact = sigma_floor * sigma_floor > threshold2
    for p in range(start, stop):
        q = out_q[p]
        for k in range(n):
            q[k] = q_start[p, k]
        in_limits = True
        above = True
        for s in range(steps + first):
            target = targets[s] if s < steps else goal
            _evaluate(q, target, True, chain, kind, position_dim, rotation_goal, w)
            sigma = _dls_one(
                task_jac, err, keep[p], damping2, threshold2, 0.0, exact, g, work, y, dq
            )
            above = above and sigma >= sigma_floor
            in_limits = _advance(q, dq, lower, upper) and in_limits
        distance = _evaluate(q, goal, True, chain, kind, position_dim, rotation_goal, w)
        landed = distance < landing_tolerance
        done = 0
        while in_limits and above and not landed and done < extra:
            sigma = _dls_one(
                task_jac, err, keep[p], damping2, threshold2, 0.0, exact, g, work, y, dq
            )
            above = sigma >= sigma_floor
            in_limits = _advance(q, dq, lower, upper) and in_limits
            distance = _evaluate(q, goal, True, chain, kind, position_dim, rotation_goal, w)
            landed = distance < landing_tolerance
            done += 1
        out_flags[p, 0] = in_limits
        out_flags[p, 1] = above
        out_flags[p, 2] = landed


@_jit
def newton_kernel(
    start: int,
    stop: int,
    q: np.ndarray,
    keep: np.ndarray,
    target: np.ndarray,
    rot0: np.ndarray,
    trans0: np.ndarray,
    tip_rot: np.ndarray,
    tip_trans: np.ndarray,
    kind: int,
    position_dim: int,
    dim: int,
    rotation_goal: np.ndarray,
    constant2: float,
    want_step: bool,
    out_step: np.ndarray,
    out_residual: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """Residual :math:`|p - f(\\theta)|` and least-norm Newton step of rows ``start:stop``.

    The step is :math:`J^T (J J^T + c I)^{-1} (p - f)` over the joints with
    ``keep`` true (the others get 0), the projections' step
    (:func:`ftp.preimage.tracing.project`); only the residual when not
    ``want_step``.
    """
    w = _scratch(q.shape[1], dim)
    err, task_jac, g, work, y = w[8], w[9], w[10], w[11], w[12]
    chain = (rot0, trans0, tip_rot, tip_trans)
    for p in range(start, stop):
        out_residual[p] = _evaluate(
            q[p], target, want_step, chain, kind, position_dim, rotation_goal, w
        )
        if want_step:
            _dls_one(task_jac, err, keep, 0.0, 0.0, constant2, False, g, work, y, out_step[p])


# -- preimage meshes ----------------------------------------------------------

_PI = math.pi
_TWO_PI = 2.0 * math.pi


@_inline
def _wrap(angle: float) -> float:  # pragma: no cover - compiled
    """:math:`((x + \\pi) \\bmod 2\\pi) - \\pi`, float ``%`` as numpy computes it."""
    return (angle + _PI) % _TWO_PI - _PI


@_inline
def _fraction(ga: float, gb: float) -> float:  # pragma: no cover - compiled
    """Where g crosses 0 from ``ga`` to ``gb``, in [0, 1] (0 when they are equal)."""
    span = gb - ga
    value = -ga / span if span > 0.0 else 0.0
    return min(max(value, 0.0), 1.0)


@_jit
def level_kernel(
    start: int,
    stop: int,
    postures: np.ndarray,
    tri: np.ndarray,
    x: np.ndarray,
    joint: int,
    out_weights: np.ndarray,
    out_distance: np.ndarray,
    out_angle: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """:func:`ftp.preimage.mesh.level_segment` for rows ``start:stop``, one triangle each."""
    n = postures.shape[1]
    e1 = np.empty(n)
    e2 = np.empty(n)
    g = np.empty(3)
    corner_u = (0.0, 1.0, 0.0)
    corner_v = (0.0, 0.0, 1.0)
    for p in range(start, stop):
        a, b, c = tri[p, 0], tri[p, 1], tri[p, 2]
        for i in range(n):
            e1[i] = _wrap(postures[b, i] - postures[a, i])
            e2[i] = _wrap(postures[c, i] - postures[a, i])
        g0 = _wrap(postures[a, joint] - x[p, joint])
        g[0] = g0
        g[1] = g0 + e1[joint]
        g[2] = g0 + e2[joint]
        level = min(max(0.0, min(g[0], g[1], g[2])), max(g[0], g[1], g[2]))
        for i in range(3):
            g[i] -= level
        # stable argsort of three values
        lo, mid, hi = 0, 1, 2
        if g[mid] < g[lo]:
            lo, mid = mid, lo
        if g[hi] < g[mid]:
            mid, hi = hi, mid
            if g[mid] < g[lo]:
                lo, mid = mid, lo
        gl, gm, gh = g[lo], g[mid], g[hi]
        clu, clv = corner_u[lo], corner_v[lo]
        cmu, cmv = corner_u[mid], corner_v[mid]
        chu, chv = corner_u[hi], corner_v[hi]
        f = _fraction(gl, gh)
        pu, pv = clu + f * (chu - clu), clv + f * (chv - clv)
        if gm >= 0.0:
            if gm > gl:
                f = _fraction(gl, gm)
                qu, qv = clu + f * (cmu - clu), clv + f * (cmv - clv)
            else:
                qu, qv = cmu, cmv
        else:
            f = _fraction(gm, gh)
            qu, qv = cmu + f * (chu - cmu), cmv + f * (chv - cmv)
        if gh <= gl:
            pu, pv, qu, qv = clu, clv, chu, chv
        # closest point of the segment PQ to x (segment_point, on the torus)
        dv = 0.0
        vv = 0.0
        for i in range(n):
            pi = pu * e1[i] + pv * e2[i]
            qi = qu * e1[i] + qv * e2[i]
            di = _wrap(_wrap(x[p, i] - postures[a, i]) - pi)
            vi = _wrap(qi - pi)
            dv += di * vi
            vv += vi * vi
        s = min(max(dv / (vv if vv > 0.0 else 1.0), 0.0), 1.0)
        dist2 = 0.0
        for i in range(n):
            pi = pu * e1[i] + pv * e2[i]
            qi = qu * e1[i] + qv * e2[i]
            di = _wrap(_wrap(x[p, i] - postures[a, i]) - pi)
            vi = _wrap(qi - pi)
            r = di - s * vi
            dist2 += r * r
        u = pu + s * (qu - pu)
        v = pv + s * (qv - pv)
        out_weights[p, 0] = 1.0 - (u + v)
        out_weights[p, 1] = u
        out_weights[p, 2] = v
        out_distance[p] = math.sqrt(dist2)
        out_angle[p] = abs(level)


@_jit
def group_argmin(
    groups: np.ndarray, values: np.ndarray, count: int
) -> np.ndarray:  # pragma: no cover
    """Per group ``g < count``, the index of its smallest value (the first on ties), or -1.

    The head of each group in ``np.lexsort((values, groups))`` order.
    """
    best = np.full(count, -1, dtype=np.int64)
    for i in range(groups.shape[0]):
        g = groups[i]
        b = best[g]
        if b < 0 or values[i] < values[b]:
            best[g] = i
    return best


@_jit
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


@_jit
def project_kernel(
    start: int,
    stop: int,
    q: np.ndarray,
    keep: np.ndarray,
    target: np.ndarray,
    iterations: int,
    max_step: float,
    tol: float,
    rot0: np.ndarray,
    trans0: np.ndarray,
    tip_rot: np.ndarray,
    tip_trans: np.ndarray,
    kind: int,
    position_dim: int,
    dim: int,
    rotation_goal: np.ndarray,
    constant2: float,
    out_ok: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """Newton projection of rows ``start:stop`` of ``q`` onto :math:`f = p`, in place, each alone.

    Per row what :func:`ftp.preimage.tracing.project` does to a batch of one:
    up to ``iterations`` least-norm steps (clipped to ``max_step``) until the
    residual is below ``tol``; the row is then wrapped and ``out_ok`` says
    whether it converged.
    """
    n = q.shape[1]
    w = _scratch(n, dim)
    err, task_jac, g, work, y = w[8], w[9], w[10], w[11], w[12]
    step = np.empty(n)
    chain = (rot0, trans0, tip_rot, tip_trans)
    for p in range(start, stop):
        row = q[p]
        converged = False
        for _ in range(iterations):
            residual = _evaluate(row, target, True, chain, kind, position_dim, rotation_goal, w)
            if residual < tol:
                converged = True
                break
            _dls_one(task_jac, err, keep, 0.0, 0.0, constant2, False, g, work, y, step)
            norm2 = 0.0
            for k in range(n):
                norm2 += step[k] * step[k]
            scale = min(1.0, max_step / max(math.sqrt(norm2), 1e-300))
            for k in range(n):
                row[k] = row[k] + step[k] * scale
        if not converged:
            residual = _evaluate(row, target, False, chain, kind, position_dim, rotation_goal, w)
            converged = residual < tol
        for k in range(n):
            row[k] = _wrap(row[k])
        out_ok[p] = converged


@_inline
def _torus_distance(x: np.ndarray, y: np.ndarray) -> float:  # pragma: no cover - compiled
    """:math:`\\lVert \\mathrm{wrap}(x - y) \\rVert` of two postures."""
    acc = 0.0
    for k in range(x.shape[0]):
        d = _wrap(x[k] - y[k])
        acc += d * d
    return math.sqrt(acc)


@_jit
def ladder_kernel(qa: np.ndarray, qb: np.ndarray) -> np.ndarray:  # pragma: no cover - compiled
    """The marching choices of :func:`ftp.preimage.mesh._ladder` between two loops.

    Walking both loops once, entry ``t`` is true when the t-th triangle
    advances on loop a (its new vertex is ``a[i + 1]``), false when on b: a
    advances while it is behind, or while its next vertex is no farther from
    b's current one than b's next is from a's current one.
    """
    m, p = qa.shape[0], qb.shape[0]
    out = np.empty(m + p, dtype=np.bool_)
    i = 0
    j = 0
    t = 0
    while i < m or j < p:
        if j >= p:
            advance = True
        elif i >= m:
            advance = False
        else:
            advance = _torus_distance(qa[(i + 1) % m], qb[j % p]) <= _torus_distance(
                qb[(j + 1) % p], qa[i % m]
            )
        out[t] = advance
        t += 1
        if advance:
            i += 1
        else:
            j += 1
    return out
