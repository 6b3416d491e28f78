"""A simulated log records the robot it was simulated with, payload included.

Reference: the payload given on the command line (5 kg at (-0.15, 0, 0.95) m)
and the bundled robot's mass of 41.5 kg from its mass properties.
"""

from __future__ import annotations

import json

import pytest

from zmp_analysis.cli.app import main
from zmp_analysis.io import read_log


@pytest.mark.parametrize("payload", [False, True])
def test_simulated_log_records_the_payload(tmp_path, payload):
    out = tmp_path / "sim.csv"
    extra = ["--payload-kg", "5", "--payload-com-m", "-0.15", "0", "0.95"] if payload else []
    assert main(["simulate", "turning", "--duration-s", "1", "--out", str(out), *extra]) == 0
    meta = read_log(out).metadata
    if not payload:
        assert "payload" not in meta and float(meta["plant_mass_kg"]) == pytest.approx(41.5, abs=1e-9)
        return
    (part,) = json.loads(meta["payload"])
    assert part["mass_kg"] == 5.0 and part["com_m"] == [-0.15, 0.0, 0.95] and part["body"] == "upper"
    assert float(meta["plant_mass_kg"]) == pytest.approx(46.5, abs=1e-9)
