"""Throughput and memory of the contact-force solvers (exudyn replay, Newton–Euler).

Usage::

    python benchmarks/bench_replay.py [--repeats 5] [--quick] [--out PATH]

Measures, on the bundled 12 s, 1 kHz log ``logs/turning_default.csv`` and the
bundled robot:

1. :func:`zmp_analysis.dynamics.replay.replay` (exudyn) throughput [samples/s]: median,
   min and max of ``--repeats`` runs, kinematics prepared once outside the
   timing; then the split of one replay into ``build_model``, exudyn's
   ``SolveSystem`` and the result extraction, with Newton iterations per step.
2. :func:`zmp_analysis.dynamics.newton_euler.solve` throughput on the same trajectory
   and on the log tiled ten times (120 s), and the per-sample time ratio
   exudyn / Newton–Euler.
3. :func:`zmp_analysis.io.logfile.read_log` and
   :func:`zmp_analysis.dynamics.kinematics.prescribe` on the log.
4. Peak memory growth against trajectory length. exudyn allocates in C++,
   invisible to tracemalloc, so each length runs in a fresh subprocess that
   resets the kernel's resident high-water mark (``/proc/self/clear_refs``)
   right before ``replay`` and reads ``VmHWM`` after it (fallback:
   ``ru_maxrss`` minus the resident size before). Newton–Euler allocates numpy
   arrays only, which tracemalloc traces, so it is measured in this process.
   Bytes per sample are the slope of a least-squares line through
   (samples, peak growth); R² tells how linear the growth is.
5. :func:`zmp_analysis.analyze` end to end from the log's path, for both solvers.
6. The lines of ``newton_euler.py`` that take the time (a line timer on the
   120 s trajectory; numpy calls are charged to the line that makes them).

The trajectories for the memory series are synthetic: a constant turn
(1 m/s, 0.6 rad/s) with the steady lean plus a 0.02 rad, 0.5 Hz roll
sinusoid, built with :func:`zmp_analysis.dynamics.kinematics.from_samples` at 1 kHz.

Writes the results to ``benchmarks/RESULTS_replay.md`` (``--quick``: a shorter
run that writes only when ``--out`` is given), keeping the section that
``benchmarks/bench_inverse.py`` writes there.
"""

from __future__ import annotations

import argparse
import gc
import json
import linecache
import math
import os
import platform
import statistics
import subprocess
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))

from zmp_analysis import __version__, analyze  # noqa: E402
from zmp_analysis.dynamics import kinematics, newton_euler  # noqa: E402
from zmp_analysis.io.logfile import read_log  # noqa: E402
from zmp_analysis.model import GRAVITY_M_S2, load_robot  # noqa: E402

LOG_PATH = ROOT / "logs" / "turning_default.csv"
RATE_HZ = 1000.0
#: Synthetic profile of the memory series: forward speed [m/s], yaw rate
#: [rad/s], roll sinusoid amplitude [rad] and frequency [Hz].
TURN_SPEED_M_S = 1.0
TURN_YAW_RATE_RAD_S = 0.6
ROLL_AMPLITUDE_RAD = 0.02
ROLL_FREQUENCY_HZ = 0.5
#: Throughput targets [samples/s]: the least to reach and the aim.
TARGET_EXUDYN_SAMPLES_S = 10_000
AIM_EXUDYN_SAMPLES_S = 40_000
TARGET_NE_SAMPLES_S = 1_000_000
NE_TILES = 10


# --------------------------------------------------------------------------- helpers


def _times_s(fn, repeats: int) -> list[float]:
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out


def _stats(times: list[float]) -> dict:
    return {"median": statistics.median(times), "min": min(times), "max": max(times), "runs": list(times)}


def synthetic_trajectory(length_s: float, robot) -> kinematics.Trajectory:
    """Constant turn plus a roll sinusoid, ``length_s`` [s] at 1 kHz."""
    n = int(round(length_s * RATE_HZ)) + 1
    t = np.arange(n) / RATE_HZ
    r, b = robot.wheel_radius_m, robot.track_m
    v, w = TURN_SPEED_M_S, TURN_YAW_RATE_RAD_S
    lean = -math.atan(v * w / GRAVITY_M_S2)
    roll = lean + ROLL_AMPLITUDE_RAD * np.sin(2.0 * math.pi * ROLL_FREQUENCY_HZ * t)
    wl = np.full(n, (v - 0.5 * w * b) / r)
    wr = np.full(n, (v + 0.5 * w * b) / r)
    return kinematics.from_samples(t, roll, wl, wr, r, b, source=f"synthetic {length_s:g} s")


def tiled_trajectory(log, robot, tiles: int) -> kinematics.Trajectory:
    """The log's samples repeated ``tiles`` times back to back (continuous time)."""
    df = log.samples
    t = df["time_s"].to_numpy()
    period = t[-1] - t[0] + float(np.median(np.diff(t)))
    time_s = np.concatenate([t + k * period for k in range(tiles)])
    cols = [np.tile(df[c].to_numpy(), tiles) for c in ("roll_rad", "wheel_left_rad_s", "wheel_right_rad_s")]
    return kinematics.from_samples(
        time_s, *cols, wheel_radius_m=robot.wheel_radius_m, track_m=robot.track_m, source=f"{log.name} x{tiles}"
    )


def _linear_fit(samples: list[int], growth: list[float]) -> dict:
    x = np.asarray(samples, float)
    y = np.asarray(growth, float)
    slope, intercept = np.polyfit(x, y, 1)
    residual = y - (slope * x + intercept)
    ss_tot = float(np.sum((y - y.mean()) ** 2))
    r2 = 1.0 - float(np.sum(residual**2)) / ss_tot if ss_tot > 0 else float("nan")
    return {"bytes_per_sample": float(slope), "intercept_bytes": float(intercept), "r2": r2}


def _versions() -> dict:
    import exudyn
    import pandas
    import scipy

    return {
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "pandas": pandas.__version__,
        "exudyn": exudyn.__version__,
        "zmp_analysis": __version__,
        "machine": platform.machine(),
        "nproc": os.cpu_count(),
        "cpus_usable": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count(),
    }


def _date_utc() -> str:
    try:
        return subprocess.run(["date", "-u"], capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return time.strftime("%a %b %d %H:%M:%S UTC %Y", time.gmtime())


# ----------------------------------------------------------- memory (child process)


def _hwm_reset() -> bool:
    """Reset the resident high-water mark of this process (Linux >= 4.0)."""
    try:
        with open("/proc/self/clear_refs", "w") as fh:
            fh.write("5")
        return True
    except OSError:
        return False


def _status_kb(key: str) -> int | None:
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith(key + ":"):
                    return int(line.split()[1])
    except OSError:
        pass
    return None


def child_memory(length_s: float) -> dict:
    """Peak resident growth of one exudyn replay of ``length_s`` [s] (run in a fresh process)."""
    import resource

    import psutil

    from zmp_analysis.dynamics.replay import replay

    robot = load_robot()
    replay(synthetic_trajectory(0.2, robot), robot)  # exudyn's one-off start-up allocations
    traj = synthetic_trajectory(length_s, robot)
    gc.collect()
    proc = psutil.Process()
    rss0 = proc.memory_info().rss
    maxrss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    hwm_ok = _hwm_reset() and _status_kb("VmHWM") is not None
    if hwm_ok:
        rss0 = _status_kb("VmRSS") * 1024
    t0 = time.perf_counter()
    result = replay(traj, robot)
    wall = time.perf_counter() - t0
    rss1 = proc.memory_info().rss
    if hwm_ok:
        peak = _status_kb("VmHWM") * 1024
        method = "VmHWM after clear_refs"
        hidden = False
    else:
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
        method = "ru_maxrss"
        hidden = peak <= maxrss0  # the replay did not exceed an earlier high-water mark
    return {
        "length_s": length_s,
        "samples": len(traj),
        "rows": len(result),
        "peak_growth_bytes": peak - rss0,
        "retained_bytes": rss1 - rss0,
        "wall_s": wall,
        "method": method,
        "hidden": hidden,
    }


def exudyn_memory_series(lengths: list[float]) -> list[dict]:
    rows = []
    for length in lengths:
        proc = subprocess.run(
            [sys.executable, str(Path(__file__).resolve()), "--child-memory", repr(length)],
            capture_output=True,
            text=True,
            check=False,
        )
        if proc.returncode != 0:
            raise RuntimeError(f"bench_replay: memory child for {length:g} s failed: {proc.stderr.strip()[-500:]}")
        rows.append(json.loads(proc.stdout.strip().splitlines()[-1]))
    return rows


def traced_peak_bytes(fn) -> int:
    """Peak of tracemalloc-traced (Python and numpy) allocations during ``fn()`` [bytes]."""
    gc.collect()
    tracemalloc.start()
    try:
        base = tracemalloc.get_traced_memory()[0]
        fn()
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    return peak - base


# ------------------------------------------------------------ Newton–Euler line timer


def line_profile(fn, path: str, repeats: int) -> tuple[float, list[tuple[float, int, str]]]:
    """Self time per line of the Python file ``path`` during ``repeats`` calls of ``fn``.

    Time spent in functions outside ``path`` (numpy) is charged to the calling
    line; time in nested functions of ``path`` to their own lines.
    Returns (wall time per call [s], [(seconds per call, line, source)]).
    """
    acc: dict[int, float] = {}
    current = {"line": None, "t": 0.0}
    stack: list = []

    def charge(now):
        if current["line"] is not None:
            acc[current["line"]] = acc.get(current["line"], 0.0) + now - current["t"]

    def local(frame, event, arg):
        now = time.perf_counter()
        charge(now)
        if event == "line":
            current["line"] = frame.f_lineno
        elif event == "return":
            if stack and stack[-1] is frame:
                stack.pop()
            current["line"] = stack[-1].f_lineno if stack else None
        current["t"] = time.perf_counter()
        return local

    def tracer(frame, event, arg):
        if frame.f_code.co_filename != path:
            return None
        now = time.perf_counter()
        charge(now)
        stack.append(frame)
        current["line"] = None
        current["t"] = time.perf_counter()
        return local

    fn()
    sys.settrace(tracer)
    t0 = time.perf_counter()
    try:
        for _ in range(repeats):
            fn()
    finally:
        sys.settrace(None)
    wall = (time.perf_counter() - t0) / repeats
    rows = sorted(((v / repeats, ln, linecache.getline(path, ln).strip()) for ln, v in acc.items()), reverse=True)
    return wall, rows


# ------------------------------------------------------------------------------ main


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--repeats", "--repeat", type=int, default=None, help="timed runs per measurement (default 5, --quick 2)"
    )
    parser.add_argument("--quick", action="store_true", help="fewer repeats and lengths; writes only with --out")
    parser.add_argument("--out", type=Path, default=None, help="results file (default benchmarks/RESULTS_replay.md)")
    parser.add_argument("--child-memory", type=float, default=None, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)

    if args.child_memory is not None:
        print(json.dumps(child_memory(args.child_memory)))
        return 0

    from zmp_analysis.dynamics import replay as replay_module

    repeats = args.repeats if args.repeats is not None else (2 if args.quick else 5)
    if repeats < 1:
        parser.error("--repeats must be >= 1")
    out_path = args.out if args.out is not None else (None if args.quick else HERE / "RESULTS_replay.md")
    lengths = [3.0, 6.0, 12.0] if args.quick else [3.0, 6.0, 12.0, 24.0]
    ne_lengths = lengths + [60.0, 120.0]
    ne_small_repeats = max(repeats, 20)

    started = time.perf_counter()
    date = _date_utc()
    load_before = os.getloadavg()
    versions = _versions()
    robot = load_robot()
    res: dict = {}

    # 3. read_log and prescribe
    res["read_log"] = _stats(_times_s(lambda: read_log(LOG_PATH), repeats))
    log = read_log(LOG_PATH)
    res["load_robot"] = _stats(_times_s(load_robot, repeats))
    res["prescribe"] = _stats(_times_s(lambda: kinematics.prescribe(log, robot), repeats))
    traj = kinematics.prescribe(log, robot)
    n = len(traj)
    print(f"log {LOG_PATH.name}: {n} samples at {1 / traj.dt_s:g} Hz, {traj.time_s[-1] - traj.time_s[0]:g} s")
    print(f"read_log   median {res['read_log']['median'] * 1e3:8.1f} ms")
    print(f"load_robot median {res['load_robot']['median'] * 1e3:8.1f} ms")
    print(
        f"prescribe  median {res['prescribe']['median'] * 1e3:8.1f} ms  "
        f"{n / res['prescribe']['median']:12,.0f} samples/s"
    )

    # 1. exudyn replay
    replay_module.replay(traj.slice(0, 200), robot)  # warm-up: exudyn's one-off start-up costs
    res["exudyn"] = _stats(_times_s(lambda: replay_module.replay(traj, robot), repeats))
    split = []
    for _ in range(min(repeats, 3)):
        t0 = time.perf_counter()
        model = replay_module.build_model(robot, traj)
        t1 = time.perf_counter()
        model.run()
        t2 = time.perf_counter()
        st = model.solver_statistics
        split.append(
            (t1 - t0, st["wall_s"], t2 - t1 - st["wall_s"], st["steps"], st["newton_iterations"], st["jacobian_updates"])
        )
    res["exudyn_split"] = {
        "build_s": statistics.median(s[0] for s in split),
        "solve_s": statistics.median(s[1] for s in split),
        "extract_s": statistics.median(s[2] for s in split),
        "steps": split[0][3],
        "newton_iterations": split[0][4],
        "jacobian_updates": split[0][5],
    }
    ex_rate = n / res["exudyn"]["median"]
    sp = res["exudyn_split"]
    total_split = sp["build_s"] + sp["solve_s"] + sp["extract_s"]
    print(
        f"exudyn     median {res['exudyn']['median'] * 1e3:8.1f} ms  {ex_rate:12,.0f} samples/s  "
        f"(min {res['exudyn']['min'] * 1e3:.1f}, max {res['exudyn']['max'] * 1e3:.1f} ms)"
    )
    print(
        f"           build {sp['build_s'] / total_split:.1%}, SolveSystem {sp['solve_s'] / total_split:.1%}, "
        f"extract {sp['extract_s'] / total_split:.1%}; {sp['newton_iterations'] / sp['steps']:.2f} Newton "
        f"iterations/step, {sp['jacobian_updates']} Jacobian updates in {sp['steps']} steps"
    )

    # 2. Newton–Euler
    res["ne_small"] = _stats(_times_s(lambda: newton_euler.solve(traj, robot), ne_small_repeats))
    long_traj = tiled_trajectory(log, robot, NE_TILES)
    n_long = len(long_traj)
    newton_euler.solve(long_traj, robot)
    res["ne_long"] = _stats(_times_s(lambda: newton_euler.solve(long_traj, robot), repeats))
    ne_rate = n / res["ne_small"]["median"]
    ne_rate_long = n_long / res["ne_long"]["median"]
    print(
        f"NE {n:6d}  median {res['ne_small']['median'] * 1e3:8.2f} ms  {ne_rate:12,.0f} samples/s  "
        f"({ne_small_repeats} runs)"
    )
    print(f"NE {n_long:6d}  median {res['ne_long']['median'] * 1e3:8.2f} ms  {ne_rate_long:12,.0f} samples/s")
    print(f"time per sample exudyn / NE: {ne_rate / ex_rate:,.0f}x (12 s log)")

    # 5. analyze end to end
    res["analyze_exudyn"] = _stats(_times_s(lambda: analyze(str(LOG_PATH)), repeats))
    res["analyze_ne"] = _stats(_times_s(lambda: analyze(str(LOG_PATH), solver="newton-euler"), repeats))
    print(f"analyze(log)                       median {res['analyze_exudyn']['median']:.3f} s")
    print(f"analyze(log, solver=newton-euler)  median {res['analyze_ne']['median']:.3f} s")

    # 6. Newton–Euler hot spots
    prof_wall, prof_rows = line_profile(
        lambda: newton_euler.solve(long_traj, robot), newton_euler.__file__, 2 if args.quick else 3
    )
    prof_total = sum(r[0] for r in prof_rows)

    # 4. memory
    ex_mem = exudyn_memory_series(lengths)
    ex_fit = _linear_fit([r["samples"] for r in ex_mem], [r["peak_growth_bytes"] for r in ex_mem])
    ex_tm = []
    if not args.quick:
        for length in lengths:
            t = synthetic_trajectory(length, robot)
            ex_tm.append((len(t), traced_peak_bytes(lambda: replay_module.replay(t, robot))))
    ne_mem = []
    for length in ne_lengths:
        t = synthetic_trajectory(length, robot)
        ne_mem.append((length, len(t), traced_peak_bytes(lambda: newton_euler.solve(t, robot))))
    ne_fit = _linear_fit([s for _, s, _ in ne_mem], [b for _, _, b in ne_mem])
    print("memory (peak growth):")
    for r in ex_mem:
        print(
            f"  exudyn {r['length_s']:5.0f} s {r['samples']:7d} samples  {r['peak_growth_bytes'] / 2**20:8.1f} MiB"
            f"  {r['peak_growth_bytes'] / r['samples']:8.0f} B/sample  ({r['method']})"
        )
    print(
        f"  exudyn fit: {ex_fit['bytes_per_sample']:.0f} B/sample, "
        f"intercept {ex_fit['intercept_bytes'] / 2**20:.1f} MiB, R² {ex_fit['r2']:.4f}"
    )
    for length, s, b in ne_mem:
        print(f"  NE     {length:5.0f} s {s:7d} samples  {b / 2**20:8.1f} MiB  {b / s:8.0f} B/sample (tracemalloc)")
    print(
        f"  NE fit: {ne_fit['bytes_per_sample']:.0f} B/sample, "
        f"intercept {ne_fit['intercept_bytes'] / 2**20:.2f} MiB, R² {ne_fit['r2']:.4f}"
    )
    print("Newton–Euler hot spots (self time per call on the 120 s trajectory, line timer):")
    for sec, ln, src in prof_rows[:8]:
        print(f"  {sec * 1e3:7.2f} ms {sec / prof_total:6.1%}  L{ln:<4d} {src[:90]}")

    load_after = os.getloadavg()
    elapsed = time.perf_counter() - started
    print(f"load average before {load_before[0]:.2f}, after {load_after[0]:.2f}; benchmark took {elapsed:.0f} s")

    if out_path is None:
        return 0

    def ms(x):
        return f"{x * 1e3:.1f}"

    def verdict(ok: bool) -> str:
        return "met" if ok else "**not met**"

    aim = ""
    if ex_rate >= TARGET_EXUDYN_SAMPLES_S:
        aim = ", aim met" if ex_rate >= AIM_EXUDYN_SAMPLES_S else ", aim not met"
    an_ex, an_ne = res["analyze_exudyn"]["median"], res["analyze_ne"]["median"]
    ex_per_sample = [r["peak_growth_bytes"] / r["samples"] for r in ex_mem]
    ne_per_sample = [b / s for _, s, b in ne_mem]
    cmd = "python benchmarks/bench_replay.py" + (f" --repeats {args.repeats}" if args.repeats is not None else "")
    cmd += " --quick" if args.quick else ""
    lines = [
        "# Replay benchmark: exudyn and Newton–Euler throughput, memory",
        "",
        f"`{cmd}` ({repeats} timed runs per figure unless stated; the whole run took {elapsed:.0f} s).",
        "",
        f"- date: {date}",
        f"- machine: {versions['nproc']} logical CPUs ({versions['cpus_usable']} usable), {versions['machine']}; "
        f"Python {versions['python']}, numpy {versions['numpy']}, scipy {versions['scipy']}, "
        f"pandas {versions['pandas']}, exudyn {versions['exudyn']}, zmp_analysis {versions['zmp_analysis']}",
        f"- load average (1/5/15 min) before {'/'.join(f'{x:.2f}' for x in load_before)}, "
        f"after {'/'.join(f'{x:.2f}' for x in load_after)}",
        "- The machine is shared with other work and noisy: single runs scatter by tens of percent. "
        "Quote the medians and the ratios, not single runs.",
        f"- input: `logs/{LOG_PATH.name}`, {n} samples at {1 / traj.dt_s:g} Hz "
        f"({traj.time_s[-1] - traj.time_s[0]:g} s), "
        "bundled robot `load_robot()`; exudyn runs single-threaded (`ReplaySettings` default), one process.",
        "",
        "## Throughput",
        "",
        "| step | samples | median [ms] | min [ms] | max [ms] | samples/s (median) |",
        "|---|---:|---:|---:|---:|---:|",
        f"| `read_log` (12 s log) | {n} | {ms(res['read_log']['median'])} | {ms(res['read_log']['min'])} | "
        f"{ms(res['read_log']['max'])} | {n / res['read_log']['median']:,.0f} |",
        f"| `load_robot()` | | {ms(res['load_robot']['median'])} | {ms(res['load_robot']['min'])} | "
        f"{ms(res['load_robot']['max'])} | |",
        f"| `kinematics.prescribe` | {n} | {ms(res['prescribe']['median'])} | {ms(res['prescribe']['min'])} | "
        f"{ms(res['prescribe']['max'])} | {n / res['prescribe']['median']:,.0f} |",
        f"| `replay.replay` (exudyn) | {n} | {ms(res['exudyn']['median'])} | {ms(res['exudyn']['min'])} | "
        f"{ms(res['exudyn']['max'])} | **{ex_rate:,.0f}** |",
        f"| `newton_euler.solve` ({ne_small_repeats} runs) | {n} | {res['ne_small']['median'] * 1e3:.2f} | "
        f"{res['ne_small']['min'] * 1e3:.2f} | {res['ne_small']['max'] * 1e3:.2f} | **{ne_rate:,.0f}** |",
        f"| `newton_euler.solve`, log tiled x{NE_TILES} | {n_long} | {ms(res['ne_long']['median'])} | "
        f"{ms(res['ne_long']['min'])} | {ms(res['ne_long']['max'])} | **{ne_rate_long:,.0f}** |",
        f"| `analyze(path)` (exudyn) | {n} | {ms(an_ex)} | {ms(res['analyze_exudyn']['min'])} | "
        f"{ms(res['analyze_exudyn']['max'])} | {n / an_ex:,.0f} |",
        f"| `analyze(path, solver=\"newton-euler\")` | {n} | {ms(an_ne)} | {ms(res['analyze_ne']['min'])} | "
        f"{ms(res['analyze_ne']['max'])} | {n / an_ne:,.0f} |",
        "",
        f"- exudyn time per sample / Newton–Euler time per sample: **{ne_rate / ex_rate:,.0f}x** (12 s log), "
        f"{ne_rate_long / ex_rate:,.0f}x against the 120 s Newton–Euler figure.",
        f"- One exudyn replay split (median of {len(split)}): `build_model` {ms(sp['build_s'])} ms "
        f"({sp['build_s'] / total_split:.1%}), exudyn `SolveSystem` {ms(sp['solve_s'])} ms "
        f"({sp['solve_s'] / total_split:.1%}), sensor read-out and DataFrame {ms(sp['extract_s'])} ms "
        f"({sp['extract_s'] / total_split:.1%}). {sp['steps']} steps (40 pre-roll), "
        f"{sp['newton_iterations']} Newton iterations ({sp['newton_iterations'] / sp['steps']:.2f} per step), "
        f"{sp['jacobian_updates']} Jacobian updates: the time is the solver's, at about "
        f"{sp['solve_s'] / sp['newton_iterations'] * 1e6:.1f} µs per Newton iteration.",
        f"- `analyze(path)` includes `read_log`, `load_robot`, `prescribe`, the solver, the ZMP and the "
        f"output frame; with Newton–Euler the solver is {res['ne_small']['median'] / an_ne:.0%} of it "
        f"and `read_log` {res['read_log']['median'] / an_ne:.0%}.",
        "",
        "## Against the targets",
        "",
        "| target | measured (median) | |",
        "|---|---:|---|",
        f"| exudyn replay >= {TARGET_EXUDYN_SAMPLES_S:,} samples/s (aim {AIM_EXUDYN_SAMPLES_S:,}) | "
        f"{ex_rate:,.0f} samples/s | {verdict(ex_rate >= TARGET_EXUDYN_SAMPLES_S)}{aim} |",
        f"| Newton–Euler >= {TARGET_NE_SAMPLES_S:,} samples/s | {ne_rate:,.0f} (12 k), {ne_rate_long:,.0f} (120 k) | "
        f"{verdict(min(ne_rate, ne_rate_long) >= TARGET_NE_SAMPLES_S)} |",
        f"| memory linear in log length | exudyn R² {ex_fit['r2']:.4f}, {ex_fit['bytes_per_sample']:,.0f} B/sample; "
        f"Newton–Euler R² {ne_fit['r2']:.4f}, {ne_fit['bytes_per_sample']:,.0f} B/sample | "
        f"{verdict(min(ex_fit['r2'], ne_fit['r2']) >= 0.99)} (R² >= 0.99) |",
        "",
        "## Memory: peak growth against trajectory length",
        "",
        f"Synthetic constant turn ({TURN_SPEED_M_S:g} m/s, {TURN_YAW_RATE_RAD_S:g} rad/s) with the steady lean and a "
        f"{ROLL_AMPLITUDE_RAD:g} rad, {ROLL_FREQUENCY_HZ:g} Hz roll sinusoid, from `kinematics.from_samples` at 1 kHz. "
        "exudyn: peak resident-set growth of one `replay()` (model build, solve, sensor storage, result), "
        f"each length in a fresh process ({ex_mem[0]['method']}; exudyn's start-up allocations excluded by a "
        "0.2 s warm-up replay). Newton–Euler: tracemalloc peak of one `solve()` (numpy arrays are traced)."
        + (" Python-visible part of the exudyn replay: tracemalloc peak in this process." if ex_tm else ""),
        "",
        "| length [s] | samples | exudyn peak [MiB] | exudyn B/sample | "
        + ("exudyn traced [MiB] | " if ex_tm else "")
        + "NE peak [MiB] | NE B/sample |",
        "|---:|---:|---:|---:|" + ("---:|" if ex_tm else "") + "---:|---:|",
    ]
    ne_by_samples = {s: b for _, s, b in ne_mem}
    tm_by_samples = dict(ex_tm)
    for r, per in zip(ex_mem, ex_per_sample):
        s = r["samples"]
        row = f"| {r['length_s']:g} | {s} | {r['peak_growth_bytes'] / 2**20:.1f} | {per:,.0f} | "
        if ex_tm:
            row += f"{tm_by_samples[s] / 2**20:.1f} | "
        row += f"{ne_by_samples[s] / 2**20:.1f} | {ne_by_samples[s] / s:,.0f} |"
        lines.append(row)
    for length, s, b in ne_mem:
        if s not in {r["samples"] for r in ex_mem}:
            lines.append(f"| {length:g} | {s} | | | " + ("| " if ex_tm else "") + f"{b / 2**20:.1f} | {b / s:,.0f} |")
    lines += [
        "",
        f"- exudyn: **{ex_fit['bytes_per_sample']:,.0f} bytes/sample** (slope of the least-squares line), "
        f"intercept {ex_fit['intercept_bytes'] / 2**20:.1f} MiB, R² {ex_fit['r2']:.4f}; per length "
        f"{', '.join(f'{p:,.0f}' for p in ex_per_sample)} B/sample.",
        f"- Newton–Euler: **{ne_fit['bytes_per_sample']:,.0f} bytes/sample**, intercept "
        f"{ne_fit['intercept_bytes'] / 2**20:.2f} MiB, R² {ne_fit['r2']:.4f}; per length "
        f"{', '.join(f'{p:,.0f}' for p in ne_per_sample)} B/sample.",
        "",
        "## Newton–Euler hot spots",
        "",
        f"Self time per call of `newton_euler.solve` on the {n_long}-sample trajectory, by source line "
        f"(line timer via `sys.settrace`; numpy calls are charged to the line that makes them; "
        f"{prof_wall * 1e3:.0f} ms per traced call).",
        "",
        "| ms/call | share | line | source |",
        "|---:|---:|---:|---|",
    ]
    for sec, ln, src in prof_rows[:10]:
        lines.append(f"| {sec * 1e3:.1f} | {sec / prof_total:.1%} | {ln} | `{src.replace('|', '/')}` |")
    text = "\n".join(lines) + "\n"
    # benchmarks/bench_inverse.py writes its own section of the file: keep it.
    begin, end = "<!-- inverse:begin", "<!-- inverse:end -->"
    old = out_path.read_text(encoding="utf-8") if out_path.exists() else ""
    if begin in old and end in old:
        section = begin + old.split(begin, 1)[1].split(end, 1)[0] + end
        first, _, body = text.partition("\n")
        text = first + "\n\n" + section + "\n\n" + body.lstrip("\n")
    out_path.write_text(text, encoding="utf-8")
    print(f"wrote {out_path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
