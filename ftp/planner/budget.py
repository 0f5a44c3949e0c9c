"""The size of a planning problem, estimated before anything is allocated.

A task's numbers decide how big the planner's arrays get: the path steps P,
the preimage samples per step N (the spacing), the joints n, the sub-steps and
corrector steps of every alternate trajectory, the random seeds of a fresh
preimage search, and for the failure injection of certification the control
ticks (duration times rate) of every run. :func:`estimate` turns them into
bytes and posture evaluations, and :func:`check_budget` refuses a problem over
its :class:`Budget` with a message that names the fields and the estimate,
before the path is even sampled: ``steps = 2**63 - 1`` or
``spacing_deg = 1e-6`` is one clear line, not a MemoryError after minutes.

The samples per step are not known before the preimages are traced; the
estimate takes each preimage as two loops of one full turn of every joint
(:data:`LOOPS`), which covers the shipped tasks (measured: the planar 3R
arm's preimages are 0.7 of that on average, at most 0.85), and a mesh
(r = 2) as :func:`~ftp.preimage.slicing.slice_values` slices of such loops of
the other joints.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..exceptions import BudgetExceeded, FtpError
from ..settings import ControllerSettings, PlannerSettings

__all__ = ["Budget", "Estimate", "estimate", "estimate_text", "check_budget"]

#: Default memory budget [bytes] (``ftp plan --max-memory``).
DEFAULT_MAX_MEMORY_BYTES = 4_000_000_000
#: Default work budget: posture evaluations (forward kinematics and Jacobian
#: of one posture), about 14 h at the measured 5 microseconds each.
DEFAULT_MAX_EVALUATIONS = 10_000_000_000
#: Seconds per posture evaluation, measured on the planar 3R task (for messages).
SECONDS_PER_EVALUATION = 5e-6
#: How far the wall time of the certified shipped tasks (README, ``make golden``) falls from
#: ``evaluations x SECONDS_PER_EVALUATION``: 0.1 (rmms5_circle) to 2.6 (panda_axis) times it.
TIME_SCALE_RANGE = (0.1, 3.0)
#: Loops of one full turn of every joint assumed per preimage.
LOOPS = 2.0
#: Bytes kept per preimage sample, per joint, for every step of the plan:
#: the posture, the membership values and the sets in S, the k-d tree.
STORED_BYTES_PER_JOINT = 8 + 8 + 1 + 24
#: Extra bytes per mesh vertex (r = 2): triangles, edges, the graph.
MESH_BYTES_PER_VERTEX = 320
#: Bytes of working arrays per traced posture, per task coordinate and joint
#: (Jacobians, Gram matrices, kinematic frames of one sweep step).
WORKING_BYTES_PER_ENTRY = 8 * 12
#: Failure instants per step interval of certification (see ftp.certification).
INSTANTS_PER_STEP = 3
#: Bytes recorded per run, tick and joint by the executor, and per run and tick.
RECORD_BYTES_PER_JOINT = 8 + 1
RECORD_BYTES_PER_TICK = 8 + 8 + 1 + 1


@dataclass(frozen=True)
class Budget:
    """The most a problem may use.

    Attributes:
        max_memory_bytes: Largest estimated memory [bytes].
        max_evaluations: Largest estimated number of posture evaluations
            (forward kinematics and Jacobian of one posture) [-].
    """

    max_memory_bytes: float = DEFAULT_MAX_MEMORY_BYTES
    max_evaluations: float = DEFAULT_MAX_EVALUATIONS

    def __post_init__(self) -> None:
        for name in ("max_memory_bytes", "max_evaluations"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise FtpError(f"budget {name} must be a number, got {value!r}")
            if not (math.isfinite(value) and value > 0):
                raise FtpError(f"budget {name} must be positive and finite, got {value!r}")


@dataclass(frozen=True)
class Estimate:
    """The estimated size of planning and certifying a problem.

    Attributes:
        samples_per_step: Preimage samples N per path step [-].
        memory_bytes: Peak memory [bytes] (the larger of the plan's arrays
            and the failure injection's record).
        evaluations: Posture evaluations [-].
        fields: The values it was computed from, as text.
    """

    samples_per_step: float
    memory_bytes: float
    evaluations: float
    fields: str


def _real(value: float) -> float:
    """A count as a float; a count beyond float range as 1e300 (still refused)."""
    return float(min(value, 1e300))


def _bytes(value: float) -> str:
    return f"{value / 1e9:.3g} GB" if value >= 1e8 else f"{value / 1e6:.3g} MB"


def estimate(
    n: int,
    m: int,
    steps: int,
    duration_s: float,
    settings: PlannerSettings,
    controller: ControllerSettings,
) -> Estimate:
    """Estimate the memory and work of planning and certifying a problem.

    Computed in floating point, so that absurd values give a large number,
    not an overflow.

    Args:
        n: Joints.
        m: Task coordinates (n - m is the redundancy).
        steps: Path steps P.
        duration_s: Path duration [s].
        settings: Planner settings.
        controller: Executor settings (the failure injection's rate).
    """
    r = n - m
    spacing = math.radians(settings.spacing_deg)
    loop = LOOPS * 2.0 * math.pi * math.sqrt(max(n - (r - 1), 1))
    per_slice = max(loop / spacing, 8.0)
    if r >= 2:
        samples = max(math.ceil(2.0 * math.pi / spacing), 8) * per_slice
        stored = samples * (STORED_BYTES_PER_JOINT * n + MESH_BYTES_PER_VERTEX)
    else:
        samples = per_slice
        stored = samples * STORED_BYTES_PER_JOINT * n
    p = _real(steps)
    traced = n * samples  # alternate trajectories of one sweep step
    if settings.method_for(r) == "sampled":  # N postures, each run to the end of the path
        samples = _real(settings.samples)
        stored = samples * (STORED_BYTES_PER_JOINT * n + MESH_BYTES_PER_VERTEX)
        traced = n * samples * (p + 1.0) / 2.0
    working = traced * (n * m + n) * WORKING_BYTES_PER_ENTRY
    seeds = _real(settings.seeds) * (max(math.ceil(2.0 * math.pi / spacing), 8) if r >= 2 else 1)
    seed_bytes = seeds * (n * m + n) * WORKING_BYTES_PER_ENTRY
    plan_bytes = p * stored + max(working, seed_bytes)
    ticks = duration_s * controller.rate_hz + 1.0
    runs = 1.0 + n * (INSTANTS_PER_STEP * (p - 1.0) + 1.0)
    record = runs * ticks * (RECORD_BYTES_PER_JOINT * n + RECORD_BYTES_PER_TICK)
    trajectory_steps = _real(settings.substeps) + min(settings.correctors, 3) + 2.0
    evaluations = (
        p * traced * trajectory_steps  # the sweep's alternate trajectories
        + p * samples * 8.0  # preimage continuation (projection and probes)
        + seeds * 60.0  # a fresh search's projections
        + runs * ticks  # the failure injection of certification
    )
    fields = (
        f"steps = {steps}, n = {n} joints, spacing_deg = {settings.spacing_deg:g} "
        f"(~{samples:.3g} samples per step), substeps = {settings.substeps}, "
        f"seeds = {settings.seeds}, duration x rate_hz = {duration_s:g} s x "
        f"{controller.rate_hz:g} Hz"
    )
    return Estimate(samples, max(plan_bytes, record), evaluations, fields)


def _duration(seconds: float) -> str:
    """``2.6 s``, ``93 s``, ``6 min``, ``14.0 h``."""
    if seconds < 10:
        return f"{seconds:.2g} s"
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


def estimate_text(size: Estimate) -> str:
    """The estimate for people: work, memory and a rough time (``ftp info``, ``ftp plan``).

    The time is ``evaluations x`` :data:`SECONDS_PER_EVALUATION`; a scale, not
    a forecast: the certified shipped tasks take :data:`TIME_SCALE_RANGE`
    times it (the cost of an evaluation differs between the sweep, a mesh and
    the failure injection), and a "none" re-checked at a refined resolution
    plans a second time at twice the samples.
    """
    seconds = size.evaluations * SECONDS_PER_EVALUATION
    low, high = TIME_SCALE_RANGE
    return (
        f"about {size.evaluations:.2g} posture evaluations and {_bytes(size.memory_bytes)} "
        f"(planning and certification): ~{_duration(seconds)} at "
        f"{SECONDS_PER_EVALUATION * 1e6:g} us an evaluation (a scale, not a forecast: "
        f"shipped tasks take {low:g} to {high:g} times it)"
    )


def check_budget(where: str, size: Estimate, budget: Budget) -> None:
    """Refuse an estimate over the budget.

    Args:
        where: The task file or name, for the message.
        size: The estimate.
        budget: The budget.

    Raises:
        BudgetExceeded: Naming the fields and the estimate.
    """
    if size.memory_bytes > budget.max_memory_bytes or size.evaluations > budget.max_evaluations:
        raise BudgetExceeded(where, _need(size, budget), size.fields, size, budget)


def _need(size: Estimate, budget: Budget) -> str:
    """What an estimate over the budget needs, and which budget it is over."""
    if size.memory_bytes > budget.max_memory_bytes:
        return (
            f"needs about {_bytes(size.memory_bytes)} of memory, over the budget of "
            f"{_bytes(budget.max_memory_bytes)} (--max-memory GB)"
        )
    hours = size.evaluations * SECONDS_PER_EVALUATION / 3600
    return (
        f"needs about {size.evaluations:.2g} posture evaluations "
        f"(~{hours:.2g} h), over the budget of {budget.max_evaluations:.2g}"
    )
