"""Faults: failing logs, dying workers, killed runs, and reruns.

Workers are killed through real mechanisms only: ``batch.process_log``
monkeypatched in this process and inherited by 'fork' workers, or a
``sitecustomize`` module on PYTHONPATH of a real ``zmp-analyze`` run. Runs
are killed with SIGKILL, from outside (the whole process group) or by the
process itself at a chosen file-system call.

The sweeps that kill a real report write at every step and the runs of the
real command that are killed are marked ``slow``; the default run keeps a
quick case of each behaviour (a worker killed by SIGKILL, a directory swap and
a file write killed at every step, leftovers of a dead writer).
"""

import csv
import html
import json
import multiprocessing
import os
import shutil
import signal
import socket
import subprocess
import sys
import textwrap
import time
import traceback
from pathlib import Path

import pandas as pd
import pytest
from PIL import Image

from zmp_analysis.io import files as _files
from zmp_analysis.reporting import batch, figures, report
from zmp_analysis.io.files import TEMP_PATTERN, atomic_dir, clean_stale, write_atomic
from zmp_analysis.reporting.batch import run_batch
from zmp_analysis.cli.app import main
from zmp_analysis.analysis.events import find_events
from zmp_analysis.io.logfile import write_log
from zmp_analysis.analysis.pipeline import AnalysisOptions, analyze
from zmp_analysis.reporting.report import REPORT_FILES, write_report
from zmp_analysis.controller.simulation import SimulationOptions, simulate
from cli_command import cli_command

pytestmark = pytest.mark.skipif(sys.platform != "linux", reason="POSIX signals, fork and flock")

ROOT = Path(__file__).resolve().parent.parent
OPTIONS = AnalysisOptions(solver="newton-euler")
FORK = multiprocessing.get_context("fork")
GOOD = ("a_turn", "b_push", "c_turn", "d_push")
CORRUPT_MESSAGE = "non-numeric cell 'abc'"


@pytest.fixture(scope="module")
def logs_dir(tmp_path_factory):
    """Four short good logs (the turning ones with overshoot flags at their turn-in)."""
    d = tmp_path_factory.mktemp("fault_logs")
    turning = simulate("turning", SimulationOptions(duration_s=6.0, rate_hz=100.0))
    push = simulate("push", SimulationOptions(duration_s=3.0, rate_hz=100.0))
    for name in GOOD:
        write_log(turning if "turn" in name else push, d / f"{name}.csv")
    return d


def _add_corrupt_logs(d: Path) -> Path:
    (d / "corrupt.csv").write_text(
        "time_s,roll_rad,wheel_left_rad_s,wheel_right_rad_s\n"
        + "".join(f"{0.01 * i},0,1,1\n" for i in range(20))
        + "0.2,abc,1,1\n"
    )
    (d / "binary.csv").write_bytes(bytes(range(256)) * 4)
    return d


@pytest.fixture()
def mixed_dir(logs_dir, tmp_path):
    """The good logs plus two corrupted ones."""
    d = tmp_path / "mixed"
    shutil.copytree(logs_dir, d)
    return _add_corrupt_logs(d)


# --- checking an output directory ------------------------------------------


def _tree(d: Path) -> dict:
    return {p.name: p.read_bytes() for p in sorted(d.iterdir())}


def _check_complete_report(d: Path) -> None:
    """Every file of a report is present and parses."""
    assert sorted(p.name for p in d.iterdir()) == sorted(REPORT_FILES), d
    page = (d / "report.html").read_text(encoding="utf-8")
    assert page.startswith("<!DOCTYPE html>") and page.rstrip().endswith("</html>"), d
    s = json.loads((d / "summary.json").read_text(encoding="utf-8"))
    ts = pd.read_csv(d / "timeseries.csv")
    assert len(ts) == s["samples"] and {"time_s", "zmp_y_m", "margin_m"} <= set(ts.columns), d
    for name in REPORT_FILES:
        if name.endswith(".png"):
            with Image.open(d / name) as im:
                im.load()


def _check_out(out: Path, old: dict, new: dict) -> dict:
    """After a kill: every visible entry is a byte-exact copy of the old or
    of the new version, and everything else is under a temporary name.
    ``old``/``new`` map entry names to their ``_tree`` (directories) or bytes,
    and come from complete runs whose reports passed ``_check_complete_report``."""
    state = {}
    for p in sorted(out.iterdir()):
        if p.name.startswith("."):
            assert TEMP_PATTERN.match(p.name), f"leftover that is not clearly temporary: {p.name}"
            continue
        assert p.name in new, f"unexpected entry {p.name}"
        if p.is_dir():
            assert sorted(f.name for f in p.iterdir()) == sorted(REPORT_FILES), p
            content = _tree(p)
        else:
            content = p.read_bytes()
        if content == new[p.name]:
            state[p.name] = "new"
        elif p.name in old and content == old[p.name]:
            state[p.name] = "old"
        else:
            raise AssertionError(f"{p.name} is neither the old nor the new version")
    for name in old:
        assert name in state, f"{name} vanished"
    return state


def _snapshot(out: Path) -> dict:
    """The visible entries of a complete run, each report checked complete."""
    assert _hidden(out) == []
    snap = {}
    for p in out.iterdir():
        if p.is_dir():
            _check_complete_report(p)
            snap[p.name] = _tree(p)
        else:
            snap[p.name] = p.read_bytes()
    return snap


def _hidden(out: Path) -> list[str]:
    return sorted(p.name for p in out.iterdir() if p.name.startswith("."))


# --- 1. failing logs and dying workers ---------------------------------------


def test_corrupt_logs_among_good_ones(logs_dir, tmp_path, capsys):
    # Fails if one bad log stops the batch, if a failure is missing from
    # index.html/summary.csv or lacks its message, or if the exit code is not 1.
    d = tmp_path / "logs"
    d.mkdir()
    good = ("a_turn", "b_push")
    for name in good:
        shutil.copy(logs_dir / f"{name}.csv", d)
    _add_corrupt_logs(d)
    out = tmp_path / "out"
    code = main(["batch", str(d), "--out", str(out), "--solver", "newton-euler"])
    stdout = capsys.readouterr().out
    assert code == 1
    assert "4 log(s): 2 ok, 2 failed" in stdout
    for name in good:
        _check_complete_report(out / name)
    with open(out / "summary.csv", newline="") as fh:
        rows = {r["log"]: r for r in csv.DictReader(fh)}
    assert {n: r["status"] for n, r in rows.items()} == {**{n: "ok" for n in good}, "binary": "failed", "corrupt": "failed"}
    assert CORRUPT_MESSAGE in rows["corrupt"]["error"]
    assert "binary.csv" in rows["binary"]["error"]
    page = html.unescape((out / "index.html").read_text(encoding="utf-8"))
    for name in ("corrupt", "binary"):
        assert rows[name]["error"] in page
    assert not (out / "corrupt").exists() and not (out / "binary").exists()
    assert _hidden(out) == []


def _dying_process_log(victims: dict):
    real = batch.process_log

    def process_log(path, *args, **kwargs):
        how = victims.get(Path(path).stem)
        if how == "exit":
            os._exit(3)
        if how == "kill":
            os.kill(os.getpid(), signal.SIGKILL)
        return real(path, *args, **kwargs)

    return process_log


@pytest.mark.slow
def test_dying_workers_do_not_take_the_batch_down(mixed_dir, tmp_path, monkeypatch):
    # Fails if the death of a pool worker loses the other logs (a broken
    # ProcessPoolExecutor fails every unfinished future), if an innocent log
    # that was in flight beside the dying one is marked failed, or if a dead
    # log is not listed with how its worker died.
    monkeypatch.setattr(batch, "process_log", _dying_process_log({"b_push": "exit", "d_push": "kill"}))
    out = tmp_path / "out"
    result = run_batch(mixed_dir, out, OPTIONS, jobs=2, progress=False, mp_context=FORK)
    by = {o.name: o for o in result.outcomes}
    assert sorted(by) == sorted([*GOOD, "corrupt", "binary"])
    assert {n for n, o in by.items() if o.ok} == {"a_turn", "c_turn"}
    assert by["b_push"].error == "worker process died while analysing this log (exit code 3)"
    assert by["d_push"].error == "worker process died while analysing this log (killed by signal SIGKILL)"
    assert by["b_push"].error_type == by["d_push"].error_type == "WorkerDied"
    assert CORRUPT_MESSAGE in by["corrupt"].error
    for name in ("a_turn", "c_turn"):
        _check_complete_report(out / name)
    assert not (out / "b_push").exists() and not (out / "d_push").exists()
    with open(out / "summary.csv", newline="") as fh:
        rows = {r["log"]: r for r in csv.DictReader(fh)}
    page = html.unescape((out / "index.html").read_text(encoding="utf-8"))
    for name in ("b_push", "d_push", "corrupt", "binary"):
        assert rows[name]["status"] == "failed" and rows[name]["error"] == by[name].error
        assert by[name].error in page


def test_all_workers_dying_still_ends(logs_dir, tmp_path, monkeypatch):
    # Fails if the rerun scheme loops or loses a log when every log kills its
    # worker (each round must settle at least one log), or if a log is not
    # listed with how its worker died: an exit code, or SIGKILL. (The quick
    # case of test_dying_workers_do_not_take_the_batch_down: no log completes,
    # so no report is rendered.)
    victims = {"a_turn": "kill", "b_push": "exit", "c_turn": "exit", "d_push": "kill"}
    monkeypatch.setattr(batch, "process_log", _dying_process_log(victims))
    result = run_batch(logs_dir, tmp_path, OPTIONS, jobs=2, progress=False, mp_context=FORK)
    assert [o.name for o in result.failed] == list(GOOD)
    for o in result.failed:
        how = "killed by signal SIGKILL" if victims[o.name] == "kill" else "exit code 3"
        assert o.error == f"worker process died while analysing this log ({how})", o.error
        assert o.error_type == "WorkerDied"


SITECUSTOMIZE = '''
import os, signal
_victim = os.environ.get("ZMP_TEST_KILL_LOG")
if _victim:
    from zmp_analysis.reporting import report
    _real = report.write_synced

    def write_synced(path, data):
        # SIGKILL this process halfway through writing the victim's report.
        parent, name = os.path.split(os.fspath(path))
        if name == "summary.json" and os.path.basename(parent).startswith("." + _victim + ".tmp-"):
            os.kill(os.getpid(), signal.SIGKILL)
        return _real(path, data)

    report.write_synced = write_synced
'''


@pytest.mark.slow
def test_sigkilled_worker_in_real_cli_batch(logs_dir, tmp_path):
    # Fails if `zmp-analyze batch --jobs 2` loses other logs when the worker
    # writing one report is SIGKILLed, does not exit 1, does not name the
    # failure in summary.csv/index.html, or leaves anything but hidden
    # temporaries behind, which the next run must then remove.
    d = tmp_path / "logs"
    d.mkdir()
    good = ("a_turn", "b_push", "c_turn")
    for name in good:
        shutil.copy(logs_dir / f"{name}.csv", d)
    _add_corrupt_logs(d)
    hook = tmp_path / "hook"
    hook.mkdir()
    (hook / "sitecustomize.py").write_text(textwrap.dedent(SITECUSTOMIZE))
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(hook), str(ROOT)]), "ZMP_TEST_KILL_LOG": "c_turn"}
    out = tmp_path / "out"
    cmd = [*cli_command(), "batch", str(d), "--out", str(out), "--solver", "newton-euler", "--jobs", "2"]
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 1, proc.stderr
    message = "worker process died while analysing this log (killed by signal SIGKILL)"
    assert f"failed c_turn: {message}" in proc.stdout
    with open(out / "summary.csv", newline="") as fh:
        rows = {r["log"]: r for r in csv.DictReader(fh)}
    assert rows["c_turn"]["status"] == "failed" and rows["c_turn"]["error"] == message
    assert {n for n, r in rows.items() if r["status"] == "ok"} == {"a_turn", "b_push"}
    assert CORRUPT_MESSAGE in rows["corrupt"]["error"]
    assert message in html.unescape((out / "index.html").read_text(encoding="utf-8"))
    for name in ("a_turn", "b_push"):
        _check_complete_report(out / name)
    assert not (out / "c_turn").exists()
    # The victim died twice (in the pool, then alone) with its report half written.
    left = _hidden(out)
    assert left and all(n.startswith(".c_turn.tmp-") for n in left)
    # A later batch in the same directory, without the fault, removes the leftovers.
    again = run_batch(d / "c_turn.csv", out, OPTIONS, progress=False)
    assert again.n_ok == 1 and _hidden(out) == []
    _check_complete_report(out / "c_turn")


# --- 2. killed mid-write ----------------------------------------------------


_COUNTED_OS = ("mkdir", "open", "rename", "replace", "chmod", "unlink", "rmdir", "scandir")


def _kill_at(k: int, action, exchange: bool) -> None:
    """In a forked child: SIGKILL ourselves just before the k-th file-system call."""
    calls = [0]

    def counted(func):
        def wrapper(*args, **kwargs):
            calls[0] += 1
            if calls[0] == k:
                os.kill(os.getpid(), signal.SIGKILL)
            return func(*args, **kwargs)

        return wrapper

    for name in _COUNTED_OS:
        setattr(os, name, counted(getattr(os, name)))
    # A kill point still, but no disk flush: SIGKILL does not lose the page cache.
    os.fsync = counted(lambda fd: None)
    real_exchange = _files._exchange
    _files._exchange = counted(real_exchange if exchange else (lambda a, b: False))
    report.write_synced = counted(report.write_synced)
    try:
        action()
    except BaseException:
        traceback.print_exc()
        os._exit(1)
    os._exit(0)


def _sweep_kills(prepare, action, check, exchange: bool, limit: int = 200) -> list:
    """Kill ``action`` at its 1st, 2nd, ... file-system call until it runs through."""
    states = []
    for k in range(1, limit):
        prepare()
        proc = FORK.Process(target=_kill_at, args=(k, action, exchange))
        proc.start()
        proc.join()
        assert proc.exitcode in (0, -signal.SIGKILL)
        states.append(check(proc.exitcode == 0))
        if proc.exitcode == 0:
            return states
    raise AssertionError("the write never completed")


def _cache_figures(mp, cache: dict) -> None:
    """Draw each figure of a report once per events object, then reuse it."""
    for name in ("fig_zmp", "fig_forces", "fig_roll", "fig_support"):
        real = getattr(figures, name)

        def cached(*args, _name=name, _real=real):
            key = (_name, id(args[1]))
            if key not in cache:
                cache[key] = _real(*args)
            return cache[key]

        mp.setattr(figures, name, cached)


@pytest.fixture(scope="module")
def two_versions(tmp_path_factory):
    """A tiny log's analysis, its report under two thresholds, and their
    figures (the kill sweep below writes the report some 40 times, in forks
    that must be quick; rendering is not what is under test)."""
    refs = tmp_path_factory.mktemp("two_versions")
    write_log(simulate("turning", SimulationOptions(duration_s=1.0, rate_hz=50.0)), refs / "a_turn.csv")
    analysis = analyze(refs / "a_turn.csv", solver="newton-euler")
    events_old = find_events(analysis, overshoot_threshold_m=1.0)
    events_new = find_events(analysis)
    cache = {}
    with pytest.MonkeyPatch.context() as mp:
        _cache_figures(mp, cache)
        write_report(analysis, events_old, refs / "old")
        write_report(analysis, events_new, refs / "new")
    return analysis, events_old, events_new, refs, cache


def _swap_check(out: Path, name: str, old_tree: dict, new_tree: dict, exchange: bool):
    """The check after each kill of a sweep that replaces ``out/name``: the
    entry is old or new, whole; leftovers are temporaries that clean_stale
    clears (with the fallback of two renames, the old one may be aside)."""

    def check(completed):
        names = [p.name for p in out.iterdir() if not p.name.startswith(".")]
        if not names:
            # Only between the two renames of the fallback: the old report is aside.
            assert not exchange
            (aside,) = [p for p in out.iterdir() if TEMP_PATTERN.match(p.name)["kind"] == "old"]
            assert _tree(aside) == old_tree
        else:
            state = _check_out(out, {name: old_tree}, {name: new_tree})
        clean_stale(out)
        assert _hidden(out) == []
        after = _check_out(out, {name: old_tree}, {name: new_tree})[name]
        if names:
            assert after == state[name]
        if completed:
            assert after == "new"
        return after if names else "aside"

    return check


@pytest.mark.parametrize("exchange", [
    pytest.param(True, id="renameat2-exchange"),
    pytest.param(False, id="two-renames", marks=pytest.mark.slow),  # the fallback where renameat2 is missing
])
def test_directory_swap_killed_at_every_step(tmp_path, exchange):
    # The quick case of test_report_killed_at_every_write_step: the same atomic
    # directory swap with small files in place of a rendered report. Fails if
    # SIGKILL at some file-system call leaves a report directory that is
    # incomplete or mixes old and new files, a leftover that is not under a
    # temporary name, or leftovers clean_stale cannot clear.
    old_tree = {n: f"old {n}\n".encode() for n in REPORT_FILES}
    new_tree = {n: f"new {n}\n".encode() for n in REPORT_FILES}
    out = tmp_path / "out"

    def prepare():
        shutil.rmtree(out, ignore_errors=True)
        (out / "a_turn").mkdir(parents=True)
        for n, data in old_tree.items():
            (out / "a_turn" / n).write_bytes(data)

    def action():
        with atomic_dir(out / "a_turn") as tmp:
            for n, data in new_tree.items():
                report.write_synced(tmp / n, data)

    states = _sweep_kills(prepare, action, _swap_check(out, "a_turn", old_tree, new_tree, exchange), exchange)
    assert len(states) > len(REPORT_FILES) and states[0] == "old" and states[-1] == "new"
    assert ("aside" in states) == (not exchange)


@pytest.mark.slow
@pytest.mark.parametrize("exchange", [True, False], ids=["renameat2-exchange", "two-renames"])
def test_report_killed_at_every_write_step(two_versions, tmp_path, monkeypatch, exchange):
    # Fails if SIGKILL at some step of write_report leaves a report directory
    # that is incomplete or mixes old and new files, a leftover that is not
    # under a temporary name, or leftovers clean_stale cannot clear (with the
    # fallback of two renames: a report moved aside and not put back).
    analysis, events_old, events_new, refs, cache = two_versions
    _cache_figures(monkeypatch, cache)
    old_tree, new_tree = _snapshot(refs / "old")["a_turn"], _snapshot(refs / "new")["a_turn"]
    assert old_tree != new_tree and old_tree["zmp.png"] != new_tree["zmp.png"]
    out = tmp_path / "out"

    def prepare():
        shutil.rmtree(out, ignore_errors=True)
        shutil.copytree(refs / "old", out)

    def action():
        write_report(analysis, events_new, out)

    states = _sweep_kills(prepare, action, _swap_check(out, "a_turn", old_tree, new_tree, exchange), exchange)
    assert len(states) > 20 and states[0] == "old" and states[-1] == "new"
    assert ("aside" in states) == (not exchange)
    assert states.index("new") > states.index("old")


@pytest.mark.parametrize("exchange", [True, False], ids=["renameat2-exchange", "two-renames"])
def test_failed_swap_keeps_previous_report(two_versions, tmp_path, monkeypatch, exchange):
    # Fails if a swap that raises (the atomic exchange, or the second of the
    # fallback's two renames) loses the previous report or leaves a temporary.
    analysis, _, events_new, refs, cache = two_versions
    _cache_figures(monkeypatch, cache)
    shutil.copytree(refs / "old", tmp_path, dirs_exist_ok=True)
    before = _tree(tmp_path / "a_turn")
    real_rename = os.rename

    def exchange_fails(a, b):
        raise OSError(5, "exchange failed (simulated)")

    def rename(src, dst):
        m = TEMP_PATTERN.match(Path(src).name)
        if Path(dst).name == "a_turn" and m and m["kind"] == "tmp":
            raise OSError(5, "rename failed (simulated)")
        return real_rename(src, dst)

    if exchange:
        monkeypatch.setattr(_files, "_exchange", exchange_fails)
    else:
        monkeypatch.setattr(_files, "_exchange", lambda a, b: False)
        monkeypatch.setattr(_files.os, "rename", rename)
    with pytest.raises(OSError, match="simulated"):
        write_report(analysis, events_new, tmp_path)
    monkeypatch.undo()
    assert [p.name for p in tmp_path.iterdir()] == ["a_turn"]
    assert _tree(tmp_path / "a_turn") == before


def test_atomic_file_killed_at_every_step(tmp_path):
    # Fails if SIGKILL during write_atomic leaves a partial target file or a
    # leftover that is not a temporary clean_stale removes.
    target = tmp_path / "summary.csv"
    old, new = b"old\n" * 1000, b"new\n" * 2000

    def prepare():
        for p in tmp_path.iterdir():
            p.unlink()
        target.write_bytes(old)

    def check(completed):
        state = _check_out(tmp_path, {"summary.csv": old}, {"summary.csv": new})["summary.csv"]
        clean_stale(tmp_path)
        assert _hidden(tmp_path) == [] and _check_out(tmp_path, {"summary.csv": old}, {"summary.csv": new})["summary.csv"] == state
        assert state == "new" or not completed
        return state

    states = _sweep_kills(prepare, lambda: write_atomic(target, new), check, exchange=True)
    assert states[0] == "old" and states[-1] == "new"


def test_clean_stale_leaves_work_in_progress_alone(tmp_path):
    # Fails if a later run removes the temporary of a writer that is still
    # alive (it holds the temporary's lock), or keeps that of a dead one.
    recv, send = FORK.Pipe(duplex=False)

    def writer():
        with _files.atomic_dir(tmp_path / "r") as d:
            (d / "f").write_text("x")
            send.send(d.name)
            time.sleep(60)

    proc = FORK.Process(target=writer)
    proc.start()
    try:
        name = recv.recv()
        assert clean_stale(tmp_path) == [] and _hidden(tmp_path) == [name]
        (tmp_path / ".r.tmp-0123456789abcdef0123456789abcdef").mkdir()  # a dead writer's (no lock)
        (tmp_path / ".other.txt").write_text("not ours")
        assert clean_stale(tmp_path) == [".r.tmp-0123456789abcdef0123456789abcdef"]
        assert _hidden(tmp_path) == sorted([name, ".other.txt"])
    finally:
        proc.kill()
        proc.join()
    assert clean_stale(tmp_path) == [name]
    assert not (tmp_path / "r").exists()


def _run_and_kill(cmd, out: Path, moment, env=None, timeout=120.0) -> bool:
    """Start ``cmd`` in its own process group; SIGKILL the group once
    ``moment(out)`` holds. False if the run finished first."""
    proc = subprocess.Popen(cmd, env=env, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + timeout
        while proc.poll() is None:
            if out.is_dir() and moment(out):
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
                return True
            if time.monotonic() > deadline:
                raise AssertionError(f"{cmd} took more than {timeout} s")
            time.sleep(0.0005)
        assert proc.returncode in (0, 1), proc.stderr.read().decode()
        return False
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        proc.stderr.close()


def _temps(out: Path) -> list[Path]:
    try:
        return [p for p in out.iterdir() if p.name.startswith(".") and ".tmp-" in p.name]
    except FileNotFoundError:
        return []


def _temp_dir_holding(filename: str):
    def moment(out):
        for p in _temps(out):
            try:
                if (p / filename).exists():
                    return True
            except OSError:
                pass
        return False

    return moment


def _first_report_is_new(new: dict, name: str):
    def moment(out):
        try:
            return (out / name / "summary.json").read_bytes() == new[name]["summary.json"]
        except OSError:
            return False

    return moment


def _cli_run(cmd, out: Path, *extra) -> None:
    env = {**os.environ, "PYTHONHASHSEED": "1"}
    proc = subprocess.run([*cmd, *extra, "--out", str(out)], env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr


@pytest.fixture(scope="module")
def cli_reruns(logs_dir, tmp_path_factory):
    """`zmp-analyze` on two logs in a fresh process (new), and the same again
    in this process (another process, another hash seed)."""
    logs = [str(logs_dir / f"{n}.csv") for n in ("a_turn", "b_push")]
    cmd = [*cli_command(), *logs, "--solver", "newton-euler"]
    base = tmp_path_factory.mktemp("cli_versions")
    runs = {label: base / label for label in ("new", "again")}
    _cli_run(cmd, runs["new"])
    assert main([*logs, "--solver", "newton-euler", "--out", str(runs["again"])]) == 0
    return {"cmd": cmd, "names": ("a_turn", "b_push"), "runs": runs}


@pytest.fixture(scope="module")
def cli_versions(cli_reruns):
    """As ``cli_reruns``, plus a run with another threshold (old), and the
    snapshots of old and new."""
    runs = {**cli_reruns["runs"], "old": cli_reruns["runs"]["new"].with_name("old")}
    _cli_run(cli_reruns["cmd"], runs["old"], "--overshoot-threshold-m", "1.0")
    return {**cli_reruns, "runs": runs, "old": _snapshot(runs["old"]), "new": _snapshot(runs["new"])}


def _check_killed_cli(cli_versions, tmp_path, moments, capsys):
    old, new = cli_versions["old"], cli_versions["new"]
    out = tmp_path / "out"
    seen = []
    for moment in moments:
        shutil.rmtree(out, ignore_errors=True)
        shutil.copytree(cli_versions["runs"]["old"], out)
        killed = _run_and_kill([*cli_versions["cmd"], "--out", str(out)], out, moment)
        state = _check_out(out, old, new)
        seen.append((killed, tuple(sorted(state.items())), bool(_hidden(out))))
    # A rerun of the same command (here in this process) completes and
    # leaves no temporary behind.
    assert main([*cli_versions["cmd"][len(cli_command()):], "--out", str(out)]) == 0
    capsys.readouterr()
    assert set(_check_out(out, old, new).values()) == {"new"} and _hidden(out) == []
    return seen


@pytest.mark.slow
def test_cli_killed_mid_write(cli_versions, tmp_path, capsys):
    # Fails if a `zmp-analyze` run SIGKILLed while it writes leaves a report
    # directory that is incomplete or mixes the old and new report, or
    # partial state under a name that is not clearly temporary, or if the
    # next run does not clean that state up.
    new = cli_versions["new"]
    moments = [
        _temp_dir_holding("zmp.png"),  # the first report half written
        _first_report_is_new(new, "a_turn"),  # the first report swapped in, the next not yet
    ]
    seen = _check_killed_cli(cli_versions, tmp_path, moments, capsys)
    assert all(killed for killed, _, _ in seen), seen
    assert dict(seen[0][1])["a_turn"] == "old" and dict(seen[1][1])["a_turn"] == "new"
    assert seen[0][2]  # the first kill left its temporary directory


@pytest.mark.slow
def test_cli_killed_at_a_sequence_of_delays(cli_versions, tmp_path, capsys):
    # As test_cli_killed_mid_write, killing at fixed delays across the whole
    # run (imports, analysis, rendering, writing) instead of at observed events.
    start = time.monotonic()
    proc = subprocess.run([*cli_versions["cmd"], "--out", str(tmp_path / "timing")], capture_output=True, timeout=300)
    assert proc.returncode == 0
    duration = time.monotonic() - start

    def after(delay):
        started = []

        def moment(out):
            if not started:
                started.append(time.monotonic())
            return time.monotonic() - started[0] >= delay

        return moment

    delays = [duration * f for f in (0.3, 0.45, 0.55, 0.65, 0.72, 0.8, 0.86, 0.92, 0.97)]
    seen = _check_killed_cli(cli_versions, tmp_path, [after(d) for d in delays], capsys)
    # How far each killed run got depends on the machine's load; at least the
    # early kills must have hit a run in progress.
    assert seen[0][0] and {s for _, s in seen[0][1]} == {"old"}, seen


@pytest.mark.slow
def test_batch_killed_at_a_sequence_of_delays(logs_dir, tmp_path):
    # Fails if a `zmp-analyze batch --jobs 2` run killed (its whole process
    # group) at some moment leaves an incomplete or mixed report, index.html
    # or summary.csv, or non-temporary partial state, or if the next batch in
    # the same directory does not clean up.
    def cmd(out, *extra):
        return [*cli_command(), "batch", str(logs_dir), "--solver", "newton-euler", "--jobs", "2", "--out", str(out), *extra]

    refs = {}
    durations = []
    for label, extra in (("old", ["--overshoot-threshold-m", "1.0"]), ("new", [])):
        start = time.monotonic()
        proc = subprocess.run(cmd(tmp_path / label, *extra), capture_output=True, text=True, timeout=300)
        durations.append(time.monotonic() - start)
        assert proc.returncode == 0, proc.stderr
        refs[label] = _snapshot(tmp_path / label)
    assert refs["old"]["summary.csv"] != refs["new"]["summary.csv"] or refs["old"]["index.html"] != refs["new"]["index.html"]
    out = tmp_path / "out"
    killed = []
    for f in (0.35, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95, 0.99):
        shutil.rmtree(out, ignore_errors=True)
        shutil.copytree(tmp_path / "old", out)
        t0 = time.monotonic()
        killed.append(_run_and_kill(cmd(out), out, lambda _o, t0=t0, d=f * min(durations): time.monotonic() - t0 >= d))
        _check_out(out, refs["old"], refs["new"])
    assert killed[0], killed
    proc = subprocess.run(cmd(out), capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert set(_check_out(out, refs["old"], refs["new"]).values()) == {"new"} and _hidden(out) == []


# --- 3. reruns are byte-identical ------------------------------------------


_TIMING_WORDS = ("wall", "elapsed", "seconds", "timestamp", "host", "date", "created", "pid", "user")


def _keys(obj):
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield str(k)
            yield from _keys(v)
    elif isinstance(obj, list):
        for v in obj:
            yield from _keys(v)


def _check_no_run_environment(d: Path, out: Path) -> None:
    summ = (d / "summary.json").read_text(encoding="utf-8")
    keys = [k.lower() for k in _keys(json.loads(summ))]
    assert not [k for k in keys if any(w in k for w in _TIMING_WORDS)], keys
    header = (d / "timeseries.csv").open().readline().lower()
    assert not any(w in header for w in _TIMING_WORDS), header
    assert socket.gethostname() not in summ and str(out) not in summ


def test_rerun_is_byte_identical_newton_euler(cli_reruns, capsys):
    # Fails if timeseries.csv or summary.json of the same command on the same
    # input differ between two processes (wall times, host names, the output
    # directory, or hash-seed dependent ordering in them).
    a, b = cli_reruns["runs"]["new"], cli_reruns["runs"]["again"]
    for name in cli_reruns["names"]:
        for f in ("timeseries.csv", "summary.json"):
            assert (a / name / f).read_bytes() == (b / name / f).read_bytes(), (name, f)
        _check_no_run_environment(a / name, a)


def test_rerun_is_byte_identical_exudyn(tmp_path, capsys):
    # As above with the exudyn replay (one short log, for speed; one run in a
    # fresh process, one in this one): fails if the multibody replay is not
    # deterministic or its statistics leak into the files.
    log = tmp_path / "short.csv"
    write_log(simulate("push", SimulationOptions(duration_s=2.0, rate_hz=100.0)), log)
    cmd = [str(log), "--solver", "exudyn", "--out"]
    env = {**os.environ, "PYTHONHASHSEED": "1"}
    proc = subprocess.run([*cli_command(), *cmd, str(tmp_path / "a")], env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert main([*cmd, str(tmp_path / "b")]) == 0
    a, b = tmp_path / "a" / "short", tmp_path / "b" / "short"
    assert json.loads((a / "summary.json").read_text())["solver"] == "exudyn"
    for f in ("timeseries.csv", "summary.json"):
        assert (a / f).read_bytes() == (b / f).read_bytes(), f
    _check_no_run_environment(a, a.parent)


# --- 4. where a write fails --------------------------------------------------


def test_symlinked_report_directory_is_replaced_without_leftovers(tmp_path):
    # Fails if writing a report over a report directory that is a symlink
    # leaves the swapped-out link under a hidden .NAME.tmp-... name for good
    # (it was removed with rmtree, which refuses links), or touches the
    # directory the link pointed to.
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "keep.txt").write_text("kept")
    out = tmp_path / "out"
    out.mkdir()
    (out / "r").symlink_to(elsewhere, target_is_directory=True)
    with _files.atomic_dir(out / "r") as tmp:
        (tmp / "report.html").write_text("new")
    assert not (out / "r").is_symlink() and (out / "r" / "report.html").read_text() == "new"
    assert _hidden(out) == [] and (elsewhere / "keep.txt").read_text() == "kept"
    # A link left by a writer killed right after the swap is removed by the next run.
    (out / ".r.tmp-0123456789abcdef0123456789abcdef").symlink_to(elsewhere)
    assert clean_stale(out) == [".r.tmp-0123456789abcdef0123456789abcdef"] and _hidden(out) == []
    assert (elsewhere / "keep.txt").is_file()


def test_report_never_replaces_a_file(tmp_path):
    # Fails if a report directory is swapped in place of a regular file of
    # the same name (the file would be lost), or the error names the temporary.
    (tmp_path / "r").write_text("someone's file")
    with pytest.raises(FileExistsError) as info:
        with _files.atomic_dir(tmp_path / "r") as tmp:
            (tmp / "report.html").write_text("new")
    assert info.value.filename == str(tmp_path / "r")
    assert (tmp_path / "r").read_text() == "someone's file" and _hidden(tmp_path) == []


@pytest.mark.parametrize("where", ["write_atomic", "atomic_dir"])
def test_disk_full_and_read_only_errors_name_the_final_path(tmp_path, monkeypatch, where):
    # Fails if a full disk (ENOSPC from fsync: no file name at all) or a
    # read-only file system (EROFS from the rename: the hidden temporary's
    # name) is reported without the path the user asked for, or leaves the
    # temporary behind. The errors are injected where the kernel raises them.
    import errno

    target = tmp_path / "summary.csv"

    def write():
        if where == "write_atomic":
            write_atomic(target, "x")
        else:
            with _files.atomic_dir(target) as tmp:
                (tmp / "a").write_text("x")

    def no_space(fd):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    with monkeypatch.context() as m:
        m.setattr(os, "fsync", no_space)
        with pytest.raises(OSError) as info:
            write()
    assert info.value.errno == errno.ENOSPC and info.value.filename == str(target), info.value
    assert str(target) in str(info.value) and ".tmp-" not in str(info.value)
    assert _hidden(tmp_path) == [] and not target.exists()

    real_rename = os.rename

    def read_only(src, dst, *a, **k):
        if ".tmp-" in str(src):
            raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(src), None, str(dst))
        return real_rename(src, dst, *a, **k)

    with monkeypatch.context() as m:
        m.setattr(os, "rename", read_only)
        m.setattr(os, "replace", read_only)
        m.setattr(_files, "_exchange", lambda a, b: False)
        with pytest.raises(OSError) as info:
            write()
    assert info.value.errno == errno.EROFS and info.value.filename == str(target), info.value
    assert ".tmp-" not in str(info.value) and _hidden(tmp_path) == []
