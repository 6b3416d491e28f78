"""What the 3D views cost: pose snapshots in the report, the Rerun recording, the URDF export.

    python benchmarks/bench_viz.py [--solver newton-euler|exudyn] [--repeat 4]

On one analysis of ``turning_default`` (held in memory), in one process:
``write_report`` with and without its pose snapshots, interleaved run by run
(the machine is shared: interleaving spreads its load over both); the
snapshots alone; ``write_recording`` at 100 Hz and its file size; the URDF
export; and the whole command ``zmp-analyze logs/turning_default.csv`` (default
solver, one process each) with and without the snapshots, interleaved. Writes
``benchmarks/RESULTS_viz.md``. Measures only.
"""

from __future__ import annotations

import argparse
import datetime
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import zmp_analysis as za
import zmp_analysis.reporting.snapshots as snapshots_module
from zmp_analysis.io.datasets import log_path
from zmp_analysis.model.urdf import write_urdf
from zmp_analysis.reporting.rerun import DEFAULT_RATE_HZ, write_recording

HERE = Path(__file__).resolve().parent

#: One run of the command in a fresh process; prints its CPU seconds, and write_report's.
_CLI = """
import resource, sys, tempfile, time
import zmp_analysis.reporting.report as report
import zmp_analysis.reporting.snapshots as snapshots
if sys.argv[1] == "without":
    snapshots.snapshots = lambda *a: []
original, spent = report.write_report, []
def timed(*a, **k):
    t = time.process_time(); out = original(*a, **k); spent.append(time.process_time() - t); return out
report.write_report = timed
from zmp_analysis.cli import main
assert main([sys.argv[2], "--out", tempfile.mkdtemp(), "--replay-jobs", "1"]) == 0
u = resource.getrusage(resource.RUSAGE_SELF)
print(u.ru_utime + u.ru_stime, spent[0])
"""


def _cli(mode: str) -> tuple[float, float]:
    out = subprocess.run([sys.executable, "-c", _CLI, mode, str(log_path("turning_default"))], capture_output=True,
                         text=True, check=True).stdout.split()
    return float(out[-2]), float(out[-1])


def _timed(fn) -> tuple[float, float]:
    """(wall, CPU) seconds of ``fn()``: the CPU time of this process is the steadier figure on a
    shared machine (the work is single-threaded)."""
    t, c = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - t, time.process_time() - c


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--solver", default="newton-euler")
    p.add_argument("--repeat", type=int, default=4)
    args = p.parse_args()

    analysis = za.analyze(log_path("turning_default"), solver=args.solver)
    events = analysis.events
    real = snapshots_module.snapshots
    za.write_report(analysis, events, tempfile.mkdtemp())  # imports, font cache
    times = {"without": [], "with": []}
    for _ in range(args.repeat):
        for mode in ("without", "with"):
            snapshots_module.snapshots = real if mode == "with" else (lambda *_: [])
            times[mode].append(_timed(lambda: za.write_report(analysis, events, tempfile.mkdtemp())))
    snapshots_module.snapshots = real
    snaps = [_timed(lambda: real(analysis, events)) for _ in range(args.repeat)]
    rrd = Path(tempfile.mkdtemp()) / "t.rrd"
    recs = [_timed(lambda: write_recording(analysis, events, rrd)) for _ in range(args.repeat)]
    cli = {"without": [], "with": []}
    for _ in range(args.repeat):
        for mode in ("without", "with"):
            cli[mode].append(_cli(mode))
    urdfs = [_timed(lambda: write_urdf(analysis.robot, Path(tempfile.mkdtemp()) / "u")) for _ in range(args.repeat)]

    def row(label, runs):
        wall, cpu = [w for w, _ in runs], [c for _, c in runs]
        return (f"| {label} | {statistics.median(cpu):.3f} | {min(cpu):.3f} | {statistics.median(wall):.3f} | "
                f"{' '.join(f'{x:.2f}' for x in wall)} |")

    def cpu(runs):
        return statistics.median([c for _, c in runs])

    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=HERE, capture_output=True,
                            text=True).stdout.strip()
    load = os.getloadavg()[0]
    lines = [
        "# The 3D views: what they cost",
        "",
        f"`python benchmarks/bench_viz.py --solver {args.solver} --repeat {args.repeat}`, "
        f"{datetime.date.today().isoformat()}, commit {commit}, load average {load:.1f} on the shared 2 cores.",
        f"One held analysis of `turning_default` (12 s, {analysis.n_samples} samples, {len(events.flags)} flags); "
        "medians, all runs listed.",
        "",
        "| what | CPU median [s] | CPU min [s] | wall median [s] | wall, each run [s] |",
        "|---|---|---|---|---|",
        row("`write_report` without pose snapshots", times["without"]),
        row("`write_report` with pose snapshots", times["with"]),
        row(f"the snapshots alone ({len(real(analysis, events))})", snaps),
        row(f"`write_recording` at {DEFAULT_RATE_HZ:g} Hz ({rrd.stat().st_size / 1e6:.2f} MB)", recs),
        row("`write_urdf`", urdfs),
        "",
        "`zmp-analyze logs/turning_default.csv` (default solver), one fresh process per run, CPU seconds:",
        "",
        "| snapshots | whole command, median | its `write_report`, median | whole command, each run |",
        "|---|---|---|---|",
        *[f"| {mode} | {statistics.median(c for c, _ in runs):.2f} | {statistics.median(w for _, w in runs):.2f} | "
          f"{' '.join(f'{c:.2f}' for c, _ in runs)} |" for mode, runs in cli.items()],
        "",
        f"With its snapshots the report takes {cpu(times['with']) / cpu(times['without']):.2f} times the CPU "
        "time it takes without them (medians).",
        "",
    ]
    (HERE / "RESULTS_viz.md").write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
