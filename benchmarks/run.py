"""One benchmark run of zmp_analysis: throughput, rendering time, batch scaling and memory.

Usage::

    python benchmarks/run.py [--quick] [--reps N] [--out PATH] [--stages a,b,...]
    python benchmarks/run.py --e2e [--reps N] [--exudyn-reps N] [--no-hour] ...

``--e2e`` times whole ``zmp-analyze LOG`` processes instead (12 s, 60 s and
hour-long logs; the old and the new timeseries writer; marginal throughput):
``benchmarks/bench_e2e.py``, which writes its own block of ``RESULTS.md``.

Stages (each in a fresh child process, so that its memory figures are its own):

``simulate``
    :func:`zmp_analysis.controller.simulation.simulate` of the ``turning`` scenario
    (default controller, 12 s at 1 kHz; ``--quick``: 3 s). Samples/s = log
    samples per second of wall time.
``newton_euler``
    :func:`zmp_analysis.analyze` with ``solver="newton-euler"`` on
    ``logs/turning_default.csv`` read beforehand (12,001 samples; ``--quick``:
    its first 3 s). Samples/s end to end (resampling, filter, splines, solve,
    ZMP, output frame) and of the solve alone (``Analysis.solve_seconds``).
``exudyn``
    The same with ``solver="exudyn"`` (exudyn's inverse dynamics per sample).
``exudyn_dynamic``
    The same with ``solver="exudyn-dynamic"`` (the time-integrated replay).
``report``
    :func:`zmp_analysis.write_report` of that log (analysed once with
    Newton–Euler, events from :func:`zmp_analysis.find_events`): figures,
    HTML, ``summary.json`` and ``timeseries.csv``.
``batch_jobs1``, ``batch_jobs2``
    :func:`zmp_analysis.run_batch` over copies of the bundled logs (10 logs:
    the five in ``logs/`` twice; ``--quick``: two logs cut to 1.5 s) with
    ``jobs=1`` and ``jobs=2``, solver exudyn (``--batch-solver``). One child
    process per repetition, alternating jobs=1 and jobs=2 so that slow drifts
    of the machine's load fall on both alike.

Timing: ``--reps`` repetitions (default 5, ``--quick`` 2; batch: 1) after one untimed
warm-up call; when one call takes less than ``--min-rep-s`` a repetition
runs the call several times and the per-call mean is recorded. Medians are
what the summary quotes; every raw time is kept in the JSON.

Memory, per stage: the child's resident high-water mark (``VmHWM``), its
``ru_maxrss`` as returned by ``os.wait4`` (the largest single process of the
stage's process tree, batch workers included), the peak of the summed
``VmRSS``/``Pss`` of the whole process tree sampled from ``/proc`` every
0.1 s (the figure for ``jobs=2``, where two workers run at once), the
resident size before the stage's work (interpreter, libraries, inputs) and
the peak of the Python heap (tracemalloc, one extra untimed call; exudyn's
C++ allocations are invisible to it).

Writes ``benchmarks/results.json``, ``benchmarks/RESULTS.md`` and the results
table in ``benchmarks/README.md`` (``--quick`` writes to a temporary
directory unless ``--out`` is given). Measurement only: nothing is compared
against a target.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import math
import os
import platform
import resource
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
LOG_PATH = ROOT / "logs" / "turning_default.csv"
DEFAULT_OUT = HERE / "results.json"
DEFAULT_MD = HERE / "RESULTS.md"
README = HERE / "README.md"
README_BEGIN = "<!-- results:begin (written by benchmarks/run.py) -->"
README_END = "<!-- results:end -->"

STAGES = ("simulate", "newton_euler", "exudyn", "exudyn_dynamic", "exudyn_parallel", "report", "batch_jobs1",
          "batch_jobs2")

#: Processes of the ``exudyn_parallel`` stage (replay_parallel of one log).
PARALLEL_REPLAY_JOBS = 2
SCHEMA_VERSION = 1
MiB = 2**20

SIM_SCENARIO = "turning"
QUICK_SIM_DURATION_S = 3.0
QUICK_LOG_SAMPLES = 3001
QUICK_BATCH_LOGS = 2
QUICK_BATCH_DURATION_S = 1.5
BATCH_COPIES = 2
SAMPLER_INTERVAL_S = 0.1


# =========================================================================== child side


def _proc_status_kb(key: str, pid: str = "self") -> int | None:
    try:
        with open(f"/proc/{pid}/status") as fh:
            for line in fh:
                if line.startswith(key + ":"):
                    return int(line.split()[1])
    except (OSError, ValueError, IndexError):
        pass
    return None


def _cpu_s() -> float:
    s = resource.getrusage(resource.RUSAGE_SELF)
    c = resource.getrusage(resource.RUSAGE_CHILDREN)
    return s.ru_utime + s.ru_stime + c.ru_utime + c.ru_stime


def _module_versions() -> dict:
    out = {}
    for name in ("numpy", "scipy", "pandas", "matplotlib", "exudyn", "zmp_analysis"):
        mod = sys.modules.get(name)
        if mod is not None:
            out[name] = str(getattr(mod, "__version__", "?"))
    zmp = sys.modules.get("zmp_analysis")
    if zmp is not None:
        out["zmp_analysis_path"] = str(Path(zmp.__file__).resolve().parent)
    return out


def _short_log(log, n: int, name: str):
    import zmp_analysis as za

    return za.LogData.from_frame(log.samples.iloc[:n].reset_index(drop=True), log.metadata, path=name)


def _setup_simulate(cfg: dict) -> dict:
    from zmp_analysis import load_robot
    from zmp_analysis.controller import simulation as sim

    robot = load_robot()
    options = sim.SimulationOptions(duration_s=QUICK_SIM_DURATION_S) if cfg["quick"] else sim.SimulationOptions()

    def call() -> dict:
        log = sim.simulate(SIM_SCENARIO, options, robot)
        return {"samples": len(log), "integration_step_s": log.metadata.get("integration_step_s")}

    return {
        "call": call,
        "trace": True,
        "input": {
            "function": "zmp_analysis.controller.simulation.simulate",
            "scenario": SIM_SCENARIO,
            "options": (f"SimulationOptions(duration_s={QUICK_SIM_DURATION_S})" if cfg["quick"]
                        else "SimulationOptions()"),
        },
    }


def _setup_analyze(cfg: dict, solver: str, replay_jobs: int = 1) -> dict:
    import zmp_analysis as za

    if solver.startswith("exudyn"):
        import exudyn  # noqa: F401  (library load belongs to the baseline, not to the first call)
    robot = za.load_robot()
    log = za.read_log(LOG_PATH)
    if cfg["quick"]:
        log = _short_log(log, QUICK_LOG_SAMPLES, f"{LOG_PATH.stem}_quick.csv")
    options = za.AnalysisOptions(solver=solver, replay_jobs=replay_jobs)

    def call() -> dict:
        a = za.analyze(log, robot=robot, options=options)
        solve = getattr(a, "solve_seconds", None)
        return {"samples": len(a.timeseries), "solve_s": float(solve) if solve else None,
                "columns": len(a.timeseries.columns)}

    return {
        "call": call,
        "trace": True,
        "input": {
            "function": "zmp_analysis.analyze",
            "solver": solver,
            "log": f"logs/{LOG_PATH.name}" + (f" (first {QUICK_LOG_SAMPLES} samples)" if cfg["quick"] else ""),
            "log_samples": len(log),
        },
    }


def _setup_report(cfg: dict) -> dict:
    import zmp_analysis as za

    robot = za.load_robot()
    log = za.read_log(LOG_PATH)
    if cfg["quick"]:
        log = _short_log(log, QUICK_LOG_SAMPLES, f"{LOG_PATH.stem}_quick.csv")
    analysis = za.analyze(log, robot=robot, solver="newton-euler")
    t0 = time.perf_counter()
    events = za.find_events(analysis)
    events_s = time.perf_counter() - t0
    out = Path(tempfile.mkdtemp(prefix="report_", dir=cfg.get("scratch")))

    def call() -> dict:
        path = za.write_report(analysis, events, out)
        files = [p for p in Path(path).parent.iterdir() if p.is_file()]
        return {"samples": len(analysis.timeseries), "files": len(files),
                "bytes_written": sum(p.stat().st_size for p in files)}

    return {
        "call": call,
        "trace": not cfg["quick"],
        "cleanup": lambda: shutil.rmtree(out, ignore_errors=True),
        "input": {
            "function": "zmp_analysis.write_report",
            "log": f"logs/{LOG_PATH.name}" + (f" (first {QUICK_LOG_SAMPLES} samples)" if cfg["quick"] else ""),
            "analysis": "analyze(log, solver='newton-euler'), find_events(analysis), once before timing",
            "find_events_s": events_s,
        },
    }


def _setup_batch(cfg: dict, jobs: int) -> dict:
    import zmp_analysis as za

    solver = cfg["batch_solver"]
    if solver.startswith("exudyn"):
        import exudyn  # noqa: F401
    work = Path(tempfile.mkdtemp(prefix="batch_", dir=cfg.get("scratch")))
    logs_dir = work / "logs"
    logs_dir.mkdir()
    sources = sorted((ROOT / "logs").glob("*.csv"))
    if not sources:
        raise RuntimeError("no bundled logs in logs/")
    if cfg["quick"]:
        for src in sources[:QUICK_BATCH_LOGS]:
            log = za.read_log(src)
            keep = int((log.samples["time_s"] <= log.samples["time_s"].iloc[0] + QUICK_BATCH_DURATION_S).sum())
            za.write_log(_short_log(log, max(keep, 10), src.name), logs_dir / src.name)
        description = f"first {QUICK_BATCH_LOGS} bundled logs cut to {QUICK_BATCH_DURATION_S:g} s"
    else:
        for k in range(cfg["batch_copies"]):
            for src in sources:
                shutil.copy(src, logs_dir / f"{src.stem}_{k}.csv")
        description = f"{cfg['batch_copies']} copies of each of the {len(sources)} bundled logs"
    files = sorted(logs_dir.glob("*.csv"))
    input_samples = sum(len(za.read_log(p)) for p in files)
    options = za.AnalysisOptions(solver=solver)
    warm = _short_log(za.read_log(files[0]), 200, "warmup.csv")
    warm_analysis = za.analyze(warm, solver=solver)
    za.write_report(warm_analysis, za.find_events(warm_analysis), work / "warmup")
    counter = {"k": 0}

    def call() -> dict:
        import csv
        import hashlib

        out = work / f"out_{counter['k']}"
        counter["k"] += 1
        result = za.run_batch(logs_dir, out, options, jobs=jobs, progress=False)
        if result.n_failed:
            raise RuntimeError(result.describe())
        summary = (out / "summary.csv").read_bytes()
        samples = None
        try:
            rows = list(csv.DictReader(summary.decode("utf-8").splitlines()))
            samples = sum(int(float(r["samples"])) for r in rows)
        except (KeyError, ValueError):
            pass
        text = summary.decode("utf-8", errors="replace")
        for prefix in (str(out.resolve()), str(out), str(work.resolve()), str(work)):
            text = text.replace(prefix, "<dir>")
        return {"samples": samples if samples else input_samples, "logs": result.n_total,
                "summary_sha256": hashlib.sha256(text.encode("utf-8")).hexdigest(), "_cleanup": str(out)}

    return {
        "call": call,
        "trace": False,
        "single_call": True,
        "cleanup": lambda: shutil.rmtree(work, ignore_errors=True),
        "input": {
            "function": "zmp_analysis.run_batch",
            "jobs": jobs,
            "solver": solver,
            "logs": len(files),
            "logs_description": description,
            "input_samples": input_samples,
        },
    }


def _setup(stage: str, cfg: dict) -> dict:
    if stage == "simulate":
        return _setup_simulate(cfg)
    if stage == "newton_euler":
        return _setup_analyze(cfg, "newton-euler")
    if stage == "exudyn":
        return _setup_analyze(cfg, "exudyn")
    if stage == "exudyn_dynamic":
        return _setup_analyze(cfg, "exudyn-dynamic")
    if stage == "exudyn_parallel":
        return _setup_analyze(cfg, "exudyn", replay_jobs=PARALLEL_REPLAY_JOBS)
    if stage == "report":
        return _setup_report(cfg)
    if stage == "batch_jobs1":
        return _setup_batch(cfg, 1)
    if stage == "batch_jobs2":
        return _setup_batch(cfg, 2)
    raise ValueError(f"unknown stage {stage!r}")


def _one(call) -> tuple[float, float, dict]:
    c0 = _cpu_s()
    t0 = time.perf_counter()
    info = call() or {}
    wall = time.perf_counter() - t0
    cpu = _cpu_s() - c0
    junk = info.pop("_cleanup", None)
    if junk:
        shutil.rmtree(junk, ignore_errors=True)
    return wall, cpu, info


def child_main(stage: str, cfg: dict) -> dict:
    sys.path.insert(0, str(ROOT))
    scratch = Path(cfg.get("scratch") or tempfile.mkdtemp(prefix="zmp_bench_"))
    scratch.mkdir(parents=True, exist_ok=True)
    cfg = {**cfg, "scratch": str(scratch)}
    try:
        return _child_run(stage, cfg)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


def _child_run(stage: str, cfg: dict) -> dict:
    import gc
    import tracemalloc

    t_start = time.perf_counter()
    rss_start_kb = _proc_status_kb("VmRSS")
    spec = _setup(stage, cfg)
    call = spec["call"]
    gc.collect()
    rss_before_kb = _proc_status_kb("VmRSS")
    setup_s = time.perf_counter() - t_start

    if spec.get("single_call"):
        warm_s, number = None, 1
    else:
        warm_s, _, _ = _one(call)
        number = 1 if warm_s >= cfg["min_rep_s"] else min(1000, max(1, math.ceil(cfg["min_rep_s"] / max(warm_s, 1e-9))))

    reps = []
    for _ in range(cfg["reps"]):
        walls, cpus, infos = [], [], []
        for _ in range(number):
            w, c, info = _one(call)
            walls.append(w)
            cpus.append(c)
            infos.append(info)
        rep = {"wall_s": sum(walls) / number, "cpu_s": sum(cpus) / number}
        last = infos[-1]
        rep["samples"] = last.get("samples")
        solves = [i.get("solve_s") for i in infos]
        if all(s is not None for s in solves):
            rep["solve_s"] = sum(solves) / number
        for key, value in last.items():
            if key not in ("samples", "solve_s"):
                rep.setdefault("info", {})[key] = value
        reps.append(rep)

    hwm_kb = _proc_status_kb("VmHWM")
    traced = None
    if spec.get("trace") and cfg.get("trace", True):
        gc.collect()
        tracemalloc.start()
        try:
            base = tracemalloc.get_traced_memory()[0]
            t0 = time.perf_counter()
            _one(call)
            traced = {"peak_bytes": tracemalloc.get_traced_memory()[1] - base,
                      "wall_s_traced": time.perf_counter() - t0}
        finally:
            tracemalloc.stop()
    cleanup = spec.get("cleanup")
    if cleanup:
        cleanup()
    self_ru = resource.getrusage(resource.RUSAGE_SELF)
    kids_ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return {
        "stage": stage,
        "input": spec.get("input", {}),
        "setup_s": setup_s,
        "warmup_s": warm_s,
        "calls_per_repetition": number,
        "repetitions": reps,
        "memory": {
            "rss_at_start_bytes": None if rss_start_kb is None else rss_start_kb * 1024,
            "rss_before_bytes": None if rss_before_kb is None else rss_before_kb * 1024,
            "hwm_after_reps_bytes": None if hwm_kb is None else hwm_kb * 1024,
            "self_maxrss_bytes": self_ru.ru_maxrss * 1024,
            "children_maxrss_bytes": kids_ru.ru_maxrss * 1024,
            "python_heap_peak_bytes": None if traced is None else traced["peak_bytes"],
            "traced_call_wall_s": None if traced is None else traced["wall_s_traced"],
        },
        "versions": _module_versions(),
    }


# ========================================================================== parent side


def _descendants(root: int) -> list[int]:
    parent_of: dict[int, int] = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as fh:
                stat = fh.read()
            parent_of[int(entry)] = int(stat[stat.rindex(")") + 2:].split()[1])
        except (OSError, ValueError, IndexError):
            continue
    tree, frontier = [root], [root]
    while frontier:
        nxt = [pid for pid, ppid in parent_of.items() if ppid in frontier]
        tree += nxt
        frontier = nxt
    return tree


def _pss_kb(pid: int) -> int | None:
    try:
        with open(f"/proc/{pid}/smaps_rollup") as fh:
            for line in fh:
                if line.startswith("Pss:"):
                    return int(line.split()[1])
    except (OSError, ValueError, IndexError):
        pass
    return None


class TreeSampler(threading.Thread):
    """Peak of the summed resident (VmRSS) and proportional (Pss) size of a process tree."""

    def __init__(self, pid: int, interval_s: float = SAMPLER_INTERVAL_S):
        super().__init__(daemon=True)
        self.pid, self.interval_s = pid, interval_s
        self.stop_event = threading.Event()
        self.peak_rss_kb = 0
        self.peak_pss_kb = 0
        self.max_processes = 0
        self.samples = 0
        self.pss_available = True

    def run(self):
        while not self.stop_event.is_set():
            try:
                pids = _descendants(self.pid)
            except OSError:
                pids = [self.pid]
            rss = pss = alive = 0
            for pid in pids:
                kb = _proc_status_kb("VmRSS", str(pid))
                if kb is None:
                    continue
                alive += 1
                rss += kb
                p = _pss_kb(pid) if self.pss_available else None
                if p is None:
                    self.pss_available = False
                else:
                    pss += p
            if alive:
                self.samples += 1
                self.peak_rss_kb = max(self.peak_rss_kb, rss)
                self.peak_pss_kb = max(self.peak_pss_kb, pss)
                self.max_processes = max(self.max_processes, alive)
            self.stop_event.wait(self.interval_s)

    def result(self) -> dict:
        return {
            "tree_rss_peak_bytes": self.peak_rss_kb * 1024 if self.samples else None,
            "tree_pss_peak_bytes": self.peak_pss_kb * 1024 if self.samples and self.pss_available else None,
            "tree_max_processes": self.max_processes,
            "tree_samples": self.samples,
        }


def run_child(stage: str, cfg: dict, tmp: Path, timeout_s: float) -> dict:
    """Run one stage in a fresh interpreter; its result, rusage and sampled memory."""
    tag = f"{stage}_{cfg.get('rep_index', 'all')}"
    result_path = tmp / f"{tag}.json"
    err_path = tmp / f"{tag}.stderr"
    cfg = {**cfg, "result": str(result_path), "scratch": str(tmp / f"{tag}_scratch")}
    parent_rss = _proc_status_kb("VmRSS")
    load_before = os.getloadavg()
    t0 = time.perf_counter()
    with open(err_path, "wb") as err:
        proc = subprocess.Popen(
            [sys.executable, str(Path(__file__).resolve()), "--child", stage, "--child-config", json.dumps(cfg)],
            stdin=subprocess.DEVNULL, stdout=err, stderr=err, cwd=str(ROOT),
        )
        sampler = TreeSampler(proc.pid)
        sampler.start()
        timer = threading.Timer(timeout_s, lambda: _kill(proc.pid))
        timer.start()
        try:
            _, status, ru = os.wait4(proc.pid, 0)
        except BaseException:
            _kill(proc.pid)
            raise
        finally:
            timer.cancel()
            sampler.stop_event.set()
            sampler.join()
        proc.returncode = os.waitstatus_to_exitcode(status)
    wall = time.perf_counter() - t0
    outer = {
        "process_wall_s": wall,
        "process_cpu_s": ru.ru_utime + ru.ru_stime,
        "wait4_maxrss_bytes": ru.ru_maxrss * 1024,
        "parent_rss_at_spawn_bytes": None if parent_rss is None else parent_rss * 1024,
        "load_before": list(load_before),
        "load_after": list(os.getloadavg()),
        "returncode": proc.returncode,
        **sampler.result(),
    }
    if proc.returncode != 0 or not result_path.exists():
        lines = [ln.rstrip() for ln in err_path.read_text(errors="replace").splitlines() if ln.strip()]
        reason = "timed out" if wall >= timeout_s else f"exit code {proc.returncode}"
        where = next((ln.strip() for ln in reversed(lines) if ln.lstrip().startswith('File "')), None)
        message = lines[-1].strip() if lines else "no output"
        return {"stage": stage, "error": f"{reason}: {message}" + (f" ({where})" if where else ""),
                "stderr_tail": lines[-30:], "outer": outer}
    out = json.loads(result_path.read_text())
    out["outer"] = outer
    return out


def _kill(pid: int):
    for victim in reversed(_descendants(pid)):
        try:
            os.kill(victim, signal.SIGKILL)
        except OSError:
            pass


# ------------------------------------------------------------------------- aggregation


def _stats(values: list[float]) -> dict:
    return {
        "median": statistics.median(values),
        "min": min(values),
        "max": max(values),
        "mean": statistics.fmean(values),
        "stdev": statistics.stdev(values) if len(values) > 1 else 0.0,
    }


def _cpu_over_wall(entry: dict):
    pairs = [c / w for c, w in zip(entry.get("cpu_s") or [], entry.get("times_s") or []) if w]
    return statistics.median(pairs) if pairs else None


def _max_or_none(values):
    values = [v for v in values if v is not None]
    return max(values) if values else None


def aggregate(stage: str, runs: list[dict]) -> dict:
    """One stage's entry of results.json from its child runs (one, or one per repetition)."""
    errors = [r["error"] for r in runs if "error" in r]
    ok = [r for r in runs if "error" not in r]
    entry: dict = {"description": STAGE_DESCRIPTIONS[stage], "processes": len(runs)}
    if errors:
        entry["errors"] = errors
        entry["stderr_tail"] = next(r.get("stderr_tail") for r in runs if "error" in r)
    if not ok:
        entry["status"] = "failed"
        entry["memory"] = {"wait4_maxrss_bytes": _max_or_none(r["outer"]["wait4_maxrss_bytes"] for r in runs)}
        return entry
    entry["status"] = "ok" if not errors else "partial"
    entry["input"] = ok[0]["input"]
    reps = [rep for r in ok for rep in r["repetitions"]]
    times = [rep["wall_s"] for rep in reps]
    samples = [rep["samples"] for rep in reps if rep.get("samples")]
    n = samples[0] if samples else None
    st = _stats(times)
    entry.update({
        "repetitions": len(reps),
        "calls_per_repetition": ok[0]["calls_per_repetition"],
        "times_s": times,
        "cpu_s": [rep["cpu_s"] for rep in reps],
        "median_s": st["median"],
        "min_s": st["min"],
        "max_s": st["max"],
        "mean_s": st["mean"],
        "stdev_s": st["stdev"],
        "samples": n,
        "samples_per_s": n / st["median"] if n else None,
        "warmup_s": [r.get("warmup_s") for r in ok],
        "setup_s": [r.get("setup_s") for r in ok],
        "load_before": [r["outer"]["load_before"] for r in runs],
        "load_after": [r["outer"]["load_after"] for r in runs],
    })
    entry["cpu_over_wall_median"] = _cpu_over_wall(entry)
    if samples and len(set(samples)) > 1:
        entry["samples_per_repetition"] = samples
    solves = [rep["solve_s"] for rep in reps if rep.get("solve_s") is not None]
    if solves and len(solves) == len(reps):
        ss = _stats(solves)
        entry["solve_times_s"] = solves
        entry["solve_median_s"] = ss["median"]
        entry["solve_samples_per_s"] = n / ss["median"] if n else None
        entry["solve_share_of_call"] = ss["median"] / st["median"]
    infos = [rep.get("info", {}) for rep in reps]
    if stage.startswith("batch"):
        logs = [i.get("logs") for i in infos if i.get("logs")]
        if logs:
            entry["logs"] = logs[0]
            entry["logs_per_s"] = logs[0] / st["median"]
        entry["summary_sha256"] = sorted({i.get("summary_sha256") for i in infos if i.get("summary_sha256")})
    else:
        extra = {k: v for k, v in infos[-1].items()} if infos else {}
        if extra:
            entry["call_info"] = extra
    mem = [r["memory"] for r in ok]
    outer = [r["outer"] for r in runs]
    rss_before = _max_or_none(m.get("rss_before_bytes") for m in mem)
    hwm = _max_or_none(m.get("hwm_after_reps_bytes") for m in mem)
    entry["memory"] = {
        "method": (
            "fresh child process per stage"
            + (" and repetition" if len(runs) > 1 else "")
            + "; wait4 ru_maxrss (largest single process of the tree), VmHWM of the stage process, "
            "/proc-sampled sum over the process tree every "
            f"{SAMPLER_INTERVAL_S:g} s, tracemalloc peak of one extra call"
        ),
        "rss_before_bytes": rss_before,
        "stage_process_hwm_bytes": hwm,
        "peak_growth_bytes": (hwm - rss_before) if (hwm is not None and rss_before is not None) else None,
        "wait4_maxrss_bytes": _max_or_none(o["wait4_maxrss_bytes"] for o in outer),
        "tree_rss_peak_bytes": _max_or_none(o.get("tree_rss_peak_bytes") for o in outer),
        "tree_pss_peak_bytes": _max_or_none(o.get("tree_pss_peak_bytes") for o in outer),
        "tree_max_processes": _max_or_none(o.get("tree_max_processes") for o in outer),
        "python_heap_peak_bytes": _max_or_none(m.get("python_heap_peak_bytes") for m in mem),
        "traced_call_wall_s": _max_or_none(m.get("traced_call_wall_s") for m in mem),
        "parent_rss_at_spawn_bytes": _max_or_none(o.get("parent_rss_at_spawn_bytes") for o in outer),
    }
    entry["process_wall_s"] = [o["process_wall_s"] for o in outer]
    entry["process_cpu_s"] = [o["process_cpu_s"] for o in outer]
    return entry


STAGE_DESCRIPTIONS = {
    "simulate": "closed-loop simulation, zmp_analysis.controller.simulation.simulate('turning'), wall time per log",
    "newton_euler": "zmp_analysis.analyze(log, solver='newton-euler'), log read beforehand",
    "exudyn": "zmp_analysis.analyze(log, solver='exudyn'), log read beforehand",
    "exudyn_dynamic": "zmp_analysis.analyze(log, solver='exudyn-dynamic'), log read beforehand",
    "exudyn_parallel": f"the same with AnalysisOptions(replay_jobs={PARALLEL_REPLAY_JOBS}): one log's replay over "
                       f"{PARALLEL_REPLAY_JOBS} processes",
    "report": "zmp_analysis.write_report(analysis, events, dir): figures, HTML, summary.json, timeseries.csv",
    "batch_jobs1": "zmp_analysis.run_batch(dir, out, options, jobs=1), reports and summary for every log",
    "batch_jobs2": "zmp_analysis.run_batch(dir, out, options, jobs=2)",
}


def _get(stages: dict, stage: str, key: str):
    entry = stages.get(stage) or {}
    return entry.get(key) if entry.get("status") in ("ok", "partial") else None


def _ratio(a, b):
    return a / b if (a is not None and b not in (None, 0)) else None


def add_ratios(stages: dict) -> dict:
    """Same-run ratios; each names its baseline."""
    ne_sps = _get(stages, "newton_euler", "samples_per_s")
    ne_solve = _get(stages, "newton_euler", "solve_samples_per_s")
    summary = {}

    def put(stage, key, value, baseline, meaning):
        if stage in stages:
            stages[stage].setdefault("ratios", {})[key] = {"value": value, "baseline": baseline, "meaning": meaning}
        summary[f"{stage}.{key}"] = value

    if "simulate" in stages:
        put("simulate", "samples_per_s_vs_newton_euler", _ratio(_get(stages, "simulate", "samples_per_s"), ne_sps),
            "newton_euler samples_per_s", "simulation samples/s divided by Newton–Euler analyze samples/s")
    if "exudyn" in stages:
        ex = _get(stages, "exudyn", "samples_per_s")
        ex_solve = _get(stages, "exudyn", "solve_samples_per_s")
        put("exudyn", "samples_per_s_vs_newton_euler", _ratio(ex, ne_sps), "newton_euler samples_per_s",
            "exudyn analyze samples/s divided by Newton–Euler analyze samples/s (end to end)")
        put("exudyn", "solve_samples_per_s_vs_newton_euler", _ratio(ex_solve, ne_solve),
            "newton_euler solve_samples_per_s", "exudyn solve samples/s divided by Newton–Euler solve samples/s")
        put("exudyn", "newton_euler_solve_speedup", _ratio(ne_solve, ex_solve), "exudyn solve_samples_per_s",
            "how many times more samples/s the Newton–Euler solve gives than the exudyn solve")
    if "exudyn_dynamic" in stages:
        put("exudyn_dynamic", "exudyn_speedup", _ratio(_get(stages, "exudyn", "samples_per_s"),
                                                       _get(stages, "exudyn_dynamic", "samples_per_s")),
            "exudyn_dynamic samples_per_s",
            "exudyn (inverse dynamics) analyze samples/s divided by the time-integrated replay's")
    if "exudyn_parallel" in stages:
        put("exudyn_parallel", "speedup_vs_exudyn", _ratio(_get(stages, "exudyn_parallel", "samples_per_s"),
                                                          _get(stages, "exudyn", "samples_per_s")),
            "exudyn samples_per_s", "samples/s of the replay over processes divided by the one-process replay")
    if "report" in stages:
        rep = _get(stages, "report", "median_s")
        put("report", "time_vs_exudyn_analyze", _ratio(rep, _get(stages, "exudyn", "median_s")),
            "exudyn median_s (same log)", "report writing time divided by the exudyn analysis time of the same log")
        put("report", "time_vs_newton_euler_analyze", _ratio(rep, _get(stages, "newton_euler", "median_s")),
            "newton_euler median_s (same log)",
            "report writing time divided by the Newton–Euler analysis time of the same log")
    if "batch_jobs1" in stages:
        batch_solver = (stages["batch_jobs1"].get("input") or {}).get("solver")
        solver_stage = "exudyn" if batch_solver == "exudyn" else "newton_euler"
        put("batch_jobs1", f"samples_per_s_vs_{solver_stage}",
            _ratio(_get(stages, "batch_jobs1", "samples_per_s"), _get(stages, solver_stage, "samples_per_s")),
            f"{solver_stage} samples_per_s",
            "batch samples/s (analysis, events, report, index per log) divided by the bare analysis samples/s")
    if "batch_jobs2" in stages:
        t1 = stages.get("batch_jobs1", {}).get("times_s") if _get(stages, "batch_jobs1", "median_s") else None
        t2 = stages["batch_jobs2"].get("times_s") if _get(stages, "batch_jobs2", "median_s") else None
        speedup = _ratio(_get(stages, "batch_jobs1", "median_s"), _get(stages, "batch_jobs2", "median_s"))
        put("batch_jobs2", "speedup_vs_jobs1", speedup, "batch_jobs1 median_s",
            "median wall time with jobs=1 divided by the median with jobs=2 (2 would be ideal on 2 idle cores)")
        put("batch_jobs2", "parallel_efficiency", None if speedup is None else speedup / 2.0,
            "2 workers", "speed-up divided by the 2 workers")
        if t1 and t2 and len(t1) == len(t2):
            paired = [a / b for a, b in zip(t1, t2)]
            put("batch_jobs2", "speedup_paired_median", statistics.median(paired),
                "batch_jobs1 run of the same round",
                "median over rounds of (jobs=1 time / jobs=2 time), each round one jobs=1 then one jobs=2 run")
        h1, h2 = stages.get("batch_jobs1", {}).get("summary_sha256"), stages["batch_jobs2"].get("summary_sha256")
        if h1 and h2:
            stages["batch_jobs2"]["summary_csv_identical_to_jobs1"] = h1 == h2 and len(h1) == 1
    return summary


# --------------------------------------------------------------------------- machine


def _cpu_model() -> str | None:
    keys = ("model name", "Hardware", "Processor", "cpu model", "uarch")
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                k, _, v = line.partition(":")
                if k.strip() in keys and v.strip():
                    return v.strip()
    except OSError:
        pass
    return platform.processor() or None


def _mem_total() -> int | None:
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemTotal:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError):
        pass
    return None


def _git_info() -> dict:
    """Branch and commit from the files under .git (no git command)."""
    git = ROOT / ".git"
    try:
        if git.is_file():
            target = git.read_text().strip()
            if target.startswith("gitdir:"):
                git = (ROOT / target.split(":", 1)[1].strip()).resolve()
        head = (git / "HEAD").read_text().strip()
    except OSError:
        return {"commit": None, "branch": None, "source": "no readable .git/HEAD"}
    if not head.startswith("ref:"):
        return {"commit": head, "branch": None, "source": ".git/HEAD (detached)"}
    ref = head.split(":", 1)[1].strip()
    common = git
    try:
        common_file = git / "commondir"
        if common_file.exists():
            common = (git / common_file.read_text().strip()).resolve()
    except OSError:
        pass
    for base in (git, common):
        try:
            return {"commit": (base / ref).read_text().strip(), "branch": ref.removeprefix("refs/heads/"),
                    "source": f".git/{ref}"}
        except OSError:
            pass
        try:
            for line in (base / "packed-refs").read_text().splitlines():
                parts = line.split()
                if len(parts) == 2 and parts[1] == ref:
                    return {"commit": parts[0], "branch": ref.removeprefix("refs/heads/"), "source": ".git/packed-refs"}
        except OSError:
            pass
    return {"commit": None, "branch": ref.removeprefix("refs/heads/"), "source": "ref not found"}


def _source_stamps() -> dict:
    """Modification time and size of every file of the package and the robot model."""
    out = {}
    for base in (ROOT / "zmp_analysis", ROOT / "cad"):
        if not base.is_dir():
            continue
        for path in sorted(base.rglob("*")):
            if path.is_file() and "__pycache__" not in path.parts:
                try:
                    st = path.stat()
                except OSError:
                    continue
                out[path.relative_to(ROOT).as_posix()] = (st.st_mtime_ns, st.st_size)
    return out


def _changed(before: dict, after: dict) -> list[str]:
    return sorted(k for k in set(before) | set(after) if before.get(k) != after.get(k))


def _dist_version(name: str) -> str | None:
    from importlib import metadata

    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return None


def machine_info() -> dict:
    cpus_usable = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return {
        "nproc": cpus_usable,
        "cpu_count": os.cpu_count(),
        "cpu_model": _cpu_model(),
        "arch": platform.machine(),
        "kernel": platform.release(),
        "mem_total_bytes": _mem_total(),
        "thread_env": {k: os.environ[k] for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
                       if k in os.environ},
    }


# --------------------------------------------------------------------------- output


def _fmt(x, spec: str = ",.0f", empty: str = "–") -> str:
    return empty if x is None else format(x, spec)


def _fmt_s(x) -> str:
    if x is None:
        return "–"
    return f"{x * 1e3:.1f} ms" if x < 1.0 else f"{x:.2f} s"


def _mib(x, spec: str = ".0f") -> str:
    return "–" if x is None else format(x / MiB, spec)


def _ratio_text(stage: str, entry: dict) -> str:
    r = entry.get("ratios") or {}

    def v(key, spec):
        val = (r.get(key) or {}).get("value")
        return None if val is None else format(val, spec)

    if stage == "simulate":
        x = v("samples_per_s_vs_newton_euler", ".2f")
        return f"{x}× NE samples/s" if x else ""
    if stage == "newton_euler":
        share = entry.get("solve_share_of_call")
        return "baseline" + (f"; solve {share:.0%} of the call" if share is not None else "")
    if stage == "exudyn":
        a, b = v("samples_per_s_vs_newton_euler", ".3f"), v("newton_euler_solve_speedup", ",.0f")
        parts = []
        if a:
            parts.append(f"{a}× NE samples/s")
        if b:
            parts.append(f"NE solve {b}× faster")
        return "; ".join(parts)
    if stage == "exudyn_dynamic":
        x = v("exudyn_speedup", ".2f")
        return f"exudyn {x}× faster" if x else ""
    if stage == "exudyn_parallel":
        x = v("speedup_vs_exudyn", ".2f")
        return f"{x}× the one-process replay" if x else ""
    if stage == "report":
        a = v("time_vs_exudyn_analyze", ".2f")
        return f"{a}× the exudyn analysis of the log" if a else ""
    if stage == "batch_jobs1":
        key = next((k for k in r if k.startswith("samples_per_s_vs_")), None)
        x = v(key, ".2f") if key else None
        return f"{x}× bare {key.removeprefix('samples_per_s_vs_')} samples/s" if x else ""
    if stage == "batch_jobs2":
        s, p = v("speedup_vs_jobs1", ".2f"), v("speedup_paired_median", ".2f")
        text = f"speed-up {s}× vs jobs=1" if s else ""
        if p:
            text += f" (paired {p}×)"
        return text
    return ""


STAGE_LABELS = {
    "simulate": "simulation (turning)",
    "newton_euler": "analyze, Newton–Euler",
    "exudyn": "analyze, exudyn (inverse dynamics)",
    "exudyn_dynamic": "analyze, exudyn-dynamic (time integration)",
    "exudyn_parallel": f"analyze, exudyn over {PARALLEL_REPLAY_JOBS} processes",
    "report": "write_report",
    "batch_jobs1": "run_batch, jobs=1",
    "batch_jobs2": "run_batch, jobs=2",
}


def table_rows(results: dict) -> list[list[str]]:
    rows = []
    for stage, e in results["stages"].items():
        label = STAGE_LABELS.get(stage, stage)
        if e.get("status") == "failed":
            rows.append([label, "failed", "", "", "", "", "", "", "", (e.get("errors") or [""])[0][:80]])
            continue
        calls = e.get("calls_per_repetition", 1)
        reps = f"{e['repetitions']}" + (f"×{calls}" if calls > 1 else "")
        sps = _fmt(e.get("samples_per_s")) if stage != "report" else "–"
        if e.get("solve_samples_per_s") is not None:
            sps += f" (solve {_fmt(e['solve_samples_per_s'])})"
        if e.get("logs_per_s") is not None:
            sps += f"; {e['logs_per_s']:.2f} logs/s"
        mem = e.get("memory", {})
        tree = mem.get("tree_pss_peak_bytes") if stage == "batch_jobs2" else None
        rows.append([
            label,
            _fmt(e.get("samples"), ",d") + (f" in {e['logs']} logs" if e.get("logs") else ""),
            reps,
            _fmt_s(e.get("median_s")),
            f"{_fmt_s(e.get('min_s'))} – {_fmt_s(e.get('max_s'))}",
            sps,
            _mib(mem.get("wait4_maxrss_bytes")) + (f" (tree PSS {_mib(tree)})" if tree else ""),
            _mib(mem.get("python_heap_peak_bytes"), ".1f"),
            _fmt(e.get("cpu_over_wall_median", _cpu_over_wall(e)), ".2f"),
            _ratio_text(stage, e),
        ])
    return rows


TABLE_HEADER = ["stage", "samples", "reps", "median", "min – max", "samples/s (median)",
                "peak RSS [MiB]", "Python heap peak [MiB]", "CPU/wall", "same-run ratio"]


def markdown_table(results: dict) -> str:
    lines = ["| " + " | ".join(TABLE_HEADER) + " |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---|"]
    for row in table_rows(results):
        lines.append("| " + " | ".join(c.replace("|", "/") for c in row) + " |")
    return "\n".join(lines)


def context_lines(results: dict) -> list[str]:
    m, s, g = results["machine"], results["software"], results["git"]
    lb, la = results["load_average_before"], results["load_average_after"]
    return [
        f"- date (UTC): {results['date_utc']}; `{results['command']}`; whole run {results['elapsed_s']:.0f} s",
        f"- machine: {m['nproc']} CPUs usable ({m['cpu_model']}, {m['arch']}), "
        f"{_fmt(m.get('mem_total_bytes') and m['mem_total_bytes'] / 2**30, '.0f')} GiB; shared with other work",
        f"- load average (1/5/15 min): before {'/'.join(f'{x:.2f}' for x in lb)}, "
        f"after {'/'.join(f'{x:.2f}' for x in la)}",
        "- Python {python}, numpy {numpy}, exudyn {exudyn}, pandas {pandas}, scipy {scipy}, matplotlib {matplotlib}, "
        "zmp_analysis {zmp_analysis}".format(**{k: s.get(k) or "?" for k in
                                                ("python", "numpy", "exudyn", "pandas", "scipy", "matplotlib",
                                                 "zmp_analysis")}),
        f"- commit {g.get('commit') or 'unknown'} at the start ({g.get('branch') or 'detached'}; read from "
        f"{g.get('source')})" + _commit_end_text(results),
        _changed_text(results),
    ]


def _commit_end_text(results: dict) -> str:
    if "git_at_end" not in results:
        return ""
    end = (results.get("git_at_end") or {}).get("commit")
    start = (results.get("git") or {}).get("commit")
    if end is None or end == start:
        return ", the same at the end"
    return f", {end} at the end"


def _changed_text(results: dict) -> str:
    changed = results.get("source_files_changed_during_run")
    if changed is None:
        return "- files of `zmp_analysis/` and `cad/` modified during the run: not recorded"
    if not changed:
        return "- no file of `zmp_analysis/` or `cad/` was modified during the run"
    shown = ", ".join(f"`{c}`" for c in changed[:8]) + (f" and {len(changed) - 8} more" if len(changed) > 8 else "")
    return (f"- modified during the run (others edit the package; stages may have measured different versions): "
            f"{shown}")


def write_markdown(results: dict, path: Path):
    body = [
        "# Benchmark results",
        "",
        "Written by `benchmarks/run.py` (see `benchmarks/README.md` for what each figure means). "
        "Medians over the repetitions; every raw time is in the JSON.",
        "",
        *context_lines(results),
        "",
        markdown_table(results),
        "",
    ]
    notes = _notes(results)
    if notes:
        body += notes + [""]
    import bench_e2e  # the end-to-end block (run.py --e2e) stays when the stage tables are rewritten

    kept = bench_e2e.saved_block(path)
    if kept:
        body += [kept, ""]
    _write_atomic(path, "\n".join(body))


def _notes(results: dict) -> list[str]:
    out = []
    st = results["stages"]
    b2 = st.get("batch_jobs2", {})
    if "summary_csv_identical_to_jobs1" in b2:
        same = "yes" if b2["summary_csv_identical_to_jobs1"] else "no"
        out.append(f"- `summary.csv` identical for jobs=1 and jobs=2: {same}.")
    for stage, e in st.items():
        errs = e.get("errors", [])
        for err in dict.fromkeys(errs):
            count = errs.count(err)
            runs = f" ({count} of {e.get('processes')} runs)" if e.get("processes", 1) > 1 else ""
            out.append(f"- {stage} failed{runs}: {err[:300]}")
    return out


def update_readme(results: dict, path: Path):
    if not path.exists():
        return False
    text = path.read_text(encoding="utf-8")
    if README_BEGIN not in text or README_END not in text:
        return False
    head, rest = text.split(README_BEGIN, 1)
    _, tail = rest.split(README_END, 1)
    block = "\n".join([README_BEGIN, "", *context_lines(results), "", markdown_table(results), "", README_END])
    _write_atomic(path, head + block + tail)
    return True


def _write_atomic(path: Path, text: str):
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=str(path.parent))
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def print_table(results: dict):
    rows = [TABLE_HEADER] + table_rows(results)
    widths = [max(len(r[i]) for r in rows) for i in range(len(TABLE_HEADER))]
    print()
    for line in context_lines(results):
        print(line.removeprefix("- "))
    print()
    for k, r in enumerate(rows):
        print("  ".join(c.ljust(w) if i in (0, 9) else c.rjust(w) for i, (c, w) in enumerate(zip(r, widths))).rstrip())
        if k == 0:
            print("  ".join("-" * w for w in widths))
    for note in _notes(results):
        print(note.removeprefix("- "))


# ------------------------------------------------------------------------------ main


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true",
                   help="2 repetitions, short logs (a check that the script works, < 1 min)")
    p.add_argument("--reps", type=int, default=None, help="timed repetitions per stage (default 5, --quick 2)")
    p.add_argument("--out", type=Path, default=None,
                   help="results JSON (default benchmarks/results.json; --quick: a temporary directory)")
    p.add_argument("--md", type=Path, default=None,
                   help="markdown results (default benchmarks/RESULTS.md with the default --out, else beside --out)")
    p.add_argument("--stages", default=",".join(STAGES), help=f"comma-separated subset of {','.join(STAGES)}")
    p.add_argument("--batch-solver", default="exudyn", choices=("exudyn", "exudyn-dynamic", "newton-euler"))
    p.add_argument("--batch-copies", type=int, default=BATCH_COPIES, help="copies of each bundled log in the batch")
    p.add_argument("--min-rep-s", type=float, default=None,
                   help="shortest repetition; faster calls are repeated within one (default 0.2 s, --quick 0.05 s)")
    p.add_argument("--no-trace", action="store_true", help="skip the tracemalloc call")
    p.add_argument("--stage-timeout-s", type=float, default=900.0, help="kill a stage's process after this long")
    p.add_argument("--no-readme", action="store_true", help="do not rewrite the results block of benchmarks/README.md")
    p.add_argument("--render", type=Path, default=None, metavar="JSON",
                   help="only rewrite the markdown (and with the default --out the README block) from a results JSON")
    p.add_argument("--child", default=None, help=argparse.SUPPRESS)
    p.add_argument("--child-config", default=None, help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.reps is not None and args.reps < 1:
        p.error("--reps must be >= 1")
    if args.batch_copies < 1:
        p.error("--batch-copies must be >= 1")
    args.stage_list = [s.strip() for s in args.stages.split(",") if s.strip()]
    unknown = [s for s in args.stage_list if s not in STAGES]
    if unknown:
        p.error(f"unknown stage(s) {', '.join(unknown)}; choose from {', '.join(STAGES)}")
    return args


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["--e2e"]:  # whole zmp-analyze processes: benchmarks/bench_e2e.py, its options after --e2e
        import bench_e2e

        return bench_e2e.main(argv[1:])
    args = parse_args(argv)
    if args.child:
        cfg = json.loads(args.child_config)
        result = child_main(args.child, cfg)
        Path(cfg["result"]).write_text(json.dumps(result))
        return 0

    if args.render is not None:
        results = json.loads(args.render.read_text(encoding="utf-8"))
        md = args.md if args.md is not None else (
            DEFAULT_MD if args.render.resolve() == DEFAULT_OUT.resolve() else args.render.with_suffix(".md"))
        write_markdown(results, md)
        print_table(results)
        print(f"\nwrote {md}")
        if args.render.resolve() == DEFAULT_OUT.resolve() and not args.no_readme and update_readme(results, README):
            print(f"updated the results block of {README}")
        return 0

    reps = args.reps if args.reps is not None else (2 if args.quick else 5)
    batch_rounds = 1 if (args.quick and args.reps is None) else reps
    min_rep_s = args.min_rep_s if args.min_rep_s is not None else (0.05 if args.quick else 0.2)
    default_out = args.out is None
    if args.out is None:
        out = (Path(tempfile.gettempdir()) / "zmp_analysis_bench_quick" / "results.json") if args.quick else DEFAULT_OUT
    else:
        out = args.out
    if args.md is not None:
        md = args.md
    else:
        md = DEFAULT_MD if (default_out and not args.quick) else out.with_suffix(".md")
    cfg = {"quick": args.quick, "reps": reps, "min_rep_s": min_rep_s, "batch_solver": args.batch_solver,
           "batch_copies": args.batch_copies, "trace": not args.no_trace}

    started = time.perf_counter()
    git_start = _git_info()
    stamps_start = _source_stamps()
    date = _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0).isoformat()
    load_before = os.getloadavg()
    print(f"load average before: {' '.join(f'{x:.2f}' for x in load_before)}; reps {reps}"
          + (" (quick)" if args.quick else ""), flush=True)

    stages: dict = {}
    versions: dict = {}
    with tempfile.TemporaryDirectory(prefix="zmp_bench_run_") as tmp:
        tmp = Path(tmp)
        single = [s for s in args.stage_list if not s.startswith("batch")]
        batch = [s for s in args.stage_list if s.startswith("batch")]
        for stage in single:
            t0 = time.perf_counter()
            print(f"{stage:13s} ...", end=" ", flush=True)
            run = run_child(stage, cfg, tmp, args.stage_timeout_s)
            versions.update(run.get("versions", {}))
            stages[stage] = aggregate(stage, [run])
            _progress_line(stages[stage], time.perf_counter() - t0)
        if batch:
            runs = {s: [] for s in batch}
            t0 = {s: 0.0 for s in batch}
            for r in range(batch_rounds):
                for stage in batch:
                    print(f"{stage:13s} round {r + 1}/{batch_rounds} ...", end=" ", flush=True)
                    t = time.perf_counter()
                    run = run_child(stage, {**cfg, "reps": 1, "rep_index": r}, tmp, args.stage_timeout_s)
                    t0[stage] += time.perf_counter() - t
                    versions.update(run.get("versions", {}))
                    runs[stage].append(run)
                    print(f"{run['repetitions'][0]['wall_s']:.2f} s" if "error" not in run else "FAILED", flush=True)
            for stage in batch:
                stages[stage] = aggregate(stage, runs[stage])
                _progress_line(stages[stage], t0[stage], prefix=f"{stage:13s}")

    ratio_summary = add_ratios(stages)
    load_after = os.getloadavg()
    git_end = _git_info()
    changed = _changed(stamps_start, _source_stamps())
    software = {"python": platform.python_version(), "implementation": platform.python_implementation()}
    for name in ("numpy", "scipy", "pandas", "matplotlib", "exudyn", "zmp_analysis"):
        software[name] = versions.get(name) or _dist_version(name)
    if versions.get("zmp_analysis_path"):
        software["zmp_analysis_path"] = versions["zmp_analysis_path"]
    command = "python benchmarks/run.py" + (" --quick" if args.quick else "") + (
        f" --reps {args.reps}" if args.reps is not None else "")
    results = {
        "schema_version": SCHEMA_VERSION,
        "command": command,
        "options": {"quick": args.quick, "reps": reps, "batch_rounds": batch_rounds, "min_rep_s": min_rep_s,
                    "batch_solver": args.batch_solver,
                    "batch_copies": args.batch_copies, "stages": args.stage_list, "trace": not args.no_trace},
        "date_utc": date,
        "elapsed_s": time.perf_counter() - started,
        "machine": machine_info(),
        "load_average_before": list(load_before),
        "load_average_after": list(load_after),
        "software": software,
        "git": git_start,
        "git_at_end": git_end,
        "source_files_changed_during_run": changed,
        "orchestrator_maxrss_bytes": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024,
        "stages": stages,
        "ratios": ratio_summary,
    }
    _write_atomic(out, json.dumps(results, indent=2) + "\n")
    write_markdown(results, md)
    print_table(results)
    print(f"\nwrote {out} and {md}")
    if default_out and not args.quick and not args.no_readme and update_readme(results, README):
        print(f"updated the results block of {README}")
    return 1 if any(e.get("status") != "ok" for e in stages.values()) else 0


def _progress_line(entry: dict, wall: float, prefix: str = ""):
    if prefix:
        print(prefix, end=" ", flush=True)
    if entry.get("status") == "failed":
        print(f"FAILED ({wall:.0f} s): {(entry.get('errors') or [''])[0][:200]}", flush=True)
        return
    is_report = entry.get("description", "").startswith("zmp_analysis.write_report")
    sps = None if is_report else entry.get("samples_per_s")
    print(f"median {_fmt_s(entry['median_s'])}" + (f", {sps:,.0f} samples/s" if sps else "")
          + f"  [{wall:.0f} s]", flush=True)


if __name__ == "__main__":
    sys.exit(main())
