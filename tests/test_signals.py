"""Interrupts: Ctrl-C, SIGTERM, SIGHUP and a killed parent end the whole process tree.

Every case runs the real ``zmp-analyze`` as the leader of its own process group, records the
processes it starts (psutil, by pid and start time, so that a reused pid is
not mistaken for a survivor), sends the signal and checks that nothing of the
run is alive shortly after, that the exit status and the single stderr line
are right, and that nothing half-written is left in ``--out``. Those cases
are marked ``slow`` (each runs a real batch or replay for seconds); the default
run keeps the in-process case of a worker's set-up.
"""

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from zmp_analysis.io import files as _files
from zmp_analysis.io.logfile import write_log
from zmp_analysis.controller.simulation import SimulationOptions, simulate
from cli_command import cli_command

psutil = pytest.importorskip("psutil")

pytestmark = pytest.mark.skipif(sys.platform != "linux", reason="POSIX signals and fork")


@pytest.fixture(scope="module")
def twelve_logs(tmp_path_factory):
    """Twelve 3 s logs: with two workers the batch is still running seconds after it starts."""
    d = tmp_path_factory.mktemp("signal_logs")
    traj = simulate("push", SimulationOptions(duration_s=3.0, rate_hz=100.0))
    for k in range(12):
        write_log(traj, d / f"log{k:02d}.csv")
    return d


def _default_sigint():
    # A shell's background job starts with SIGINT ignored, and an ignored
    # signal stays ignored across exec: give the run the terminal's default.
    signal.signal(signal.SIGINT, signal.SIG_DFL)


class _Run:
    """A ``zmp-analyze`` run leading its own process group, with the processes it started."""

    def __init__(self, args):
        self.proc = subprocess.Popen(
            [*cli_command(), *args], start_new_session=True, preexec_fn=_default_sigint,
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
        )
        self.t0 = time.monotonic()
        self.seen = {}  # pid -> start time of every descendant observed

    def watch(self, at_least_s: float, children: int, limit_s: float = 120.0) -> None:
        """Record descendants until ``at_least_s`` [s] passed and ``children`` were seen."""
        while time.monotonic() - self.t0 < limit_s:
            try:
                for c in psutil.Process(self.proc.pid).children(recursive=True):
                    self.seen.setdefault(c.pid, c.create_time())
            except psutil.NoSuchProcess:
                break
            if self.proc.poll() is not None:
                break
            if len(self.seen) >= children and time.monotonic() - self.t0 >= at_least_s:
                return
            time.sleep(0.05)
        raise AssertionError(f"the run did not start {children} worker(s) in time ({self.proc.poll()=})")

    def alive(self) -> list[int]:
        left = []
        for pid, started in self.seen.items():
            try:
                p = psutil.Process(pid)
                if p.create_time() == started and p.status() != psutil.STATUS_ZOMBIE:
                    left.append(pid)
            except psutil.NoSuchProcess:
                pass
        return left

    def signal_and_wait(self, signum: int, group: bool, within_s: float) -> tuple[float, float, str]:
        """Send ``signum``; seconds until the main process ended, until every
        recorded process was gone, and the main process's stderr."""
        sent = time.monotonic()
        (os.killpg if group else os.kill)(self.proc.pid, signum)
        try:
            _, err = self.proc.communicate(timeout=within_s + 30)
        finally:
            self.kill_leftovers()
        main_s = time.monotonic() - sent
        while self.alive() and time.monotonic() - sent < within_s + 5:
            time.sleep(0.02)
        return main_s, time.monotonic() - sent, err

    def kill_leftovers(self) -> None:
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait()
        for pid in self.alive():
            os.kill(pid, signal.SIGKILL)


def _check_nothing_half_written(out: Path) -> None:
    if not out.exists():
        return
    entries = sorted(p.name for p in out.iterdir())
    assert not [e for e in entries if e.startswith(".")], f"temporaries left: {entries}"
    assert "index.html" not in entries and "summary.csv" not in entries, entries
    for d in out.iterdir():  # a report is either complete or absent
        assert (d / "report.html").is_file(), d


def _batch_args(logs, out):
    return ["batch", str(logs), "--jobs", "2", "--solver", "newton-euler", "--out", str(out)]


@pytest.mark.slow
def test_ctrl_c_ends_a_pool_batch(twelve_logs, tmp_path):
    # Fails if Ctrl-C (SIGINT to the process group, as a terminal sends it)
    # 3 s into `batch --jobs 2` over 12 logs leaves the command or a worker
    # alive 3 s later (the pool used to wait for every submitted task: 21.7 s),
    # exits other than 130, prints a worker traceback, or leaves a
    # half-written report, temporary or index. The run is signalled once its
    # two workers exist (on a loaded machine the imports alone can take 3 s).
    out = tmp_path / "out"
    run = _Run(_batch_args(twelve_logs, out))
    try:
        run.watch(at_least_s=3.0, children=2)
        main_s, all_s, err = run.signal_and_wait(signal.SIGINT, group=True, within_s=3.0)
    finally:
        run.kill_leftovers()
    print(f"Ctrl-C: main process gone after {main_s:.2f} s, every process after {all_s:.2f} s")
    assert run.proc.returncode == 130, err
    assert run.alive() == [] and all_s < 3.0, (all_s, run.alive())
    assert "Traceback" not in err and err.strip().splitlines() == ["zmp-analyze: interrupted (SIGINT)"], err
    _check_nothing_half_written(out)


@pytest.mark.slow
@pytest.mark.parametrize("signum, status", [(signal.SIGTERM, 143), (signal.SIGHUP, 129)])
def test_termination_of_the_main_process_ends_a_pool_batch(twelve_logs, tmp_path, signum, status):
    # Fails if SIGTERM or SIGHUP to the main process alone (not its group)
    # orphans the workers (they used to go on writing reports under PID 1),
    # if anything of the run is alive 5 s later, or if the exit status is
    # not 128 + the signal's number.
    out = tmp_path / "out"
    run = _Run(_batch_args(twelve_logs, out))
    try:
        run.watch(at_least_s=3.0, children=2)
        main_s, all_s, err = run.signal_and_wait(signum, group=False, within_s=5.0)
    finally:
        run.kill_leftovers()
    print(f"{signal.Signals(signum).name}: main gone after {main_s:.2f} s, every process after {all_s:.2f} s")
    assert run.proc.returncode == status, err
    assert run.alive() == [] and all_s < 5.0, (all_s, run.alive())
    assert err.strip().splitlines() == [f"zmp-analyze: interrupted ({signal.Signals(signum).name})"], err
    _check_nothing_half_written(out)


@pytest.mark.slow
def test_workers_end_when_the_parent_is_killed(twelve_logs, tmp_path):
    # Fails if the workers of a batch whose main process is SIGKILLed (no
    # handler can run in it) do not notice and end (PR_SET_PDEATHSIG, and the
    # parent check), or leave their report temporaries behind.
    out = tmp_path / "out"
    run = _Run(_batch_args(twelve_logs, out))
    try:
        run.watch(at_least_s=3.0, children=2)
        _, all_s, _ = run.signal_and_wait(signal.SIGKILL, group=False, within_s=5.0)
    finally:
        run.kill_leftovers()
    print(f"SIGKILL of the parent: every worker gone after {all_s:.2f} s")
    assert run.alive() == [] and all_s < 5.0, (all_s, run.alive())
    # The workers removed what they were writing; no index was ever started.
    _check_nothing_half_written(out)


@pytest.fixture(scope="module")
def long_log(tmp_path_factory):
    """45 s at 100 Hz: 4500 samples, enough for two replay parts of MIN_SAMPLES_PER_PART."""
    path = tmp_path_factory.mktemp("signal_long") / "long.csv"
    write_log(simulate("turning", SimulationOptions(duration_s=45.0, rate_hz=100.0)), path)
    return path


@pytest.mark.slow
@pytest.mark.parametrize("signum, group, status", [(signal.SIGTERM, False, 143), (signal.SIGINT, True, 130)])
def test_interrupt_during_a_parallel_replay(long_log, tmp_path, signum, group, status):
    # Fails if SIGTERM to the main process (or Ctrl-C to the group) of a
    # single run during its 2-process exudyn replay leaves a replay worker
    # alive 5 s later, prints a worker traceback, or leaves a report behind.
    out = tmp_path / "out"
    run = _Run([str(long_log), "--solver", "exudyn-dynamic", "--replay-jobs", "2", "--out", str(out)])
    try:
        run.watch(at_least_s=0.0, children=2)
        main_s, all_s, err = run.signal_and_wait(signum, group=group, within_s=5.0)
    finally:
        run.kill_leftovers()
    print(f"single run, {signal.Signals(signum).name}: main gone after {main_s:.2f} s, all after {all_s:.2f} s")
    assert run.proc.returncode == status, err
    assert run.alive() == [] and all_s < 5.0, (all_s, run.alive())
    assert err.strip().splitlines() == [f"zmp-analyze: interrupted ({signal.Signals(signum).name})"], err
    assert not out.exists() or list(out.iterdir()) == []


# --- in-process pieces --------------------------------------------------------


def test_worker_setup_ignores_sigint_and_ends_with_its_parent(tmp_path):
    # Fails if a process set up by init_worker dies of SIGINT (the parent
    # decides), or outlives its parent killed with SIGKILL, or keeps the
    # temporary it was writing. Reference: the process states in /proc via psutil.
    r, w = os.pipe()
    middle = os.fork()
    if middle == 0:  # the "parent": forks a worker, reports its pid, then waits to be killed
        os.close(r)
        me = os.getpid()
        worker = os.fork()
        if worker == 0:
            _files.init_worker(me)
            tmp, fd = _files._new_temp(tmp_path, "report", directory=True)
            os.write(w, f"{os.getpid()} {tmp.name}\n".encode())
            os.kill(os.getpid(), signal.SIGINT)  # ignored
            while True:
                time.sleep(0.1)
        time.sleep(60)
        os._exit(0)
    os.close(w)
    with os.fdopen(r) as fh:
        pid, name = fh.readline().split()
    worker = psutil.Process(int(pid))
    time.sleep(0.3)
    assert worker.is_running() and worker.status() != psutil.STATUS_ZOMBIE  # SIGINT did not end it
    assert (tmp_path / name).is_dir()
    os.kill(middle, signal.SIGKILL)
    os.waitpid(middle, 0)
    gone, alive = psutil.wait_procs([worker], timeout=3)
    if alive:
        alive[0].kill()
    assert not alive, "the worker outlived its parent"
    assert not (tmp_path / name).exists(), "the worker left its temporary"
