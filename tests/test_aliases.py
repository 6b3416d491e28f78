"""A log with its own column names and units, read through an alias file from the CLI.

The log is made here from the bundled turning log (3 s of its turn, where the ZMP
moves) by the units' definitions, not by the reader's table: time in ms (×1000),
roll in degrees (×180/π), wheel rates in rpm (×60/2π), plus a battery voltage
column the analysis does not use. Analysed with the alias file it must give the
ZMP of the same samples written with the canonical names; with seconds in its
``t_ms`` column it must be refused, through the CLI and through
``analyze(read_log(...))`` alike, with one message.
"""

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from zmp_analysis.analysis.pipeline import AnalysisOptions, analyze
from zmp_analysis.cli.app import main
from zmp_analysis.errors import LogFormatError
from zmp_analysis.io import LogData, read_log, write_log

ROOT = Path(__file__).resolve().parent.parent
TURNING = ROOT / "logs" / "turning_default.csv"
CANONICAL = ["time_s", "roll_rad", "wheel_left_rad_s", "wheel_right_rad_s"]
ALIASES = """[aliases]
t_ms = "time_ms"
imu_roll_deg = "roll_deg"
wl_rpm = "wheel_left_rpm"
wr_rpm = "wheel_right_rpm"
"""
CLI_ARGS = ["--solver", "newton-euler", "--cutoff-hz", "5"]


def _window() -> pd.DataFrame:
    samples = read_log(TURNING).samples
    return samples.loc[(samples["time_s"] >= 3.0) & (samples["time_s"] <= 6.0), CANONICAL]


def _own_csv(path: Path, window: pd.DataFrame, time_factor: float) -> Path:
    own = pd.DataFrame({
        "t_ms": window["time_s"] * time_factor,
        "imu_roll_deg": window["roll_rad"] * 180.0 / math.pi,
        "wl_rpm": window["wheel_left_rad_s"] * 60.0 / (2.0 * math.pi),
        "wr_rpm": window["wheel_right_rad_s"] * 60.0 / (2.0 * math.pi),
        "battery_V": 24.0,
    })
    lines = [",".join(own.columns)] + [",".join(map(repr, map(float, row)))
                                       for row in own.itertuples(index=False)]
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture
def no_figures(monkeypatch):
    """Reports without their figures: drawing them is most of a run's time and
    does not touch the timeseries compared here."""
    from zmp_analysis.reporting import figures

    for name in ("fig_zmp", "fig_forces", "fig_roll", "fig_support", "fig_margin", "fig_spectrum"):
        monkeypatch.setattr(figures, name, lambda *args, **kwargs: b"")


@pytest.fixture
def files(tmp_path):
    window = _window()
    canonical = write_log(LogData(window.reset_index(drop=True), {}), tmp_path / "canonical.csv")
    aliases = tmp_path / "a.toml"
    aliases.write_text(ALIASES)
    return {
        "canonical": canonical,
        "own": _own_csv(tmp_path / "own.csv", window, 1000.0),
        "seconds": _own_csv(tmp_path / "own_seconds.csv", window, 1.0),
        "aliases": aliases,
        "out": tmp_path / "out",
    }


def test_own_names_and_units_give_the_canonical_zmp_from_the_cli(files, capsys, no_figures):
    # Fails if the alias file, the rpm or degree conversions or the kept battery
    # column change what is analysed. Tolerance 1e-9 m: timeseries.csv holds 9
    # significant digits (a step of 1e-10 m at the 18 mm this window reaches), and
    # the unit round trips differ from the canonical values by a few ulp.
    out = files["out"]
    assert main([str(files["own"]), "--aliases", str(files["aliases"]), *CLI_ARGS, "--out", str(out)]) == 0
    assert main([str(files["canonical"]), *CLI_ARGS, "--out", str(out)]) == 0
    assert capsys.readouterr().err == ""  # every column is known: no notice
    own = pd.read_csv(out / "own" / "timeseries.csv")
    canonical = pd.read_csv(out / "canonical" / "timeseries.csv")
    assert len(own) == len(canonical) == 3001
    assert canonical["zmp_y_m"].abs().max() > 0.01  # the window holds the turn's ZMP excursion
    assert np.abs(own["zmp_y_m"] - canonical["zmp_y_m"]).max() <= 1e-9


def test_seconds_in_t_ms_are_refused_by_the_cli_and_the_api_alike(files, capsys):
    # Fails if the CLI does not exit 2 with one line, or if the LogData route
    # (read_log with aliases, then analyze) accepts the log the path route
    # refuses, or words the refusal otherwise.
    seconds, aliases = files["seconds"], files["aliases"]
    code = main([str(seconds), "--aliases", str(aliases), *CLI_ARGS, "--out", str(files["out"])])
    lines = capsys.readouterr().err.splitlines()
    assert code == 2 and len(lines) == 1, lines
    assert "column 't_ms'" in lines[0] and "median time step 1e-06 s" in lines[0]
    options = AnalysisOptions(solver="newton-euler", cutoff_hz=5.0)
    with pytest.raises(LogFormatError) as by_path:
        analyze(seconds, aliases=aliases, options=options)
    log = read_log(seconds, aliases=aliases)  # a plain read applies no limits
    with pytest.raises(LogFormatError) as by_data:
        analyze(log, options=options)
    assert str(by_data.value) == str(by_path.value)
    assert lines[0] == f"zmp-analyze: {by_path.value}"
    assert not files["out"].exists()


def test_unknown_columns_are_dropped_with_one_notice_or_refused_when_strict(files, capsys):
    # Fails if a column of no known unit suffix stops a read (or is kept), if the
    # notice is not one line naming every dropped column and the absent alias, or
    # if --strict / strict=True does not refuse them in one line.
    text = files["canonical"].read_text().splitlines()
    text[0] += ",motor_temp_degC,status"
    text[1:] = [line + ",40,1" for line in text[1:]]
    path = files["out"].parent / "extra.csv"
    path.write_text("\n".join(text) + "\n")
    log = read_log(path, aliases={"gyro_deg_s": "roll_rate_deg_s"})
    assert list(log.samples.columns) == CANONICAL
    notice = capsys.readouterr().err.splitlines()
    assert len(notice) == 1 and "notice" in notice[0], notice
    assert "columns 'motor_temp_degC', 'status': dropped" in notice[0]
    assert "alias 'gyro_deg_s' matches no column" in notice[0]
    with pytest.raises(LogFormatError) as info:
        read_log(path, aliases={"gyro_deg_s": "roll_rate_deg_s"}, strict=True)
    message = str(info.value)
    assert "columns 'motor_temp_degC', 'status': unknown unit suffix" in message
    assert "alias 'gyro_deg_s' matches no column" in message and "\n" not in message
    code = main([str(path), *CLI_ARGS, "--strict", "--out", str(files["out"])])
    lines = capsys.readouterr().err.splitlines()
    assert code == 2 and len(lines) == 1 and "unknown unit suffix" in lines[0]


def test_batch_reads_every_log_through_the_alias_file(files, capsys, no_figures):
    # Fails if `batch --aliases` does not reach the logs' reader (the log then has
    # no time_s and fails) or if --strict does not: the absent alias is refused.
    out = files["out"]
    args = ["batch", str(files["own"]), *CLI_ARGS, "--out", str(out)]
    assert main(args) == 1  # without aliases: no required column in the file
    assert "missing required column(s) time_s" in capsys.readouterr().out
    assert main([*args, "--aliases", str(files["aliases"])]) == 0
    zmp = pd.read_csv(out / "own" / "timeseries.csv")["zmp_y_m"]
    assert zmp.abs().max() > 0.01
    files["aliases"].write_text(ALIASES + 'gyro_deg_s = "roll_rate_deg_s"\n')
    assert main([*args, "--aliases", str(files["aliases"]), "--strict"]) == 1
    assert "alias 'gyro_deg_s' matches no column" in capsys.readouterr().out
