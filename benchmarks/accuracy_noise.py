"""ZMP error caused by sensor noise, against the noise-free replay, per low-pass cutoff.

The bundled turning log (default controller, no noise) is replayed unfiltered as the
reference. The same scenario is simulated with the simulation's sensor noise
(``noise = 1``: 1e-4 rad on the roll angle, 2e-2 rad/s on each wheel speed; seeds
0..4) and replayed with each cutoff. Also reported: the error the filter alone causes
on the noise-free log (signal distortion). Newton–Euler path (it agrees with the
exudyn replay to micrometres, so the figures hold for both).

Run: ``python benchmarks/accuracy_noise.py`` (writes benchmarks/RESULTS_noise.md).
"""

from pathlib import Path

import numpy as np

import zmp_analysis as za
from zmp_analysis.controller.simulation import SimulationOptions, simulate

CUTOFFS_HZ = (3.0, 4.0, 5.0, 6.0, 8.0, 10.0)
SEEDS = range(5)


def main() -> None:
    here = Path(__file__).resolve().parent
    robot = za.load_robot()
    clean = za.read_log(here.parent / "logs" / "turning_default.csv")
    ref = za.analyze(clean, robot=robot, options=za.AnalysisOptions(solver="newton-euler", cutoff_hz=None))
    ref_y = ref.timeseries["zmp_y_m"].to_numpy()
    noisy = [simulate("turning", SimulationOptions(noise=1.0, seed=s), robot) for s in SEEDS]
    lines = [
        "# ZMP error from sensor noise (turning log, default controller)",
        "",
        f"Reference: noise-free log replayed unfiltered; peak |zmp_y| {np.abs(ref_y).max() * 1e3:.2f} mm.",
        "Noise: simulation noise scale 1 (roll 1e-4 rad, wheel speeds 2e-2 rad/s, white, 1 kHz); seeds 0-4.",
        "",
        "| cutoff [Hz] | max abs dzmp_y, noisy [mm] (median of seeds) | rms dzmp_y, noisy [mm] | max abs dzmp_y, filter only [mm] |",
        "|---|---|---|---|",
    ]
    for cutoff in CUTOFFS_HZ:
        opts = za.AnalysisOptions(solver="newton-euler", cutoff_hz=cutoff)
        maxs, rmss = [], []
        for log in noisy:
            d = za.analyze(log, robot=robot, options=opts).timeseries["zmp_y_m"].to_numpy() - ref_y
            maxs.append(np.abs(d).max())
            rmss.append(np.sqrt(np.mean(d**2)))
        only = np.abs(za.analyze(clean, robot=robot, options=opts).timeseries["zmp_y_m"].to_numpy() - ref_y).max()
        lines.append(f"| {cutoff:g} | {np.median(maxs) * 1e3:.3f} | {np.median(rmss) * 1e3:.3f} | {only * 1e3:.3f} |")
    text = "\n".join(lines) + "\n"
    (here / "RESULTS_noise.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
