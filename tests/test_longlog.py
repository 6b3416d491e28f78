"""One pipeline for every log length: chunked analyses equal one-chunk ones, streamed reading equals read_log.

References: the one-chunk analysis (``analyze`` of the log held whole, as it has
always been computed) for the chunked one; ``read_log`` for the block reader at
other block sizes; pandas' ``to_csv`` for the CSV writer; a whole-signal
``decimate`` for the streamed plot rows.
"""

import gc
import json
import math
import random
import tracemalloc
import types
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import signal

from zmp_analysis.analysis import chunks, pipeline
from zmp_analysis.cli.app import main
from zmp_analysis.dynamics import kinematics
from zmp_analysis.errors import LogFormatError
from zmp_analysis.io import LogData, LogStream, PhysicalLimits, read_log, write_log
from zmp_analysis.io.blocks import BlockReader
from zmp_analysis.model import GRAVITY_M_S2, load_robot
from zmp_analysis.reporting import report

ROOT = Path(__file__).resolve().parents[1]
TURNING = ROOT / "logs" / "turning_default.csv"
DATA = ROOT / "tests" / "data"
NE = pipeline.AnalysisOptions(solver="newton-euler")
# The time-integrated replay: its chunks start with a warm-up (exudyn's inverse
# dynamics, the default, is pointwise: tests/test_inverse_dynamics.py).
EXUDYN = pipeline.AnalysisOptions(solver="exudyn-dynamic")

# Chunked against one-chunk Newton–Euler. What is left after the overlap is the
# zero-phase filter's round-off: a chunk's filter states and the whole log's
# differ by ulps once the edge transient has decayed (1e-14 of the signal), and
# the spline's second derivative amplifies that by 1/dt^2 to ~6e-9 rad/s^2 of
# roll acceleration, J θ'' / (M g) ~ 2e-10 m of ZMP. 1e-9 m leaves a factor 5; a
# chunking error (an edge transient, an integral not continued) is 1e-4 of the
# signal or more. Forces: M g x 1e-9 m / (b/2) = 2e-6 N.
ZMP_TOL_M = 1e-9
FORCE_TOL_N = 2e-6
MOMENT_TOL_NM = 1e-6
# Other columns and trajectory fields: relative to the column's largest value
# (the roll acceleration's 6e-9 rad/s^2 is 3.5e-8 of its 0.18 rad/s^2).
RELATIVE_TOL = 1e-7


@pytest.fixture(scope="module")
def robot():
    return load_robot()


@pytest.fixture(scope="module")
def turning():
    return read_log(TURNING)


def varied(turning, tiles):
    """``tiles`` runs of the bundled 12 s turning log end to end at 1 kHz, time continuous.

    Run ``k`` has its wheel speeds scaled by ``1 + 0.03 k``, so no two turns are
    alike (no ties between repeats when a minimum or a peak is located). Every run
    starts and ends at rest, so the joins are smooth.
    """
    s = turning.samples.iloc[:12000]
    parts = []
    for k in range(tiles):
        p = s.copy()
        p["time_s"] = s["time_s"].to_numpy() + 12.0 * k
        for c in ("wheel_left_rad_s", "wheel_right_rad_s"):
            p[c] = s[c].to_numpy() * (1.0 + 0.03 * k)
        parts.append(p)
    return LogData(pd.concat(parts, ignore_index=True), dict(turning.metadata), None)


def _outcome(fn):
    try:
        return ("ok", fn())
    except LogFormatError as exc:
        return ("error", str(exc))


def _read_log(path, limits=None):
    log = read_log(path, limits=limits)
    return log.samples.to_numpy().tobytes(), tuple(log.samples.columns), log.metadata


def _stream(path, block_bytes, limits=None):
    s = LogStream(path, block_bytes=block_bytes, limits=limits)
    frame = pd.concat(list(s.blocks()), ignore_index=True)
    return frame.to_numpy().tobytes(), tuple(frame.columns), s.metadata


def _streamed_timeseries(analysis) -> pd.DataFrame:
    return pd.concat(list(analysis.timeseries_blocks()))


def _assert_columns_equal(got: pd.DataFrame, ref: pd.DataFrame) -> float:
    """Every column of ``got`` within the tolerances above of ``ref``; returns the largest ZMP difference [m]."""
    assert list(got.columns) == list(ref.columns)
    worst_zmp = 0.0
    for name in ref.columns:
        a, b = got[name].to_numpy(), ref[name].to_numpy()
        if a.dtype.kind != "f" or name == "time_s":
            assert np.array_equal(a, b), name
            continue
        if name.endswith("_m"):
            tol = ZMP_TOL_M
        elif name.endswith("_N"):
            tol = FORCE_TOL_N
        elif name.endswith("_Nm"):
            tol = MOMENT_TOL_NM
        else:
            tol = RELATIVE_TOL * max(1.0, float(np.nanmax(np.abs(b))))
        assert np.array_equal(np.isnan(a), np.isnan(b)), name
        diff = float(np.nanmax(np.abs(a - b))) if a.size else 0.0
        assert diff <= tol, f"{name}: chunked differs by {diff:.3g} (tolerance {tol:.3g})"
        if name.startswith("zmp_"):
            worst_zmp = max(worst_zmp, diff)
    return worst_zmp


# --- the overlap and the grid ----------------------------------------------


def test_overlap_is_the_filter_decay_length():
    # Fails if the overlap no longer covers the filter's impulse response down to
    # EDGE_DECAY (a changed filter order or cutoff rule), or grossly exceeds it.
    dt, fc = 1e-3, kinematics.DEFAULT_CUTOFF_HZ
    overlap = chunks.overlap_samples(dt, fc)
    filter_part = overlap - chunks.SPLINE_EDGE_SAMPLES
    # Independent figure: the slowest pole pair of the analog Butterworth of
    # order N decays as exp(-2π fc sin(π/2N) t), so its envelope falls to
    # EDGE_DECAY after ln(1/EDGE_DECAY) / (2π fc sin(π/2N)) = 3.26 s at 5 Hz;
    # the discrete response's residues add a little.
    rate = 2 * math.pi * fc * math.sin(math.pi / (2 * kinematics.FILTER_ORDER))
    analog = math.log(1 / chunks.EDGE_DECAY) / rate / dt
    assert analog < filter_part < 1.1 * analog
    sos = signal.butter(kinematics.FILTER_ORDER, fc, btype="low", fs=1 / dt, output="sos")
    h = np.abs(signal.sosfilt(sos, np.r_[1.0, np.zeros(3 * overlap)]))
    assert h[filter_part:].max() < chunks.EDGE_DECAY * h.max()
    # The spline margin: end-condition influence 2 - sqrt(3) per knot (cubic; the
    # quintic's 0.43 is smaller still).
    assert (2 - math.sqrt(3)) ** chunks.SPLINE_EDGE_SAMPLES < chunks.EDGE_DECAY


@pytest.mark.parametrize("rate_hz", [None, 997.0])
def test_chunk_grid_is_the_whole_logs_grid(turning, robot, rate_hz):
    # Jittered stamps: the median step and the stretching to the last stamp
    # matter. Fails if the grid the chunks cut differs from the grid the
    # kinematics build for the whole log in any bit (time stamps, step, length).
    rng = np.random.default_rng(7)
    s = turning.samples.copy()
    s["time_s"] = s["time_s"].to_numpy() + rng.uniform(-2e-4, 2e-4, len(s)) * (np.arange(len(s)) > 0)
    log = LogData(s, turning.metadata, None)
    traj = kinematics.prescribe(log, robot, rate_hz=rate_hz)
    grid, dt = chunks.uniform_grid(log.time_s, rate_hz)
    assert dt == traj.dt_s and np.array_equal(grid, traj.time_s)


# --- reading ----------------------------------------------------------------


@pytest.fixture(scope="module")
def varied_csv(turning, tmp_path_factory):
    """24 s of the varied log as a CSV file."""
    path = tmp_path_factory.mktemp("csv") / "varied24.csv"
    write_log(varied(turning, 2), path)
    return path


def test_stream_reads_what_read_log_reads(varied_csv):
    # Fails if a block boundary or the unit conversion changes any sample bit,
    # or the stream's metadata, columns, count or time stamps differ.
    ref = read_log(varied_csv)
    for block_bytes in (65536, 1 << 20):
        s = LogStream(varied_csv, block_bytes=block_bytes)
        got = pd.concat(list(s.blocks()), ignore_index=True)
        pd.testing.assert_frame_equal(got, ref.samples, check_exact=True)
        assert s.metadata == ref.metadata and s.columns == tuple(ref.samples.columns)
        assert s.n_samples == len(ref) and np.array_equal(s.time_s, ref.time_s)


@pytest.mark.parametrize("path", sorted(DATA.glob("*.csv")), ids=lambda p: p.name)
def test_stream_refuses_the_bundled_bad_logs_as_read_log(path):
    # One defect per file: whatever the block size, the same one-line message.
    # Fails if the reader accepts what read_log refuses (or the reverse), or a
    # block boundary changes the message (line, data row, cell, column).
    ref = _outcome(lambda: _read_log(path))
    for block_bytes in (16, 1 << 20):
        assert _outcome(lambda: _stream(path, block_bytes)) == ref


def _rows_text(turning_path, rows):
    lines = turning_path.read_text().split("\n")
    header = next(i for i, x in enumerate(lines) if not x.startswith("#"))
    return lines[: header + 1], lines[header + 1 : header + 1 + rows]


def _defects():
    """Logs of 600 rows with defects placed in later blocks, several per file."""
    head, rows = _rows_text(TURNING, 600)

    def build(edit, newline="\n", bom=False):
        r = list(rows)
        edit(r)
        text = newline.join(head + r) + newline
        return (b"\xef\xbb\xbf" if bom else b"") + text.encode("utf-8", "surrogatepass")

    def cell(r, i, j, value):
        cells = r[i].split(",")
        cells[j] = value
        r[i] = ",".join(cells)

    return {
        "valid": build(lambda r: None),
        "valid_crlf_bom": build(lambda r: None, "\r\n", bom=True),
        "valid_cr": build(lambda r: None, "\r"),
        "blank_lines": build(lambda r: r.insert(300, "") or r.insert(450, "   ")),
        "nan_late": build(lambda r: cell(r, 500, 3, "nan")),
        "nan_then_ragged": build(lambda r: (cell(r, 100, 2, "inf"), r.__setitem__(400, r[400] + ",1"))),
        "numeric_then_nan": build(lambda r: (cell(r, 450, 1, "1_0"), cell(r, 200, 4, "NaN"))),
        "empty_cell": build(lambda r: cell(r, 333, 5, "")),
        "time_back_at_row": build(lambda r: cell(r, 377, 0, r[376].split(",")[0])),
        "time_then_nan": build(lambda r: (cell(r, 150, 0, "0.0"), cell(r, 590, 2, "nan"))),
        "quote": build(lambda r: cell(r, 250, 1, '"0.5')),
        "nul_after_ragged": build(lambda r: (r.__setitem__(50, r[50] + ",2"), cell(r, 590, 1, "0\x00"))),
        "bad_utf8_after_ragged": build(lambda r: (r.__setitem__(50, "1,2"), cell(r, 580, 1, "\udcff"))),
        "gap": build(lambda r: [cell(r, i, 0, repr(float(r[i].split(",")[0]) + 0.5)) for i in range(420, 600)]),
        "roll_beyond_then_gap": build(lambda r: (cell(r, 100, 1, "2.0"),
                                                 [cell(r, i, 0, repr(float(r[i].split(",")[0]) + 0.5))
                                                  for i in range(500, 600)])),
        "few_rows": "\n".join(head + rows[:5]).encode(),
        "header_only": "\n".join(head).encode(),
    }


# Where a file has several defects, the first in reading order is reported:
# read_log reads these 600-row files as one block (by kind within the block:
# the header, ragged rows, non-numeric cells, NaN, time order), 4 kB blocks of
# ~58 rows find the earlier defect first. Binary bytes are refused in the block
# that holds them; the sample count and the physical limits (median step, then
# the first gap, then the first value beyond a bound) after the last block.
SEVERAL = {
    # name: (read_log, 4 kB blocks)
    "nan_then_ragged": ("ragged row", "NaN or inf"),
    "numeric_then_nan": ("non-numeric cell", "NaN or inf"),
    "time_then_nan": ("NaN or inf", "time not strictly increasing"),
    "nul_after_ragged": ("NUL byte", "ragged row"),
    "bad_utf8_after_ragged": ("non-UTF-8", "ragged row"),
    "roll_beyond_then_gap": ("time gap", "time gap"),
}


@pytest.mark.parametrize("name", list(_defects()))
def test_stream_refuses_defects_in_later_blocks(name, tmp_path):
    # 4 kB blocks: the defects sit in different blocks. Fails if a file with one
    # defect is refused with another message than read_log's, a valid one is
    # refused, or of several defects another than the first in reading order
    # is reported.
    data = _defects()[name]
    path = tmp_path / f"{name}.csv"
    path.write_bytes(data.replace("\udcff".encode("utf-8", "surrogatepass"), b"\xff"))
    for limits in (None, pipeline.physical_limits(NE)):
        ref = _outcome(lambda: _read_log(path, limits))
        got = _outcome(lambda: _stream(path, 4096, limits))
        if name not in SEVERAL:
            assert got == ref, limits
        elif name != "roll_beyond_then_gap" or limits is not None:
            whole, blocks = SEVERAL[name]
            assert ref[0] == got[0] == "error"
            assert whole in ref[1] and blocks in got[1], (ref, got)
    if name.startswith("valid") or name == "blank_lines":
        assert ref[0] == "ok"


def _fuzz(cases, seed):
    rng = random.Random(seed)
    head, rows = _rows_text(TURNING, 120)
    base = ("\n".join(head + rows) + "\n").encode()
    start = len(("\n".join(head) + "\n").encode())
    inserts = [b",", b'"', b"\n", b"\r", b"\r\n", b"_", b" ", b"nan", b"inf", b"#", b"1e", b"\x00",
               b"\n\n", b"-", b"\xc3\xa9", b"\xff"]
    limits = [None, PhysicalLimits(), PhysicalLimits(max_abs_roll_rad=1e-6, max_time_step_s=0.0021),
              PhysicalLimits(max_abs_wheel_rate_rad_s=1.0, min_median_time_step_s=0.0015)]
    for _ in range(cases):
        data = bytearray(base)
        for _ in range(rng.randint(1, 4)):
            i = rng.randrange(start if rng.random() < 0.9 else 0, len(data))
            op = rng.random()
            if op < 0.3:
                data[i:i] = rng.choice(inserts)
            elif op < 0.5:
                del data[i : i + rng.randint(1, 8)]
            elif op < 0.7:
                data[i] = ord(rng.choice("0123456789.,-e"))
            else:
                lines = bytes(data).split(b"\n")
                a, b = rng.randrange(len(lines)), rng.randrange(len(lines))
                lines[a], lines[b] = lines[b], lines[a]
                data = bytearray(b"\n".join(lines))
        yield bytes(data), rng.choice([7, 100, 1000]), rng.choice(limits)


def _check_fuzz(cases, seed, tmp_path):
    path = tmp_path / "fuzz.csv"
    for data, block_bytes, limits in _fuzz(cases, seed):
        path.write_bytes(data)
        ref = _outcome(lambda: _read_log(path, limits))
        got = _outcome(lambda: _stream(path, block_bytes, limits))
        # Valid at one block size is valid at every block size, with the same
        # samples; a refused file may be refused at another of its defects.
        assert got[0] == ref[0], (data, ref, got)
        if ref[0] == "ok":
            assert got == ref, data


def test_stream_agrees_with_read_log_on_damaged_logs(tmp_path):
    # Random bytes, cells, separators, line breaks and swapped rows in a 120-row
    # log read in blocks of 7 to 1000 bytes, with and without physical limits.
    # Fails on any file one reader accepts and the other refuses, or reads
    # differently.
    _check_fuzz(100, 11, tmp_path)


@pytest.mark.slow
def test_stream_agrees_with_read_log_on_many_damaged_logs(tmp_path):
    # As above, 3000 files.
    _check_fuzz(3000, 12, tmp_path)


# --- Newton–Euler: chunked equals one chunk -----------------------------------


def _chunked_against_one_chunk(log, robot, options, chunk_samples):
    """(largest ZMP difference [m], the two analyses) of ``log`` chunked and in one chunk."""
    whole = pipeline.analyze(log, robot=robot, options=options)
    chunked = pipeline.analyze(log, robot=robot, options=options, chunk_samples=chunk_samples)
    assert not whole.streamed and chunked.streamed
    ts = _streamed_timeseries(chunked)
    assert np.array_equal(ts.index.to_numpy(), np.arange(len(whole.timeseries)))
    return _assert_columns_equal(ts.reset_index(drop=True), whole.timeseries), whole, chunked


def test_newton_euler_chunked_equals_one_chunk_12s(turning, robot):
    # The 12 s turning log in chunks of 2048 (6 chunks, boundaries in and around
    # both turns) through the same analyze. Tolerances at the top of this file.
    # Fails if the overlap is too short, the grid, the resampling or a logged
    # column is chunked differently, or a chunk's rows land in the wrong place.
    worst, _whole, chunked = _chunked_against_one_chunk(turning, robot, NE, 2048)
    assert chunked.chunks == 6
    assert worst < ZMP_TOL_M


def test_newton_euler_chunked_equals_one_chunk_60s(turning, robot):
    # Five varied turns (60 s) in chunks of 8192 (8 chunks), as above (a few
    # seconds: not marked slow).
    worst, _whole, chunked = _chunked_against_one_chunk(varied(turning, 5), robot, NE, 8192)
    assert chunked.chunks == 8
    assert worst < ZMP_TOL_M


@pytest.mark.parametrize("settings", [{"cutoff_hz": None}, {"cutoff_hz": 2.0}, {"rate_hz": 1234.5, "cutoff_hz": 8.0}],
                         ids=["unfiltered", "2Hz", "1234.5Hz-grid"])
def test_newton_euler_chunked_with_other_cutoffs_and_rates(turning, robot, settings):
    # A lower cutoff needs a longer overlap (2 Hz: 8.3 s), another rate a grid
    # that is not the log's own, no filter only the splines' margin. Fails if
    # the overlap or the grid rule is right for the defaults only. Chunks of
    # 3000 samples, shorter than the overlap; tolerances as above.
    options = pipeline.AnalysisOptions(solver="newton-euler", **settings)
    _chunked_against_one_chunk(varied(turning, 2), robot, options, 3000)


@pytest.fixture(scope="module")
def trajectories(turning, robot):
    """The 24 s varied log's whole trajectory and its chunks of 3000 samples."""
    log = varied(turning, 2)
    whole = kinematics.prescribe(log, robot)
    parts = list(chunks.iter_chunks(log, robot, kinematics.DEFAULT_CUTOFF_HZ, None, 3000))
    return whole, parts


def test_every_trajectory_field_is_continued_across_chunks(trajectories):
    # Generic over the fields of Trajectory: fails if a field is added that a
    # chunk cannot compute locally (e.g. another integral from the start) and
    # the chunks do not continue it.
    whole, parts = trajectories
    for f in kinematics.Trajectory.__dataclass_fields__.values():
        ref = getattr(whole, f.name)
        if not isinstance(ref, np.ndarray):
            assert all(getattr(c.trajectory, f.name) == ref for c in parts), f.name
            continue
        got = np.concatenate([getattr(c.trajectory, f.name) for c in parts])
        tol = RELATIVE_TOL * max(1.0, float(np.max(np.abs(ref))))
        assert float(np.max(np.abs(got - ref))) <= tol, f.name


def test_heading_and_path_continue_across_chunk_boundaries(trajectories):
    # Fails if a chunk restarts heading, wheel angles or position at zero or
    # at a wrong offset or rotation: every boundary would show a jump. The
    # steps across a boundary must be the whole log's to round-off (1e-9 rad
    # or m: the values reach 1e2 rad and metres, whose ulps are 1e-14).
    whole, parts = trajectories
    for prev, nxt in zip(parts, parts[1:]):
        k = nxt.start
        for name in chunks.INTEGRATED_FIELDS + chunks.POSITION_FIELDS:
            series = getattr(whole, name)
            step = getattr(nxt.trajectory, name)[0] - getattr(prev.trajectory, name)[-1]
            assert abs(step - (series[k] - series[k - 1])) < 1e-9, (name, k)
    yaw = parts[-1].trajectory.yaw_rad[-1]
    assert abs(yaw) > 3.0  # two left turns: a restarted heading would be far off
    assert abs(yaw - whole.yaw_rad[-1]) < 1e-9


# --- exudyn: chunked equals one chunk ---------------------------------------


def _live_replay_closures() -> int:
    """Functions made inside zmp_analysis.dynamics.replay (a model's drive) still alive."""
    gc.collect()
    return sum(1 for o in gc.get_objects()
               if isinstance(o, types.FunctionType) and (o.__module__ or "").startswith("zmp_analysis.dynamics.replay")
               and "<locals>" in o.__qualname__)


def _check_exudyn_chunks(log, robot, chunk_samples, replay_jobs=1):
    """Chunked exudyn against one-chunk exudyn and against Newton–Euler."""
    full = pipeline.analyze(log, robot=robot, options=EXUDYN).timeseries
    ne = pipeline.analyze(log, robot=robot, options=NE).timeseries
    before = _live_replay_closures()
    options = pipeline.AnalysisOptions(solver="exudyn-dynamic", replay_jobs=replay_jobs)
    ts = _streamed_timeseries(pipeline.analyze(log, robot=robot, options=options, chunk_samples=chunk_samples))
    # No chunk's model stays alive (a replay model that is not released keeps
    # its drive and stored results: memory growing with the log).
    assert _live_replay_closures() == before
    assert len(ts) == len(full)
    # The one-chunk replay's own error against the independent Newton–Euler
    # path sets what a chunked replay can be held to; 1e-5 m is the accepted
    # difference of exudyn against Newton–Euler (docs/accuracy.md).
    bound = max(1e-5, 2.0 * float(np.max(np.abs(full["zmp_y_m"].to_numpy() - ne["zmp_y_m"].to_numpy()))))
    for name in ("zmp_y_m", "zmp_x_m", "margin_m"):
        chunked = ts[name].to_numpy()
        assert np.max(np.abs(chunked - ne[name].to_numpy())) < bound, name
        assert np.max(np.abs(chunked - full[name].to_numpy())) < 2 * bound, name
    # The normal force that moves the ZMP by that much: M g x 2 bound / (b/2).
    force_tol = robot.total_mass_kg * GRAVITY_M_S2 * 2 * bound / (0.5 * robot.track_m)
    for name in ("fz_left_N", "fz_right_N", "fz_rear_N", "fx_left_N", "fx_right_N", "fy_front_N"):
        assert np.max(np.abs(ts[name].to_numpy() - full[name].to_numpy())) < force_tol, name


def test_exudyn_chunked_equals_one_chunk(turning, robot):
    # The 12 s turning log in 3 chunks of 4001 samples: the second starts in the
    # turn-in, the third just after the turn-out (v·ω changing). Fails if a chunk's
    # replay does not start consistently (without the pre-roll a start with
    # 2 rad/s^2 of roll acceleration is far off) or the wrong warm-up rows are
    # dropped. What remains is the replay's own noise at its Newton tolerances:
    # two replays of the same motion that start at different samples differ by
    # the order of exudyn against Newton–Euler; tolerances in _check_exudyn_chunks.
    _check_exudyn_chunks(turning, robot, 4001)


@pytest.mark.slow
def test_exudyn_chunked_equals_one_chunk_over_a_minute(turning, robot):
    # Five varied turns (60 s) in 4 chunks, as above. At these wheel speeds the
    # integrator's high-frequency oscillation flares up now and then, chunked or
    # not, at different samples, which is why the bound follows the one-chunk
    # replay's own error.
    _check_exudyn_chunks(varied(turning, 5), robot, 15000)


@pytest.mark.slow
def test_exudyn_chunks_split_over_processes(turning, robot):
    # --replay-jobs 2: each chunk of 6000 samples is itself replayed in two
    # forked parts (replay.replay_parallel). Fails if the chunked path does not
    # pass the option on consistently (tolerances in _check_exudyn_chunks).
    _check_exudyn_chunks(turning, robot, 6000, replay_jobs=2)


# --- memory -------------------------------------------------------------------


def _traced_peak(fn) -> int:
    tracemalloc.start()
    try:
        fn()
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def test_chunked_memory_does_not_grow_with_the_log(turning, robot):
    # 24 s and 240 s of log (3 and 30 chunks of 8192 samples), each built
    # before tracing, through the chunks analyze streams. Fails if anything is
    # kept per chunk (results, the raw window not trimmed): the peak of ten
    # times the samples would be ~10x, while a bounded working set gives ~1x
    # (allow 1.5x).
    short, long_ = varied(turning, 2), varied(turning, 20)

    def run(log):
        return lambda: [None for _ in chunks.iter_timeseries(log, robot, solver="newton-euler", cutoff_hz=5.0,
                                                             rate_hz=None, chunk_samples=8192)]

    assert _traced_peak(run(long_)) < 1.5 * _traced_peak(run(short))


def test_streamed_reading_memory_does_not_grow_with_the_file(tmp_path):
    # The same text, 20x and 200x the turning log's first 1200 rows (24k and
    # 240k rows), validated and read in 1 MB blocks. Fails if the reader holds
    # more than its block and the time stamps (8 bytes per sample).
    head, rows = _rows_text(TURNING, 1200)
    times = [float(r.split(",", 1)[0]) for r in rows]
    rest = [r.split(",", 1)[1] for r in rows]

    def write(path, copies):
        with open(path, "w") as fh:
            fh.write("\n".join(head) + "\n")
            for k in range(copies):
                fh.write("\n".join(f"{1.2 * k + t!r},{r}" for t, r in zip(times, rest)) + "\n")
        return path

    small, large = write(tmp_path / "small.csv", 20), write(tmp_path / "large.csv", 200)

    def run(path):
        return lambda: [len(b) for b in LogStream(path, block_bytes=1 << 20).blocks()]

    assert _traced_peak(run(large)) < 1.5 * _traced_peak(run(small))


def test_block_reader_is_read_log(varied_csv):
    # read_log is the concatenation of the blocks of one pass. Fails if a
    # block's samples differ from read_log's rows in any bit.
    ref = read_log(varied_csv).samples
    got = pd.concat(list(BlockReader(varied_csv, block_bytes=5000)), ignore_index=True)
    pd.testing.assert_frame_equal(got, ref, check_exact=True)


def test_numbers_read_as_python_float_reads_them(tmp_path):
    # Plain numeric rows are parsed at once by pandas' C reader, others cell by
    # cell. Reference: float() of each cell's text. Fails if any value differs
    # in a bit (a conversion that is not correctly rounded), whatever the
    # spelling (repr, 17 and 25 digits, fixed point, leading '+', '.5', '1.'),
    # or if a row that needs the cell-by-cell path (a space) reads differently.
    rng = np.random.default_rng(11)
    x = rng.normal(size=3000) * 10.0 ** rng.integers(-30, 30, 3000)
    spell = [repr, lambda v: "%.17g" % v, lambda v: "%.25e" % v, lambda v: "%.9f" % v,
             lambda v: ("+" if v >= 0 else "") + repr(v), lambda v: repr(v).replace("0.", ".", 1)]
    cells = [spell[k % len(spell)](float(v)) for k, v in enumerate(x)]
    cells[7], cells[8] = "1.", ".5"
    lines = ["time_s,roll_rad,wheel_left_rad_s,wheel_right_rad_s"]
    lines += [f"{k * 1e-3!r},{c},0,0" if k != 2500 else f"{k * 1e-3!r}, {c},0,0" for k, c in enumerate(cells)]
    path = tmp_path / "spellings.csv"
    path.write_text("\n".join(lines) + "\n")
    got = read_log(path).samples["roll_rad"].to_numpy()
    ref = np.array([float(c) for c in cells])
    assert np.array_equal(got.view(np.uint64), ref.view(np.uint64))


# --- outputs ------------------------------------------------------------------


def test_plot_rows_keep_each_buckets_minimum_and_maximum():
    # The figures of a streamed log get min/max rows per bucket, the buckets
    # decimate uses on the whole signal. Fails if a point decimate would draw
    # for the whole log (its peaks) is missing, whatever the blocks.
    rng = np.random.default_rng(5)
    n = 30001
    ts = pd.DataFrame({"time_s": np.arange(n) * 1e-3, "a": rng.normal(size=n), "b": np.cumsum(rng.normal(size=n))})
    ts.loc[12345, "a"] = 50.0
    ts.loc[777, "b"] = np.nan
    rows = report.PlotRows(n)
    start = 0
    for size in (1000, 7, 5000, 1, 9000, 20000):
        part = ts.iloc[start:start + size]
        if len(part):
            rows.add(part)
        start += size
    got = rows.frame()
    for name in ("a", "b"):
        t, y = report.decimate(ts["time_s"].to_numpy(), ts[name].to_numpy())
        kept = set(zip(got["time_s"], got[name].fillna(-1e300)))
        assert all((ti, -1e300 if np.isnan(yi) else yi) in kept for ti, yi in zip(t, y)), name
    assert got["a"].max() == 50.0


def _compare_summaries(a, b, path="summary"):
    if isinstance(a, dict):
        assert a.keys() == b.keys(), path
        for key in a:
            _compare_summaries(a[key], b[key], f"{path}.{key}")
    elif isinstance(a, list):
        assert len(a) == len(b), path
        for k, (x, y) in enumerate(zip(a, b)):
            _compare_summaries(x, y, f"{path}[{k}]")
    elif isinstance(a, float) and isinstance(b, float):
        # Round-off of the chunked solve (see the tolerances above), relative
        # to the value for forces and moments of tens of newtons.
        assert abs(a - b) <= 2e-6 + 1e-8 * abs(a), (path, a, b)
    else:
        assert a == b, (path, a, b)


def test_streamed_report_equals_the_held_report(varied_csv, robot, tmp_path):
    # write_report of a streamed analysis (3 chunks of 10000) against that of
    # the held one of the same 24 s file. Fails if summary.json differs beyond
    # round-off, timeseries.csv differs beyond its 9 digits, a report file is
    # missing, a temporary is left behind, or progress is not 0..1 in order.
    ref = pipeline.analyze(varied_csv, robot=robot, options=NE)
    ref_page = report.write_report(ref, None, tmp_path / "memory")
    seen = []
    analysis = pipeline.analyze(varied_csv, robot=robot, options=NE, chunk_samples=10000, progress=seen.append)
    page = report.write_report(analysis, None, tmp_path / "long")
    assert page == tmp_path / "long" / "varied24" / "report.html"
    assert sorted(p.name for p in page.parent.iterdir()) == sorted(report.REPORT_FILES)
    assert [p.name for p in (tmp_path / "long").iterdir()] == ["varied24"]
    assert analysis.chunks == 3 and seen == sorted(seen) and seen[-1] == 1.0
    _compare_summaries(json.loads((ref_page.parent / "summary.json").read_text()),
                       json.loads((page.parent / "summary.json").read_text()))
    a = pd.read_csv(ref_page.parent / "timeseries.csv")
    b = pd.read_csv(page.parent / "timeseries.csv")
    assert list(a.columns) == list(b.columns) == list(ref.timeseries.columns)
    numeric = a.select_dtypes("number").columns
    # 9 significant digits: a round-off difference can move the last one.
    np.testing.assert_allclose(b[numeric].to_numpy(), a[numeric].to_numpy(), rtol=1e-8, atol=FORCE_TOL_N)
    assert (a["lift_off"] == b["lift_off"]).all()
    # The events of the streamed analysis are found once, from every sample.
    assert analysis.events is analysis.events
    assert [f.kind for f in analysis.events.flags] == [f.kind for f in ref.events.flags]


def test_cli_streams_long_logs(tmp_path, monkeypatch, capsys):
    # --chunk-samples streams a log; without it, a log of more lines than
    # LONG_LOG_SAMPLES is streamed by itself. Fails if either is not streamed
    # in the chunks asked for, or the streamed run does not write a complete
    # report.
    out = tmp_path / "cli"
    rc = main([str(TURNING), "--out", str(out), "--solver", "newton-euler", "--chunk-samples", "5000"])
    assert rc == 0
    assert "analysed in 3 chunk(s) of 5000 samples" in capsys.readouterr().out
    assert sorted(p.name for p in (out / "turning_default").iterdir()) == sorted(report.REPORT_FILES)

    monkeypatch.setattr(chunks, "LONG_LOG_SAMPLES", 1000)
    monkeypatch.setattr(chunks, "DEFAULT_CHUNK_SAMPLES", 6000)
    assert pipeline.is_long_log(TURNING) is True
    assert main([str(TURNING), "--out", str(out), "--solver", "newton-euler"]) == 0
    assert "analysed in 3 chunk(s) of 6000 samples" in capsys.readouterr().out
    monkeypatch.setattr(chunks, "LONG_LOG_SAMPLES", 10**9)
    assert pipeline.is_long_log(TURNING) is False
