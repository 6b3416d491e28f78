"""Parquet logs: same columns, units, metadata and checks as CSV; convert round trips."""

import numpy as np
import pandas as pd
import pytest

pa = pytest.importorskip("pyarrow")
pq = pytest.importorskip("pyarrow.parquet")

from pathlib import Path

from zmp_analysis import AnalysisOptions, analyze
from zmp_analysis.cli.app import main
from zmp_analysis.errors import LogFormatError
from zmp_analysis.io import LogData, read_log, write_log
from zmp_analysis.io.datasets import log_path

DATA = Path(__file__).resolve().parent / "data"


def _same(a: LogData, b: LogData) -> None:
    # read_log equality: the same columns in order, bit-identical float64 samples, the same metadata in order
    assert list(a.samples.columns) == list(b.samples.columns)
    assert a.samples.equals(b.samples)
    assert list(a.metadata.items()) == list(b.metadata.items())


def test_convert_round_trips_csv_parquet_csv(tmp_path, capsys):
    source = log_path("turning_default")
    parquet, csv = tmp_path / "turn.parquet", tmp_path / "turn.csv"
    assert main(["convert", str(source), "--out", str(parquet)]) == 0
    assert main(["convert", str(parquet), "--out", str(csv)]) == 0
    original = read_log(source)
    _same(read_log(parquet), original)
    _same(read_log(csv), original)
    # the CSV written back is the bundled file's text, byte for byte (the bundled
    # log was written by write_log too)
    assert csv.read_bytes() == source.read_bytes()


def test_metadata_is_the_files_key_value_metadata(tmp_path):
    log = read_log(DATA / "valid_small.csv")
    path = write_log(log, tmp_path / "small.parquet")
    schema = pq.read_schema(path)
    assert {k.decode(): v.decode() for k, v in schema.metadata.items()} == log.metadata
    assert schema.names[0] == "time_s" and all(str(t) == "double" for t in schema.types)


def test_unit_variants_aliases_and_pandas_files(tmp_path, capsys):
    # A Parquet file written by pandas (its own "pandas" metadata is not the log's),
    # in degrees and milliseconds under other names: read as the CSV of the same
    # columns is (tests/data/valid_unit_variants.csv is read the same way).
    log = read_log(DATA / "valid_small.csv")
    s = log.samples
    frame = pd.DataFrame({"t_ms": s["time_s"] * 1000.0, "imu_roll_deg": np.degrees(s["roll_rad"]),
                          "wheel_left_rad_s": s["wheel_left_rad_s"], "wheel_right_rad_s": s["wheel_right_rad_s"],
                          "battery": 24.0})
    path = tmp_path / "recorded.parquet"
    frame.to_parquet(path)
    read = read_log(path, aliases={"t_ms": "time_ms", "imu_roll_deg": "roll_deg"})
    assert "battery" in capsys.readouterr().err  # dropped with a notice, as in a CSV
    assert list(read.samples.columns) == ["time_s", "roll_rad", "wheel_left_rad_s", "wheel_right_rad_s"]
    # ms -> s is one correctly rounded division, deg -> rad one multiplication: round-off only
    assert np.allclose(read.samples["time_s"], s["time_s"], rtol=0, atol=1e-15)
    assert np.allclose(read.samples["roll_rad"], s["roll_rad"], rtol=1e-15, atol=1e-18)
    assert read.metadata == {}
    assert read.source_columns["roll_rad"] == "imu_roll_deg"
    with pytest.raises(LogFormatError, match="column 'battery'.*unknown unit suffix"):
        read_log(path, aliases={"t_ms": "time_ms", "imu_roll_deg": "roll_deg"}, strict=True)


def test_parquet_analyses_as_its_csv(tmp_path):
    # The same samples: the same analysis, bit for bit.
    options = AnalysisOptions(solver="newton-euler", cutoff_hz=5.0)
    log = read_log(log_path("push_default"))
    path = write_log(log, tmp_path / "push.parquet")
    a, b = analyze(path, options=options), analyze(log_path("push_default"), options=options)
    assert a.timeseries.equals(b.timeseries)
    assert a.name == "push"


def _table(tmp_path, name, **columns) -> Path:
    path = tmp_path / name
    pq.write_table(pa.table(columns), path)
    return path


_GOOD = {"time_s": [0.01 * i for i in range(12)], "roll_rad": [0.0] * 12,
         "wheel_left_rad_s": [1.0] * 12, "wheel_right_rad_s": [1.0] * 12}


@pytest.mark.parametrize("name, change, pieces", [
    ("null_cell.parquet", {"roll_rad": pa.array([0.0] * 5 + [None] + [0.0] * 6, type=pa.float64())},
     ["index 5", "column 'roll_rad'", "null (missing) value"]),
    ("text_column.parquet", {"wheel_left_rad_s": pa.array(["1.0"] * 12)},
     ["column 'wheel_left_rad_s'", "not a column of numbers (Parquet type string)"]),
    ("nan_cell.parquet", {"roll_rad": [0.0] * 3 + [float("nan")] + [0.0] * 8},
     ["index 3", "column 'roll_rad'", "NaN or inf value nan"]),
    ("time_backwards.parquet", {"time_s": [0.0, 0.01, 0.02, 0.015] + [0.1 + 0.01 * i for i in range(8)]},
     ["index 3", "column 'time_s'", "time not strictly increasing"]),
    ("no_wheel_right.parquet", {"wheel_right_rad_s": None},
     ["missing required column(s) wheel_right_rad_s"]),
])
def test_bad_parquet_through_the_cli(tmp_path, capsys, name, change, pieces):
    # One line naming the file, row and column, exit 2, nothing written (as a bad CSV).
    columns = {k: v for k, v in {**_GOOD, **change}.items() if v is not None}
    path = _table(tmp_path, name, **columns)
    out = tmp_path / "out"
    code = main([str(path), "--solver", "newton-euler", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and len(err.splitlines()) == 1 and str(path) in err, err
    for piece in pieces:
        assert piece in err, (piece, err)
    assert not out.exists()
    converted = tmp_path / "converted.csv"
    assert main(["convert", str(path), "--out", str(converted)]) == 2
    assert not converted.exists()


def test_truncated_parquet_is_one_line(tmp_path, capsys):
    path = write_log(read_log(DATA / "valid_small.csv"), tmp_path / "cut.parquet")
    path.write_bytes(path.read_bytes()[:-40])
    assert main(["convert", str(path), "--out", str(tmp_path / "x.csv")]) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "not a Parquet file, or truncated or corrupt" in err, err
    assert not (tmp_path / "x.csv").exists()


def test_convert_refuses_an_unknown_output_suffix(tmp_path, capsys):
    assert main(["convert", str(DATA / "valid_small.csv"), "--out", str(tmp_path / "x.txt")]) == 2
    assert "give a file ending in .csv, .parquet or .pq" in capsys.readouterr().err
    assert not (tmp_path / "x.txt").exists()


def test_convert_refuses_a_directory_as_output(tmp_path, capsys):
    (tmp_path / "d.csv").mkdir()
    for out in (tmp_path / "d.csv", f"{tmp_path / 'new.csv'}/"):
        assert main(["convert", str(DATA / "valid_small.csv"), "--out", str(out)]) == 2
        assert "is a directory, not a log file" in capsys.readouterr().err
    assert not (tmp_path / "new.csv").exists()
