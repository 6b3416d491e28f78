"""Compute time of one step of the ZMP preview controller.

Usage::

    python benchmarks/bench_preview.py [--reps N] [--out PATH]

What a step does on the robot: the observer update, the preview sum over the
horizon (N + 1 = 301 gains at 200 Hz and 1.5 s) and the computed torque —
:meth:`zmp_analysis.controller.preview.PreviewController.step` with the
turning scenario's plan. Measured:

- ``step``: one call of ``step`` in this Python process (the loop of the
  simulation, the plan sliced out of a precomputed array), per call, over the
  whole 12 s turn (2400 steps), the median of ``--reps`` runs;
- ``step causal``: the same with ``preview_s = 0``;
- ``design``: the one-off design (Riccati solution and preview gains) and the
  feedback analysis (:func:`preview_design`);
- ``simulate``: the whole ``simulate("turning", controller="preview")`` run.

Writes ``benchmarks/RESULTS_preview.md`` (or ``--out``). Measurement only.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import subprocess
import time
from pathlib import Path

import numpy as np


def _git_commit() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                              cwd=Path(__file__).resolve().parent, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def _step_run(preview_s: float) -> tuple[float, int]:
    """Wall time per step [s] of one run over the turn, and the number of steps."""
    from zmp_analysis.controller.parameters import PlantParameters
    from zmp_analysis.controller.preview import PreviewController, PreviewParameters
    from zmp_analysis.controller.preview_loop import plan_disturbances
    from zmp_analysis.controller.scenarios import SimulationOptions, scenario_inputs

    plant = PlantParameters()
    params = PreviewParameters(preview_s=preview_s, yaw_coupling_kgm2=-2.708)
    ctrl = PreviewController(params, plant)
    opts = SimulationOptions()
    T, n = params.period_s, int(round(12.0 / params.period_s))
    n_prev = params.horizon_steps

    def plan(t):
        v, w, *_ = scenario_inputs("turning", opts, t)
        return v, w

    d_plant, zmp = plan_disturbances(plan, plant, params.yaw_coupling_kgm2, (np.arange(-1, n + n_prev + 1) + 0.5) * T)
    rng = np.random.default_rng(0)
    th = rng.normal(0.0, 1e-3, n)
    om = rng.normal(0.0, 1e-2, n)
    step = ctrl.step
    t0 = time.perf_counter()
    if n_prev == 0:
        for k in range(n):
            step(th[k], om[k])
    else:
        for k in range(n):
            step(th[k], om[k], zmp_plan=zmp[k + 1:k + n_prev + 2], d_prev_Nm=d_plant[k], d_next_Nm=d_plant[k + 1])
    return (time.perf_counter() - t0) / n, n


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=7)
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parent / "RESULTS_preview.md")
    args = ap.parse_args(argv)

    from zmp_analysis.controller.preview import PreviewParameters, preview_design, preview_gains
    from zmp_analysis.controller.parameters import PlantParameters
    from zmp_analysis.controller.simulation import SimulationOptions, simulate

    rows = []
    for label, ps in (("step (preview 1.5 s, 301 gains)", 1.5), ("step causal (preview 0 s)", 0.0)):
        _step_run(ps)  # warm-up
        times = [_step_run(ps)[0] for _ in range(args.reps)]
        rows.append((label, statistics.median(times), min(times), max(times), "per step"))
    plant = PlantParameters()
    for label, fn in (("design: Riccati + preview gains", lambda: preview_gains(PreviewParameters(), plant)),
                      ("design: feedback analysis (preview_design)", lambda: preview_design(PreviewParameters(),
                                                                                             plant)),
                      ("simulate turning 12 s at 1 kHz, controller preview",
                       lambda: simulate("turning", SimulationOptions(controller="preview")))):
        fn()
        times = []
        for _ in range(max(3, args.reps // 2)):
            t0 = time.perf_counter()
            fn()
            times.append(time.perf_counter() - t0)
        rows.append((label, statistics.median(times), min(times), max(times), "per call"))

    load = os.getloadavg()
    lines = [
        "# The preview controller's compute time",
        "",
        f"Measured by `python benchmarks/bench_preview.py` on {time.strftime('%Y-%m-%d', time.gmtime())}, "
        f"commit {_git_commit()}, Python {platform.python_version()}, {platform.machine()}, "
        f"{os.cpu_count()} cores shared (load {load[0]:.1f} {load[1]:.1f} {load[2]:.1f}), "
        f"median of {args.reps} runs (min, max beside it).",
        "",
        "| what | median | min | max | |",
        "|---|---|---|---|---|",
    ]
    for label, med, lo, hi, unit in rows:
        if unit == "per step":
            lines.append(f"| {label} | {med * 1e6:.1f} µs | {lo * 1e6:.1f} µs | {hi * 1e6:.1f} µs | {unit} |")
        else:
            lines.append(f"| {label} | {med * 1e3:.1f} ms | {lo * 1e3:.1f} ms | {hi * 1e3:.1f} ms | {unit} |")
    step_us = rows[0][1] * 1e6
    lines += [
        "",
        f"At 200 Hz a control period is 5 ms; the budget asked for is 1 ms per step. One step with the "
        f"full horizon took {step_us:.0f} µs here, in interpreted Python with numpy "
        f"({step_us / 1000.0 * 100:.1f} % of that budget): the preview is one dot product of 301 "
        "numbers, the rest a dozen scalar operations. The design (the Riccati equation and the gains) "
        "runs once, before the controller starts.",
        "",
    ]
    args.out.write_text("\n".join(lines), encoding="utf-8")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
