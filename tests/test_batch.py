"""Batch runs: serial, process pool and dask.distributed (zmp_analysis.reporting.batch)."""

import csv
import html
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

from zmp_analysis.reporting.batch import SUMMARY_COLUMNS, expand_paths, run_batch
from zmp_analysis.errors import ZmpError
from zmp_analysis.io.logfile import LogData, read_log, write_log
from zmp_analysis.analysis.pipeline import AnalysisOptions
from zmp_analysis.controller.simulation import SimulationOptions, simulate

OPTIONS = AnalysisOptions(solver="newton-euler")
BROKEN_MESSAGE = "non-numeric cell 'abc'"


@pytest.fixture(scope="module")
def logs_dir(tmp_path_factory):
    """Two short simulated logs and one corrupted log."""
    d = tmp_path_factory.mktemp("logs")
    write_log(simulate("turning", SimulationOptions(duration_s=6.0, rate_hz=200.0)), d / "turn_a.csv")
    write_log(simulate("push", SimulationOptions(duration_s=4.0, rate_hz=200.0)), d / "push_b.csv")
    (d / "corrupt.csv").write_text(
        "time_s,roll_rad,wheel_left_rad_s,wheel_right_rad_s\n"
        + "".join(f"{0.01 * i},0,1,1\n" for i in range(20))
        + "0.2,abc,1,1\n"
    )
    return d


@pytest.fixture(scope="module")
def serial(logs_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("serial")
    return out, run_batch(logs_dir, out, OPTIONS, jobs=1, progress=False)


def _read(path):
    return path.read_bytes()


def test_batch_reports_good_logs_and_lists_failure(serial):
    out, result = serial
    assert (result.n_total, result.n_ok, result.n_failed) == (3, 2, 1)
    assert [o.name for o in result.outcomes] == ["corrupt", "push_b", "turn_a"]
    (bad,) = result.failed
    assert bad.name == "corrupt" and bad.error_type == "LogFormatError"
    assert BROKEN_MESSAGE in bad.error and "\n" not in bad.error
    for o in result.succeeded:
        assert (out / o.name / "report.html").is_file()
        assert (out / o.name / "summary.json").is_file()
    assert not (out / "corrupt").exists()
    assert "1 failed" in result.describe() and BROKEN_MESSAGE in result.describe()


def test_batch_index_links_and_failure(serial):
    out, result = serial
    page = (out / "index.html").read_text(encoding="utf-8")
    for o in result.succeeded:
        assert f'href="{o.name}/report.html"' in page
        assert (out / o.name / "report.html").exists()  # the relative link resolves
    assert 'href="summary.csv"' in page
    shown = html.unescape(page)
    assert result.failed[0].error in shown
    assert "http://" not in page and "https://" not in page


def test_batch_summary_csv(serial):
    out, result = serial
    with open(out / "summary.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == list(SUMMARY_COLUMNS)
    assert [r["log"] for r in rows] == sorted(r["log"] for r in rows)
    by = {r["log"]: r for r in rows}
    assert by["corrupt"]["status"] == "failed" and BROKEN_MESSAGE in by["corrupt"]["error"]
    assert by["turn_a"]["status"] == "ok" and by["turn_a"]["report"] == "turn_a/report.html"
    assert int(by["turn_a"]["samples"]) == 1201
    # The short turning run overshoots at its turn-in (its only transient).
    assert int(by["turn_a"]["flags_overshoot"]) >= 1


def test_batch_jobs2_gives_identical_summaries(logs_dir, serial, tmp_path):
    out1, r1 = serial
    r2 = run_batch(logs_dir, tmp_path, OPTIONS, jobs=2, progress=False)
    assert (r2.n_ok, r2.n_failed) == (2, 1)
    assert _read(tmp_path / "summary.csv") == _read(out1 / "summary.csv")
    for o in r1.succeeded:
        assert _read(tmp_path / o.name / "summary.json") == _read(out1 / o.name / "summary.json")


def test_batch_dask_local_cluster_gives_identical_summaries(logs_dir, serial, tmp_path):
    distributed = pytest.importorskip("distributed")
    out1, _ = serial
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None
    ) as cluster:
        r = run_batch(logs_dir, tmp_path, OPTIONS, scheduler=cluster.scheduler_address, progress=False)
    assert (r.n_ok, r.n_failed) == (2, 1)
    assert _read(tmp_path / "summary.csv") == _read(out1 / "summary.csv")


def test_missing_distributed_is_a_clear_error(logs_dir, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import raises ImportError
    with pytest.raises(ZmpError, match=r"zmp_analysis\[distributed\]"):
        run_batch(logs_dir, tmp_path, OPTIONS, scheduler="tcp://127.0.0.1:1", progress=False)


def test_expand_paths(logs_dir, tmp_path):
    files = expand_paths(logs_dir)
    assert [p.name for p in files] == ["corrupt.csv", "push_b.csv", "turn_a.csv"]
    assert [p.name for p in expand_paths(str(logs_dir / "t*.csv"))] == ["turn_a.csv"]
    # A file named twice (directly and through the directory) is analysed once.
    assert len(expand_paths([logs_dir / "turn_a.csv", logs_dir])) == 3
    with pytest.raises(FileNotFoundError, match="no such file"):
        expand_paths(tmp_path / "missing.csv")
    with pytest.raises(FileNotFoundError, match="matches no file"):
        expand_paths(str(tmp_path / "*.csv"))
    with pytest.raises(FileNotFoundError, match=r"no \*\.csv"):
        expand_paths(tmp_path)


def test_same_stem_in_two_directories_gets_two_reports(logs_dir, tmp_path):
    other = tmp_path / "other"
    other.mkdir()
    (other / "turn_a.csv").write_bytes((logs_dir / "turn_a.csv").read_bytes())
    result = run_batch([logs_dir / "turn_a.csv", other / "turn_a.csv"], tmp_path / "out", OPTIONS, progress=False)
    assert [o.name for o in result.outcomes] == ["turn_a", "turn_a-2"]
    assert all((tmp_path / "out" / o.name / "report.html").is_file() for o in result.outcomes)


def test_bad_jobs(logs_dir, tmp_path):
    with pytest.raises(ValueError, match="jobs"):
        run_batch(logs_dir, tmp_path, OPTIONS, jobs=0)


@pytest.mark.slow
def test_batch_dask_worker_processes(logs_dir, serial, tmp_path):
    # Two worker processes: tasks and results cross process boundaries (pickled).
    distributed = pytest.importorskip("distributed")
    out1, _ = serial
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        r = run_batch(logs_dir, tmp_path, OPTIONS, scheduler=cluster, progress=False)
    assert (r.n_ok, r.n_failed) == (2, 1)
    assert _read(tmp_path / "summary.csv") == _read(out1 / "summary.csv")


def test_report_names_keep_distinct_logs_apart():
    # Fails if two stems that sanitising maps to one name ("café" and "cafè"
    # both became "caf_") or that differ only in case, or a stem equal to a
    # batch output ("summary.csv.csv" -> "summary.csv"), share a directory.
    # Reference: the rule as documented in report_names (stem, else the safe
    # stem plus 8 hex digits of its SHA-1, then -2, -3, ...).
    import hashlib

    from zmp_analysis.reporting.batch import report_names

    names = report_names(["a/run.csv", "b/run.csv", "café.csv", "cafè.csv", "Run.csv", "summary.csv.csv"])
    assert names[:2] == ["run", "run-2"]
    assert names[2] == "caf_-" + hashlib.sha1("café".encode()).hexdigest()[:8]
    assert names[3] == "caf_-" + hashlib.sha1("cafè".encode()).hexdigest()[:8]
    assert names[4] == "Run-3" and names[5] == "summary.csv-2"  # "run-2" is taken whatever the case
    assert len({n.casefold() for n in names}) == len(names)


def test_same_stem_in_one_single_run_gives_two_reports(logs_dir, tmp_path, capsys):
    # Fails if `zmp-analyze a/turn_a.csv b/turn_a.csv --out X` writes both
    # reports to X/turn_a (the second replacing the first, exit 0 regardless).
    from zmp_analysis.cli.app import main

    other = tmp_path / "other"
    other.mkdir()
    (other / "turn_a.csv").write_bytes((logs_dir / "turn_a.csv").read_bytes())
    out = tmp_path / "out"
    assert main([str(logs_dir / "turn_a.csv"), str(other / "turn_a.csv"), "--solver", "newton-euler",
                 "--out", str(out)]) == 0
    lines = capsys.readouterr().out
    assert str(out / "turn_a" / "report.html") in lines and str(out / "turn_a-2" / "report.html") in lines
    assert sorted(p.name for p in out.iterdir()) == ["turn_a", "turn_a-2"]
    assert all((out / n / "report.html").is_file() for n in ("turn_a", "turn_a-2"))


def test_batch_does_not_read_its_own_outputs(logs_dir, tmp_path):
    # Fails if `batch DIR --out DIR` run a second time takes its own
    # summary.csv (or, under a recursive pattern, a report's timeseries.csv)
    # for a log. Only file listings: the exclusion is decided from the paths.
    d = tmp_path / "d"
    d.mkdir()
    (d / "turn_a.csv").write_bytes((logs_dir / "turn_a.csv").read_bytes())
    (d / "summary.csv").write_text("log,status\n")
    (d / "turn_a").mkdir()
    (d / "turn_a" / "report.html").write_text("<!DOCTYPE html>")
    (d / "turn_a" / "timeseries.csv").write_text("time_s\n")
    assert [p.name for p in expand_paths(d, exclude_dir=d)] == ["turn_a.csv"]
    assert [p.name for p in expand_paths(str(d / "**" / "*.csv"), exclude_dir=d)] == ["turn_a.csv"]
    # Without an output directory (or named explicitly) it is still a file to read.
    assert "summary.csv" in [p.name for p in expand_paths(d)]
    assert [p.name for p in expand_paths(d / "summary.csv", exclude_dir=d)] == ["summary.csv"]


def test_out_that_is_a_file_is_one_clear_line(logs_dir, tmp_path, capsys):
    # Fails if --out naming an existing file gives the bare "File exists" of
    # mkdir, a traceback, or an exit status other than 2, in either command.
    from zmp_analysis.cli.app import main

    target = tmp_path / "taken"
    target.write_text("not a directory")
    for argv in ([str(logs_dir / "turn_a.csv")], ["batch", str(logs_dir)]):
        assert main([*argv, "--solver", "newton-euler", "--out", str(target)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert err == [f"zmp-analyze: --out {target} exists and is not a directory"], err
    with pytest.raises(ZmpError, match="is not a directory"):
        run_batch(logs_dir, target, OPTIONS, progress=False)
    assert target.read_text() == "not a directory"


@pytest.mark.slow
def test_dask_without_workers_gives_up_after_the_timeout(logs_dir, tmp_path):
    # Fails if a batch on a scheduler with no worker waits forever (it used
    # to), gives up much later than --scheduler-timeout, or leaves an output
    # directory behind although no log was started.
    distributed = pytest.importorskip("distributed")
    out = tmp_path / "out"
    with distributed.LocalCluster(n_workers=0, processes=False, dashboard_address=None) as cluster:
        start = time.monotonic()
        with pytest.raises(ZmpError, match=r"no dask worker joined .* within 2 s"):
            run_batch(logs_dir, out, OPTIONS, scheduler=cluster.scheduler_address, scheduler_timeout_s=2.0,
                      progress=False)
        waited = time.monotonic() - start
    print(f"no worker: gave up after {waited:.1f} s")
    assert 2.0 <= waited < 10.0, waited  # the timeout, plus connecting and closing the client
    assert not out.exists()


@pytest.mark.slow
def test_unreachable_scheduler_is_reported_within_seconds(logs_dir, tmp_path):
    # Fails if a scheduler address nobody listens on is reported only after
    # dask's 30 s default connect timeout, as more than one line, not with
    # exit 2, or leaves the --out folder behind. Port 9 (discard) on the
    # loopback has no listener on a test machine.
    out = tmp_path / "out"
    cli = Path(sys.executable).with_name("zmp-analyze")
    cmd = [str(cli)] if cli.is_file() else [sys.executable, "-m", "zmp_analysis.cli"]
    start = time.monotonic()
    proc = subprocess.run([*cmd, "batch", str(logs_dir), "--scheduler", "tcp://127.0.0.1:9", "--out", str(out)],
                          capture_output=True, text=True, timeout=120)
    took = time.monotonic() - start
    print(f"unreachable scheduler: exit after {took:.1f} s (imports included)")
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "cannot reach the dask scheduler tcp://127.0.0.1:9" in lines[0], proc.stderr
    assert not out.exists()


@pytest.mark.slow
def test_dask_batch_that_loses_every_worker_ends(tmp_path):
    # Fails if a dask batch whose cluster loses all its workers mid-run waits
    # forever (it used to) instead of giving up --scheduler-timeout later.
    import threading

    distributed = pytest.importorskip("distributed")
    d = tmp_path / "logs"
    d.mkdir()
    traj = simulate("push", SimulationOptions(duration_s=3.0, rate_hz=100.0))
    for k in range(8):
        write_log(traj, d / f"log{k}.csv")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as cluster:
        threading.Timer(2.0, cluster.scale, args=(0,)).start()
        start = time.monotonic()
        with pytest.raises(ZmpError, match=r"no worker for 2 s .* not analysed"):
            run_batch(d, tmp_path / "out", OPTIONS, scheduler=cluster.scheduler_address, scheduler_timeout_s=2.0,
                      progress=False)
        took = time.monotonic() - start
    print(f"all workers lost: gave up after {took:.1f} s")
    assert took < 60.0


def test_batch_loads_the_robot_once_and_refuses_a_bad_one_up_front(tmp_path, monkeypatch, capsys):
    # The robot is the same for every log: a serial batch of two logs loads it
    # once (fails if each log reloads it), and a bad --robot fails the batch once,
    # before anything is written, with one line and exit 2.
    import zmp_analysis.reporting.workers as workers
    from zmp_analysis.cli.app import main

    src = Path(__file__).resolve().parents[1] / "logs" / "push_default.csv"
    logs = tmp_path / "logs"
    logs.mkdir()
    frame = read_log(src).samples.iloc[:300]
    for k in range(2):
        write_log(LogData.from_frame(frame), logs / f"run{k}.csv")
    calls = []
    original = workers.load_robot

    def counting(path=None):
        calls.append(path)
        return original(path)

    monkeypatch.setattr(workers, "load_robot", counting)
    workers._robot_cached.cache_clear()
    result = run_batch(logs, tmp_path / "out", options=AnalysisOptions(solver="newton-euler"), progress=False)
    assert result.n_ok == 2 and len(calls) == 1
    bad = Path(__file__).resolve().parent / "data" / "bad_robots" / "bad_mass_typo.toml"
    code = main(["batch", str(logs), "--robot", str(bad), "--solver", "newton-euler", "--out", str(tmp_path / "bad")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "mass_kq" in err[0]
    assert not (tmp_path / "bad").exists()


def test_batch_index_escapes_log_text():
    # The index is rendered from a template with autoescape: a failed log's
    # error text and its path are shown as text, never as markup or a link.
    # Reference: the text itself (after unescaping) and the absence of the raw markup.
    from zmp_analysis.analysis.pipeline import AnalysisOptions
    from zmp_analysis.reporting.batch import BatchResult, LogOutcome, _index_html

    hostile = '<script>alert(1)</script> see http://example.org/?a=1&b="2"'
    bad = LogOutcome(name="x<y", path="logs/<b>.csv", ok=False, error=hostile, error_type="LogFormatError")
    page = _index_html(BatchResult(out_dir=Path("."), outcomes=[bad]), AnalysisOptions())
    assert "<script>" not in page and "http://" not in page and "<b>" not in page
    shown = html.unescape(page)
    assert f"<td>{bad.name}</td><td>failed</td><td colspan=\"7\">{hostile}</td><td>{bad.path}</td>" in shown


def test_batch_pages_share_one_stylesheet(serial):
    # One stylesheet for every page: the index's <style> block is the reports'.
    out, result = serial
    style = re.compile(r"<style>(.*?)</style>", re.S)
    index = style.search((out / "index.html").read_text(encoding="utf-8")).group(1)
    report = style.search((out / result.succeeded[0].name / "report.html").read_text(encoding="utf-8")).group(1)
    assert index == report and ".kind-roll_residual{" in index
