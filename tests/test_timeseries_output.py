"""The report's timeseries file: timeseries.csv (nine digits, as %.9g) and timeseries.parquet (exact).

References that do not come from the writer: Python's own ``"%.9g"`` (printf),
pandas' ``to_csv(float_format="%.9g")`` (the writer the file format was defined
by) and the in-memory frame of the analysis.
"""

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

from zmp_analysis.analysis.pipeline import analyze
from zmp_analysis.cli.app import main
from zmp_analysis.io.logfile import read_log
from zmp_analysis.reporting.report import report_files, write_report
from zmp_analysis.reporting.timeseries_file import round_9g, write_timeseries

ROOT = Path(__file__).resolve().parent.parent
LOG = ROOT / "logs" / "turning_default.csv"


def _printf_9g(x: np.ndarray) -> np.ndarray:
    with np.errstate(all="ignore"):
        return np.array([float("%.9g" % v) for v in x.tolist()])


def _same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    return bool(np.array_equal(a.view(np.uint64), b.view(np.uint64)) or
                np.all((a == b) & (np.signbit(a) == np.signbit(b)) | (np.isnan(a) & np.isnan(b))))


def test_round_9g_is_printf():
    # Exact equality with printf's %.9g on values chosen to be hard: exact
    # ties (12345678.25 -> ...8.2, ties to even), decimals with a 5 in the tenth
    # digit (near ties both sides), powers of ten and their neighbours (the digit
    # count), tiny values (10**k not exact: their own path, random and near ties
    # down to 1e-300), subnormals, huge values, signed
    # zeros, infinities and NaN. One wrong bit fails.
    rng = np.random.default_rng(7)
    n = 20000
    x = np.concatenate([
        rng.normal(size=n) * 10.0 ** rng.uniform(-300, 300, n),
        rng.normal(size=n) * 10.0 ** rng.uniform(-20, 10, n),
        rng.integers(-10**9, 10**9, n) / 10.0 ** rng.integers(0, 12, n),
        (rng.integers(0, 10**10, n) + 0.5) / 10.0 ** rng.integers(1, 15, n),
        (rng.integers(0, 10**9, n) + 0.5) * 10.0 ** rng.integers(-90, -14, n),
        (rng.integers(10**8, 10**9, n) + 0.5) * 10.0 ** rng.integers(-300, -14, n),
        rng.normal(size=n) * 10.0 ** rng.uniform(-300, -14, n),
        10.0 ** np.arange(-320, 309),
        np.nextafter(10.0 ** np.arange(-300, 300), 0.0),
        np.nextafter(10.0 ** np.arange(-300, 300), np.inf),
        [12345678.25, 12345678.75, 0.5, 1e8 - 0.5, 99999999.95, 999999999.5, 9.9999999995e-5, 5e-324,
         2.2250738585072014e-308, 1.7976931348623157e308, -0.0, 0.0, np.inf, -np.inf, np.nan],
    ])
    assert _same_bits(round_9g(x), _printf_9g(x))


class _Blocks:
    """A streamed analysis's interface: the timeseries in blocks of rows."""

    def __init__(self, frame, sizes):
        self.frame, self.sizes = frame, sizes

    def timeseries_blocks(self):
        start = 0
        for size in self.sizes:
            yield self.frame.iloc[start:start + size]
            start += size


@pytest.fixture(scope="module")
def analysis():
    return analyze(LOG, solver="newton-euler")


def test_csv_reads_back_as_the_percent_9g_file(analysis, tmp_path):
    # The contract: pandas.read_csv gives the same float64 values, bit for
    # bit, as the file pandas' to_csv(float_format="%.9g") writes (tolerance
    # zero: both files hold the same nine-digit decimals), and the frame in
    # memory to within the nine-digit rounding (half a unit in the ninth digit:
    # relative 5e-9). Header, bool cells, line endings and the row count are
    # those of today's file.
    ts = analysis.timeseries.reset_index(drop=True)
    new = write_timeseries(tmp_path / "timeseries.csv", analysis, "csv")
    old = tmp_path / "old.csv"
    ts.to_csv(old, index=False, float_format="%.9g", lineterminator="\n")
    a, b = pd.read_csv(old), pd.read_csv(new)
    pd.testing.assert_frame_equal(b, a, check_exact=True)
    floats = [c for c in ts.columns if ts[c].dtype.kind == "f"]
    for c in floats:
        assert _same_bits(b[c].to_numpy(), _printf_9g(ts[c].to_numpy())), c
        np.testing.assert_allclose(b[c], ts[c], rtol=5.000001e-9, atol=0, err_msg=c)
    raw, ref = new.read_bytes(), old.read_bytes()
    assert b"\r" not in raw and b'"' not in raw
    assert raw.split(b"\n", 1)[0] == ref.split(b"\n", 1)[0]
    assert raw.count(b"\n") == ref.count(b"\n") == len(ts) + 1
    column = list(ts.columns).index("lift_off")
    cells = {line.split(b",")[column] for line in raw.split(b"\n")[1:-1]}
    assert cells <= {b"True", b"False"} and cells


def test_csv_special_values_and_blocks(tmp_path):
    # NaN an empty cell, inf, -0, bools, integers; written in uneven blocks
    # (a streamed log) with one header: reads back as pandas' %.9g file of the
    # whole frame, every non-float cell as pandas writes it.
    rng = np.random.default_rng(3)
    n = 70001  # more than one of the writer's row batches
    ts = pd.DataFrame({
        "time_s": np.arange(n) * 1e-3,
        "zmp_y_m": rng.normal(0, 1e-2, n),
        "fz_left_N": rng.normal(200, 50, n) * 10.0 ** rng.integers(-40, 12, n),
        "lift_off": rng.random(n) < 0.3,
        "count": np.arange(n),
    })
    ts.loc[3, "zmp_y_m"] = np.nan
    ts.loc[4, "zmp_y_m"] = -0.0
    ts.loc[5, "fz_left_N"] = np.inf
    ts.loc[6, "fz_left_N"] = -np.inf
    ts.loc[40000:40010, "zmp_y_m"] = np.nan
    path = write_timeseries(tmp_path / "t.csv", _Blocks(ts, [1, 9999, 50000, 10001]), "csv")
    old = tmp_path / "old.csv"
    ts.to_csv(old, index=False, float_format="%.9g", lineterminator="\n")
    pd.testing.assert_frame_equal(pd.read_csv(path), pd.read_csv(old), check_exact=True)
    new_lines, old_lines = path.read_text().split("\n"), old.read_text().split("\n")
    assert len(new_lines) == len(old_lines)
    for i in (0, 4, 5, 6, 7, 40005):
        got, ref = new_lines[i].split(","), old_lines[i].split(",")
        assert [got[j] for j in (3, 4)] == [ref[j] for j in (3, 4)]  # bool, integer
        assert (got[1] == "") == (ref[1] == "")  # NaN empty in both
    assert np.signbit(pd.read_csv(path)["zmp_y_m"][4])


def test_parquet_is_the_frame_and_the_metadata(analysis, tmp_path):
    # Every float64 bit for bit, the bool column bool, the columns in order;
    # the key-value metadata carries the log's metadata lines and how it was
    # analysed.
    ts = analysis.timeseries.reset_index(drop=True)
    path = write_timeseries(tmp_path / "timeseries.parquet", analysis, "parquet")
    back = pd.read_parquet(path)
    pd.testing.assert_frame_equal(back, ts, check_exact=True)
    meta = {k.decode(): v.decode() for k, v in pq.read_schema(path).metadata.items()}
    assert meta["log"] == "turning_default" and meta["solver"] == "newton-euler" and meta["robot"] == "pr1"
    assert float(meta["cutoff_hz"]) == analysis.cutoff_hz and meta["cutoff_method"] == analysis.filter_check.method
    assert json.loads(meta["metadata"]) == {str(k): str(v) for k, v in read_log(LOG).metadata.items()}
    # Blocks of a streamed analysis: row groups of one file, the same frame.
    parts = write_timeseries(tmp_path / "blocks.parquet", type("A", (_Blocks,), {
        "log": analysis.log, "robot": analysis.robot, "options": analysis.options, "name": analysis.name,
        "filter_check": analysis.filter_check, "cutoff_hz": analysis.cutoff_hz})(ts, [5000, 1, 7000]), "parquet")
    pd.testing.assert_frame_equal(pd.read_parquet(parts), ts, check_exact=True)


@pytest.fixture(scope="module")
def short_log(tmp_path_factory):
    """The first 2 s of the bundled turning log (a report's cost is mostly its figures)."""
    lines = LOG.read_text().split("\n")
    header = next(i for i, x in enumerate(lines) if not x.startswith("#"))
    path = tmp_path_factory.mktemp("log") / "turn_2s.csv"
    path.write_text("\n".join(lines[:header + 2001]) + "\n")
    return path


def test_run_and_batch_write_the_chosen_file_and_name_it(short_log, tmp_path, capsys):
    # zmp-analyze and batch (through its worker) with --timeseries-format
    # parquet: the report holds timeseries.parquet instead of the csv, its
    # summary.json and page name that file, and both commands' files are the
    # same frame.
    code = main([str(short_log), "--solver", "newton-euler", "--timeseries-format", "parquet",
                 "--out", str(tmp_path / "run")])
    assert code == 0, capsys.readouterr().err
    code = main(["batch", str(short_log), "--solver", "newton-euler", "--timeseries-format", "parquet",
                 "--out", str(tmp_path / "batch")])
    assert code == 0, capsys.readouterr().err
    for d in (tmp_path / "run" / "turn_2s", tmp_path / "batch" / "turn_2s"):
        assert sorted(p.name for p in d.iterdir()) == sorted(report_files("parquet"))
        assert json.loads((d / "summary.json").read_text())["timeseries_file"] == "timeseries.parquet"
        assert 'href="timeseries.parquet"' in (d / "report.html").read_text(encoding="utf-8")
    pd.testing.assert_frame_equal(pd.read_parquet(tmp_path / "batch" / "turn_2s" / "timeseries.parquet"),
                                  pd.read_parquet(tmp_path / "run" / "turn_2s" / "timeseries.parquet"),
                                  check_exact=True)


def test_unknown_format_is_refused_before_writing(analysis, short_log, tmp_path, capsys):
    with pytest.raises(ValueError, match="timeseries format 'xml'"):
        write_report(analysis, analysis.events, tmp_path / "api", timeseries_format="xml")
    assert not (tmp_path / "api").exists()
    code = main([str(short_log), "--timeseries-format", "xml", "--out", str(tmp_path / "cli")])
    err = capsys.readouterr().err
    assert code == 2 and "--timeseries-format" in err and "Traceback" not in err
    assert not (tmp_path / "cli").exists()


def test_figure_failure_while_the_file_is_written_leaves_no_report(analysis, tmp_path, monkeypatch):
    # A held analysis's file is written on other threads while the figures
    # are drawn: a failing figure must still leave no report and no temporary
    # directory (the writer is waited for before the directory is removed).
    from zmp_analysis.reporting import figures

    def broken(*args, **kwargs):
        raise RuntimeError("figure failed (simulated)")

    monkeypatch.setattr(figures, "fig_zmp", broken)
    with pytest.raises(RuntimeError, match="simulated"):
        write_report(analysis, analysis.events, tmp_path)
    assert list(tmp_path.iterdir()) == []
