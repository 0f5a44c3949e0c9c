"""Benchmark: the speed issue's target table, every shipped task against its target.

For each shipped task (tasks/*.toml) it measures, in this process:

- planning, ``ftp.plan(task, certified=False)``: the median of ``--repeats``
  runs for a task whose first run took under ``--slow`` seconds, else that
  one run (every run is listed);
- the verification of that plan, ``ftp.verify(plan)`` (every single-joint
  failure at every planner step), timed the same way;

and, for the planar example, the whole-process wall time of
``ftp plan tasks/planar3r_paredis.toml --no-figures --out TMP`` (which
certifies the plan, as the command does by default; the same command with
``--no-certify`` is shown beside it, for information), and the cost per
alternate-trajectory step (plan wall time / ``plan.alternate_steps``) as a
ratio to one Pinocchio FK + Jacobian call measured in the same run; plus
``ftp --help`` as a whole process (median of 5).

It prints a Markdown table: task | P | spacing | plan s (runs) | verify s |
target | met?. The machine is shared: numbers are medians and still vary by
some 10-20 % between runs; compare runs made on the same machine at the same
time (``--compare``). Before each task is measured, it is planned and
verified once at P = 4, timed apart (warm-up: lazy imports, JIT compilation
or loading its cache), so that a task measured once does not pay for those
(``--no-warm-up``: cold first runs).

Run (from the repository root)::

    PYTHONPATH=. .venv/bin/python bench/speed.py                  # the whole table
    PYTHONPATH=. .venv/bin/python bench/speed.py --only planar3r_paredis,help
    PYTHONPATH=. .venv/bin/python bench/speed.py --json /tmp/before.json
    PYTHONPATH=. .venv/bin/python bench/speed.py --compare /tmp/before.json  # + ratio columns
    PYTHONPATH=. .venv/bin/python bench/speed.py --threads-speedup --only planar3r_paredis

``--threads-speedup`` prints, instead of the table, each chosen task planned
(and verified) in subprocesses with ``FTP_THREADS=1`` and ``FTP_THREADS=2``
and the ratio of the two; on code that does not read ``FTP_THREADS`` the two
times are about equal (the header says whether the ``ftp`` source mentions it).
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from common import (
    ftp_command,
    ftp_source_mentions,
    load_shipped,
    machine,
    pinocchio_fk_jacobian_seconds,
    repeated,
    run_json_worker,
    subprocess_env,
    task_file,
    whole_process_seconds,
    with_settings,
)

import ftp


@dataclass(frozen=True)
class Target:
    """The issue's target for one task [s]; ``None``: no target."""

    plan_s: float | None = None
    verify_s: float | None = None

    def text(self) -> str:
        parts = []
        if self.plan_s is not None:
            parts.append(f"plan ≤ {self.plan_s:g} s")
        if self.verify_s is not None:
            parts.append(f"verify ≤ {self.verify_s:g} s")
        return ", ".join(parts) or "—"


#: The shipped tasks in table order, with the issue's targets.
TARGETS: dict[str, Target] = {
    "planar3r_paredis": Target(plan_s=1.0),
    "rmms_circle": Target(plan_s=2.0),
    "rmms5_circle": Target(plan_s=5.0),
    "planar4r": Target(plan_s=5.0),
    "panda_pose": Target(plan_s=5.0, verify_s=5.0),
    "xarm7_pose": Target(plan_s=5.0, verify_s=5.0),
    "ur5_axis": Target(),
}
#: Long; only with ``--repeated``.
REPEATED = "rmms_circle_repeated"
PLANAR = "planar3r_paredis"
#: Whole-process targets [s].
WHOLE_PLAN_TARGET_S = 2.0
HELP_TARGET_S = 0.5
#: Per alternate-trajectory step, in Pinocchio FK + J calls.
STEP_TARGET_CALLS = 1.0
HELP_REPEATS = 5
#: ``ftp plan`` exit codes that are verdicts (planned, none exists, not tolerated).
PLAN_EXIT_CODES = (0, 3, 4)
#: Path samples of the warm-up plan of each task.
WARM_UP_STEPS = 4


def median(values: list[float]) -> float:
    return statistics.median(values) if values else math.nan


def runs_cell(values: list[float]) -> str:
    """``10.18 (1 run)`` or ``5.01 (runs 5.01, 5.10, 4.90)``."""
    if not values:
        return "—"
    if len(values) == 1:
        return f"{values[0]:.2f} (1 run)"
    return f"{median(values):.2f} (runs " + ", ".join(f"{v:.2f}" for v in values) + ")"


def met_text(pairs: list[tuple[float | None, float]]) -> str:
    """``yes`` / ``no`` over (target, measured) pairs with a target; ``—`` without any."""
    checked = [(t, m) for t, m in pairs if t is not None]
    if not checked:
        return "—"
    if any(math.isnan(m) for _, m in checked):
        return "no (not measured)"
    return "yes" if all(m <= t for t, m in checked) else "no"


def measure_task(name: str, repeats: int, slow_s: float, warm: bool) -> dict[str, Any]:
    """Plan and verify one shipped task in this process (after its warm-up if ``warm``)."""
    warm_up_s = warm_up(name) if warm else math.nan
    task = load_shipped(name)
    plan_runs, plan = repeated(lambda: ftp.plan(task, certified=False), repeats, slow_s)
    row: dict[str, Any] = {
        "task": name,
        "steps": task.steps,
        "spacing_deg": task.settings.spacing_deg,
        "found": bool(plan.found),
        "alternate_steps": int(plan.alternate_steps),
        "timings": {k: round(float(v), 4) for k, v in plan.timings.items()},
        "refined": bool(getattr(plan, "refinements", None)),
        "plan_runs": plan_runs,
        "plan_s": median(plan_runs),
        "verify_runs": [],
        "verify_s": math.nan,
        "warm_up_s": warm_up_s,
    }
    if plan.found and plan.trajectory is not None:
        verify_runs, check = repeated(lambda: ftp.verify(plan), repeats, slow_s)
        row["verify_runs"] = verify_runs
        row["verify_s"] = median(verify_runs)
        row["all_tolerated"] = bool(check.all_tolerated)
        row["injected"] = int(check.tolerated.size)
    return row


def warm_up(name: str) -> float:
    """Plan and verify the task once at P = 4, untimed in the table; its wall time [s].

    Lazy imports, JIT compilation (or loading its cache) and the like happen
    here, for the task's own robot and task space, so that a task measured
    once does not pay for them.
    """
    task = with_settings(load_shipped(name), steps=WARM_UP_STEPS)
    start = time.perf_counter()
    plan = ftp.plan(task, certified=False)
    if plan.found and plan.trajectory is not None:
        ftp.verify(plan)
    return time.perf_counter() - start


def whole_plan_runs(repeats: int, slow_s: float, extra: list[str], codes: list[int]) -> list[float]:
    """``ftp plan tasks/planar3r_paredis.toml --no-figures --out TMP [extra]`` wall times.

    Each run's exit code is appended to ``codes`` (0 planned and certified,
    3 none exists, 4 not certified).
    """
    walls: list[float] = []
    for index in range(max(repeats, 1)):
        with tempfile.TemporaryDirectory(prefix="ftp-bench-") as out:
            argv = ftp_command() + ["plan", str(task_file(PLANAR)), "--no-figures"]
            argv += ["--out", str(Path(out) / "plan"), *extra]
            walls += whole_process_seconds(argv, 1, ok_codes=PLAN_EXIT_CODES, codes=codes)
        if index == 0 and walls[0] >= slow_s:
            break
    return walls


def worker(name: str, repeats: int, slow_s: float, warm: bool) -> None:
    """Subprocess mode: measure one task, print its row as JSON."""
    row = measure_task(name, repeats, slow_s, warm)
    print(json.dumps(row))


def fmt(value: float, digits: int = 2) -> str:
    return "—" if value is None or math.isnan(value) else f"{value:.{digits}f}"


def ratio_text(before: float | None, after: float) -> str:
    """``before / after`` as ``×3.1`` (above 1: faster now), ``—`` when unknown."""
    if before is None or math.isnan(before) or math.isnan(after) or after <= 0:
        return "—"
    return f"×{before / after:.2f}"


def print_table(rows: list[dict[str, Any]], old: dict[str, Any] | None) -> None:
    """The Markdown table, with before/after columns when ``old`` (a ``--json`` file) is given."""
    head = ["task", "P", "spacing", "plan s (runs)", "verify s", "target", "met?"]
    if old is not None:
        head += ["plan s before", "plan speed-up", "verify s before", "verify speed-up"]
    print("| " + " | ".join(head) + " |")
    print("|" + "|".join("---" for _ in head) + "|")
    old_rows = {} if old is None else old.get("rows", {})
    for row in rows:
        cells = [
            row["label"],
            str(row.get("steps", "")),
            "" if row.get("spacing_deg") is None else f"{row['spacing_deg']:g}°",
            row["plan_cell"],
            row.get("verify_cell", "—"),
            row["target"],
            row["met"],
        ]
        if old is not None:
            before = old_rows.get(row["id"], {})
            cells += [
                fmt(before.get("value", math.nan), 3 if row["id"].startswith("step") else 2),
                ratio_text(before.get("value"), row.get("value", math.nan)),
                fmt(before.get("verify_s", math.nan)),
                ratio_text(before.get("verify_s"), row.get("verify_s", math.nan)),
            ]
        print("| " + " | ".join(cells) + " |")


def table_rows(args: argparse.Namespace, chosen: list[str], want_help: bool) -> dict[str, Any]:
    """Measure everything chosen; rows ready for :func:`print_table` and the JSON file."""
    rows: list[dict[str, Any]] = []
    report: dict[str, Any] = {"machine": machine(), "repeats": args.repeats, "slow_s": args.slow}
    for name in chosen:
        print(f"measuring {name} ...", file=sys.stderr, flush=True)
        m = measure_task(name, args.repeats, args.slow, not args.no_warm_up)
        print(f"  warm-up (P = {WARM_UP_STEPS}) {m['warm_up_s']:.2f} s", file=sys.stderr)
        target = TARGETS.get(name, Target())
        plan_note = "" if m["found"] else " no trajectory"
        plan_note += " (refined)" if m["refined"] else ""
        rows.append(
            {
                **m,
                "id": f"task:{name}",
                "label": name,
                "value": m["plan_s"],
                "plan_cell": runs_cell(m["plan_runs"]) + plan_note,
                "verify_cell": runs_cell(m["verify_runs"]),
                "target": target.text(),
                "met": met_text([(target.plan_s, m["plan_s"]), (target.verify_s, m["verify_s"])]),
            }
        )
        if name != PLANAR:
            continue
        fk = pinocchio_fk_jacobian_seconds(load_shipped(PLANAR).build_robot())
        report["fk_jacobian_s"] = fk
        per_step = m["plan_s"] / max(m["alternate_steps"], 1)
        calls = per_step / fk
        sweep = m["timings"].get("tolerant_sets")
        sweep_note = (
            ""
            if sweep is None
            else (f"; sweep alone {sweep / max(m['alternate_steps'], 1) / fk:.2f}")
        )
        rows.append(
            {
                "id": "step:planar3r_paredis",
                "label": f"{name}: per alternate-trajectory step",
                "steps": m["steps"],
                "spacing_deg": m["spacing_deg"],
                "value": calls,
                "per_step_s": per_step,
                "fk_jacobian_s": fk,
                "alternate_steps": m["alternate_steps"],
                "plan_cell": (
                    f"{calls:.2f} FK+J calls ({per_step * 1e6:.2f} µs / {fk * 1e6:.2f} µs, "
                    f"{m['alternate_steps']} steps{sweep_note})"
                ),
                "target": f"≤ {STEP_TARGET_CALLS:g} FK+J call",
                "met": met_text([(STEP_TARGET_CALLS, calls)]),
            }
        )
        print("measuring ftp plan (whole process) ...", file=sys.stderr, flush=True)
        for suffix, extra, target_s in (
            ("", [], WHOLE_PLAN_TARGET_S),
            (" --no-certify", ["--no-certify"], None),
        ):
            codes: list[int] = []
            walls = whole_plan_runs(args.repeats, args.slow, extra, codes)
            verdict = "" if set(codes) <= {0} else f" exit {sorted(set(codes))}"
            rows.append(
                {
                    "id": "whole:planar3r_paredis" + suffix.replace(" ", ""),
                    "label": f"`ftp plan {PLANAR}.toml --no-figures{suffix}` (whole process)",
                    "steps": m["steps"],
                    "spacing_deg": m["spacing_deg"],
                    "value": median(walls),
                    "runs": walls,
                    "exit_codes": codes,
                    "plan_cell": runs_cell(walls) + verdict,
                    "target": "—" if target_s is None else f"≤ {target_s:g} s",
                    "met": met_text([(target_s, median(walls))]),
                }
            )
    if want_help:
        print("measuring ftp --help ...", file=sys.stderr, flush=True)
        walls = whole_process_seconds(ftp_command() + ["--help"], HELP_REPEATS)
        rows.append(
            {
                "id": "help",
                "label": "`ftp --help` (whole process)",
                "value": median(walls),
                "runs": walls,
                "plan_cell": runs_cell(walls),
                "target": f"≤ {HELP_TARGET_S:g} s",
                "met": met_text([(HELP_TARGET_S, median(walls))]),
            }
        )
    report["rows"] = {row["id"]: row for row in rows}
    return report


def threads_speedup(args: argparse.Namespace, chosen: list[str]) -> dict[str, Any]:
    """Each chosen task in subprocesses with FTP_THREADS=1 and 2; prints the table."""
    honoured = ftp_source_mentions("FTP_THREADS")
    print(
        f"FTP_THREADS mentioned in the ftp source: {'yes' if honoured else 'no'} "
        f"({'a speed-up can show' if honoured else 'both times should be about equal'}); "
        "one subprocess per task and thread count, each warmed up as in the table"
    )
    print()
    head = ["task", "plan s, 1 thread", "plan s, 2 threads", "plan 1→2 speed-up"]
    head += ["verify s, 1 thread", "verify s, 2 threads", "verify 1→2 speed-up"]
    print("| " + " | ".join(head) + " |")
    print("|" + "|".join("---" for _ in head) + "|")
    results: dict[str, Any] = {"machine": machine(), "ftp_threads_in_source": honoured}
    for name in chosen:
        print(f"measuring {name} with 1 and 2 threads ...", file=sys.stderr, flush=True)
        by_threads = {}
        for threads in (1, 2):
            argv = [sys.executable, __file__, "--worker", name]
            argv += ["--repeats", str(args.repeats), "--slow", str(args.slow)]
            argv += ["--no-warm-up"] if args.no_warm_up else []
            by_threads[threads] = run_json_worker(argv, subprocess_env(FTP_THREADS=str(threads)))
        one, two = by_threads[1], by_threads[2]
        results[name] = {"1": one, "2": two}
        cells = [
            name,
            runs_cell(one["plan_runs"]),
            runs_cell(two["plan_runs"]),
            ratio_text(one["plan_s"], two["plan_s"]),
            runs_cell(one["verify_runs"]),
            runs_cell(two["verify_runs"]),
            ratio_text(one["verify_s"], two["verify_s"]),
        ]
        print("| " + " | ".join(cells) + " |", flush=True)
    return results


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    names = [*TARGETS, REPEATED, "help"]
    parser.add_argument(
        "--only",
        default="",
        help=f"comma-separated subset of: {', '.join(names)} (default: all but {REPEATED})",
    )
    parser.add_argument(
        "--repeats",
        type=int,
        default=3,
        help="runs of a measurement whose first run is under --slow s (default 3)",
    )
    parser.add_argument(
        "--slow",
        type=float,
        default=10.0,
        help="a first run at least this long [s] is not repeated (default 10)",
    )
    parser.add_argument(
        "--repeated", action="store_true", help=f"also {REPEATED} (long on today's code)"
    )
    parser.add_argument("--json", type=Path, help="write the measurements to this file")
    parser.add_argument(
        "--compare", type=Path, help="an earlier --json file: add before and speed-up columns"
    )
    parser.add_argument(
        "--threads-speedup",
        action="store_true",
        help="instead of the table: the chosen tasks with FTP_THREADS=1 and 2 (subprocesses)",
    )
    parser.add_argument(
        "--no-warm-up",
        action="store_true",
        help=f"skip each task's warm-up plan at P = {WARM_UP_STEPS} (then the first run is cold)",
    )
    parser.add_argument("--worker", metavar="TASK", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        worker(args.worker, args.repeats, args.slow, not args.no_warm_up)
        return
    wanted = [n.strip() for n in args.only.split(",") if n.strip()]
    unknown = sorted(set(wanted) - set(names))
    if unknown:
        parser.error(f"unknown --only names {unknown}; choose from {names}")
    if not wanted:
        wanted = [*TARGETS, "help"] + ([REPEATED] if args.repeated else [])
    elif args.repeated and REPEATED not in wanted:
        wanted.append(REPEATED)
    chosen = [n for n in [*TARGETS, REPEATED] if n in wanted]
    old = None if args.compare is None else json.loads(args.compare.read_text())
    if args.threads_speedup:
        report = threads_speedup(args, chosen)
    else:
        report = table_rows(args, chosen, "help" in wanted)
        info = report["machine"]
        print(
            f"ftp from {info['ftp']} (commit {info['commit']}), {info['cpus']} CPUs, "
            f"load average {info['load_avg']}; medians, shared machine"
        )
        if old is not None:
            was = old.get("machine", {})
            print(
                f"before: {args.compare} (commit {was.get('commit')}, {was.get('date')}); "
                "speed-up = before / now"
            )
        print()
        print_table(list(report["rows"].values()), old)
    if args.json:
        args.json.write_text(json.dumps(report, indent=2, default=float))
        print(f"\nmeasurements written to {args.json}", file=sys.stderr)


if __name__ == "__main__":
    main()
