"""Compiled loops of the hot path (numba), one posture or matrix at a time.

The planner and the verifier evaluate the kinematics and the damped
least-squares law of thousands of postures per path step, each with matrices
of at most 6 x 7 entries. numpy's batched routines carry a per-matrix
overhead far larger than the arithmetic for such sizes, and Pinocchio
evaluates one posture per Python call. These kernels loop over the batch in
machine code instead; each row is independent, so :func:`run_rows` splits
large batches over threads (the kernels release the GIL).

One concept per module: :mod:`~ftp.kernels.threads` (how many threads, a
batch in blocks of rows), :mod:`~ftp.kernels.chain` (forward kinematics and
Jacobian), :mod:`~ftp.kernels.rotation` (the log map),
:mod:`~ftp.kernels.linalg` (Gram, Cholesky, smallest eigenvalue, damped least
squares, the floor tests), :mod:`~ftp.kernels.task` (task-space error and
Jacobian), :mod:`~ftp.kernels.alternate` (whole alternate trajectories),
:mod:`~ftp.kernels.execute` (whole executor runs),
:mod:`~ftp.kernels.projection` (Newton steps and projections),
:mod:`~ftp.kernels.torus` (wrapped angles), :mod:`~ftp.kernels.landing`
(nearest samples and landings on a polyline) and :mod:`~ftp.kernels.mesh`
(level cuts, group minima, ladders); :mod:`~ftp.kernels.jit` holds the two
decorators. This package re-exports the names the rest of ``ftp`` uses.

Every kernel writes into arrays its caller allocates; the callers are
:class:`ftp.model.kinematics.SerialChain` and the functions of :mod:`ftp.linalg`,
which keep the numpy-facing API. Pinocchio stays the reference:
``tests/test_kinematics.py`` checks the chain kernel against it to 1e-12 on
every shipped arm; ``tests/test_kernels.py`` checks the linear algebra
against numpy's SVD and solver, the log map against scipy, whole alternate
trajectories against a re-implementation with Pinocchio and numpy, the
mesh kernels against the numpy code they replace; ``tests/test_verify.py``
checks the executor's runs against its numpy loop.

Compiled code is cached on disk (``cache=True``, numba's ``__pycache__``
beside these files or ``NUMBA_CACHE_DIR``): the first run on a machine (or
after a kernel module changes) compiles the kernels once, about 25 s on a
2-core machine; later processes load them in well under a second. numba
checks only the file of each cached kernel, not the files of the helpers it
inlines (numba issue #1833), so :mod:`~ftp.kernels.cache` empties the cache
when any source of this package changed since it was built, and
:mod:`~ftp.kernels.compiled` times what this process compiled (``ftp plan``
reports its time without that, and says what was compiled once).
"""

from __future__ import annotations

from . import cache as _cache  # noqa: F401  (first: it empties a stale cache)
from . import compiled as _compiled  # noqa: F401  (before any kernel: it times compiles)
from .alternate import alternate_kernel
from .chain import chain_kernel
from .execute import execute_kernel
from .landing import build_tree, locate_kernel
from .linalg import (
    dls_inverse_kernel,
    dls_kernel,
    gram_sigma_kernel,
    min_eig_sym,
    reduced_above_kernel,
    reduced_sigma_kernel,
)
from .mesh import group_argmin, ladder_kernel, level_kernel
from .projection import newton_kernel, project_kernel
from .rotation import rotvec_kernel
from .task import KIND_AXIS, KIND_POSE, KIND_POSITION
from .threads import PARALLEL_ROWS, run_rows, thread_count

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
    "dls_inverse_kernel",
    "gram_sigma_kernel",
    "reduced_sigma_kernel",
    "reduced_above_kernel",
    "alternate_kernel",
    "execute_kernel",
    "newton_kernel",
    "project_kernel",
    "level_kernel",
    "build_tree",
    "locate_kernel",
    "group_argmin",
    "ladder_kernel",
]
