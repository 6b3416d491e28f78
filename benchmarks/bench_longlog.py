"""An hour of log at 1 kHz, analysed in chunks: wall time and peak memory.

Usage::

    python benchmarks/bench_longlog.py [--hours 1] [--repeats 3] [--skip-exudyn]
                                       [--skip-unchunked] [--out PATH]

The log is the bundled 12 s turning log (``logs/turning_default.csv``, 1 kHz)
repeated end to end with continuous time (the first 12,000 rows of each
repeat, shifted by 12 s: 300 turns in an hour, 3.6 million samples, 0.67 GB),
written to a temporary directory. Every measurement runs in a fresh child
process, which reports its wall time and its peak resident set size
(``getrusage(RUSAGE_SELF).ru_maxrss``: every allocation, numpy's and exudyn's
C++ included):

1. Newton–Euler, chunked, the whole job as ``zmp-analyze`` runs it
   (:func:`zmp_analysis.analyze` with ``chunk_samples`` and ``write_report``: validation pass, chunked
   kinematics and solve, ``timeseries.csv`` written chunk by chunk, events,
   summary, figures, HTML), ``--repeats`` times; the same on a tenth of the
   log (memory against length).
2. Newton–Euler, chunked, the analysis alone (``analyze(..., chunk_samples=N)`` without
   writing anything), ``--repeats`` times.
3. Newton–Euler unchunked for comparison (``read_log`` + ``analyze`` +
   ``find_events``, no report), once, if the machine has the memory (it needs
   ~2.1 kB per sample); the same child then streams the chunked timeseries and
   gives the largest difference of every column from the unchunked one.
4. exudyn, chunked, the whole job, once (~10 min); and once more with each
   chunk split over two processes (``replay_jobs=2``, what ``zmp-analyze``
   does by default on a machine with two or more CPUs), if there are two.

Writes ``benchmarks/RESULTS_longlog.md`` (or ``--out``).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))

TURNING = ROOT / "logs" / "turning_default.csv"
TILE_ROWS = 12000  # rows of one repeat: 0 .. 11.999 s at 1 kHz
TILE_S = 12.0
#: Bytes of memory per sample the unchunked run needs (measured: 2.1 kB), with margin.
UNCHUNKED_BYTES_PER_SAMPLE = 3000


def make_log(path: Path, tiles: int) -> int:
    """Write ``tiles`` repeats of the turning log with continuous time; returns the rows."""
    lines = TURNING.read_text().split("\n")
    header = next(i for i, x in enumerate(lines) if not x.startswith("#"))
    rows = lines[header + 1 : header + 1 + TILE_ROWS]
    times = [float(r.split(",", 1)[0]) for r in rows]
    rest = [r.split(",", 1)[1] for r in rows]
    head = [x for x in lines[:header] if not x.startswith("# duration_s")]
    head.append(f"# duration_s: {tiles * TILE_S!r}")
    head.append(f"# note: {tiles} repeats of logs/turning_default.csv (first {TILE_ROWS} rows), time continuous")
    with open(path, "w", encoding="utf-8") as fh:
        fh.write("\n".join(head + [lines[header]]) + "\n")
        for k in range(tiles):
            shift = TILE_S * k
            fh.write("\n".join(f"{shift + t!r},{r}" for t, r in zip(times, rest)) + "\n")
    return tiles * TILE_ROWS


def _rss_bytes() -> int:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


def child(mode: str, log: str, out: str) -> dict:
    """One measurement (runs in its own process)."""
    import numpy as np
    import pandas as pd

    from zmp_analysis.analysis import chunks, events, pipeline
    from zmp_analysis.io import read_log
    from zmp_analysis.reporting.report import write_report
    from zmp_analysis.model import load_robot

    robot = load_robot()
    rss_imports = _rss_bytes()
    solver = "exudyn" if mode.startswith("exudyn") else "newton-euler"
    options = pipeline.AnalysisOptions(solver=solver, replay_jobs=2 if mode.endswith("-2jobs") else 1)
    last = [-1]

    def progress(fraction):
        step = int(fraction * 20)
        if step > last[0]:
            last[0] = step
            print(f"  {mode}: {fraction * 100:.0f} % at {time.strftime('%H:%M:%S')}", file=sys.stderr, flush=True)

    result = {"mode": mode, "rss_after_imports_bytes": rss_imports}
    start = time.perf_counter()
    if mode in ("ne-chunked-report", "exudyn-chunked-report", "exudyn-chunked-report-2jobs"):
        analysis = pipeline.analyze(log, robot=robot, options=options, chunk_samples=chunks.DEFAULT_CHUNK_SAMPLES,
                                    progress=progress)
        write_report(analysis, None, out)
        found = analysis.events
        result.update(samples=len(analysis.timeseries), chunks=analysis.chunks,
                      chunk_samples=analysis.chunk_samples,
                      solve_s=analysis.solve_seconds, flags=len(found.flags),
                      csv_bytes=os.path.getsize(Path(out) / Path(log).stem / "timeseries.csv"))
    elif mode == "ne-chunked-analysis":
        analysis = pipeline.analyze(log, robot=robot, options=options, chunk_samples=chunks.DEFAULT_CHUNK_SAMPLES)
        analysis.timeseries  # one pass over the chunks
        result.update(samples=len(analysis.timeseries), chunks=analysis.chunks, solve_s=analysis.solve_seconds)
    elif mode == "ne-unchunked":
        data = read_log(log, limits=pipeline.physical_limits(options))
        result["read_s"] = time.perf_counter() - start
        full = pipeline.analyze(data, robot=robot, options=options)
        events.find_events(full)
        result.update(samples=len(full.timeseries), solve_s=full.solve_seconds)
        result["wall_s"] = time.perf_counter() - start
        result["rss_peak_bytes"] = _rss_bytes()
        ref = full.timeseries
        del data
        worst: dict[str, float] = {}
        streamed = pipeline.analyze(log, robot=robot, options=options, chunk_samples=chunks.DEFAULT_CHUNK_SAMPLES)
        for ts in streamed.timeseries_blocks():
            part = ref.iloc[int(ts.index[0]) : int(ts.index[-1]) + 1]
            for name in ts.columns:
                x = ts[name].to_numpy()
                if x.dtype.kind == "f":
                    d = float(np.nanmax(np.abs(x - part[name].to_numpy()))) if len(x) else 0.0
                    worst[name] = max(worst.get(name, 0.0), d)
        result["max_abs_difference"] = worst
        return result
    else:
        raise SystemExit(f"unknown mode {mode!r}")
    result["wall_s"] = time.perf_counter() - start
    result["rss_peak_bytes"] = _rss_bytes()
    result["rss_children_peak_bytes"] = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss * 1024
    del pd
    return result


def run_child(mode: str, log: Path, work: Path) -> dict:
    out = work / f"out-{mode}"
    shutil.rmtree(out, ignore_errors=True)
    proc = subprocess.run([sys.executable, __file__, "--child", mode, str(log), str(out)],
                          stdout=subprocess.PIPE, text=True, check=True)
    shutil.rmtree(out, ignore_errors=True)
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _mem_available_bytes() -> int | None:
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except OSError:
        pass
    return None


def _mib(x: float) -> str:
    return f"{x / 2**20:,.0f}"


def _versions() -> str:
    import numpy
    import pandas

    from zmp_analysis import __version__

    try:
        from importlib.metadata import version

        ex = version("exudyn")
    except Exception:  # noqa: BLE001 - reported as unknown
        ex = "unknown"
    return (f"Python {platform.python_version()}, numpy {numpy.__version__}, pandas {pandas.__version__}, "
            f"exudyn {ex}, zmp_analysis {__version__}")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--hours", type=float, default=1.0)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--skip-exudyn", action="store_true")
    p.add_argument("--skip-unchunked", action="store_true")
    p.add_argument("--out", type=Path, default=HERE / "RESULTS_longlog.md")
    p.add_argument("--child", nargs=3, metavar=("MODE", "LOG", "OUT"), help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.child:
        print(json.dumps(child(*args.child)))
        return 0

    load_start = os.getloadavg()
    began = time.strftime("%Y-%m-%d %H:%M:%S %Z")
    work = Path(tempfile.mkdtemp(prefix="zmp_bench_longlog_"))
    try:
        tiles = int(round(args.hours * 3600 / TILE_S))
        log = work / "turning_1h.csv"
        t0 = time.perf_counter()
        samples = make_log(log, tiles)
        make_s = time.perf_counter() - t0
        tenth = work / "turning_6min.csv"
        make_log(tenth, max(1, tiles // 10))
        print(f"log: {samples} rows, {log.stat().st_size / 1e9:.2f} GB, written in {make_s:.1f} s", file=sys.stderr)

        runs: dict[str, list[dict]] = {}

        def measure(mode, path, repeats, key=None):
            key = key or mode
            for _ in range(repeats):
                r = run_child(mode, path, work)
                print(f"{key}: {r['wall_s']:.1f} s, peak {_mib(r['rss_peak_bytes'])} MiB", file=sys.stderr)
                runs.setdefault(key, []).append(r)

        measure("ne-chunked-report", log, args.repeats)
        measure("ne-chunked-report", tenth, 1, key="ne-chunked-report-tenth")
        measure("ne-chunked-analysis", log, args.repeats)
        unchunked_note = ""
        if args.skip_unchunked:
            unchunked_note = "skipped (--skip-unchunked)"
        else:
            available = _mem_available_bytes()
            needed = UNCHUNKED_BYTES_PER_SAMPLE * samples
            if available is not None and available < 2 * needed:
                unchunked_note = (f"skipped: {_mib(available)} MiB available, the unchunked run needs "
                                  f"~{_mib(needed)} MiB (twice that is required, the machine is shared)")
            else:
                measure("ne-unchunked", log, 1)
        if not args.skip_exudyn:
            measure("exudyn-chunked-report", log, 1)
            if len(os.sched_getaffinity(0)) >= 2:
                measure("exudyn-chunked-report-2jobs", log, 1)
        load_end = os.getloadavg()
        write_results(args.out, runs, samples, log.stat().st_size, began, load_start, load_end, unchunked_note,
                      args.skip_exudyn)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    print(f"wrote {args.out}", file=sys.stderr)
    return 0


def write_results(path, runs, samples, size, began, load_start, load_end, unchunked_note, skip_exudyn):
    def med(key, field):
        return statistics.median(r[field] for r in runs[key])

    def row(label, key):
        rs = runs[key]
        walls = [r["wall_s"] for r in rs]
        peaks = [r["rss_peak_bytes"] for r in rs]
        n = rs[0]["samples"]
        spread = f"{min(walls):.1f}–{max(walls):.1f}" if len(rs) > 1 else "–"
        return (f"| {label} | {n:,} | {len(rs)} | {statistics.median(walls):.1f} | {spread} | "
                f"{n / statistics.median(walls):,.0f} | {_mib(statistics.median(peaks))} | "
                f"{statistics.median(peaks) / n:,.0f} |")

    first = runs["ne-chunked-report"][0]
    lines = [
        "# Long logs: an hour at 1 kHz in chunks (zmp_analysis.analysis.chunks)",
        "",
        f"`python benchmarks/bench_longlog.py` (started {began}).",
        "",
        f"- machine: {os.cpu_count()} logical CPUs ({len(os.sched_getaffinity(0))} usable), "
        f"{platform.machine()}; {_versions()}",
        f"- load average (1/5/15 min) at the start {load_start[0]:.2f}/{load_start[1]:.2f}/{load_start[2]:.2f}, "
        f"at the end {load_end[0]:.2f}/{load_end[1]:.2f}/{load_end[2]:.2f}; the machine is shared, so single "
        "runs scatter: quote the medians.",
        f"- input: the bundled `logs/turning_default.csv` repeated {samples // TILE_ROWS} times with continuous "
        f"time: {samples:,} samples at 1 kHz ({samples / 3.6e6:.2f} h), {size / 1e9:.2f} GB of CSV, 15 columns.",
        f"- chunks: {first['chunk_samples']:,} samples kept, {first['overlap_samples']:,} computed on each side "
        f"(the 5 Hz filter's decay to 1e-17 plus the spline margin), {first['chunks']} chunks; exudyn chunks "
        "replay 100 steps more before their first kept sample.",
        "- time: wall clock of the child process's work (imports and robot loading excluded); memory: the "
        "child's peak resident set (`ru_maxrss`), imports included (~"
        f"{_mib(first['rss_after_imports_bytes'])} MiB); bytes per sample = peak / samples.",
        "",
        "| run | samples | runs | median [s] | range [s] | samples/s | peak RSS [MiB] | bytes/sample |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
        row("Newton–Euler chunked, whole job (report included)", "ne-chunked-report"),
        row("same, a tenth of the log", "ne-chunked-report-tenth"),
        row("Newton–Euler chunked, analysis only (nothing written)", "ne-chunked-analysis"),
    ]
    if "ne-unchunked" in runs:
        lines.append(row("Newton–Euler unchunked (read_log + analyze + find_events, no report)", "ne-unchunked"))
    if "exudyn-chunked-report" in runs:
        lines.append(row("exudyn chunked, whole job", "exudyn-chunked-report"))
    if "exudyn-chunked-report-2jobs" in runs:
        lines.append(row("exudyn chunked, each chunk over 2 processes (`replay_jobs=2`)",
                         "exudyn-chunked-report-2jobs"))
    lines.append("")
    rep = runs["ne-chunked-report"]
    whole, alone = med("ne-chunked-report", "wall_s"), med("ne-chunked-analysis", "wall_s")
    lines.append(f"- Newton–Euler chunked, whole job: {med('ne-chunked-report', 'solve_s'):.1f} s of it in the "
                 f"solver; writing the {rep[0]['csv_bytes'] / 1e9:.2f} GB `timeseries.csv`, the events and the "
                 f"figures take {whole - alone:.0f} s of the {whole:.0f} s (reading, kinematics and solve alone: "
                 f"{alone:.0f} s).")
    tenth = runs["ne-chunked-report-tenth"][0]
    full_peak = med("ne-chunked-report", "rss_peak_bytes")
    slope = (full_peak - tenth["rss_peak_bytes"]) / (rep[0]["samples"] - tenth["samples"])
    lines.append(f"- Memory against length: the whole job peaks at {_mib(tenth['rss_peak_bytes'])} MiB for "
                 f"{tenth['samples']:,} samples and {_mib(full_peak)} MiB for "
                 f"{rep[0]['samples']:,} ({rep[0]['samples'] / tenth['samples']:.0f}x), {slope:.0f} bytes per "
                 "added sample: the chunk's working set is fixed; what grows is the full-resolution event "
                 "columns (LIGHT_COLUMNS, 121 bytes per sample) and the events' temporaries over them.")
    if "ne-unchunked" in runs:
        u = runs["ne-unchunked"][0]
        lines.append(f"- Newton–Euler unchunked: `read_log` took {u['read_s']:.1f} s of its "
                     f"{u['wall_s']:.1f} s; peak {_mib(u['rss_peak_bytes'])} MiB.")
        diff = u["max_abs_difference"]
        picks = [c for c in ("zmp_y_m", "zmp_x_m", "margin_m", "fz_left_N", "fz_right_N", "fz_rear_N",
                             "fx_left_N", "fy_front_N", "roll_acc_rad_s2", "tau_id_Nm") if c in diff]
        lines += ["", "Chunked against unchunked Newton–Euler over the hour (largest |difference|):", "",
                  "| column | max abs difference |", "|---|---:|"]
        lines += [f"| `{c}` | {diff[c]:.2g} |" for c in picks]
        worst = max(diff.items(), key=lambda kv: kv[1])
        lines.append(f"\nLargest over all {len(diff)} float columns: `{worst[0]}` {worst[1]:.2g}.")
    else:
        lines.append(f"- Newton–Euler unchunked: {unchunked_note}.")
    if "exudyn-chunked-report" in runs:
        e = runs["exudyn-chunked-report"][0]
        lines.append(f"- exudyn chunked: {e['solve_s']:.0f} s of {e['wall_s']:.0f} s in the solver "
                     f"({e['samples'] / e['solve_s']:,.0f} samples/s in the solver); peak "
                     f"{_mib(e['rss_peak_bytes'])} MiB, each chunk's model released after its solve.")
    if "exudyn-chunked-report-2jobs" in runs:
        e2 = runs["exudyn-chunked-report-2jobs"][0]
        lines.append(f"- exudyn chunked over 2 processes: {e2['wall_s']:.0f} s; the peak above is the parent "
                     f"process's; the largest forked part peaked at {_mib(e2['rss_children_peak_bytes'])} MiB "
                     "(its pages shared with the parent at the fork included).")
    elif skip_exudyn:
        lines.append("- exudyn: skipped (--skip-exudyn).")
    lines.append("")
    Path(path).write_text("\n".join(lines) + "\n", encoding="utf-8")


if __name__ == "__main__":
    sys.exit(main())
