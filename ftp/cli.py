"""The ``ftp`` command line: ``info``, ``plan``, ``verify``, ``view``, ``batch`` and ``sweep``.

``ftp info TASK`` describes a task, ``ftp plan TASK --out DIR`` plans it and
certifies the trajectory by failure injection (``--no-certify`` skips that),
and ``ftp verify DIR`` injects every single-joint failure into the trajectory
file of a result directory.

Exit codes (``ftp batch --help`` too): 0 success (a certified fault-tolerant trajectory, or with
``--no-certify`` a fault-tolerant one; every injected failure was
tolerated), 2 bad input (one line on standard error, no
traceback), 3 no fault-tolerant trajectory exists (the reason on standard
error), 4 some injected failure was not tolerated (for ``ftp plan``: a
trajectory was found but could not be certified). ``ftp batch`` returns 4
when any planned trajectory is not certified or fails its verification, else 2 when a task file
could not be read, else 3 when a task has no fault-tolerant trajectory.
``ftp sweep`` returns 0 when every point ran, whatever the verdicts, 2 for a
bad sweep file (nothing is run), 1 when some point could not be run.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .exceptions import FtpError

if TYPE_CHECKING:
    from .planner import PlanningProblem

__all__ = ["main"]

EXIT_OK, EXIT_BAD_INPUT, EXIT_NO_SOLUTION, EXIT_NOT_TOLERATED = 0, 2, 3, 4


#: ``--max-memory``'s default [GB]: the planner's ``DEFAULT_MAX_MEMORY_BYTES`` (a test
#: checks; not imported, so that ``ftp --help`` does not load the planner).
DEFAULT_GB = 4.0
MAX_MEMORY_HELP = (
    f"refuse a task whose estimated memory exceeds this [GB] (default {DEFAULT_GB:g}), "
    "before planning"
)


def _budget(args: argparse.Namespace) -> Any:
    """The planning budget of ``--max-memory``."""
    from .planner import Budget

    if not (math.isfinite(args.max_memory) and args.max_memory > 0):
        raise FtpError(f"--max-memory must be a positive number [GB] (got {args.max_memory})")
    return Budget(max_memory_bytes=args.max_memory * 1e9)


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        self.print_usage(sys.stderr)
        self.exit(EXIT_BAD_INPUT, f"ftp: error: {message}\n")


def _parser() -> argparse.ArgumentParser:
    from importlib.metadata import version

    parser = _Parser(prog="ftp", description="Fault-tolerant trajectory planning.")
    parser.add_argument("--version", action="version", version=f"ftp {version('ftp')}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    info = sub.add_parser(
        "info",
        help="describe a task: robot, n, m, r, path, obstacles (exit 2 unless r = 1 or 2)",
    )
    info.add_argument("task", type=Path)
    plan = sub.add_parser("plan", help="plan a fault-tolerant trajectory")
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
        help="skip failure injection and repair (the plan is then reported not certified)",
    )
    plan.add_argument(
        "--best-effort",
        action="store_true",
        help="when no fault-tolerant trajectory exists, write the one tolerating the largest "
        "share of failures (weighted by the task's [failures] rate; still exit 3)",
    )
    plan.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    plan.add_argument(
        "--max-memory", type=float, default=DEFAULT_GB, metavar="GB", help=MAX_MEMORY_HELP
    )
    plan.add_argument(
        "--view", action="store_true", help="stream the sweep to a meshcat viewer (127.0.0.1)"
    )
    check = sub.add_parser(
        "verify", help="inject every single-joint failure into a planned trajectory"
    )
    check.add_argument("dir", type=Path, help="result directory written by ftp plan")
    check.add_argument(
        "--instants",
        type=int,
        default=None,
        help="failure instants, evenly spaced (default: the certification's: every planner "
        "step and two between each pair)",
    )
    check.add_argument(
        "--rate",
        type=float,
        default=None,
        help="control rate [Hz] (default: the task's [controller] rate_hz)",
    )
    check.add_argument("--tolerance", type=float, default=None, help="position tolerance [m]")
    check.add_argument(
        "--show",
        default=None,
        metavar="JOINT@T",
        help="failure drawn in failure_joints.png and failure_error.png "
        "(default: last joint at mid-path)",
    )
    check.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    check.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    versus = sub.add_parser(
        "compare", help="the planner against the paper's baselines, by failure injection"
    )
    versus.add_argument("task", type=Path)
    versus.add_argument("--out", type=Path, required=True, help="result directory")
    versus.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    batch = sub.add_parser(
        "batch",
        help="plan and verify many tasks; one summary table",
        description="Plan, certify and verify every task; write OUT/batch.csv and OUT/batch.md. "
        "A task that cannot be read or is refused is a row with its error, and the run goes on. "
        "Exit 4 when any planned trajectory is not certified or fails verification, else 2 when "
        "any task file was bad, else 3 when a task has no fault-tolerant trajectory, else 0.",
    )
    batch.add_argument("tasks", nargs="+", help="task files or glob patterns")
    batch.add_argument("--out", type=Path, required=True, help="result directory")
    batch.add_argument("--steps", type=int, default=None, help="cap on every task's steps P")
    batch.add_argument(
        "--spacing-scale", type=float, default=1.0, help="factor on every task's spacing"
    )
    batch.add_argument("--figures", action="store_true", help="also write each plan's figures")
    batch.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    batch.add_argument(
        "--max-memory", type=float, default=DEFAULT_GB, metavar="GB", help=MAX_MEMORY_HELP
    )
    batch.add_argument(
        "--workers",
        type=int,
        default=None,
        help="run the tasks on a local Dask cluster of N worker processes (default: one by one)",
    )
    batch.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="run the tasks on a running Dask cluster (it must see the task files and --out)",
    )
    sweep = sub.add_parser(
        "sweep",
        help="plan and certify a grid of tasks (placements, designs) on Dask; a table and a map",
        description="Plan and certify every point of the sweep file's grid on Dask; write "
        "DIR/sweep.csv (one row per point), DIR/<id>/ (each point's result files) and "
        "DIR/map.png. Re-running skips the points already done. Exit 0 when every point ran, "
        "whatever the verdicts; 2 for a bad sweep file (nothing is run); 1 when some point "
        "could not be run (re-run to retry it).",
    )
    sweep.add_argument("sweep", type=Path, help="the sweep file (TOML)")
    sweep.add_argument("--out", type=Path, required=True, help="result directory")
    sweep.add_argument(
        "--workers", type=int, default=None, help="local worker processes (default: one per core)"
    )
    sweep.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="run on a running Dask cluster (dask scheduler / dask worker) instead",
    )
    sweep.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    view = sub.add_parser("view", help="play a plan (and a failure) in a meshcat 3-D viewer")
    view.add_argument("dir", type=Path, help="result directory written by ftp plan")
    view.add_argument(
        "--fail", default=None, metavar="JOINT@T", help="inject a lock of JOINT at time T [s]"
    )
    view.add_argument(
        "--html", type=Path, default=None, help="write a self-contained HTML page and exit"
    )
    for command in (info, plan, check, versus, view):
        command.add_argument(
            "--trust-robot-files",
            action="store_true",
            help="expand the robot's xacro with full xacro (Python) and allow files anywhere; "
            "only for your own robot files",
        )
    return parser


def _trusting(task: Any, args: argparse.Namespace) -> Any:
    """``task`` with its robot files trusted when ``--trust-robot-files`` was given."""
    from dataclasses import replace

    if not args.trust_robot_files:
        return task
    return replace(task, robot=replace(task.robot, trusted=True))


def _info(args: argparse.Namespace) -> int:
    from .planner.problem import check_failure_rates, check_redundancy
    from .task import load_task

    task = _trusting(load_task(args.task), args)
    robot = task.build_robot()
    check_redundancy(task, robot)  # as ftp plan: r outside {1, 2} is refused, exit 2
    check_failure_rates(task, robot)
    lines = [
        f"task        {task.name}  ({task.file})",
        f"robot       {robot.name}  [{task.robot.source}: {task.robot.location}]",
        f"tip frame   {robot.tip}",
        f"joints      n = {robot.n}: {', '.join(robot.joint_names)}",
        f"task space  {robot.space.describe()}",
        f"redundancy  r = {robot.r}: plannable (the planner handles r = 1 or 2)",
        f"path        {type(task.path).__name__}, length {task.path.length:.4f} m, "
        f"duration {task.duration:g} s, P = {task.steps} steps",
        f"obstacles   {len(task.obstacles)}"
        + "".join(f"\n  - {o.name}: {o.kind} {o.params}" for o in task.obstacles),
        f"self-collision: {len(robot.world.self_collision_pairs)} pairs "
        f"{robot.world.self_pairs_origin}",
        _structural_line(robot),
    ]
    print("\n".join(lines))
    return EXIT_OK


def _structural_line(robot: Any) -> str:
    """``ftp info``'s line on joints whose failure no path can tolerate."""
    from .diagnosis import POSTURES, structural_losses, structural_message

    losses = structural_losses(robot)
    if not losses:
        return (
            f"structure   no joint's failure is structurally intolerable in {robot.space.name} "
            f"(each reduced arm has full rank at some of {POSTURES} random postures)"
        )
    return "structure   " + structural_message(losses).replace("\n", "\n            ")


def _plan(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from .io import check_out_dir
    from .planner import PlanningProblem
    from .task import load_task

    out = check_out_dir(args.out or Path("out") / args.task.stem)  # before any work
    task = _trusting(load_task(args.task), args)
    if args.steps is not None:
        if args.steps < 3:
            raise FtpError("--steps must be at least 3")
        task = replace(task, steps=args.steps)
    settings = task.settings
    if args.spacing is not None:
        if args.spacing <= 0:
            raise FtpError("--spacing must be positive [deg]")
        settings = settings.updated(spacing_deg=args.spacing)
    budget = _budget(args)
    problem = PlanningProblem.from_task(task, settings, budget=budget)  # the one robot build
    from .diagnosis import structural_losses, structural_message

    losses = structural_losses(problem.robot)  # a proof over all postures: no sweep needed
    if losses and not args.best_effort:
        print(
            f"{task.name}: no fault-tolerant trajectory exists for this task: "
            + structural_message(losses),
            file=sys.stderr,
        )
        return EXIT_NO_SOLUTION
    viewer = None
    if args.view:
        from .viz.viewer import Viewer

        viewer = Viewer.from_problem(problem)
        print(f"meshcat viewer at {viewer.url()}", flush=True)
    try:
        return _plan_and_report(args, problem, out, viewer)
    finally:
        if viewer is not None:
            viewer.close()


def _plan_and_report(
    args: argparse.Namespace, problem: PlanningProblem, out: Path, viewer: Any
) -> int:
    from .certification import certify
    from .io import dir_lock
    from .planner import solve
    from .progress import progress_bar
    from .results import save_plan

    task = problem.task
    with dir_lock(out):  # a second ftp writing `out` meanwhile is refused
        progress, close = progress_bar(not args.quiet)
        clock = time.perf_counter()
        try:
            if args.no_certify:
                result = solve(problem, progress, viewer, best_effort=args.best_effort)
            else:
                result = certify(problem, progress, viewer, best_effort=args.best_effort)
        finally:
            close()
        elapsed = time.perf_counter() - clock
        save_plan(result, out, figures=not args.no_figures)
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
    print(
        f"{task.name}: fault_tolerant = {str(result.fault_tolerant).lower()}"
        + (f", {verdict}" if result.fault_tolerant else "")
        + f", P = {len(result.times)}, max regions per step = {max(regions) if regions else 0}, "
        f"{result.alternate_steps} alternate-trajectory steps, {elapsed:.2f} s -> {out}"
    )
    if viewer is not None:
        _wait_for_interrupt(viewer.url())
    if result.best_effort is not None:
        print(_prediction_line(result.best_effort, result.joint_names))
    if not result.fault_tolerant:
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


def _parse_show(
    text: str | None, joint_names: list[str], duration: float, option: str = "--show"
) -> tuple[int, float]:
    """``JOINT@T`` (joint name or 1-based number) -> (index, time)."""
    if text is None:
        return len(joint_names) - 1, duration / 2
    joint, sep, time_text = text.partition("@")
    try:
        t = float(time_text)
    except ValueError:
        t = float("nan")
    if not sep or not 0 <= t <= duration:
        raise FtpError(f"{option} must be JOINT@T with 0 <= T <= {duration:g} (got {text!r})")
    if joint in joint_names:
        return joint_names.index(joint), t
    if joint.isdigit() and 1 <= int(joint) <= len(joint_names):
        return int(joint) - 1, t
    raise FtpError(
        f"{option}: unknown joint {joint!r} "
        f"(valid: {', '.join(joint_names)} or 1..{len(joint_names)})"
    )


def _verify(args: argparse.Namespace) -> int:
    from .io import dir_lock

    with dir_lock(args.dir, create=False):  # from reading the plan to writing verify.json
        return _verify_locked(args)


def _verify_locked(args: argparse.Namespace) -> int:
    import numpy as np

    from .certification import certification_instants
    from .execution.control import Failure
    from .execution.verification import execute_failure, verify
    from .progress import progress_bar
    from .results import load_saved_plan, save_verification

    # the one robot build of this command; trajectory.csv. A `trusted` in the
    # directory's task.json is ignored (the directory may come from anyone).
    saved = load_saved_plan(args.dir, args.trust_robot_files)
    task = saved.task
    if saved.trajectory is None:
        raise FtpError(f"{args.dir}: the plan found no fault-tolerant trajectory to verify")
    if args.instants is not None and args.instants < 1:
        raise FtpError("--instants must be at least 1")
    for name in ("rate", "tolerance"):
        value = getattr(args, name)
        if value is not None and not (math.isfinite(value) and value > 0):
            raise FtpError(f"--{name} must be a positive finite number (got {value})")
    controller = task.controller.updated(rate_hz=args.rate, position_tolerance=args.tolerance)
    instants = certification_instants(saved.times)  # the instants the plan was certified at
    if args.instants is not None:
        instants = np.linspace(0.0, task.duration, args.instants)
    names = list(saved.problem.robot.joint_names)
    show = _parse_show(args.show, names, task.duration)
    progress, close = progress_bar(not args.quiet)
    try:
        result = verify(saved, instants, controller, progress)
    finally:
        close()
    figures: dict[str, bytes] = {}
    if not args.no_figures:
        from .viz.verification import verification_figures

        failure = Failure(*show)
        run = execute_failure(saved.problem, saved.times, saved.trajectory, failure, controller)
        figures = verification_figures(result, (run, failure))
    summary = result.summary()
    rates = saved.problem.failure_rates
    summary["tolerated_share"] = result.share_summary(rates)
    predicted = saved.predicted_tolerated
    if predicted is not None:
        summary["predicted_tolerated"] = {
            "overall": predicted.overall,
            "per_joint": dict(zip(names, predicted.per_joint)),
        }
    save_verification(args.dir, summary, figures, saved.manifest_sha256)
    ok = int(result.tolerated.sum())
    print(
        f"{task.name}: {ok} of {result.tolerated.size} injected failures tolerated "
        f"({len(names)} joints x {len(result.failure_times)} instants), "
        f"max position error {result.max_error:.3e} m at {result.rate_hz:g} Hz, "
        f"{result.elapsed_s:.2f} s -> {args.dir / 'verify.json'}"
    )
    if predicted is not None:
        print(
            f"best effort: {100 * result.tolerated_share(rates):.1f}% of failures tolerated "
            f"(weighted by the failure rates), {100 * predicted.overall:.1f}% predicted"
        )
    if not result.all_tolerated:
        lines = result.event_lines()
        for line in lines[:10]:
            print(line, file=sys.stderr)
        if len(lines) > 10:
            print(f"... and {len(lines) - 10} more (see verify.json)", file=sys.stderr)
        return EXIT_NOT_TOLERATED
    return EXIT_OK


def _compare(args: argparse.Namespace) -> int:
    from .io import check_out_dir, write_files

    check_out_dir(args.out)  # before any work (and the imports below)
    from .planner import PlanningProblem
    from .progress import progress_bar
    from .study.compare import compare, comparison_csv, comparison_markdown
    from .task import load_task
    from .viz.figures import figure_png
    from .viz.verification import figure_comparison

    task = _trusting(load_task(args.task), args)
    problem = PlanningProblem.from_task(task)  # the one robot build of this command
    names = list(problem.robot.joint_names)
    progress, close = progress_bar(not args.quiet)
    try:
        results = compare(problem, progress)
    finally:
        close()
    table = comparison_markdown(results, names)
    files = {
        "compare.md": f"# {task.name}\n\n{table}".encode(),
        "compare.csv": comparison_csv(results, names).encode(),
        "compare.png": figure_png(figure_comparison(results, names)),
    }
    write_files(args.out, files)
    print(table, end="")
    print(f"-> {args.out / 'compare.md'}, compare.csv, compare.png")
    planner = results[0]
    if planner.verification is None:
        return EXIT_NO_SOLUTION
    return EXIT_OK if planner.verification.all_tolerated else EXIT_NOT_TOLERATED


def _batch(args: argparse.Namespace) -> int:
    from .io import check_out_dir
    from .progress import progress_bar
    from .study.batch import expand_task_paths, run_batch, table_markdown
    from .study.engine import check_cluster

    check_out_dir(args.out)  # before any work
    if args.steps is not None and args.steps < 3:
        raise FtpError("--steps must be at least 3")
    if not (math.isfinite(args.spacing_scale) and args.spacing_scale > 0):
        raise FtpError(f"--spacing-scale must be a positive number (got {args.spacing_scale})")
    check_cluster(args.workers, args.scheduler)
    paths = expand_task_paths(args.tasks)
    progress, close = progress_bar(not args.quiet)
    try:
        rows = run_batch(
            paths,
            args.out,
            args.steps,
            args.spacing_scale,
            args.figures,
            progress,
            _budget(args),
            args.workers,
            args.scheduler,
        )
    finally:
        close()
    print(table_markdown(rows).decode(), end="")
    print(f"-> {args.out / 'batch.csv'}, {args.out / 'batch.md'}")
    for row in rows:
        if row.error:  # a task file's error names the file already
            named = row.error.startswith(str(row.file))
            print(row.error if named else f"{row.file}: {row.error}", file=sys.stderr)
    if any(r.failed_verification for r in rows):
        return EXIT_NOT_TOLERATED
    if any(r.bad_input for r in rows):
        return EXIT_BAD_INPUT
    if any(r.fault_tolerant is False for r in rows):
        return EXIT_NO_SOLUTION
    return EXIT_OK


def _sweep(args: argparse.Namespace) -> int:
    from .io import check_out_dir
    from .progress import progress_bar
    from .study import load_sweep, run_sweep
    from .study.engine import check_cluster

    check_out_dir(args.out)  # before any work
    check_cluster(args.workers, args.scheduler)
    sweep = load_sweep(args.sweep)
    points = sweep.points()  # every point's task validated before anything runs (exit 2)
    progress, close = progress_bar(not args.quiet)
    clock = time.perf_counter()
    try:
        result = run_sweep(
            sweep,
            args.out,
            args.workers,
            args.scheduler,
            progress,
            lambda m: print(m, flush=True),
            points=points,
        )
    finally:
        close()
    rows = [r for r in result.rows if r is not None]
    counts = {
        "certified": sum(bool(r.fault_tolerant and r.certified) for r in rows),
        "not certified": sum(bool(r.fault_tolerant and not r.certified) for r in rows),
        "no fault-tolerant trajectory": sum(r.fault_tolerant is False for r in rows),
        "error": sum(r.fault_tolerant is None for r in rows),
    }
    print(
        f"{len(rows)} of {len(result.points)} points: "
        + ", ".join(f"{n} {what}" for what, n in counts.items() if n)
        + f"; {time.perf_counter() - clock:.1f} s -> {args.out / 'sweep.csv'}, "
        f"{args.out / 'map.png'}"
    )
    for point, row in zip(result.points, result.rows):
        if row is not None and row.error:
            print(f"{args.sweep}: {point.id}: {row.error}", file=sys.stderr)
    for point_id, message in result.failures:
        print(f"{args.sweep}: {point_id} could not be run: {message}", file=sys.stderr)
    return 1 if result.failures else EXIT_OK


def _wait_for_interrupt(url: str) -> None:
    print(f"meshcat viewer at {url} (Ctrl-C to stop)", flush=True)
    try:
        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        pass


def _view(args: argparse.Namespace) -> int:

    from .execution.control import Failure, JointReference
    from .execution.verification import execute_failure
    from .io import check_out_file
    from .results import load_saved_plan
    from .viz.viewer import Viewer

    if args.html is not None:
        check_out_file(args.html, "--html")  # before any work
    saved = load_saved_plan(args.dir, args.trust_robot_files)
    if saved.trajectory is None:
        raise FtpError(f"{args.dir}: the plan found no fault-tolerant trajectory to play")
    task = saved.task
    viewer = Viewer.from_problem(saved.problem)
    try:
        if args.fail is None:
            viewer.play(saved.times, saved.trajectory)
        else:
            names = list(viewer.robot.joint_names)
            failure = Failure(*_parse_show(args.fail, names, task.duration, "--fail"))
            run = execute_failure(saved.problem, saved.times, saved.trajectory, failure)
            planned = JointReference(saved.times, saved.trajectory).at(run.times)
            viewer.play(run.times, run.postures[0], failure.joint, failure.time, ghost=planned)
        if args.html is not None:
            viewer.save_html(args.html)
            print(f"{task.name}: scene and animation -> {args.html}")
        else:
            _wait_for_interrupt(viewer.url())
    finally:
        viewer.close()
    return EXIT_OK


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``ftp`` command."""
    args = _parser().parse_args(argv)
    try:
        if args.command == "info":
            return _info(args)
        if args.command == "verify":
            return _verify(args)
        if args.command == "view":
            return _view(args)
        if args.command == "batch":
            return _batch(args)
        if args.command == "sweep":
            return _sweep(args)
        if args.command == "compare":
            return _compare(args)
        return _plan(args)
    except FtpError as exc:
        print(f"ftp: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("ftp: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # output piped into `head` and the like
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK
    except OSError as exc:  # a result file that cannot be written, and the like
        print(f"ftp: error: {exc.strerror or exc}: {exc.filename or ''}".rstrip(), file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
