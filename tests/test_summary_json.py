"""summary.json numbers carry the digits their unit means, and no float noise.

The references are the rounding rules stated in docs/outputs.md (times to the
sample, lengths to 0.1 µm, angles to 0.1 µrad, forces and moments to 1 mN),
checked on the written file of a bundled log, not on the code's tables.
"""

from __future__ import annotations

import json
from decimal import Decimal
from pathlib import Path

import numpy as np
import pytest

from zmp_analysis.reporting.summary import rounded, time_decimals

LOG = Path(__file__).resolve().parents[1] / "logs" / "turning_default.csv"


def _decimals(x: float) -> int:
    exponent = Decimal(repr(x)).normalize().as_tuple().exponent
    return max(0, -exponent)


def _numbers(obj, key=""):
    """(key, value) of every float in a JSON tree; list items and unit-less
    children take their parent's key."""
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _numbers(v, k if any(c in k for c in "_") else key)
    elif isinstance(obj, list):
        for v in obj:
            yield from _numbers(v, key)
    elif isinstance(obj, float):
        yield key, obj


@pytest.fixture(scope="module")
def summary(tmp_path_factory):
    from zmp_analysis.cli.app import main

    out = tmp_path_factory.mktemp("rep")
    assert main([str(LOG), "--solver", "newton-euler", "--out", str(out)]) == 0
    return json.loads((out / "turning_default" / "summary.json").read_text())


def test_times_lengths_forces_have_their_digits(summary):
    limits = {"_s": 3, "_m": 7, "_rad": 7, "_N": 3, "_Nm": 3}
    seen = set()
    for key, value in _numbers(summary):
        for suffix in ("_m_s2", "_m_s3", "_m_s", "_rad_s"):
            if key.endswith(suffix):
                break
        else:
            for suffix, most in limits.items():
                if key.endswith(suffix):
                    seen.add(suffix)
                    assert _decimals(value) <= most, (key, value)
                    break
    assert seen == set(limits)
    # the float noise that motivated the rounding is gone
    starts = [w["start_s"] for w in summary["steady_windows"]]
    assert 4.951 in starts and 3.05 in [t["start_s"] for t in summary["transients"]]


def test_flag_values_follow_their_unit(summary):
    for flag in summary["flags"]:
        assert flag["unit"] == "m" and _decimals(flag["value"]) <= 7


@pytest.mark.parametrize(("rate_hz", "decimals"), [(1000, 3), (50, 2), (300, 3), (1, 0), (2000, 4)])
def test_time_decimals_resolve_the_sample(rate_hz, decimals):
    t = np.arange(101) / rate_hz
    assert time_decimals(t) == decimals
    # every grid time survives the rounding as a distinct value
    assert len(set(np.round(t, decimals))) == t.size


def test_rounding_rules_inherit_and_skip():
    data = {"zmp_y_m": {"min": 0.0123456789, "max": -0.0000000123}, "ratio": 0.123456789,
            "times_s": [1.0000000002, 2.4999999998], "fz_N": -0.00012, "rate_rad_s": 0.1234567891,
            "flag": {"value": 1.23456789, "unit": "N"}, "count": 3, "flagged": True}
    got = rounded(data, 3)
    assert got == {"zmp_y_m": {"min": 0.0123457, "max": 0.0}, "ratio": 0.123456789, "times_s": [1.0, 2.5],
                   "fz_N": 0.0, "rate_rad_s": 0.123457, "flag": {"value": 1.235, "unit": "N"}, "count": 3,
                   "flagged": True}
    # no negative zero after rounding
    assert repr(got["zmp_y_m"]["max"]) == "0.0" and repr(got["fz_N"]) == "0.0"
