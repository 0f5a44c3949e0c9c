"""Benchmark: the compiled smallest eigenvalue, Householder + implicit QL against cyclic Jacobi.

For m = 3, 5, 6, 7 it builds one batch of ``--count`` Gram matrices
:math:`J J^T` (random (m, m + 1) ``J`` of mixed scales) and times, on this
thread, ``ftp.kernels.min_eig_sym`` (Householder tridiagonalisation, implicit
QL with Wilkinson shifts) and the cyclic Jacobi method it replaced (copied
here, compiled with the same numba options but not cached, called like the
kernels call it), each over the whole batch, alternately, ``--rounds`` times after an
untimed warm-up; it prints the medians [ns per matrix], their ratio and the
largest difference of the two answers relative to :math:`\\max(1, \\|G\\|_F)`.

Then the Panda pose executor runs: ``ftp.verify(plan)`` with ``plan =
ftp.plan(ftp.load_task("tasks/panda_pose.toml"), certified=False)``, the
median of ``--rounds`` after a warm-up, and the share of it spent in the
compiled executor kernel (``ftp.kernels.execute_kernel``, timed by a wrapper
around it). The load average at the start is printed; run it with
``FTP_THREADS=1`` for the one-thread figures.

Run (from the repository root)::

    FTP_THREADS=1 PYTHONPATH=. .venv/bin/python bench/min_eig.py
    FTP_THREADS=1 PYTHONPATH=. .venv/bin/python bench/min_eig.py --count 20000 --no-verify
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import time
from collections.abc import Callable
from typing import Any

import numba as nb
import numpy as np
from common import load_shipped, runs_text

import ftp
from ftp import kernels

SIZES = (3, 5, 6, 7)

#: Not cached: a cached batch would keep an outdated ``min_eig_sym`` (numba issue #1833).
_njit = nb.njit(cache=False, nogil=True, fastmath=False, error_model="numpy")


@_njit
def jacobi_min_eig(g: np.ndarray, work: np.ndarray) -> float:  # pragma: no cover - compiled
    """The former ``ftp.kernels.linalg._jacobi_min_eig``, unchanged: cyclic Jacobi sweeps."""
    m = g.shape[0]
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


@_njit
def batch_jacobi(gram: np.ndarray, out: np.ndarray) -> None:  # pragma: no cover - compiled
    """``out[p]`` = Jacobi's smallest eigenvalue of ``gram[p]``."""
    m = gram.shape[1]
    work = np.empty((m, m))
    for p in range(gram.shape[0]):
        out[p] = jacobi_min_eig(gram[p], work)


@_njit
def batch_new(gram: np.ndarray, out: np.ndarray) -> None:  # pragma: no cover - compiled
    """``out[p]`` = ``ftp.kernels.min_eig_sym(gram[p])``, as the kernels call it."""
    m = gram.shape[1]
    work = np.empty((m, m))
    for p in range(gram.shape[0]):
        out[p] = kernels.min_eig_sym(gram[p], work)


def seconds(function: Callable[..., Any], *arguments: Any) -> float:
    """Wall time [s] of one call ``function(*arguments)``."""
    start = time.perf_counter()
    function(*arguments)
    return time.perf_counter() - start


def eigenvalue_table(count: int, rounds: int) -> None:
    """The per-size table: medians [ns per matrix], ratio, largest relative difference."""
    rng = np.random.default_rng(0)
    print("| m | matrices | QL ns/matrix | Jacobi ns/matrix | Jacobi / QL | max difference |")
    print("| --- | --- | --- | --- | --- | --- |")
    for m in SIZES:
        jac = rng.normal(size=(count, m, m + 1)) * 10.0 ** rng.uniform(-4.0, 1.0, (count, 1, 1))
        gram = np.ascontiguousarray(jac @ jac.transpose(0, 2, 1))
        new, old = np.empty(count), np.empty(count)
        batch_new(gram, new)
        batch_jacobi(gram, old)
        walls: dict[str, list[float]] = {"new": [], "old": []}
        for _ in range(rounds):
            walls["new"].append(seconds(batch_new, gram, new))
            walls["old"].append(seconds(batch_jacobi, gram, old))
        a, b = statistics.median(walls["new"]), statistics.median(walls["old"])
        scale = np.maximum(1.0, np.sqrt((gram**2).sum(axis=(1, 2))))
        difference = float((np.abs(new - old) / scale).max())
        print(f"| {m} | {count} | {1e9 * a / count:.0f} | {1e9 * b / count:.0f} "
              f"| {b / a:.1f} | {difference:.1e} |")  # fmt: skip


def verify_figures(rounds: int) -> None:
    """``ftp.verify`` of the Panda pose plan, and the executor kernel's share of it."""
    plan = ftp.plan(load_shipped("panda_pose"), certified=False)
    inner = kernels.execute_kernel
    spent = [0.0]

    def timed_kernel(*arguments: Any) -> None:
        start = time.perf_counter()
        inner(*arguments)
        spent[0] += time.perf_counter() - start

    kernels.execute_kernel = timed_kernel  # looked up at each call by ftp.execution.control
    try:
        ftp.verify(plan)  # warm-up
        walls, shares = [], []
        for _ in range(rounds):
            spent[0] = 0.0
            walls.append(seconds(ftp.verify, plan))
            shares.append(spent[0])
    finally:
        kernels.execute_kernel = inner
    wall, kernel = statistics.median(walls), statistics.median(shares)
    print(f"panda_pose ftp.verify(plan): {wall:.2f} s {runs_text(walls)}; executor kernel "
          f"{kernel:.2f} s {runs_text(shares)} ({100 * kernel / wall:.0f} %)")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--count", type=int, default=100_000, help="matrices per size")
    parser.add_argument("--rounds", type=int, default=5, help="timed runs (default 5)")
    parser.add_argument("--no-verify", action="store_true", help="only the eigenvalue table")
    args = parser.parse_args()
    print(f"load average {os.getloadavg()[0]:.1f} at the start, {os.cpu_count()} CPUs, "
          f"FTP_THREADS={os.environ.get('FTP_THREADS', 'unset')}")  # fmt: skip
    eigenvalue_table(args.count, args.rounds)
    if not args.no_verify:
        verify_figures(args.rounds)


if __name__ == "__main__":
    main()
