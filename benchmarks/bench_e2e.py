"""End-to-end ``zmp-analyze LOG``: the whole command in one process, old and new timeseries writer.

Run through ``python benchmarks/run.py --e2e`` (or this file directly, same options).

Each measurement is one ``zmp-analyze LOG --out DIR`` process (interpreter start,
imports, robot, reading, analysis, ``timeseries.csv``, events, summary, figures,
HTML), timed from the parent as wall time of the child, with the child's peak
resident set (``ru_maxrss`` from ``os.wait4``: its largest process, a replay
worker included). Logs at 1 kHz: the turning scenario simulated for 12 s and
for 60 s (``zmp-analyze simulate turning --duration-s D``: one turn, then
straight, so both logs raise the same two flags and draw the same figures and
snapshots, and those fixed costs cancel in the marginal), and an hour of the
bundled 12 s turning log repeated with continuous time
(``bench_longlog.make_log``: 300 turns, 3,600,000 samples).

1. Newton–Euler, 12 s and 60 s, the new writer and the old one (``%.9g`` text
   built in Python, :func:`_legacy_write_timeseries`, put in place of the report's
   writer in the child), interleaved in the same run: every repetition runs the
   four cases, in an order that alternates between repetitions so drifts of a
   shared machine's load fall on all alike. Marginal throughput
   ``(n60 - n12) / (t60 - t12)`` from the medians (the fixed costs: start-up,
   imports, figures, cancel), and the median of the per-repetition marginals.
2. The same for ``--solver exudyn`` (new writer, ``--replay-jobs 1``: one process).
3. The same marginal with start-up and imports paid once: one child process calls
   ``zmp_analysis.cli.main`` on the 12 s and the 60 s log alternately (:func:`child_loop`;
   ``--loop-reps`` each, Newton–Euler and exudyn), each call the whole command. On a
   shared machine the seconds of start-up, imports and figures vary by more than the
   marginal itself; in one process they are the same for both logs.
4. The hour log with Newton–Euler, new writer and old: wall time and peak RSS.
5. The hour log with exudyn over two processes (``--replay-jobs 2``).

Writes the block between the ``e2e`` markers of ``benchmarks/RESULTS.md`` and
``benchmarks/results_e2e.json``.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))

import bench_longlog  # noqa: E402  (the log generator)

RESULTS_MD = HERE / "RESULTS.md"
RESULTS_JSON = HERE / "results_e2e.json"
BEGIN = "<!-- e2e:begin (written by benchmarks/run.py --e2e) -->"
END = "<!-- e2e:end -->"
DURATIONS_S = {"12s": 12, "60s": 60}
HOUR_TILES = 300
#: Targets the figures are read against (the measurement itself compares nothing).
TARGETS = {"ne_marginal": 150_000, "exudyn_marginal": 20_000, "hour_ne_s": 30.0, "hour_ne_rss_bytes": 1.5 * 2**30,
           "hour_exudyn_2jobs_s": 180.0}


# --------------------------------------------------------------------------- the old writer


def _legacy_csv_text(ts, header: bool) -> str:
    """The text of ``ts.to_csv(index=False, header=header, float_format="%.9g", lineterminator="\\n")``,
    built with one ``%`` over all rows (the report's writer before pyarrow)."""
    import numpy as np

    formats, columns = [], []
    for name in ts.columns:
        x = ts[name].to_numpy()
        if x.dtype.kind == "f":
            if np.isnan(x).any():
                formats.append("%s")
                columns.append(["%.9g" % v if v == v else "" for v in x.tolist()])
                continue
            formats.append("%.9g")
        elif x.dtype.kind == "b":
            formats.append("%s")
        elif x.dtype.kind in "iu":
            formats.append("%d")
        else:
            return ts.to_csv(index=False, header=header, float_format="%.9g", lineterminator="\n")
        columns.append(x)
    cells = np.empty((len(ts), len(columns)), dtype=object)
    for j, column in enumerate(columns):
        cells[:, j] = column
    body = ((",".join(formats) + "\n") * len(ts)) % tuple(cells.ravel().tolist())
    return ",".join(ts.columns) + "\n" + body if header else body


def _legacy_write_timeseries(path, analysis, fmt: str = "csv", on_block=None):
    """The old ``timeseries.csv`` writer, with the signature of
    :func:`zmp_analysis.reporting.timeseries_file.write_timeseries` (csv only)."""
    if fmt != "csv":
        raise ValueError("the old writer writes csv only")
    path = Path(path)
    with open(path, "w", encoding="utf-8", newline="") as fh:
        header = True
        blocks = analysis.timeseries_blocks() if hasattr(analysis, "timeseries_blocks") else [analysis.timeseries]
        for block in blocks:
            for row in range(0, len(block), 8192):
                fh.write(_legacy_csv_text(block.iloc[row:row + 8192], header))
                header = False
            if on_block is not None:
                on_block(block)
        fh.flush()
        os.fsync(fh.fileno())
    return path


def child(writer: str, argv: list[str]) -> int:
    """``zmp-analyze argv`` in this process, with the old writer in place if ``writer == "old"``."""
    from zmp_analysis.cli.app import main
    from zmp_analysis.reporting import report

    if writer == "old":
        report.write_timeseries = _legacy_write_timeseries
    return main(argv)


def child_loop(spec_json: str) -> int:
    """Each case's ``zmp-analyze argv`` run by ``main`` in this one process, ``reps`` times in an order
    that alternates between repetitions (imports and start-up paid once, before a warm-up call of each);
    the wall time of every call, as JSON on stdout."""
    import contextlib
    import io

    from zmp_analysis.cli.app import main as cli_main

    spec = json.loads(spec_json)
    cases = [(label, argv) for label, argv in spec["cases"]]
    times: dict[str, list[float]] = {label: [] for label, _ in cases}

    def call(argv):
        with contextlib.redirect_stdout(io.StringIO()):
            code = cli_main(argv)
        if code != 0:
            raise SystemExit(f"zmp-analyze {' '.join(argv)} exited {code}")

    for _label, argv in cases:  # warm-up: lazy imports, file cache
        call(argv)
    for rep in range(spec["reps"]):
        for label, argv in (cases if rep % 2 == 0 else cases[::-1]):
            start = time.perf_counter()
            call(argv)
            times[label].append(time.perf_counter() - start)
    sys.stdout.write(json.dumps(times) + "\n")
    return 0


# --------------------------------------------------------------------------- parent


def _run(writer: str, log: Path, out: Path, solver: str, replay_jobs: int) -> dict:
    """One ``zmp-analyze`` child: wall time [s], peak RSS [bytes], exit code."""
    argv = [str(log), "--solver", solver, "--replay-jobs", str(replay_jobs), "--out", str(out)]
    cmd = [sys.executable, str(Path(__file__).resolve()), "--child", writer, "--", *argv]
    start = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    err = proc.stderr.read()
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - start
    proc.returncode = os.waitstatus_to_exitcode(status)
    shutil.rmtree(out, ignore_errors=True)
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} exited {proc.returncode}: {err.decode(errors='replace')[-500:]}")
    return {"wall_s": wall, "peak_rss_bytes": usage.ru_maxrss * 1024}


def _run_loop(logs: dict, solver: str, reps: int, out: Path) -> dict[str, list[float]]:
    """The 12 s and 60 s logs analysed by ``solver`` in one child process (:func:`child_loop`)."""
    spec = {"reps": reps, "cases": [[key, [str(logs[key][0]), "--solver", solver, "--replay-jobs", "1",
                                           "--out", str(out / key)]] for key in DURATIONS_S]}
    cmd = [sys.executable, str(Path(__file__).resolve()), "--child-loop", json.dumps(spec)]
    proc = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    shutil.rmtree(out, ignore_errors=True)
    if proc.returncode != 0:
        raise RuntimeError(f"in-process loop ({solver}) exited {proc.returncode}: "
                           f"{proc.stderr.decode(errors='replace')[-500:]}")
    return json.loads(proc.stdout.decode().strip().splitlines()[-1])


def _load() -> list[float]:
    return [round(x, 2) for x in os.getloadavg()]


def _marginal(n12: int, n60: int, t12: float, t60: float) -> float | None:
    return (n60 - n12) / (t60 - t12) if t60 > t12 else None


def measure(reps: int, exudyn_reps: int, hour: bool, hour_old: bool, hour_exudyn: bool, scratch: Path,
            loop_reps: int = 0) -> dict:
    logs = {}
    for key, duration in DURATIONS_S.items():
        path = scratch / f"turning_{key}.csv"
        subprocess.run([sys.executable, "-m", "zmp_analysis.cli", "simulate", "turning", "--duration-s",
                        str(duration), "--out", str(path)], check=True, stdout=subprocess.DEVNULL)
        with open(path, encoding="utf-8") as fh:
            rows = sum(1 for line in fh if not line.startswith("#")) - 1
        logs[key] = (path, rows)
    if hour or hour_exudyn:
        path = scratch / "turning_hour.csv"
        logs["hour"] = (path, bench_longlog.make_log(path, HOUR_TILES))
    out = scratch / "out"
    res: dict = {"reps": reps, "exudyn_reps": exudyn_reps, "samples": {k: n for k, (_, n) in logs.items()},
                 "runs": []}

    def run(case: str, writer: str, key: str, solver: str, jobs: int = 1):
        r = _run(writer, logs[key][0], out, solver, jobs)
        r.update(case=case, writer=writer, log=key, solver=solver, replay_jobs=jobs, load=_load())
        res["runs"].append(r)
        print(f"  {case:<14} {writer:<3} {key:<4} {r['wall_s']:7.2f} s  {r['peak_rss_bytes'] / 2**20:6.0f} MiB",
              file=sys.stderr, flush=True)
        return r

    # Warm-up (file cache, .pyc), not recorded.
    _run("new", logs["12s"][0], out, "newton-euler", 1)
    cases = [("new", "12s"), ("old", "12s"), ("new", "60s"), ("old", "60s")]
    for rep in range(reps):
        order = cases if rep % 2 == 0 else cases[::-1]
        for writer, key in order:
            run("ne", writer, key, "newton-euler")
    for rep in range(exudyn_reps):
        for key in (("12s", "60s") if rep % 2 == 0 else ("60s", "12s")):
            run("exudyn", "new", key, "exudyn")
    if loop_reps:
        res["in_process"] = {"reps": loop_reps}
        for solver in ("newton-euler", "exudyn"):
            times = _run_loop(logs, solver, loop_reps, out)
            res["in_process"][solver] = times
            print(f"  in one process {solver:<13} 12s {statistics.median(times['12s']):6.2f} s  "
                  f"60s {statistics.median(times['60s']):6.2f} s (medians of {loop_reps})", file=sys.stderr, flush=True)
    if hour:
        run("hour_ne", "new", "hour", "newton-euler")
        if hour_old:
            run("hour_ne", "old", "hour", "newton-euler")
    if hour_exudyn:
        run("hour_exudyn", "new", "hour", "exudyn", jobs=2)
    return res


def _marginal_entry(n: dict, t12: list[float], t60: list[float]) -> dict:
    """Medians of the 12 s and 60 s times and the marginal throughput from them and per repetition."""
    m12, m60 = statistics.median(t12), statistics.median(t60)
    paired = [x for x in (_marginal(n["12s"], n["60s"], a, b) for a, b in zip(t12, t60)) if x]
    return {
        "t12_median_s": m12, "t60_median_s": m60, "t12_s": t12, "t60_s": t60,
        "marginal_samples_per_s": _marginal(n["12s"], n["60s"], m12, m60),
        "marginal_paired_median": statistics.median(paired) if paired else None,
    }


def summarize(res: dict) -> dict:
    n = res["samples"]
    out = {}

    def walls(case, writer, key):
        return [r["wall_s"] for r in res["runs"] if (r["case"], r["writer"], r["log"]) == (case, writer, key)]

    for case, writers in (("ne", ("new", "old")), ("exudyn", ("new",))):
        for w in writers:
            t12, t60 = walls(case, w, "12s"), walls(case, w, "60s")
            if not (t12 and t60):
                continue
            out[f"{case}_{w}"] = _marginal_entry(n, t12, t60)
    loop = res.get("in_process")
    if loop:
        for solver in ("newton-euler", "exudyn"):
            times = loop.get(solver)
            if not times:
                continue
            out[f"in_process_{solver}"] = _marginal_entry(n, times["12s"], times["60s"])
    if "ne_new" in out and "ne_old" in out:
        new, old = out["ne_new"], out["ne_old"]
        out["ne_ratios"] = {
            "marginal_new_over_old": _ratio(new["marginal_samples_per_s"], old["marginal_samples_per_s"]),
            "t60_old_over_new": _ratio(old["t60_median_s"], new["t60_median_s"]),
            "t12_old_over_new": _ratio(old["t12_median_s"], new["t12_median_s"]),
        }
    for r in res["runs"]:
        if r["case"].startswith("hour"):
            out[f"{r['case']}_{r['writer']}"] = {"wall_s": r["wall_s"], "peak_rss_bytes": r["peak_rss_bytes"],
                                                 "replay_jobs": r["replay_jobs"]}
    return out


def _ratio(a, b):
    return a / b if (a is not None and b) else None


def _f(x, spec=",.0f", none="–"):
    return none if x is None else format(x, spec)


def markdown(res: dict, s: dict, meta: dict) -> str:
    n = res["samples"]
    lines = [
        BEGIN,
        "",
        "## End to end: `zmp-analyze LOG`, one process",
        "",
        "Written by `python benchmarks/run.py --e2e` (`benchmarks/bench_e2e.py`): each figure is one whole "
        "`zmp-analyze LOG --solver S --out DIR` process timed from outside (start-up, imports, reading, analysis, "
        "`timeseries.csv`, events, figures, HTML), peak RSS its largest process (`ru_maxrss`). Logs at 1 kHz: "
        f"the turning scenario simulated for 12 s and 60 s ({n['12s']:,} and {n['60s']:,} samples, the same two "
        "flags)" + (f", and the bundled turning log repeated for an hour ({n['hour']:,} samples)" if "hour" in n
                    else "") + ". Marginal throughput "
        "(n60 − n12)/(t60 − t12) from the medians, so the fixed costs cancel; the paired figure is the median of "
        "the per-repetition marginals. Old writer: the `%.9g` text built in Python, run in the same "
        "session interleaved with the new one.",
        "",
        f"- date (UTC): {meta['date']}; `{meta['command']}`; whole run {meta['wall_s']:.0f} s",
        f"- machine: {meta['machine']}",
        f"- load average (1/5/15 min): before {'/'.join(map(str, meta['load_before']))}, "
        f"after {'/'.join(map(str, meta['load_after']))} (a 2-core machine shared with other work: "
        "the figures are slower than on an idle one, the same-run ratios less so)",
        f"- commit {meta['commit']}; Python {meta['python']}, pyarrow {meta['pyarrow']}",
        "",
        "| case | reps | t(12 s log) median | t(60 s log) median | marginal samples/s | paired | target |",
        "|---|---:|---:|---:|---:|---:|---|",
    ]
    labels = {"ne_new": ("Newton–Euler, new writer", TARGETS["ne_marginal"]),
              "ne_old": ("Newton–Euler, old writer", None),
              "exudyn_new": ("exudyn (per-sample inverse dynamics), new writer", TARGETS["exudyn_marginal"])}
    for key, (label, target) in labels.items():
        e = s.get(key)
        if not e:
            continue
        reps = len(e["t12_s"])
        met = "" if target is None else (f"≥ {target:,}: " + ("met" if (e["marginal_samples_per_s"] or 0) >= target
                                                                else "not met"))
        lines.append(f"| {label} | {reps} | {e['t12_median_s']:.2f} s | {e['t60_median_s']:.2f} s | "
                     f"{_f(e['marginal_samples_per_s'])} | {_f(e['marginal_paired_median'])} | {met} |")
    r = s.get("ne_ratios")
    if r:
        lines += ["", f"Same-run ratios, Newton–Euler: marginal throughput new/old "
                      f"{_f(r['marginal_new_over_old'], '.2f')}×; whole command on the 60 s log old/new "
                      f"{_f(r['t60_old_over_new'], '.2f')}×, on the 12 s log {_f(r['t12_old_over_new'], '.2f')}×."]
    loops = [(k, v) for k, v in s.items() if k.startswith("in_process_")]
    if loops:
        lines += ["", "In one process: the same command called by `zmp_analysis.cli.main` again and again in one "
                      "child (the 12 s and 60 s logs alternating, after a warm-up call of each), so start-up and "
                      "imports are paid once and the marginal is not buried in their noise; each call is still "
                      "the whole command (reading, analysis, `timeseries.csv`, events, figures, HTML).", "",
                  "| solver, in one process | reps | t(12 s log) median | t(60 s log) median | marginal samples/s "
                  "| paired | target |", "|---|---:|---:|---:|---:|---:|---|"]
        for k, e in loops:
            solver = k[len("in_process_"):]
            target = TARGETS["ne_marginal" if solver == "newton-euler" else "exudyn_marginal"]
            met = f"≥ {target:,}: " + ("met" if (e["marginal_samples_per_s"] or 0) >= target else "not met")
            lines.append(f"| {solver} | {len(e['t12_s'])} | {e['t12_median_s']:.2f} s | {e['t60_median_s']:.2f} s | "
                         f"{_f(e['marginal_samples_per_s'])} | {_f(e['marginal_paired_median'])} | {met} |")
    hours = [(k, v) for k, v in s.items() if k.startswith("hour")]
    if hours:
        lines += ["", "| hour log (3,600,000 samples) | wall time | peak RSS | target |", "|---|---:|---:|---|"]
        for k, v in hours:
            if k == "hour_ne_new":
                label = "Newton–Euler, new writer"
                target = (f"< {TARGETS['hour_ne_s']:.0f} s: {'met' if v['wall_s'] < TARGETS['hour_ne_s'] else 'not met'}"
                          f"; < 1.5 GiB: {'met' if v['peak_rss_bytes'] < TARGETS['hour_ne_rss_bytes'] else 'not met'}")
            elif k == "hour_ne_old":
                label, target = "Newton–Euler, old writer", ""
            else:
                label = f"exudyn over {v['replay_jobs']} processes, new writer"
                t = TARGETS["hour_exudyn_2jobs_s"]
                target = f"< {t:.0f} s: {'met' if v['wall_s'] < t else 'not met'}"
            lines.append(f"| {label} | {v['wall_s']:.1f} s | {v['peak_rss_bytes'] / 2**20:,.0f} MiB | {target} |")
    lines += ["", END]
    return "\n".join(lines)


def write_block(block: str, path: Path = RESULTS_MD) -> None:
    """Put ``block`` between the markers of ``path`` (appended if the file has none)."""
    text = path.read_text(encoding="utf-8") if path.exists() else "# Benchmark results\n"
    if BEGIN in text and END in text:
        head, rest = text.split(BEGIN, 1)
        tail = rest.split(END, 1)[1]
        text = head + block + tail
    else:
        text = text.rstrip("\n") + "\n\n" + block + "\n"
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


def saved_block(path: Path = RESULTS_MD) -> str | None:
    """The e2e block of ``path`` (None if it has none): kept when the stage tables are rewritten."""
    if not path.exists():
        return None
    text = path.read_text(encoding="utf-8")
    if BEGIN not in text or END not in text:
        return None
    return BEGIN + text.split(BEGIN, 1)[1].split(END, 1)[0] + END


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--reps", type=int, default=5, help="repetitions of the Newton–Euler cases (default 5)")
    p.add_argument("--exudyn-reps", type=int, default=3, help="repetitions of the exudyn cases (default 3; 0: skip)")
    p.add_argument("--loop-reps", type=int, default=9,
                   help="repetitions of the in-process marginal, per solver (default 9; 0: skip)")
    p.add_argument("--no-hour", action="store_true", help="skip the hour log with Newton–Euler")
    p.add_argument("--no-hour-old", action="store_true", help="skip the hour log with the old writer")
    p.add_argument("--no-hour-exudyn", action="store_true", help="skip the hour log with exudyn over two processes")
    p.add_argument("--md", type=Path, default=RESULTS_MD, help="markdown file with the e2e block")
    p.add_argument("--json", type=Path, default=RESULTS_JSON, help="raw results")
    p.add_argument("--scratch", type=Path, default=None, help="directory for the logs and reports (default: a temp dir)")
    return p.parse_args(argv)


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["--child-loop"]:
        return child_loop(argv[1])
    if argv[:1] == ["--child"]:
        writer, rest = argv[1], argv[argv.index("--") + 1:]
        return child(writer, rest)
    args = parse_args(argv)
    sys.path.insert(0, str(HERE))
    import run as bench  # machine and commit, as the stage tables give them

    scratch = Path(tempfile.mkdtemp(prefix="e2e_", dir=args.scratch))
    start, load_before = time.perf_counter(), _load()
    try:
        res = measure(args.reps, args.exudyn_reps, not args.no_hour, not args.no_hour_old,
                      not args.no_hour_exudyn, scratch, loop_reps=args.loop_reps)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    m = bench.machine_info()
    import pyarrow

    meta = {
        "date": _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0).isoformat(),
        "command": "python benchmarks/run.py --e2e " + " ".join(argv),
        "wall_s": time.perf_counter() - start,
        "machine": f"{m['nproc']} CPUs usable ({m['cpu_model'] or platform.processor()}, {m['arch']}), "
                   f"{(m['mem_total_bytes'] or 0) / 2**30:.0f} GiB",
        "load_before": load_before, "load_after": _load(),
        "commit": bench._git_info().get("commit"),
        "python": platform.python_version(), "pyarrow": pyarrow.__version__,
    }
    s = summarize(res)
    args.json.write_text(json.dumps({"meta": meta, "summary": s, "raw": res}, indent=1) + "\n")
    block = markdown(res, s, meta)
    write_block(block, args.md)
    print(block)
    return 0


if __name__ == "__main__":
    sys.exit(main())
