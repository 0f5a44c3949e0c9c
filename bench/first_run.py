"""Benchmark: the first ``ftp plan`` after a fresh install (nothing compiled) against a warm one.

The whole process ``python -m ftp.cli plan TASK --no-figures --out TMP`` is
timed with numba's disk cache

- *cold*: ``NUMBA_CACHE_DIR`` a new, empty directory: every kernel the task
  uses is compiled, as on the first run after an installation;
- *warm*: ``NUMBA_CACHE_DIR`` a directory an earlier run of the same source
  filled: every kernel is loaded from the cache.

With ``--after-install`` the cold cache is first filled by ``make warm-up``
(what the installation ends with: 4-step plans that compile the kernels), so
*cold* is the first run after ``make`` installed the package; the warm-up's
own time is listed apart.

With ``--before REF`` the same is measured, in the same run and interleaved
(cold, warm of this worktree, then cold, warm of REF, ``--repeats`` times),
for the ``ftp/`` of the git commit REF, exported with ``git archive`` into a
temporary directory and imported ahead of the editable install through
``PYTHONPATH``; both use this interpreter and its packages. The table gives
medians of wall time and of the child's CPU time (user + system): the
machine is shared, and the CPU time varies less with the load than the wall
time does. The load averages before and after are printed with it.

Run (from the repository root)::

    .venv/bin/python bench/first_run.py                       # this worktree
    .venv/bin/python bench/first_run.py --before main         # side by side with main
    .venv/bin/python bench/first_run.py --task tasks/rmms_circle.toml --repeats 1
    .venv/bin/python bench/first_run.py --after-install --task tasks/ur5_xyz.toml
    .venv/bin/python bench/first_run.py --warm-only --before 8210905 --repeats 5

``--warm-only`` leaves the cold runs out: the whole warm process of this
worktree and REF side by side (the speed issue's "plan + certify" rows).
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

from common import REPO, subprocess_env

#: ``ftp plan`` exit codes that are verdicts (planned, none exists, not tolerated).
PLAN_EXIT_CODES = (0, 3, 4)


@dataclass
class Source:
    """One ``ftp`` source tree measured: its label, its root (put on ``PYTHONPATH``), its runs."""

    label: str
    root: Path
    warm_cache: Path
    cold_wall: list[float] = field(default_factory=list)
    cold_cpu: list[float] = field(default_factory=list)
    warm_wall: list[float] = field(default_factory=list)
    warm_cpu: list[float] = field(default_factory=list)
    install_wall: list[float] = field(default_factory=list)


def child_cpu_seconds() -> float:
    """User + system CPU time of this process's finished children so far [s]."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def source_env(root: Path, cache: Path, threads: str | None) -> dict[str, str]:
    """The environment of a run of the source at ``root`` with the numba cache ``cache``."""
    env = subprocess_env(NUMBA_CACHE_DIR=str(cache))
    parts = [str(root)] + [p for p in env["PYTHONPATH"].split(os.pathsep) if p != str(REPO)]
    env["PYTHONPATH"] = os.pathsep.join(parts)
    if threads is not None:
        env["FTP_THREADS"] = threads
    return env


def warm_up(root: Path, cache: Path, threads: str | None) -> float:
    """``make warm-up`` (the installation's last step) into ``cache``; its wall time [s].

    Raises:
        RuntimeError: If it fails.
    """
    start = time.perf_counter()
    done = subprocess.run(
        ["make", "--no-print-directory", "-s", "warm-up"],
        env=source_env(root, cache, threads),
        capture_output=True,
        text=True,
        cwd=REPO,
    )
    if done.returncode != 0:
        raise RuntimeError(f"make warm-up exited {done.returncode}:\n{done.stdout}{done.stderr}")
    return time.perf_counter() - start


def run_plan(root: Path, task: Path, cache: Path, threads: str | None) -> tuple[float, float]:
    """One whole ``ftp plan`` process of the source at ``root``; (wall, CPU) [s].

    Raises:
        RuntimeError: If it exits with another code than a verdict's.
    """
    env = source_env(root, cache, threads)
    with tempfile.TemporaryDirectory(prefix="ftp-first-run-") as out:
        argv = [sys.executable, "-m", "ftp.cli", "plan", str(task.resolve()), "--no-figures"]
        argv += ["--out", str(Path(out) / "plan")]
        cpu = child_cpu_seconds()
        start = time.perf_counter()
        # not from the repository: ``-m`` puts the working directory first on
        # sys.path, and its ftp/ would then be imported whatever ``root`` is
        done = subprocess.run(argv, env=env, capture_output=True, text=True, cwd=out)
        wall = time.perf_counter() - start
        cpu = child_cpu_seconds() - cpu
    if done.returncode not in PLAN_EXIT_CODES:
        raise RuntimeError(f"{' '.join(argv)} exited {done.returncode}:\n{done.stderr[-2000:]}")
    return wall, cpu


def export_commit(ref: str, into: Path) -> Path:
    """``git archive REF ftp`` unpacked into ``into``; the directory to put on PYTHONPATH."""
    archive = subprocess.run(
        ["git", "archive", ref, "ftp"], cwd=REPO, capture_output=True, check=True
    ).stdout
    subprocess.run(["tar", "-x", "-C", str(into)], input=archive, check=True)
    return into


def cell(values: list[float]) -> str:
    """``12.3 (runs 12.1, 12.3, 14.0)``."""
    if not values:
        return "—"
    runs = ", ".join(f"{v:.1f}" for v in values)
    return f"{statistics.median(values):.1f} (runs {runs})"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", type=Path, default=REPO / "tasks" / "planar3r_paredis.toml")
    parser.add_argument("--repeats", type=int, default=3, help="runs of each kind (default 3)")
    parser.add_argument("--before", metavar="REF", help="also measure this git commit's ftp/")
    parser.add_argument("--threads", help="FTP_THREADS of the runs (default: unset)")
    parser.add_argument(
        "--after-install",
        action="store_true",
        help="fill the cold cache with `make warm-up` first (the first run after `make`)",
    )
    parser.add_argument(
        "--warm-only", action="store_true", help="no cold runs: warm processes side by side"
    )
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="ftp-first-run-") as tmp_text:
        tmp = Path(tmp_text)
        sources = [Source("this worktree", REPO, tmp / "warm-this")]
        if args.before:
            root = export_commit(args.before, Path(tempfile.mkdtemp(dir=tmp)))
            sources.append(Source(f"before ({args.before})", root, tmp / "warm-before"))
        load_before = os.getloadavg()
        for source in sources:  # fill each warm cache once (not counted)
            source.warm_cache.mkdir()
            run_plan(source.root, args.task, source.warm_cache, args.threads)
        for index in range(max(1, args.repeats)):
            for source in sources:
                if not args.warm_only:
                    cold = tmp / f"cold-{source.warm_cache.name}-{index}"
                    cold.mkdir()
                    if args.after_install:
                        source.install_wall.append(warm_up(source.root, cold, args.threads))
                    wall, cpu = run_plan(source.root, args.task, cold, args.threads)
                    source.cold_wall.append(wall)
                    source.cold_cpu.append(cpu)
                wall, cpu = run_plan(source.root, args.task, source.warm_cache, args.threads)
                source.warm_wall.append(wall)
                source.warm_cpu.append(cpu)
                cold_text = (
                    f"cold {source.cold_wall[-1]:.1f} s (CPU {source.cold_cpu[-1]:.1f} s), "
                    if source.cold_wall
                    else ""
                )
                print(
                    f"{source.label} run {index + 1}: {cold_text}warm {wall:.1f} s "
                    f"(CPU {cpu:.1f} s)",
                    file=sys.stderr,
                    flush=True,
                )
        load_after = os.getloadavg()
    kind = "after `make warm-up`" if args.after_install else "nothing compiled"
    print(f"`ftp plan {args.task.name} --no-figures`, whole process, medians of {args.repeats}")
    print(f"(cold: {kind}; warm: every kernel in the cache)")
    print(f"(load averages {load_before[0]:.1f} before, {load_after[0]:.1f} after, 2 cores)\n")
    if args.warm_only:
        print("| source | warm wall s | warm CPU s |")
        print("|---|---|---|")
        for s in sources:
            print(f"| {s.label} | {cell(s.warm_wall)} | {cell(s.warm_cpu)} |")
        return
    print("| source | cold wall s | warm wall s | cold - warm s | cold CPU s | warm CPU s |")
    print("|---|---|---|---|---|---|")
    for s in sources:
        extra = statistics.median(s.cold_wall) - statistics.median(s.warm_wall)
        print(
            f"| {s.label} | {cell(s.cold_wall)} | {cell(s.warm_wall)} | {extra:.1f} | "
            f"{cell(s.cold_cpu)} | {cell(s.warm_cpu)} |"
        )
    for s in sources:
        if s.install_wall:
            print(f"\n{s.label}: `make warm-up` (not in the table) {cell(s.install_wall)} s")


if __name__ == "__main__":
    main()
