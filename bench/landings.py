"""Benchmark: the compiled polyline location against scipy's k-d tree and numpy (the old code).

A closed polyline of 1,625 samples (about the planar example's preimages at
0.5 deg); 2,000 postures near it (normal noise of 0.005 rad) and 2,000
anywhere on the torus. For each: ``PreimagePolyline.locate`` (the kernel),
scipy's periodic ``cKDTree`` query alone, and the old location (that query
plus the numpy segment location); best of 20 [ms].

Run (from the repository root)::

    PYTHONPATH=. FTP_THREADS=1 .venv/bin/python bench/landings.py
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
from scipy.spatial import cKDTree

from ftp.angles import TWO_PI
from ftp.preimage.base import torus_box
from ftp.preimage.polyline import PreimagePolyline, segment_point


def old_locate(pre: PreimagePolyline, tree: cKDTree, q: np.ndarray) -> np.ndarray:
    """The old location: the tree's nearest sample, then both segments in numpy."""
    i = tree.query(torus_box(q))[1]
    best_s, best_d = None, None
    for other in (pre.next_index[i], pre.prev_index[i]):
        j = np.where(other >= 0, other, i)
        s, d = segment_point(q, pre.postures[i], pre.postures[j])
        if best_d is None:
            best_s, best_d = s, d
        else:
            take = d < best_d
            best_s, best_d = np.where(take, s, best_s), np.where(take, d, best_d)
    return np.asarray(best_d)


def best_ms(call: Callable[[], object], repeats: int = 20) -> float:
    """Best wall time of ``repeats`` calls [ms]."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        call()
        times.append(time.perf_counter() - start)
    return 1e3 * min(times)


def main() -> None:
    rng = np.random.default_rng(0)
    t = np.linspace(0.0, TWO_PI, 1625, endpoint=False)
    pre = PreimagePolyline.from_loops([np.column_stack([2 * np.cos(t), np.sin(2 * t), t])])
    tree = cKDTree(torus_box(pre.postures), boxsize=TWO_PI)
    near = pre.postures[rng.integers(0, pre.size, 2000)] + rng.normal(0.0, 0.005, (2000, 3))
    far = rng.uniform(-4.0, 4.0, (2000, 3))
    print("| postures | kernel locate [ms] | cKDTree query alone [ms] | old locate [ms] |")
    print("|---|---|---|---|")
    for label, q in (("2,000 near the curve", near), ("2,000 anywhere", far)):
        pre.locate(q)  # compiled (or loaded) before timing
        print(
            f"| {label} | {best_ms(lambda q=q: pre.locate(q)):.2f} "
            f"| {best_ms(lambda q=q: tree.query(torus_box(q))):.2f} "
            f"| {best_ms(lambda q=q: old_locate(pre, tree, q)):.2f} |"
        )


if __name__ == "__main__":
    main()
