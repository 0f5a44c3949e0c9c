"""The executor's records reduced run by run: one compiled pass per run instead of numpy passes.

A verification's record holds B runs of T ticks of n joints (the planar
example's certification: 1,795 x 1,501 x 3). What is read from it after the
executor (:mod:`ftp.execution.after_failure`, :mod:`ftp.execution.events`,
:mod:`ftp.execution.velocity`, :mod:`ftp.execution.acceleration`) was a dozen
full-array numpy passes, each tens of milliseconds; these kernels compute the
same numbers in one pass over each run, from its lock on where only that part
counts, and stop at a run's first offending tick.

They compute what the numpy code computed, bit for bit: the same operations
in the same order (a chord is :math:`|\\mathrm{wrap}(\\Delta\\theta) /
\\Delta t| / v`, wrapped as :func:`ftp.angles.wrap` does; a Euclidean norm
sums its squares in the order of numpy's pairwise summation,
:func:`numpy_sum`), and a minimum or maximum met by a NaN is NaN, as
``np.minimum`` and ``np.max`` make it. ``tests/test_records.py`` checks each
against the numpy code.

Kinds of offence (:data:`KIND_TRACKING` ...) are numbered in the order
:func:`ftp.execution.events.first_event` prefers them at one tick.
"""

from __future__ import annotations

import math

import numpy as np

from .jit import inline, jit
from .torus import wrap

__all__ = [
    "KIND_TRACKING",
    "KIND_JOINT_LIMIT",
    "KIND_COLLISION",
    "KIND_SINGULARITY",
    "KIND_VELOCITY",
    "KIND_ACCELERATION",
    "NO_OFFENCE",
    "numpy_sum",
    "path_tail_kernel",
    "after_failure_kernel",
    "first_offence_kernel",
    "motion_maxima_kernel",
]

#: The end-effector position error is above the tolerance.
KIND_TRACKING = 0
#: A joint is beyond its limits.
KIND_JOINT_LIMIT = 1
#: A link touches an obstacle.
KIND_COLLISION = 2
#: The active Jacobian's smallest singular value is below the margin.
KIND_SINGULARITY = 3
#: A velocity held over the period from the tick is above its limit.
KIND_VELOCITY = 4
#: The acceleration commanded at the tick is above its limit.
KIND_ACCELERATION = 5
#: The tick of a run without offence.
NO_OFFENCE = -1

#: numpy's pairwise summation: blocks of at most this many values are summed directly.
_PAIRWISE_BLOCK = 128


@inline
def _block_sum(values: np.ndarray, lo: int, count: int) -> float:  # pragma: no cover - compiled
    """The pairwise sum of numpy of ``values[lo : lo + count]``, ``count <= 128``.

    Fewer than 8 values are added in order; more into 8 running sums, the 8
    added pairwise, then the rest in order.
    """
    if count < 8:
        res = -0.0
        for i in range(count):
            res += values[lo + i]
        return res
    r0 = values[lo]
    r1 = values[lo + 1]
    r2 = values[lo + 2]
    r3 = values[lo + 3]
    r4 = values[lo + 4]
    r5 = values[lo + 5]
    r6 = values[lo + 6]
    r7 = values[lo + 7]
    i = 8
    whole = count - count % 8
    while i < whole:
        r0 += values[lo + i]
        r1 += values[lo + i + 1]
        r2 += values[lo + i + 2]
        r3 += values[lo + i + 3]
        r4 += values[lo + i + 4]
        r5 += values[lo + i + 5]
        r6 += values[lo + i + 6]
        r7 += values[lo + i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < count:
        res += values[lo + i]
        i += 1
    return res


#: Deepest halving of a sum of more than 128 values (2^40 values).
_MAX_DEPTH = 40


@jit
def _pairwise_sum(values: np.ndarray, count: int) -> float:  # pragma: no cover - compiled
    """The pairwise sum of numpy of ``values[:count]``, ``count > 128``.

    numpy halves such a sum (the first half a multiple of 8) until blocks of
    at most 128 remain (:func:`_block_sum`) and adds the halves' sums; here
    without recursion (numba's cache does not keep recursive functions), a
    stack of the halves still open.
    """
    lo = np.empty(_MAX_DEPTH, dtype=np.int64)
    size = np.empty(_MAX_DEPTH, dtype=np.int64)
    stage = np.zeros(_MAX_DEPTH, dtype=np.int64)  # 0: new, 1: first half open, 2: second half open
    first = np.zeros(_MAX_DEPTH)
    top = 0
    lo[0] = 0
    size[0] = count
    while True:
        if size[top] > _PAIRWISE_BLOCK:
            half = size[top] // 2
            half -= half % 8
            stage[top] = 1
            lo[top + 1] = lo[top]
            size[top + 1] = half
            stage[top + 1] = 0
            top += 1
            continue
        value = _block_sum(values, lo[top], size[top])
        while True:  # hand the value up to the halves it completes
            top -= 1
            if top < 0:
                return value
            if stage[top] == 1:
                first[top] = value
                stage[top] = 2
                half = size[top] // 2
                half -= half % 8
                lo[top + 1] = lo[top] + half
                size[top + 1] = size[top] - half
                stage[top + 1] = 0
                top += 1
                break
            value = first[top] + value


@inline
def numpy_sum(values: np.ndarray, count: int) -> float:  # pragma: no cover - compiled
    """``np.add.reduce(values[:count])`` bit for bit: 0 plus numpy's pairwise sum."""
    if count <= _PAIRWISE_BLOCK:
        return 0.0 + _block_sum(values, 0, count)
    return 0.0 + _pairwise_sum(values, count)


@inline
def _first_locked(locked: np.ndarray, b: int) -> int:  # pragma: no cover - compiled
    """The first tick at which run ``b`` has a joint locked; T when none."""
    count, n = locked.shape[1], locked.shape[2]
    for k in range(count):
        for j in range(n):
            if locked[b, k, j]:
                return k
    return count


@inline
def _step_length(
    postures: np.ndarray, b: int, k: int, squares: np.ndarray
) -> float:  # pragma: no cover - compiled
    """:math:`\\|\\theta_{b, k+1} - \\theta_{b, k}\\|_2` (unwrapped), as ``np.linalg.norm``."""
    n = postures.shape[2]
    for j in range(n):
        d = postures[b, k + 1, j] - postures[b, k, j]
        squares[j] = d * d
    return math.sqrt(numpy_sum(squares, n))


@jit
def path_tail_kernel(postures: np.ndarray, row: int, tail: np.ndarray) -> None:  # pragma: no cover
    """Joint-space path length of run ``row`` from each tick to the end, (T + 1,) [rad].

    ``tail[k]`` = :math:`\\sum_{k' \\ge k} \\|\\theta_{k'+1} - \\theta_{k'}\\|_2`,
    added from the end (as ``np.cumsum`` of the reversed lengths); 0 at
    ``k = T - 1`` and ``k = T``.
    """
    count = postures.shape[1]
    squares = np.empty(postures.shape[2])
    tail[count] = 0.0
    if count >= 1:
        tail[count - 1] = 0.0
    total = 0.0
    for k in range(count - 2, -1, -1):
        length = _step_length(postures, row, k, squares)
        total = length if k == count - 2 else total + length
        tail[k] = total


@jit
def after_failure_kernel(
    start: int,
    stop: int,
    postures: np.ndarray,
    locked: np.ndarray,
    rate: np.ndarray,
    sigma_min: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    nominal_tail: np.ndarray,
    lock_tick: np.ndarray,
    jump: np.ndarray,
    extra: np.ndarray,
    sigma_after: np.ndarray,
    limit_after: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """Each run's numbers after its lock (rows ``start:stop``), row 0 the nominal run.

    With :math:`k^*` the run's first tick with a joint locked (``lock_tick``, T
    when none):

    - ``jump`` :math:`= \\|(\\theta^b_{k^*+1} - \\theta^b_{k^*}) -
      (\\theta^0_{k^*+1} - \\theta^0_{k^*})\\|_2 \\cdot \\mathrm{rate}_{k^*}`,
      0 when :math:`k^* \\ge T - 1`;
    - ``extra`` = the run's path length from :math:`k^*` to the end
      (added from the end) minus ``nominal_tail[k*]``, 0 when :math:`k^* = T`;
    - ``sigma_after`` :math:`= \\min_{k \\ge k^*} \\sigma_{b k}`,
      ``limit_after`` :math:`= \\min_{k \\ge k^*, i} \\min(\\theta_{b k i} -
      \\theta^{lo}_i, \\theta^{hi}_i - \\theta_{b k i})`: ``inf`` over no tick,
      NaN when a NaN is among them.

    Args:
        start: First row.
        stop: Row after the last.
        postures: (B, T, n) [rad].
        locked: (B, T, n).
        rate: :math:`1 / (t_{k+1} - t_k)` (T - 1,) [1/s].
        sigma_min: (B, T) [m/rad].
        lower: Lower joint limits (n,) [rad].
        upper: Upper joint limits (n,) [rad].
        nominal_tail: Row 0's :func:`path_tail_kernel` (T + 1,) [rad].
        lock_tick: Out (B,).
        jump: Out (B,) [rad/s].
        extra: Out (B,) [rad].
        sigma_after: Out (B,) [m/rad].
        limit_after: Out (B,) [rad].
    """
    count, n = postures.shape[1], postures.shape[2]
    squares = np.empty(n)
    for b in range(start, stop):
        first = _first_locked(locked, b)
        lock_tick[b] = first
        if first < count - 1:
            for j in range(n):
                d = (postures[b, first + 1, j] - postures[b, first, j]) - (
                    postures[0, first + 1, j] - postures[0, first, j]
                )
                squares[j] = d * d
            jump[b] = math.sqrt(numpy_sum(squares, n)) * rate[first]
        else:
            jump[b] = 0.0
        if first < count:
            total = 0.0
            for k in range(count - 2, first - 1, -1):
                length = _step_length(postures, b, k, squares)
                total = length if k == count - 2 else total + length
            extra[b] = total - nominal_tail[first]
        else:
            extra[b] = 0.0
        smallest = np.inf
        for k in range(first, count):
            value = sigma_min[b, k]
            if value != value:
                smallest = np.nan
                break
            if value < smallest:
                smallest = value
        sigma_after[b] = smallest
        smallest = np.inf
        for k in range(first, count):
            for j in range(n):
                q = postures[b, k, j]
                below = q - lower[j]
                above = upper[j] - q
                if below != below or above != above:
                    smallest = np.nan
                    break
                if below < smallest:
                    smallest = below
                if above < smallest:
                    smallest = above
            if smallest != smallest:
                break
        limit_after[b] = smallest


@inline
def _over_velocity(
    times: np.ndarray, postures: np.ndarray, b: int, k: int, limit: np.ndarray
) -> bool:  # pragma: no cover - compiled
    """Whether the largest :math:`|\\dot\\theta_{k j}| / v_j` is above 1 (not when one is NaN)."""
    period = times[k + 1] - times[k]
    over = False
    for j in range(postures.shape[2]):
        ratio = abs(wrap(postures[b, k + 1, j] - postures[b, k, j]) / period) / limit[j]
        if ratio != ratio:
            return False
        if ratio > 1.0:
            over = True
    return over


@inline
def _any_locked(locked: np.ndarray, b: int, k: int) -> bool:  # pragma: no cover - compiled
    """Whether run ``b`` has a joint locked at tick ``k``."""
    for j in range(locked.shape[2]):
        if locked[b, k, j]:
            return True
    return False


@inline
def _changes_locks(locked: np.ndarray, b: int, k: int) -> bool:  # pragma: no cover - compiled
    """Whether run ``b``'s locked joints at tick ``k`` differ from those at ``k - 1``."""
    for j in range(locked.shape[2]):
        if locked[b, k, j] != locked[b, k - 1, j]:
            return True
    return False


@inline
def _acceleration_ratio(
    times: np.ndarray, postures: np.ndarray, b: int, k: int, j: int, limit: float
) -> float:  # pragma: no cover - compiled
    """:math:`|\\dot\\theta_k - \\dot\\theta_{k-1}| / ((T_{k-1} + T_k) / 2) / a` of joint j."""
    after = wrap(postures[b, k + 1, j] - postures[b, k, j]) / (times[k + 1] - times[k])
    before = wrap(postures[b, k, j] - postures[b, k - 1, j]) / (times[k] - times[k - 1])
    between = 0.5 * (times[k + 1] - times[k - 1])
    return abs((after - before) / between) / limit


@inline
def _over_acceleration(
    times: np.ndarray, postures: np.ndarray, b: int, k: int, limit: np.ndarray
) -> bool:  # pragma: no cover - compiled
    """Whether the largest :math:`|\\ddot\\theta_{k j}| / a_j` is above 1 (not when one is NaN)."""
    over = False
    for j in range(postures.shape[2]):
        ratio = _acceleration_ratio(times, postures, b, k, j, limit[j])
        if ratio != ratio:
            return False
        if ratio > 1.0:
            over = True
    return over


@jit
def first_offence_kernel(
    start: int,
    stop: int,
    rows: np.ndarray,
    times: np.ndarray,
    postures: np.ndarray,
    position_error: np.ndarray,
    within_limits: np.ndarray,
    collision: np.ndarray,
    sigma_min: np.ndarray,
    locked: np.ndarray,
    tolerance: float,
    margin: float,
    velocity_limit: np.ndarray,
    velocity_limited: bool,
    acceleration_limit: np.ndarray,
    acceleration_limited: bool,
    tick: np.ndarray,
    kind: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """The first offending tick of runs ``rows[start:stop]`` and its kind.

    At each tick in turn: the position error above ``tolerance``, a joint
    beyond its limits, a collision, :math:`\\sigma_{min}` below ``margin``,
    a velocity held over the period from the tick above its limit (ticks up
    to T - 2) and, when ``acceleration_limited``, the acceleration commanded
    at the tick above its limit (ticks 1 to T - 2, not where the locked
    joints change); the first of these that holds is the kind. A comparison
    with NaN does not offend; a tick whose ratios include a NaN is not over.

    Args:
        start: First index into ``rows``.
        stop: Index after the last.
        rows: Runs to check (R,).
        times: Control instants (T,) [s].
        postures: (B, T, n) [rad].
        position_error: (B, T) [m].
        within_limits: (B, T).
        collision: (B, T).
        sigma_min: (B, T) [m/rad].
        locked: (B, T, n).
        tolerance: Position tolerance [m].
        margin: Singularity margin [m/rad].
        velocity_limit: (n,) [rad/s], ``inf`` for none.
        velocity_limited: Whether any is finite (else no velocity is checked).
        acceleration_limit: (n,) [rad/s^2], ``inf`` for none.
        acceleration_limited: Whether any is finite (else no acceleration is checked).
        tick: Out (R,): the first offending tick, :data:`NO_OFFENCE` for none.
        kind: Out (R,): its kind (:data:`KIND_TRACKING` ...).
    """
    count = postures.shape[1]
    for i in range(start, stop):
        b = rows[i]
        tick[i] = NO_OFFENCE
        kind[i] = NO_OFFENCE
        for k in range(count):
            found = NO_OFFENCE
            if position_error[b, k] > tolerance:
                found = KIND_TRACKING
            elif not within_limits[b, k]:
                found = KIND_JOINT_LIMIT
            elif collision[b, k]:
                found = KIND_COLLISION
            elif sigma_min[b, k] < margin:
                found = KIND_SINGULARITY
            elif (
                velocity_limited
                and k < count - 1
                and _over_velocity(times, postures, b, k, velocity_limit)
            ):
                found = KIND_VELOCITY
            elif (
                acceleration_limited
                and 1 <= k < count - 1
                and not _changes_locks(locked, b, k)
                and _over_acceleration(times, postures, b, k, acceleration_limit)
            ):
                found = KIND_ACCELERATION
            if found != NO_OFFENCE:
                tick[i] = k
                kind[i] = found
                break


@inline
def _keep_max(current: float, value: float) -> float:  # pragma: no cover - compiled
    """The larger of the two, NaN once either was NaN (as ``np.max``)."""
    if value > current or value != value:
        return value
    return current


@jit
def motion_maxima_kernel(
    start: int,
    stop: int,
    times: np.ndarray,
    postures: np.ndarray,
    locked: np.ndarray,
    every: np.ndarray,
    velocity_limit: np.ndarray,
    acceleration_limit: np.ndarray,
    accelerations: bool,
    velocity_max: np.ndarray,
    acceleration_max: np.ndarray,
    step_max: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """Per run (rows ``start:stop``) and joint: the largest velocity and acceleration ratios.

    ``velocity_max[b, j]`` :math:`= \\max_k |\\dot\\theta_{k j}| / v_j` over
    every period k (``every[b]``) or over the periods with a joint locked at
    their start; 0 over none, NaN when a NaN is among them. With
    ``accelerations``: ``acceleration_max[b, j]`` the same of
    :math:`|\\ddot\\theta_{k j}| / a_j` over every inner tick (``every[b]``)
    or over those with a joint locked whose locked joints did not change
    since the tick before; ``step_max[b, j]`` :math:`= |\\dot\\theta_{k^* j} -
    \\dot\\theta_{k^*-1, j}|` [rad/s] at the run's first locked tick
    :math:`k^*` when :math:`1 \\le k^* \\le T - 2`, else 0.

    Args:
        start: First row.
        stop: Row after the last.
        times: Control instants (T,) [s].
        postures: (B, T, n) [rad].
        locked: (B, T, n).
        every: (B,): count every period and tick of the run (a nominal run).
        velocity_limit: (n,) [rad/s], ``inf`` for none.
        acceleration_limit: (n,) [rad/s^2], ``inf`` for none.
        accelerations: Whether to compute ``acceleration_max`` and ``step_max``.
        velocity_max: Out (B, n).
        acceleration_max: Out (B, n) (untouched without ``accelerations``).
        step_max: Out (B, n) [rad/s] (untouched without ``accelerations``).
    """
    count, n = postures.shape[1], postures.shape[2]
    for b in range(start, stop):
        for j in range(n):
            velocity_max[b, j] = 0.0
        for k in range(count - 1):
            if not every[b] and not _any_locked(locked, b, k):
                continue
            period = times[k + 1] - times[k]
            for j in range(n):
                ratio = (
                    abs(wrap(postures[b, k + 1, j] - postures[b, k, j]) / period)
                    / velocity_limit[j]
                )
                velocity_max[b, j] = _keep_max(velocity_max[b, j], ratio)
        if not accelerations:
            continue
        for j in range(n):
            acceleration_max[b, j] = 0.0
            step_max[b, j] = 0.0
        for k in range(1, count - 1):
            if not every[b] and (not _any_locked(locked, b, k) or _changes_locks(locked, b, k)):
                continue
            for j in range(n):
                ratio = _acceleration_ratio(times, postures, b, k, j, acceleration_limit[j])
                acceleration_max[b, j] = _keep_max(acceleration_max[b, j], ratio)
        first = _first_locked(locked, b)
        if 1 <= first <= count - 2:
            for j in range(n):
                after = wrap(postures[b, first + 1, j] - postures[b, first, j]) / (
                    times[first + 1] - times[first]
                )
                before = wrap(postures[b, first, j] - postures[b, first - 1, j]) / (
                    times[first] - times[first - 1]
                )
                step_max[b, j] = abs(after - before)
