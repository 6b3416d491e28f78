"""Wall time of the closed-loop simulation, per scenario.

Usage::

    python benchmarks/bench_simulate.py [--repeat 5]

Runs :func:`zmp_analysis.controller.simulation.simulate_core` (the integration alone, no
robot or file I/O) and :func:`zmp_analysis.controller.simulation.simulate` (plus the log
columns from the bundled robot) for each case, ``--repeat`` times, and writes
the median wall times to ``benchmarks/RESULTS_simulate.md``.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from zmp_analysis import __version__  # noqa: E402
from zmp_analysis.model import load_robot  # noqa: E402
from zmp_analysis.controller.simulation import SimulationOptions, simulate, simulate_core  # noqa: E402

CASES = [
    ("turning", "proposed, 12 s, 1 kHz", SimulationOptions()),
    ("turning", "conventional, 12 s, 1 kHz", SimulationOptions(controller="conventional")),
    ("friction", "uncompensated, 10 s, 1 kHz", SimulationOptions()),
    ("friction", "dither + compensation, 10 s, 1 kHz", SimulationOptions(dither=True, friction_comp=True)),
    ("push", "proposed, 8 s, 1 kHz", SimulationOptions()),
]


def _median_s(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--out", type=Path, default=HERE / "RESULTS_simulate.md")
    args = parser.parse_args(argv)
    robot = load_robot()
    rows = []
    for scenario, label, options in CASES:
        core = simulate_core(scenario, options)
        n = len(core.time_s)
        t_core = _median_s(lambda: simulate_core(scenario, options), args.repeat)
        t_log = _median_s(lambda: simulate(scenario, options, robot), args.repeat)
        rows.append((scenario, label, n, core.step_s, core.events, t_core, t_log))
        print(f"{scenario:9s} {label:36s} {n:6d} samples  core {t_core * 1e3:7.1f} ms  with log {t_log * 1e3:7.1f} ms")
    lines = [
        "# Simulation benchmark",
        "",
        f"`python benchmarks/bench_simulate.py --repeat {args.repeat}`; median wall time of {args.repeat} runs, "
        "one process, one core.",
        "",
        f"- zmp_analysis {__version__}, Python {platform.python_version()}, {platform.machine()}, "
        f"{os.cpu_count()} logical CPUs (shared)",
        "- core: `simulate_core` (RK4 integration with stick-slip events); with log: `simulate` "
        "(plus wheel speeds, actuator strokes from the robot, LogData validation)",
        "",
        "| scenario | case | samples | step [ms] | stick/slip events | core [ms] | with log [ms] |",
        "|---|---|---:|---:|---:|---:|---:|",
    ]
    for scenario, label, n, step, events, t_core, t_log in rows:
        lines.append(
            f"| {scenario} | {label} | {n} | {step * 1e3:g} | {events} | {t_core * 1e3:.1f} | {t_log * 1e3:.1f} |"
        )
    args.out.write_text("\n".join(lines) + "\n", encoding="utf-8")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
