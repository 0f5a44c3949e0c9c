"""``ftp plan TASK``: plan a fault-tolerant trajectory, certify it, write the result files."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..exceptions import FtpError
from .exit_codes import EXIT_NO_SOLUTION, EXIT_NOT_TOLERATED, EXIT_OK
from .parser import (
    Subparsers,
    add_max_memory,
    add_quiet,
    add_trust_robot_files,
    budget,
    trusting,
)
from .view import wait_for_interrupt

if TYPE_CHECKING:
    from ..pipeline import PlanOptions
    from ..planner import PlanningProblem
    from ..planner.structure import Structure

__all__ = ["add_command", "run"]


def add_command(commands: Subparsers) -> None:
    """Add ``ftp plan`` to ``commands``."""
    plan = commands.add_parser("plan", help="plan a fault-tolerant trajectory")
    plan.add_argument("task", type=Path)
    plan.add_argument(
        "--out", type=Path, default=None, help="result directory (default out/<task>)"
    )
    plan.add_argument("--steps", type=int, default=None, help="path samples P (overrides the task)")
    plan.add_argument("--spacing", type=float, default=None, help="preimage spacing [deg]")
    plan.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    plan.add_argument(
        "--no-certify",
        action="store_true",
        help="skip failure injection and repair (a trajectory found is then a candidate, "
        "reported not certified and not fault tolerant; still exit 0)",
    )
    plan.add_argument(
        "--best-effort",
        action="store_true",
        help="when no fault-tolerant trajectory exists, write the one tolerating the largest "
        "share of failures (weighted by the task's [failures] rate; still exit 3)",
    )
    plan.add_argument(
        "--no-refine",
        action="store_true",
        help="do not re-check a 'none' verdict at a refined resolution (faster; the verdict "
        "then says none was found at this resolution, not that none exists; still exit 3)",
    )
    add_quiet(plan)
    add_max_memory(plan)
    plan.add_argument(
        "--view", action="store_true", help="stream the sweep to a meshcat viewer (127.0.0.1)"
    )
    add_trust_robot_files(plan)
    plan.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Plan (and certify) the task into ``--out``; the exit code of the outcome."""
    from ..io import check_out_dir
    from ..pipeline import PlanOptions, build_problem
    from ..planner.structure import check_structure
    from ..planner.verdict import structural_message
    from ..task import load_task

    out = check_out_dir(args.out or Path("out") / args.task.stem)  # before any work
    from ..results import check_result_dir

    check_result_dir(out)  # a foreign directory is refused before planning, not after
    task = trusting(load_task(args.task), args)
    if args.steps is not None and args.steps < 3:
        raise FtpError("--steps must be at least 3")
    if args.spacing is not None and args.spacing <= 0:
        raise FtpError("--spacing must be positive [deg]")
    options = PlanOptions(
        steps=args.steps,
        spacing_deg=args.spacing,
        certify=not args.no_certify,
        best_effort=args.best_effort,
        budget=budget(args),
        refine=not args.no_refine,
    )
    problem = build_problem(task, options)  # the one robot build
    structure = check_structure(problem.robot)  # a proof over all postures: no sweep needed
    if structure.losses and not args.best_effort:
        print(
            f"{task.name}: no fault-tolerant trajectory exists for this task: "
            + structural_message(structure.losses),
            file=sys.stderr,
        )
        return EXIT_NO_SOLUTION
    if not args.quiet:  # before the long phases: how long this may take
        from ..planner.budget import estimate, estimate_text

        size = estimate(
            problem.robot.n,
            problem.robot.m,
            problem.steps,
            problem.task.duration,
            problem.settings,
            problem.task.controller,
        )
        print(f"{task.name}: estimated {estimate_text(size)}", file=sys.stderr, flush=True)
    viewer = None
    if args.view:
        from ..viz.viewer import Viewer

        viewer = Viewer.from_problem(problem)
        print(f"meshcat viewer at {viewer.url()}", flush=True)
    try:
        return _plan_and_report(args, problem, options, structure, out, viewer)
    finally:
        if viewer is not None:
            viewer.close()


def _plan_and_report(
    args: argparse.Namespace,
    problem: PlanningProblem,
    options: PlanOptions,
    structure: Structure,
    out: Path,
    viewer: Any,
) -> int:
    """Plan (and certify) ``problem`` by the pipeline, save it into ``out``, print the outcome."""
    from ..io import dir_lock
    from ..kernels.compiled import compiled_so_far
    from ..pipeline import run
    from ..progress import progress_bar
    from ..results import save_plan

    with dir_lock(out):  # a second ftp writing `out` meanwhile is refused
        progress, close = progress_bar(not args.quiet)
        compiling_s = -compiled_so_far().seconds
        try:
            outcome = run(problem, options, structure, progress, viewer)
        finally:
            close()
        compiling_s += compiled_so_far().seconds
        save_plan(outcome.plan, out, figures=not args.no_figures)
    result, task = outcome.plan, problem.task
    elapsed = max(0.0, outcome.elapsed_s - compiling_s)  # the time of a warm run
    regions = result.regions_per_step
    certificate = result.certificate
    if certificate is None:
        verdict = "not certified (--no-certify)"
    else:
        chosen = certificate.rounds[certificate.chosen_round]
        verdict = (
            f"certified = {str(certificate.certified).lower()} "
            f"({chosen.tolerated} of {chosen.injected} failures tolerated, "
            f"{len(certificate.rounds)} round{'s' if len(certificate.rounds) > 1 else ''})"
        )
    # fault tolerant only once certified: an uncertified trajectory is a candidate (found)
    print(
        f"{task.name}: fault_tolerant = {str(result.fault_tolerant).lower()}, "
        f"found = {str(result.found).lower()}"
        + (f", {verdict}" if result.found else "")
        + f", P = {len(result.times)}, max regions per step = {max(regions) if regions else 0}, "
        f"{result.alternate_steps} alternate trajectories traced, {elapsed:.2f} s -> {out}"
    )
    compiled = compiled_so_far()
    if compiled.kernels:
        print(_compiled_line(compiled.kernels, compiled.seconds))
    if viewer is not None:
        wait_for_interrupt(viewer.url())
    if result.best_effort is not None:
        print(_prediction_line(result.best_effort, result.joint_names))
    if not result.found:
        assert result.blocking is not None
        print(result.blocking.message, file=sys.stderr)
        return EXIT_NO_SOLUTION
    if certificate is not None and not certificate.certified:
        chosen = certificate.rounds[certificate.chosen_round]
        print(
            f"the trajectory could not be certified in {len(certificate.rounds)} rounds; "
            f"the one kept (round {certificate.chosen_round + 1}) fails:",
            file=sys.stderr,
        )
        for line in chosen.first_events:
            print(line, file=sys.stderr)
        return EXIT_NOT_TOLERATED
    return EXIT_OK


def _prediction_line(best: Any, joint_names: list[str]) -> str:
    """``ftp plan --best-effort``'s line: the predicted share, overall and per joint."""
    shares = ", ".join(
        f"{name} {100 * share:.0f}%" for name, share in zip(joint_names, best.per_joint)
    )
    return (
        f"best effort: trajectory.csv is predicted to tolerate "
        f"{100 * best.predicted_tolerated:.1f}% of failures ({shares}; weighted by the "
        "failure rates, instants uniform in time); ftp verify measures it"
    )


def _compiled_line(kernels: tuple[str, ...], seconds: float) -> str:
    """The line a run that compiled kernels prints: which, how long, and that it was once."""
    names = ", ".join(dict.fromkeys(kernels))
    return (
        f"compiled once (numba, cached on disk for later runs; not in the time above): "
        f"{len(kernels)} kernel{'s' if len(kernels) != 1 else ''} in {seconds:.1f} s ({names})"
    )
