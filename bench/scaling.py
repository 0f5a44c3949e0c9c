"""Benchmark: how planning time and peak memory grow with P, the spacing and r.

Each point is planned (``ftp.plan(task, certified=False)``) in a subprocess
of its own, which reports the planning wall time (median of ``--repeats``),
the alternate-trajectory steps evaluated and its peak resident memory
(``ru_maxrss``), also as the increase over the process's peak before planning
(imports, the task loaded and a warm-up plan of the task at P = 4 and 12°,
which pays for lazy imports and JIT compilation). Three sweeps:

- P (path samples): 50, 100, 200, 400 on planar3r_paredis at 0.5°
  (``--full``: also 800);
- spacing: 2°, 1°, 0.5°, 0.25° on planar3r_paredis at P = 100
  (``--full``: also 0.125°);
- r (redundancy): planar3r_paredis (r = 1, its P = 200) against planar4r
  (r = 2, its P = 40) at 12°, 9°, 6° (``--full``: also 4.5°);
- R (redundancy, the sampled method): planar nR arms, n = 3, 4, 5, 6 (r = 1-4),
  links of 3/n m (reach 3 m), on planar4r's circle without its obstacle, at
  P = 20 and N = 60 postures per step (``--full``: also n = 7, r = 5);
- N (samples): the planar 5R (r = 3) of the R sweep at N = 30, 60, 120
  (``--full``: also 240).

It prints a Markdown table of the points, then the exponents fitted by
log-log least squares (time ∝ P^a: expected a ≈ 1; time ∝ (1/spacing)^b:
expected b ≈ r, the preimage being an r-manifold sampled at that spacing;
the sampled method: time ∝ r^c at fixed N, ∝ N^d with d ≈ 1, its
alternate-trajectory steps being n N P²/2 at most), for
the time, the alternate-trajectory steps, the memory increase and each phase
of ``plan.timings`` (which shows where fixed costs hide), and saves a log-log
plot (matplotlib, Agg) to ``--plot``. A point whose first attempt
found no trajectory is re-planned by the planner at a refined resolution
(marked "refined"); such points are left out of the fits. Fixed costs (seeds,
tracing, graph search) flatten the coarsest points, so the fitted exponents
lie somewhat under the asymptotic ones. The machine is shared: single runs
vary by some 10-20 %.

Run (from the repository root; about 7 minutes on the pure-Python planner)::

    PYTHONPATH=. .venv/bin/python bench/scaling.py                      # table + plot
    PYTHONPATH=. .venv/bin/python bench/scaling.py --only P,r --repeats 3
    PYTHONPATH=. .venv/bin/python bench/scaling.py --only R,N             # the sampled method
    PYTHONPATH=. .venv/bin/python bench/scaling.py --full --plot /tmp/s.png --json /tmp/s.json
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from common import (
    REPO,
    fit_exponent,
    load_shipped,
    machine,
    peak_rss_mib,
    run_json_worker,
    timed,
    with_settings,
)

import ftp

PLANAR3R = "planar3r_paredis"
PLANAR4R = "planar4r"
#: The sampled method's sweeps: path samples P, the default N, the joints of the N sweep.
SAMPLED_STEPS = 20
SAMPLED_N = 60
N_SWEEP_JOINTS = 5
#: One link of the generated planar nR arms (``planar_arm_urdf``), as in robots/planar4r.urdf.
LINK_URDF = """  <link name="link{i}">
    <inertial><origin xyz="{h} 0 0"/><mass value="1"/><inertia ixx="1e-4" ixy="0" ixz="0" \
iyy="0.047" iyz="0" izz="0.047"/></inertial>
    <collision name="link{i}_shaft"><origin xyz="{h} 0 0" rpy="0 1.5707963267948966 0"/>\
<geometry><cylinder radius="0.01" length="{length}"/></geometry></collision>
    <collision name="link{i}_cap1"><origin xyz="{length} 0 0"/><geometry><sphere \
radius="0.01"/></geometry></collision>
  </link>
"""
JOINT_URDF = """  <joint name="joint{i}" type="revolute">
    <parent link="{parent}"/><child link="link{i}"/>
    <origin xyz="{offset} 0 0"/><axis xyz="0 0 1"/>
    <limit lower="{lower}" upper="{upper}" effort="10" velocity="2"/>
  </joint>
"""
#: The warm-up plan before each point (lazy imports, JIT compilation): P and spacing [deg].
WARM_UP_STEPS = 4
WARM_UP_SPACING = 12.0


@dataclass(frozen=True)
class Point:
    """One planning run: a shipped task at some P and spacing, in one sweep."""

    sweep: str
    task: str
    steps: int | None
    spacing_deg: float
    joints: int | None = None  # a generated planar nR arm, planned by the sampled method
    samples: int | None = None  # its N

    def argv(self, repeats: int) -> list[str]:
        spec = json.dumps(
            {
                "task": self.task,
                "steps": self.steps,
                "spacing": self.spacing_deg,
                "joints": self.joints,
                "samples": self.samples,
            }
        )
        return [sys.executable, __file__, "--point", spec, "--repeats", str(repeats)]


def planar_arm_urdf(joints: int, reach: float = 3.0) -> str:
    """A planar nR arm like robots/planar4r.urdf: links of reach/n m, capsules of 1 cm.

    Joint 1 within ±100°, the others ±150°; the tip at the end of the last link.
    """
    length = reach / joints
    parts = ['<?xml version="1.0"?>', f'<robot name="planar{joints}r">', '  <link name="base"/>']
    for i in range(1, joints + 1):
        parts.append(LINK_URDF.format(i=i, h=length / 2, length=length).rstrip("\n"))
    parts.append('  <link name="tip"/>')
    for i in range(1, joints + 1):
        limit = math.radians(100.0 if i == 1 else 150.0)
        parent, offset = ("base", 0.0) if i == 1 else (f"link{i - 1}", length)
        joint = JOINT_URDF.format(i=i, parent=parent, offset=offset, lower=-limit, upper=limit)
        parts.append(joint.rstrip("\n"))
    parts.append(
        f'  <joint name="tip_joint" type="fixed"><parent link="link{joints}"/>'
        f'<child link="tip"/><origin xyz="{length} 0 0"/></joint>'
    )
    parts.append("</robot>")
    return "\n".join(parts) + "\n"


def planar_arm_task(joints: int, folder: Path) -> ftp.Task:
    """planar4r's circle (no obstacle) on the planar nR arm, ``[planner] method = "sampled"``."""
    (folder / "arm.urdf").write_text(planar_arm_urdf(joints))
    text = "\n".join(
        [
            f'name = "planar{joints}r-circle"',
            "[robot]",
            'urdf = "arm.urdf"',
            'tip = "tip"',
            "[task]",
            'space = "xy"',
            "duration = 10.0",
            "[path]",
            'kind = "circle"',
            "center = [1.6, 0.0]",
            "radius = 0.5",
            "start = [2.1, 0.0]",
            "[planner]",
            'method = "sampled"',
            "",
        ]
    )
    (folder / "task.toml").write_text(text)
    return ftp.load_task(folder / "task.toml")


def points(full: bool, sweeps: list[str]) -> list[Point]:
    """The points of the chosen sweeps."""
    out: list[Point] = []
    if "P" in sweeps:
        for p in [50, 100, 200, 400] + ([800] if full else []):
            out.append(Point("P", PLANAR3R, p, 0.5))
    if "spacing" in sweeps:
        for s in [2.0, 1.0, 0.5, 0.25] + ([0.125] if full else []):
            out.append(Point("spacing", PLANAR3R, 100, s))
    if "r" in sweeps:
        for task in (PLANAR3R, PLANAR4R):
            for s in [12.0, 9.0, 6.0] + ([4.5] if full else []):
                out.append(Point("r", task, None, s))
    if "R" in sweeps:
        for n in [3, 4, 5, 6] + ([7] if full else []):
            out.append(Point("R", f"planar{n}r", SAMPLED_STEPS, 0.0, n, SAMPLED_N))
    if "N" in sweeps:
        for count in [30, 60, 120] + ([240] if full else []):
            name = f"planar{N_SWEEP_JOINTS}r"
            out.append(Point("N", name, SAMPLED_STEPS, 0.0, N_SWEEP_JOINTS, count))
    return out


def measure_point(
    task_name: str,
    steps: int | None,
    spacing: float,
    repeats: int,
    joints: int | None = None,
    samples: int | None = None,
) -> None:
    """Subprocess mode: plan one point, print its measurements as one JSON line."""
    if joints is None:
        shipped = load_shipped(task_name)
        task = with_settings(shipped, steps=steps, spacing_deg=spacing)
        warm = with_settings(
            shipped, steps=WARM_UP_STEPS, spacing_deg=max(spacing, WARM_UP_SPACING)
        )
    else:
        import tempfile

        generated = planar_arm_task(joints, Path(tempfile.mkdtemp(prefix="ftp-scaling-")))
        task = with_settings(generated, steps=steps, samples=samples)
        warm = with_settings(generated, steps=WARM_UP_STEPS, samples=8)
    warm_up_s, _ = timed(lambda: ftp.plan(warm, certified=False))
    base = peak_rss_mib()
    walls = []
    plan: ftp.Plan | None = None
    for _ in range(max(repeats, 1)):
        wall, plan = timed(lambda: ftp.plan(task, certified=False))
        walls.append(wall)
    assert plan is not None
    peak = peak_rss_mib()
    walls.sort()
    result = {
        "task": task_name,
        "steps": task.steps,
        "spacing_deg": task.settings.spacing_deg,
        "joints": joints,
        "r": None if joints is None else joints - 2,  # an xy task: m = 2
        "samples": samples,
        "plan_s": walls[len(walls) // 2],
        "runs": walls,
        "alternate_steps": int(plan.alternate_steps),
        "timings": {k: float(v) for k, v in plan.timings.items()},
        "found": bool(plan.found),
        "refined": bool(getattr(plan, "refinements", None)),
        "base_mib": base,
        "peak_mib": peak,
        "increase_mib": peak - base,
        "warm_up_s": warm_up_s,
    }
    print(json.dumps(result))


def run_points(todo: list[Point], repeats: int) -> list[dict[str, Any]]:
    """Each point in its own subprocess."""
    rows = []
    for index, point in enumerate(todo, 1):
        what = (
            f"spacing {point.spacing_deg:g}°" if point.samples is None else f"N = {point.samples}"
        )
        print(
            f"[{index}/{len(todo)}] {point.sweep}: {point.task} P = {point.steps or 'task'} "
            f"{what} ...",
            file=sys.stderr,
            flush=True,
        )
        result = run_json_worker(point.argv(repeats))
        result["sweep"] = point.sweep
        rows.append(result)
    return rows


def _phase_getter(phase: str) -> Callable[[dict[str, Any]], float]:
    """A point's wall time of one ``plan.timings`` phase [s]."""
    return lambda r: float(r["timings"][phase])


def fits(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Fitted exponents per sweep and quantity (refined points left out).

    The quantities: the plan's wall time, its alternate-trajectory steps, its
    peak memory increase, and each phase of ``plan.timings`` that every point
    of the series reports (whatever the planner names its phases).
    """
    out = []

    def add(
        sweep: str,
        label: str,
        x_name: str,
        xs: list[float],
        group: list[dict[str, Any]],
        expected: str,
    ) -> None:
        phases = [k for k in group[0].get("timings", {}) if all(k in r["timings"] for r in group)]
        quantities: list[tuple[str, str, Callable[[dict[str, Any]], float]]] = [
            ("time", expected, lambda r: float(r["plan_s"])),
            ("alt. steps", expected, lambda r: float(r["alternate_steps"])),
            ("memory", "—", lambda r: float(r["increase_mib"])),
        ]
        for phase in phases:
            quantities.append((f"phase {phase}", "", _phase_getter(phase)))
        for name, hoped, value in quantities:
            out.append(
                {
                    "sweep": sweep,
                    "series": label,
                    "x": x_name,
                    "quantity": name,
                    "exponent": fit_exponent(xs, [value(r) for r in group]),
                    "expected": hoped,
                    "points": len(group),
                }
            )

    usable = [r for r in rows if not r["refined"]]
    group = [r for r in usable if r["sweep"] == "P"]
    if group:
        add("P", PLANAR3R, "P", [r["steps"] for r in group], group, "≈ 1")
    group = [r for r in usable if r["sweep"] == "spacing"]
    if group:
        add("spacing", PLANAR3R, "1/spacing", [1 / r["spacing_deg"] for r in group], group, "≈ 1")
    for task, r_value in ((PLANAR3R, 1), (PLANAR4R, 2)):
        group = [r for r in usable if r["sweep"] == "r" and r["task"] == task]
        if group:
            xs = [1 / r["spacing_deg"] for r in group]
            add("r", f"{task} (r = {r_value})", "1/spacing", xs, group, f"≈ {r_value}")
    group = [r for r in usable if r["sweep"] == "R"]
    if group:
        label = f"planar nR, sampled, N = {SAMPLED_N}"
        add("R", label, "r", [r["r"] for r in group], group, "polynomial")
    group = [r for r in usable if r["sweep"] == "N"]
    if group:
        label = f"planar {N_SWEEP_JOINTS}R (r = {N_SWEEP_JOINTS - 2}), sampled"
        add("N", label, "N", [r["samples"] for r in group], group, "≈ 1")
    return out


def print_tables(rows: list[dict[str, Any]], fitted: list[dict[str, Any]]) -> None:
    head = [
        "sweep",
        "task",
        "P",
        "spacing / N",
        "plan s",
        "alt. steps",
        "peak MiB",
        "Δ MiB",
        "note",
    ]
    print("| " + " | ".join(head) + " |")
    print("|" + "|".join("---" for _ in head) + "|")
    for r in rows:
        note = []
        if not r["found"]:
            note.append("no trajectory")
        if r["refined"]:
            note.append("refined (not fitted)")
        if len(r["runs"]) > 1:
            note.append("runs " + ", ".join(f"{w:.2f}" for w in r["runs"]))
        cells = [
            r["sweep"],
            r["task"],
            str(r["steps"]),
            f"{r['spacing_deg']:g}°" if r.get("samples") is None else f"N = {r['samples']}",
            f"{r['plan_s']:.2f}",
            str(r["alternate_steps"]),
            f"{r['peak_mib']:.0f}",
            f"{r['increase_mib']:.0f}",
            "; ".join(note),
        ]
        print("| " + " | ".join(cells) + " |")
    print()
    head = ["sweep", "series", "against", "quantity", "exponent", "expected", "points"]
    print("| " + " | ".join(head) + " |")
    print("|" + "|".join("---" for _ in head) + "|")
    for f in fitted:
        exponent = "—" if math.isnan(f["exponent"]) else f"{f['exponent']:.2f}"
        cells = [f["sweep"], f["series"], f["x"], f["quantity"], exponent, f["expected"]]
        print("| " + " | ".join(cells + [str(f["points"])]) + " |")


def plot(rows: list[dict[str, Any]], path: Path) -> None:
    """Log-log plot: time (top) and memory increase (bottom) against each sweep's variable."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    from matplotlib.ticker import NullFormatter

    panels = [
        ("P", "P (path samples), planar3r at 0.5°", lambda r: r["steps"], ["P"]),
        (
            "spacing",
            "1 / spacing [1/deg], planar3r at P = 100",
            lambda r: 1 / r["spacing_deg"],
            ["spacing"],
        ),
        ("r", "1 / spacing [1/deg]: r = 1 vs r = 2", lambda r: 1 / r["spacing_deg"], ["r"]),
        ("R", f"r (planar nR, sampled, N = {SAMPLED_N})", lambda r: r["r"], ["R"]),
        ("N", f"N (planar {N_SWEEP_JOINTS}R, sampled)", lambda r: r["samples"], ["N"]),
    ]
    panels = [p for p in panels if any(r["sweep"] == p[0] for r in rows)]
    fig, axes = plt.subplots(
        2, max(len(panels), 1), figsize=(4.4 * len(panels), 7.5), squeeze=False
    )
    for col, (sweep, xlabel, xof, _) in enumerate(panels):
        group = [r for r in rows if r["sweep"] == sweep]
        series = sorted({r["task"] for r in group}) if sweep == "r" else [None]
        for row_index, (key, ylabel) in enumerate(
            (("plan_s", "plan wall time [s]"), ("increase_mib", "peak memory increase [MiB]"))
        ):
            ax = axes[row_index][col]
            for task in series:
                pts = [r for r in group if task is None or r["task"] == task]
                pts = [r for r in pts if r[key] > 0]
                if not pts:
                    continue
                xs = np.array([xof(r) for r in pts], dtype=float)
                ys = np.array([r[key] for r in pts], dtype=float)
                fitted = [r for r in pts if not r["refined"]]
                slope = fit_exponent([xof(r) for r in fitted], [r[key] for r in fitted])
                name = task or (PLANAR3R if sweep in ("P", "spacing") else pts[0]["task"])
                (line,) = ax.loglog(xs, ys, "o", label=f"{name}: slope {slope:.2f}")
                if not math.isnan(slope) and len(fitted) >= 2:
                    fx = np.array([xof(r) for r in fitted], dtype=float)
                    fy = np.array([r[key] for r in fitted], dtype=float)
                    intercept = np.mean(np.log(fy) - slope * np.log(fx))
                    grid = np.geomspace(fx.min(), fx.max(), 20)
                    ax.loglog(grid, np.exp(intercept) * grid**slope, "-", color=line.get_color())
            ax.xaxis.set_minor_formatter(NullFormatter())
            ax.set_xlabel(xlabel)
            ax.set_ylabel(ylabel)
            ax.grid(True, which="both", alpha=0.3)
            ax.legend(fontsize=8)
    fig.suptitle("ftp planning scaling (one subprocess per point; shared 2-core machine)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--full", action="store_true", help="add the largest, slowest points")
    parser.add_argument(
        "--only",
        default="P,spacing,r,R,N",
        help="comma-separated sweeps: P, spacing, r, R, N (default all)",
    )
    parser.add_argument("--repeats", type=int, default=1, help="runs per point, median (default 1)")
    parser.add_argument(
        "--plot",
        type=Path,
        default=REPO / "bench" / "scaling.png",
        help="where to save the plot (default bench/scaling.png; not committed)",
    )
    parser.add_argument("--json", type=Path, help="write the points and fits to this file")
    parser.add_argument("--point", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.point:
        spec = json.loads(args.point)
        measure_point(
            spec["task"],
            spec["steps"],
            spec["spacing"],
            args.repeats,
            spec.get("joints"),
            spec.get("samples"),
        )
        return
    sweeps = [s.strip() for s in args.only.split(",") if s.strip()]
    unknown = sorted(set(sweeps) - {"P", "spacing", "r", "R", "N"})
    if unknown:
        parser.error(f"unknown sweeps {unknown}: choose from P, spacing, r, R, N")
    info = machine()
    start = time.perf_counter()
    rows = run_points(points(args.full, sweeps), args.repeats)
    fitted = fits(rows)
    print(
        f"ftp from {info['ftp']} (commit {info['commit']}), {info['cpus']} CPUs, load average "
        f"{info['load_avg']}; {args.repeats} run(s) per point, one subprocess per point, "
        f"shared machine; {time.perf_counter() - start:.0f} s in all"
    )
    print(f"FTP_THREADS = {os.environ.get('FTP_THREADS', 'unset')}")
    print()
    print_tables(rows, fitted)
    plot(rows, args.plot)
    print(f"\nplot saved to {args.plot}")
    if args.json:
        args.json.write_text(
            json.dumps({"machine": info, "points": rows, "fits": fitted}, indent=2)
        )


if __name__ == "__main__":
    main()
