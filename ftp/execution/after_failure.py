"""What a failure costs: the numbers after each injected failure, beyond its verdict.

Per (joint, instant) of a failure injection (:mod:`ftp.execution.verification`):
the joint-velocity jump at the failure instant, the extra joint-space path
length after it, and the smallest margins met after it: the reduced arm's
singular value, the obstacle clearance and the joint-limit distance.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from ..exceptions import ShapeError
from ..kernels import run_rows
from ..kernels.records import after_failure_kernel, path_tail_kernel
from ..model.robot import Robot
from .control import Execution

__all__ = ["AfterFailure", "CLEARANCE_INSTANTS", "RunNumbers", "clearance_ticks", "run_numbers"]


#: Most planner step instants along the trajectory at which the obstacle
#: clearance of the runs is measured (coal's distance of the moving links'
#: obstacle pairs costs about 0.6 ms per Panda posture: 16 instants add ~10% to ``ftp verify`` on
#: tasks/panda_pose.toml; the other numbers use every tick).
CLEARANCE_INSTANTS = 16


@dataclass(frozen=True)
class AfterFailure:
    """What each injected failure costs, per (joint, instant): arrays (n, F).

    Run b fails at :math:`t^*`; its first locked control tick is
    :math:`k^* = \\min\\{k : t_k \\ge t^*\\}` (read from the executor's
    ``locked`` record). The executor holds
    :math:`\\dot\\theta_k = (\\theta_{k+1} - \\theta_k) / (t_{k+1} - t_k)`
    over the period from tick k, and :math:`\\dot\\theta_{T-1} = 0` (the run
    ends). Until :math:`k^*` the run is the nominal run (superscript 0), bit
    for bit, so :math:`\\theta^b_{k^*} = \\theta^0_{k^*}`.

    Attributes:
        velocity_jump: :math:`\\|\\dot\\theta^b_{k^*} - \\dot\\theta^0_{k^*}\\|_2`
            [rad/s]: the velocity the locked arm takes at :math:`t^*` minus
            the one the nominal run takes at the same tick from the same
            posture (the jump Abdi, Nahavandi & Maciejewski minimise). It
            differs from the in-run step
            :math:`\\dot\\theta^b_{k^*} - \\dot\\theta^b_{k^*-1}` by the nominal
            run's own change over one period,
            :math:`\\dot\\theta^0_{k^*} - \\dot\\theta^0_{k^*-1}`, which the
            failure does not cause (it is large at a polyline's corners).
        extra_path: :math:`\\sum_{k \\ge k^*} \\|\\theta^b_{k+1} - \\theta^b_k\\|_2
            - \\sum_{k \\ge k^*} \\|\\theta^0_{k+1} - \\theta^0_k\\|_2` [rad],
            that is :math:`\\int_{t^*}^{t_{end}} \\|\\dot\\theta^b\\|\\,dt -
            \\int_{t^*}^{t_{end}} \\|\\dot\\theta^0\\|\\,dt`, exact for the
            executor's piecewise-linear motion (both runs share the period
            that holds :math:`t^*`); negative when the failed run moves less.
        sigma_min: :math:`\\min_{k \\ge k^*} \\sigma_{min}(J_{locked}(\\theta^b_k))`
            [m/rad], the smallest singular value of the active (locked) task
            Jacobian after the failure, over every tick.
        clearance: Smallest distance between a moving link and an obstacle
            after the failure [m] (coal,
            :meth:`~ftp.model.collision.CollisionWorld.obstacle_distances`: geometry
            fixed to the world left out; the clearance margin not
            subtracted, negative in penetration, ``inf`` without obstacles),
            at the ticks of :attr:`clearance_ticks` from :math:`k^*` on: a
            subsample, so the minimum between them may be lower.
        limit_distance: :math:`\\min_{k \\ge k^*} \\min_i
            \\min(\\theta^b_{k,i} - \\theta_i^{lo}, \\theta_i^{hi} - \\theta^b_{k,i})`
            [rad], over every tick and every joint (the locked one too);
            negative when a limit is crossed.
        lock_tick: :math:`k^*` of each run (n, F); ``T`` when the joint never
            locked (then the jump and the extra path are 0 and the margins
            ``inf``: minima over nothing).
        clearance_ticks: The control ticks (C,) at which clearances are
            measured: the first tick at or after each of at most
            :data:`CLEARANCE_INSTANTS` planner step instants evenly chosen
            among all (the first and the last always among them).
        clearance_times: Their times (C,) [s].
        nominal_sigma_min: Smallest singular value of the nominal run [m/rad].
        nominal_clearance: Its smallest clearance at ``clearance_ticks`` [m].
        nominal_limit_distance: Its smallest joint-limit distance [rad].
    """

    velocity_jump: np.ndarray
    extra_path: np.ndarray
    sigma_min: np.ndarray
    clearance: np.ndarray
    limit_distance: np.ndarray
    lock_tick: np.ndarray
    clearance_ticks: np.ndarray
    clearance_times: np.ndarray
    nominal_sigma_min: float
    nominal_clearance: float
    nominal_limit_distance: float

    @classmethod
    def of(
        cls,
        run: Execution,
        robot: Robot,
        step_times: np.ndarray,
        shape: tuple[int, int],
        instants: int = CLEARANCE_INSTANTS,
    ) -> AfterFailure:
        """The numbers of a verification batch: row 0 nominal, then the (joint, instant) rows.

        Args:
            run: The executor's record of all runs (1 + n F rows, row-major).
            robot: The arm (limits and obstacles).
            step_times: The planner step instants (P,) [s].
            shape: ``(n, F)``, the layout of rows 1 on.
            instants: Most step instants at which clearances are measured.

        Raises:
            ShapeError: If the record has not ``1 + n F`` runs.
        """
        q = run.postures
        batch = q.shape[0]
        if batch != 1 + shape[0] * shape[1]:
            raise ShapeError("run.postures", f"(1 + {shape[0]} x {shape[1]}, T, n)", q.shape)
        numbers = run_numbers(run, robot)
        lock_tick = numbers.lock_tick
        ticks = clearance_ticks(run.times, step_times, instants)
        clearance, nominal_clearance = _clearances(robot, q, ticks, lock_tick)

        def grid(values: np.ndarray) -> np.ndarray:
            return values[1:].reshape(shape)

        nominal = q[0]
        return cls(
            velocity_jump=grid(numbers.velocity_jump),
            extra_path=grid(numbers.extra_path),
            sigma_min=grid(numbers.sigma_min),
            clearance=grid(clearance),
            limit_distance=grid(numbers.limit_distance),
            lock_tick=grid(lock_tick),
            clearance_ticks=ticks,
            clearance_times=run.times[ticks],
            nominal_sigma_min=float(run.sigma_min[0].min()),
            nominal_clearance=nominal_clearance,
            nominal_limit_distance=float(
                np.minimum(nominal - robot.lower, robot.upper - nominal).min()
            ),
        )

    def summary(
        self, joint_names: Sequence[str], failure_times: np.ndarray, tolerated: np.ndarray
    ) -> dict[str, Any]:
        """JSON-ready numbers, overall and per joint (``inf``: ``None``).

        Velocity jumps by their largest and median, extra path lengths by
        their median and largest, margins by their smallest among all runs
        and among the tolerated runs only (``None`` when there is none).

        Args:
            joint_names: The joints' URDF names (n,).
            failure_times: The failure instants (F,) [s].
            tolerated: The verdicts (n, F).
        """

        def numbers(rows: slice | int) -> dict[str, Any]:
            ok = tolerated[rows]
            out: dict[str, Any] = {
                "max_velocity_jump_rad_s": _number(self.velocity_jump[rows], np.max),
                "median_velocity_jump_rad_s": _number(self.velocity_jump[rows], np.median),
                "median_extra_path_rad": _number(self.extra_path[rows], np.median),
                "max_extra_path_rad": _number(self.extra_path[rows], np.max),
            }
            for key, values in (
                ("min_sigma_min_m_per_rad", self.sigma_min),
                ("min_clearance_m", self.clearance),
                ("min_limit_distance_rad", self.limit_distance),
            ):
                out[key] = {
                    "all": _number(values[rows], np.min),
                    "tolerated": _number(values[rows][ok], np.min),
                }
            return out

        j, f = np.unravel_index(int(np.argmax(self.velocity_jump)), self.velocity_jump.shape)
        return {
            "velocity_jump": "|dq/dt at t* of the failed run - of the nominal run| [rad/s]",
            "extra_path": "joint-space path length from t* to the end, failed - nominal [rad]",
            "margins": "smallest from the first locked tick to the end",
            "clearance_times": [round(float(t), 6) for t in self.clearance_times],
            **numbers(slice(None)),
            "largest_velocity_jump": {
                "joint": joint_names[int(j)],
                "time": round(float(failure_times[int(f)]), 6),
            },
            "nominal": {
                "min_sigma_min_m_per_rad": _finite(self.nominal_sigma_min),
                "min_clearance_m": _finite(self.nominal_clearance),
                "min_limit_distance_rad": _finite(self.nominal_limit_distance),
            },
            "per_joint": {name: numbers(i) for i, name in enumerate(joint_names)},
        }

    def run_numbers(self, j: int, f: int) -> dict[str, float | None]:
        """The numbers of the run of joint ``j`` failing at instant ``f`` (JSON-ready)."""
        return {
            "velocity_jump_rad_s": _finite(self.velocity_jump[j, f]),
            "extra_path_rad": _finite(self.extra_path[j, f]),
            "min_sigma_min_m_per_rad": _finite(self.sigma_min[j, f]),
            "min_clearance_m": _finite(self.clearance[j, f]),
            "min_limit_distance_rad": _finite(self.limit_distance[j, f]),
        }


class RunNumbers(NamedTuple):
    """Each run's numbers after its lock (B,), row 0 the nominal run (:func:`run_numbers`).

    Attributes:
        lock_tick: :math:`k^*`, the first tick with a joint locked; T when none.
        velocity_jump: :attr:`AfterFailure.velocity_jump` of each run [rad/s].
        extra_path: :attr:`AfterFailure.extra_path` [rad].
        sigma_min: :attr:`AfterFailure.sigma_min` [m/rad].
        limit_distance: :attr:`AfterFailure.limit_distance` [rad].
    """

    lock_tick: np.ndarray
    velocity_jump: np.ndarray
    extra_path: np.ndarray
    sigma_min: np.ndarray
    limit_distance: np.ndarray


def run_numbers(run: Execution, robot: Robot) -> RunNumbers:
    """The numbers of :class:`AfterFailure` but the clearances, for every run of a record.

    One compiled pass per run (:func:`ftp.kernels.records.after_failure_kernel`,
    threaded over the runs), from its lock tick :math:`k^*` on: the velocity
    jump at :math:`k^*`, the path length from :math:`k^*` to the end minus the
    nominal run's (row 0's, added from the end), and the smallest
    :math:`\\sigma_{min}` and joint-limit distance from :math:`k^*` on (``inf``
    for a run that never locks, NaN when a NaN is among them), each as the
    numpy expressions of :class:`AfterFailure`'s formulas compute it, bit
    for bit (``tests/test_records.py``).

    Args:
        run: The executor's record (B, T, n); row 0 is the nominal run.
        robot: The arm (its joint limits).
    """
    postures = np.ascontiguousarray(run.postures, dtype=float)
    locked = np.ascontiguousarray(run.locked, dtype=bool)
    sigma = np.ascontiguousarray(run.sigma_min, dtype=float)
    batch, count, _ = postures.shape
    rate = 1.0 / np.diff(np.asarray(run.times, dtype=float))
    tail = np.zeros(count + 1)
    path_tail_kernel(postures, 0, tail)
    lock_tick = np.empty(batch, dtype=np.int64)
    jump, extra, sigma_after, limit_after = (np.empty(batch) for _ in range(4))
    run_rows(
        after_failure_kernel,
        batch,
        postures,
        locked,
        rate,
        sigma,
        np.ascontiguousarray(robot.lower, dtype=float),
        np.ascontiguousarray(robot.upper, dtype=float),
        tail,
        lock_tick,
        jump,
        extra,
        sigma_after,
        limit_after,
    )
    return RunNumbers(lock_tick, jump, extra, sigma_after, limit_after)


def clearance_ticks(times: np.ndarray, step_times: np.ndarray, instants: int) -> np.ndarray:
    """The ticks at which :class:`AfterFailure` measures clearances (C,), increasing.

    The first control tick at or after each of at most ``instants`` planner
    step instants, evenly chosen among the P steps (the first and the last
    always among them).

    Args:
        times: Control instants (T,) [s].
        step_times: Planner step instants (P,) [s].
        instants: Most instants (>= 1).
    """
    step_times = np.asarray(step_times, dtype=float)
    chosen = step_times[
        np.unique(np.linspace(0, len(step_times) - 1, max(1, instants)).round()).astype(int)
    ]
    ticks = np.searchsorted(times, chosen - 1e-9 * max(1.0, float(times[-1])))
    return np.unique(np.minimum(ticks, len(times) - 1))


def _clearances(
    robot: Robot, postures: np.ndarray, ticks: np.ndarray, lock_tick: np.ndarray
) -> tuple[np.ndarray, float]:
    """Smallest clearance of each run at ``ticks`` from its lock tick on (B,), and the nominal's.

    A run's postures at ticks before its lock are the nominal run's: only
    the ticks from its lock on are queried (once each), with the nominal
    run's at every tick of ``ticks``.
    """
    world = robot.world
    nominal = world.obstacle_distances(postures[0, ticks])
    out = np.full(len(postures), np.inf)
    if not np.isfinite(nominal).any():
        return out, float(nominal.min(initial=np.inf))
    out[0] = nominal.min()
    rows, columns = np.nonzero(ticks[None, :] >= lock_tick[1:, None])
    rows = rows + 1
    if len(rows):
        distance = world.obstacle_distances(postures[rows, ticks[columns]])
        np.minimum.at(out, rows, distance)
    return out, float(nominal.min())


def _finite(value: float) -> float | None:
    """A float for JSON: ``None`` when not finite."""
    return float(value) if np.isfinite(value) else None


def _number(values: np.ndarray, reduce: Any) -> float | None:
    """``reduce`` of some values for JSON; ``None`` when there are none."""
    values = np.asarray(values)
    return None if values.size == 0 else _finite(float(reduce(values)))
