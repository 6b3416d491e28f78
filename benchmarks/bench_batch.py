"""Batch report generation: speed-up of 2 worker processes over 1.

Usage::

    python benchmarks/bench_batch.py [--repeat 3] [--copies 2] [--solver newton-euler|exudyn]

Copies the bundled logs (``logs/*.csv``) ``--copies`` times into a temporary
directory and runs :func:`zmp_analysis.reporting.batch.run_batch` over them with
``jobs=1`` and ``jobs=2``, ``--repeat`` times each (alternating), into fresh
temporary output directories. Writes the median wall times and the speed-up
to ``benchmarks/RESULTS_batch.md``. Also checks that both runs wrote the same
``summary.csv``.
"""

from __future__ import annotations

import argparse
import os
import platform
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))

from zmp_analysis import __version__  # noqa: E402
from zmp_analysis.reporting.batch import run_batch  # noqa: E402
from zmp_analysis.io.logfile import read_log  # noqa: E402
from zmp_analysis.analysis.pipeline import AnalysisOptions  # noqa: E402


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--copies", type=int, default=2, help="copies of each bundled log")
    parser.add_argument("--solver", default="newton-euler", choices=("newton-euler", "exudyn"))
    parser.add_argument("--out", type=Path, default=HERE / "RESULTS_batch.md")
    args = parser.parse_args(argv)

    sources = sorted((ROOT / "logs").glob("*.csv"))
    if not sources:
        print("bench_batch: no bundled logs in logs/", file=sys.stderr)
        return 2
    options = AnalysisOptions(solver=args.solver)
    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="bench_batch_") as tmp:
        tmp = Path(tmp)
        logs = tmp / "logs"
        logs.mkdir()
        for k in range(args.copies):
            for src in sources:
                shutil.copy(src, logs / f"{src.stem}_{k}.csv")
        samples = args.copies * sum(len(read_log(src)) for src in sources)
        times = {1: [], 2: []}
        summaries = {}
        for r in range(args.repeat):
            for jobs in (1, 2):
                out = tmp / f"out_{jobs}_{r}"
                t0 = time.perf_counter()
                result = run_batch(logs, out, options, jobs=jobs, progress=False)
                times[jobs].append(time.perf_counter() - t0)
                if result.n_failed:
                    print(result.describe(), file=sys.stderr)
                    return 1
                summaries[jobs] = (out / "summary.csv").read_bytes()
                shutil.rmtree(out)
        n_logs = len(list(logs.glob("*.csv")))
    load_after = os.getloadavg()
    t1, t2 = statistics.median(times[1]), statistics.median(times[2])
    identical = summaries[1] == summaries[2]
    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    text = "\n".join([
        "# Batch benchmark",
        "",
        f"`python benchmarks/bench_batch.py --repeat {args.repeat} --copies {args.copies} --solver {args.solver}`;"
        f" median wall time of {args.repeat} runs of `run_batch` (analyze + find_events + write_report per log,"
        " then index.html and summary.csv).",
        "",
        f"- zmp_analysis {__version__}, Python {platform.python_version()}, {platform.machine()},"
        f" {cpus} CPUs available (shared with other work)",
        f"- load average (1 min) {load_before[0]:.2f} before, {load_after[0]:.2f} after",
        f"- {n_logs} logs ({args.copies} copies of each bundled log), {samples} samples in all, solver {args.solver}",
        "",
        "| jobs | runs [s] | median [s] | logs/s |",
        "|---:|---|---:|---:|",
        f"| 1 | {', '.join(f'{x:.2f}' for x in times[1])} | {t1:.2f} | {n_logs / t1:.2f} |",
        f"| 2 | {', '.join(f'{x:.2f}' for x in times[2])} | {t2:.2f} | {n_logs / t2:.2f} |",
        "",
        f"Speed-up with 2 jobs: **{t1 / t2:.2f}x** (ideal 2x on 2 idle cores; the load average"
        " above shows how much other work shared them).",
        f"summary.csv identical for jobs=1 and jobs=2: {'yes' if identical else 'NO'}.",
        "",
    ])
    args.out.write_text(text, encoding="utf-8")
    print(text)
    return 0 if identical else 1


if __name__ == "__main__":
    sys.exit(main())
