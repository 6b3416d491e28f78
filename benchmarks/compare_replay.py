"""exudyn replay speed of this checkout against another one, interleaved in one run.

Usage (from the repository root)::

    git worktree add /tmp/zmp_before f3c5deb          # the checkout to compare with
    python benchmarks/compare_replay.py /tmp/zmp_before [--reps 3] [--jobs 2]

Each repetition replays the bundled ``logs/turning_default.csv`` (12 s, 1 kHz)
once with the other checkout's model and once with this one's, each in a fresh
Python process (so the two packages never share an interpreter), alternating
so that a change of machine load hits both alike. With ``--jobs N`` this
checkout is also timed with ``replay_parallel`` over N processes. Prints the
samples/s of every run, the medians and the ratios of the medians, and the
Newton iterations per step of each model.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent.parent

_CHILD = r"""
import json, sys, time
root, jobs = sys.argv[1], int(sys.argv[2])
sys.path.insert(0, root)
import zmp_analysis as za
from zmp_analysis.dynamics import kinematics, replay
robot = za.load_robot(f"{root}/cad/pr1/robot.toml")
traj = kinematics.prescribe(za.read_log(f"{root}/logs/turning_default.csv"), robot)
start = time.perf_counter()
if jobs > 1:
    replay.replay_parallel(traj, robot, jobs)
    stats = {}
else:
    model = replay.build_model(robot, traj)
    model.run()
    stats = model.solver_statistics
wall = time.perf_counter() - start
print(json.dumps({"samples": len(traj), "wall_s": wall, "samples_per_s": len(traj) / wall,
                  "newton_per_step": stats["newton_iterations"] / stats["steps"] if stats else None}))
"""


def _run(root: Path, jobs: int = 1) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    out = subprocess.run([sys.executable, "-c", _CHILD, str(root), str(jobs)], capture_output=True, text=True,
                         check=True, env=env, cwd=root)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("other", type=Path, help="root of the checkout to compare with")
    parser.add_argument("--reps", type=int, default=3)
    parser.add_argument("--jobs", type=int, default=2, help="also time replay_parallel with this many processes (1: skip)")
    args = parser.parse_args(argv)
    runs: dict[str, list[dict]] = {"other": [], "this": [], "this_parallel": []}
    print(f"load average before: {os.getloadavg()}, cpus: {os.cpu_count()}")
    for k in range(args.reps):
        runs["other"].append(_run(args.other.resolve()))
        runs["this"].append(_run(HERE))
        if args.jobs > 1:
            runs["this_parallel"].append(_run(HERE, args.jobs))
        print(f"rep {k + 1}: " + ", ".join(f"{name} {r[-1]['samples_per_s']:.0f}/s" for name, r in runs.items() if r))
    print(f"load average after: {os.getloadavg()}")
    med = {name: statistics.median(r["samples_per_s"] for r in rs) for name, rs in runs.items() if rs}
    for name, value in med.items():
        nit = runs[name][0]["newton_per_step"]
        print(f"median {name:14s} {value:8.0f} samples/s" + (f"   {nit:.2f} Newton iterations/step" if nit else ""))
    print(f"this / other: {med['this'] / med['other']:.2f}")
    if "this_parallel" in med:
        print(f"this with {args.jobs} processes / other: {med['this_parallel'] / med['other']:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
