"""exudyn's per-sample inverse dynamics against the time-integrated replay and Newton–Euler.

Usage::

    python benchmarks/bench_inverse.py [--repeats 5] [--quick] [--out PATH]

Throughput on the bundled 12 s, 1 kHz log ``logs/turning_default.csv`` (5 Hz
cutoff, kinematics prepared once outside the timing), one process: the four
solves run interleaved in each repetition (inverse dynamics in the frozen
pose, i.e. the ``exudyn`` solver; the same in the true pose; the
time-integrated replay, ``exudyn-dynamic``; Newton–Euler), after one untimed
warm-up of each, so that drifts of the machine's load fall on all alike.
Medians of the repetitions, and the ratios of the same repetition's times
(median over repetitions). Then the phases of one inverse-dynamics solve.

Agreement on every bundled log (whole log, 5 Hz cutoff): max |Δ zmp_y| and
max |Δ Σfz| of ``exudyn`` and ``exudyn-dynamic`` against Newton–Euler, and
of the default analysis (automatic cutoff) ``exudyn`` against the
``exudyn-dynamic`` one.

Writes its section of ``benchmarks/RESULTS_replay.md`` (between the
``inverse:begin``/``inverse:end`` markers; the rest of the file is kept);
``--quick`` (3 repetitions, 3 s of the log, no agreement table) writes only
when ``--out`` is given.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))

import zmp_analysis as za  # noqa: E402
from zmp_analysis.dynamics import kinematics, newton_euler, zmp  # noqa: E402

LOG_PATH = ROOT / "logs" / "turning_default.csv"
CUTOFF_HZ = 5.0
BEGIN = "<!-- inverse:begin (written by benchmarks/bench_inverse.py) -->"
END = "<!-- inverse:end -->"
FZ = ["fz_left_N", "fz_right_N", "fz_rear_N"]
#: Throughput target and aim of the inverse dynamics [samples/s].
TARGET_SAMPLES_S = 25_000
AIM_SAMPLES_S = 50_000


def _load() -> str:
    try:
        return "/".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        return "n/a"


def _versions() -> str:
    import exudyn
    import pandas
    import scipy

    return (f"Python {platform.python_version()}, numpy {np.__version__}, scipy {scipy.__version__}, "
            f"pandas {pandas.__version__}, exudyn {exudyn.__version__}, zmp_analysis {za.__version__}")


def throughput(traj, robot, repeats: int) -> dict:
    from zmp_analysis.dynamics import replay

    solves = {
        "exudyn": lambda: replay.inverse_dynamics(traj, robot),
        "exudyn_true_pose": lambda: replay.inverse_dynamics(traj, robot, pose="true"),
        "exudyn-dynamic": lambda: replay.replay(traj, robot),
        "newton-euler": lambda: newton_euler.solve(traj, robot),
    }
    short = traj.slice(0, min(len(traj), 300))
    replay.inverse_dynamics(short, robot)  # exudyn's one-off start-up costs
    replay.inverse_dynamics(short, robot, pose="true")
    replay.replay(short, robot)
    newton_euler.solve(short, robot)
    times = {name: [] for name in solves}
    cpu = {name: [] for name in solves}
    for _ in range(repeats):
        for name, fn in solves.items():
            c0, t0 = time.process_time(), time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - t0)
            cpu[name].append(time.process_time() - c0)
    n = len(traj)
    out = {name: {"median_s": statistics.median(t), "min_s": min(t), "max_s": max(t),
                  "samples_s": n / statistics.median(t), "runs": t, "cpu_s": cpu[name],
                  "samples_cpu_s": n / statistics.median(cpu[name])} for name, t in times.items()}

    def ratio(slow, fast):
        return statistics.median(a / b for a, b in zip(times[slow], times[fast]))

    out["ratios"] = {
        "exudyn_over_dynamic_speed": ratio("exudyn-dynamic", "exudyn"),
        "exudyn_over_true_pose_speed": ratio("exudyn_true_pose", "exudyn"),
        "true_pose_over_dynamic_speed": ratio("exudyn-dynamic", "exudyn_true_pose"),
        "exudyn_per_sample_over_newton_euler": ratio("exudyn", "newton-euler"),
    }
    phases = []
    for _ in range(3):
        info = {}
        replay.inverse_dynamics(traj, robot, info=info)
        phases.append(info)
    out["phases_s"] = {k: statistics.median(p["seconds"][k] for p in phases) for k in phases[0]["seconds"]}
    out["degree"] = phases[0]["degree"]
    out["check_error_N"] = phases[0]["check_error_N"]
    return out


def agreement(robot) -> list[dict]:
    from zmp_analysis.dynamics import replay

    rows = []
    for path in sorted((ROOT / "logs").glob("*.csv")):
        log = za.read_log(path)
        traj = kinematics.prescribe(log, robot, cutoff_hz=CUTOFF_HZ)
        ne = newton_euler.solve(traj, robot)
        row = {"log": path.name, "samples": len(traj)}
        for name, fn in (("exudyn", replay.inverse_dynamics), ("exudyn-dynamic", replay.replay)):
            res = fn(traj, robot)
            row[f"{name} zmp_y"] = float(np.abs(zmp.zmp_frame(res)["zmp_y_m"] - zmp.zmp_frame(ne)["zmp_y_m"]).max())
            row[f"{name} sum_fz"] = float(np.abs(res[FZ].sum(axis=1) - ne[FZ].sum(axis=1)).max())
        new = za.analyze(log, robot=robot)
        old = za.analyze(log, robot=robot, solver="exudyn-dynamic")
        row["auto cutoff_hz"] = float(new.cutoff_hz) if new.cutoff_hz is not None else float("nan")
        row["default new-old zmp_y"] = float(np.abs(new.timeseries["zmp_y_m"] - old.timeseries["zmp_y_m"]).max())
        rows.append(row)
    return rows


def render(res: dict, rows: list[dict], meta: dict) -> str:
    t = res
    r = t["ratios"]
    n = meta["samples"]

    def line(name, label):
        x = t[name]
        return (f"| {label} | {n} | {x['median_s'] * 1e3:.1f} | {x['min_s'] * 1e3:.1f} | {x['max_s'] * 1e3:.1f} | "
                f"**{x['samples_s']:,.0f}** | {x['samples_cpu_s']:,.0f} |")

    ex = t["exudyn"]["samples_s"]
    met = "met" if ex >= TARGET_SAMPLES_S else "not met"
    aim = "aim met" if ex >= AIM_SAMPLES_S else "aim not met"
    out = [
        BEGIN,
        "## exudyn inverse dynamics (`--solver exudyn`) against the time integration (`exudyn-dynamic`)",
        "",
        f"`{meta['command']}` ({meta['repeats']} interleaved repetitions; the whole run took {meta['wall_s']:.0f} s).",
        "",
        f"- date: {meta['date']}",
        f"- machine: {os.cpu_count()} logical CPUs, {platform.machine()}; {_versions()}",
        f"- load average (1/5/15 min) before {meta['load_before']}, after {meta['load_after']}; the machine is "
        "shared with other work: quote medians and the same-run ratios, not single runs.",
        f"- input: `{meta['input']}`, {n} samples, cutoff {CUTOFF_HZ:g} Hz, bundled robot; one process, "
        "exudyn single-threaded.",
        "",
        "| solver | samples | median [ms] | min [ms] | max [ms] | samples/s (median) | samples per CPU-s (median) |",
        "|---|---:|---:|---:|---:|---:|---:|",
        line("exudyn", "`inverse_dynamics` (exudyn, frozen pose)"),
        line("exudyn_true_pose", "`inverse_dynamics(pose=\"true\")`"),
        line("exudyn-dynamic", "`replay` (exudyn-dynamic, generalized-alpha)"),
        line("newton-euler", "`newton_euler.solve`"),
        "",
        f"- Same-run ratios (median over repetitions): exudyn is **{r['exudyn_over_dynamic_speed']:.1f}x** as fast as "
        f"exudyn-dynamic, {r['exudyn_over_true_pose_speed']:.1f}x the true pose; the true pose "
        f"{r['true_pose_over_dynamic_speed']:.1f}x exudyn-dynamic; exudyn takes "
        f"{r['exudyn_per_sample_over_newton_euler']:.0f}x Newton–Euler's time per sample.",
        f"- Target >= {TARGET_SAMPLES_S:,} samples/s (aim {AIM_SAMPLES_S:,}), wall time: {met}, {aim}. "
        "CPU time (all threads of the process) is less sensitive to the other work on the machine than wall time; "
        "on a busy machine the two differ by the share of the cores the process got.",
        "- One exudyn solve (median of 3): " + ", ".join(
            f"{k.replace('_', ' ')} {v * 1e3:.1f} ms" for k, v in t["phases_s"].items())
        + f". The roll interpolant has degree {t['degree']}; it is off the exact solve by "
        f"{t['check_error_N']:.1e} N at the checked samples. Per sample exudyn evaluates only f "
        "(the 'rhs' phase); M and C at the interpolant's nodes ('operator').",
    ]
    if rows:
        out += [
            "",
            f"Agreement with Newton–Euler, whole bundled logs at {CUTOFF_HZ:g} Hz, and the default analysis (automatic "
            "cutoff) of the new `exudyn` against the old one (`exudyn-dynamic`):",
            "",
            "| log | samples | exudyn Δzmp_y [m] | exudyn ΔΣfz [N] | exudyn-dynamic Δzmp_y [m] | "
            "exudyn-dynamic ΔΣfz [N] | auto cutoff [Hz] | default new − old Δzmp_y [m] |",
            "|---|---:|---:|---:|---:|---:|---:|---:|",
        ]
        for row in rows:
            out.append(
                f"| {row['log']} | {row['samples']} | {row['exudyn zmp_y']:.1e} | {row['exudyn sum_fz']:.1e} | "
                f"{row['exudyn-dynamic zmp_y']:.1e} | {row['exudyn-dynamic sum_fz']:.1e} | "
                f"{row['auto cutoff_hz']:.2f} | {row['default new-old zmp_y']:.1e} |"
            )
    out.append(END)
    return "\n".join(out) + "\n"


def write_section(path: Path, section: str) -> None:
    text = path.read_text(encoding="utf-8") if path.exists() else "# Replay benchmark\n"
    if BEGIN in text and END in text:
        head, rest = text.split(BEGIN, 1)
        tail = rest.split(END, 1)[1].lstrip("\n")
        text = head + section + "\n" + tail
    else:
        first, _, body = text.partition("\n")
        text = first + "\n\n" + section + "\n" + body.lstrip("\n")
    path.write_text(text, encoding="utf-8")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=None, help="interleaved repetitions (default 5, --quick 3)")
    parser.add_argument("--quick", action="store_true", help="3 s of the log, 3 repetitions, no agreement table")
    parser.add_argument("--out", type=Path, default=None, help="results file (default benchmarks/RESULTS_replay.md)")
    args = parser.parse_args(argv)
    repeats = args.repeats or (3 if args.quick else 5)
    if repeats < 3:
        parser.error("--repeats: at least 3 (medians)")
    out_path = args.out if args.out is not None else (None if args.quick else HERE / "RESULTS_replay.md")
    start = time.perf_counter()
    load_before = _load()
    robot = za.load_robot()
    traj = kinematics.prescribe(za.read_log(LOG_PATH), robot, cutoff_hz=CUTOFF_HZ)
    if args.quick:
        traj = traj.slice(0, 3001)
    res = throughput(traj, robot, repeats)
    rows = [] if args.quick else agreement(robot)
    command = "python benchmarks/bench_inverse.py" + (" --quick" if args.quick else "") + (
        f" --repeats {args.repeats}" if args.repeats else "")
    meta = {"command": command, "repeats": repeats, "wall_s": time.perf_counter() - start,
            "date": time.strftime("%a %b %d %H:%M:%S UTC %Y", time.gmtime()), "load_before": load_before,
            "load_after": _load(), "samples": len(traj),
            "input": f"logs/{LOG_PATH.name}" + (" (first 3 s)" if args.quick else "")}
    section = render(res, rows, meta)
    print(section)
    if out_path is not None:
        write_section(out_path, section)
        print(f"wrote {out_path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
