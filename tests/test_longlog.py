"""Long logs in bounded memory (zmp_analysis.analysis.longlog): chunked results equal unchunked ones."""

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

from zmp_analysis.analysis import events, longlog, pipeline
from zmp_analysis.dynamics import kinematics
from zmp_analysis.reporting import report
from zmp_analysis.cli.app import main
from zmp_analysis.io.logfile import LogData, PhysicalLimits, read_log, write_log
from zmp_analysis.model import GRAVITY_M_S2, load_robot

ROOT = Path(__file__).resolve().parents[1]
TURNING = ROOT / "logs" / "turning_default.csv"
DATA = ROOT / "tests" / "data"
NE = pipeline.AnalysisOptions(solver="newton-euler")
EXUDYN = pipeline.AnalysisOptions(solver="exudyn")

# Chunked against unchunked Newton–Euler. What is left after the overlap is the
# zero-phase filter's round-off: a chunk's filter states and the whole log's
# differ by ulps once the edge transient has decayed (measured 1e-14 of the
# signal), and the spline's second derivative amplifies that by 1/dt^2 to
# ~6e-9 rad/s^2 of roll acceleration, J θ'' / (M g) ~ 2e-10 m of ZMP. 1e-9 m
# leaves a factor 5; a chunking error (an edge transient, an integral not
# continued) is 1e-4 of the signal or more. Forces: M g x 1e-9 m / (b/2) = 2e-6 N.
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
    except Exception as exc:  # noqa: BLE001 - the outcome is compared, whatever it is
        return ("error", type(exc).__name__, str(exc))


def _read_log(path, limits=None):
    log = read_log(path, limits=limits)
    return log.samples.to_numpy().tobytes(), tuple(log.samples.columns), log.metadata


def _stream(path, block_bytes, limits=None):
    s = longlog.LogStream(path, block_bytes=block_bytes, limits=limits)
    frame = pd.concat(list(s.blocks()), ignore_index=True)
    return frame.to_numpy().tobytes(), tuple(frame.columns), s.metadata


def _assert_columns_equal(got: pd.DataFrame, ref: pd.DataFrame):
    assert list(got.columns) == list(ref.columns)
    for name in ref.columns:
        a, b = got[name].to_numpy(), ref[name].to_numpy()
        if a.dtype.kind != "f":
            assert np.array_equal(a, b), name
            continue
        if name == "time_s":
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


# --- the overlap and the grid ----------------------------------------------


def test_overlap_is_the_filter_decay_length():
    # Fails if the overlap no longer covers the filter's impulse response down to
    # EDGE_DECAY (a changed filter order or cutoff rule), or grossly exceeds it.
    dt, fc = 1e-3, kinematics.DEFAULT_CUTOFF_HZ
    overlap = longlog.overlap_samples(dt, fc)
    filter_part = overlap - longlog.SPLINE_EDGE_SAMPLES
    # Independent figure: the slowest pole pair of the analog Butterworth of
    # order N decays as exp(-2π fc sin(π/2N) t), so its envelope falls to
    # EDGE_DECAY after ln(1/EDGE_DECAY) / (2π fc sin(π/2N)) = 3.26 s at 5 Hz;
    # the discrete response's residues add a little.
    rate = 2 * math.pi * fc * math.sin(math.pi / (2 * kinematics.FILTER_ORDER))
    analog = math.log(1 / longlog.EDGE_DECAY) / rate / dt
    assert analog < filter_part < 1.1 * analog
    sos = signal.butter(kinematics.FILTER_ORDER, fc, btype="low", fs=1 / dt, output="sos")
    h = np.abs(signal.sosfilt(sos, np.r_[1.0, np.zeros(3 * overlap)]))
    assert h[filter_part:].max() < longlog.EDGE_DECAY * h.max()
    assert overlap == 3357  # the figure the module notes state
    # The spline margin: end-condition influence 2 - sqrt(3) per knot.
    assert (2 - math.sqrt(3)) ** longlog.SPLINE_EDGE_SAMPLES < longlog.EDGE_DECAY


@pytest.mark.parametrize("rate_hz", [None, 997.0])
def test_chunk_grid_is_the_whole_logs_grid(turning, robot, rate_hz):
    # Jittered stamps: the median step and the stretching to the last stamp
    # matter. Fails if the grid built for a chunk differs from the grid
    # kinematics builds for the whole log in any bit (time stamps, step, length).
    rng = np.random.default_rng(7)
    s = turning.samples.copy()
    s["time_s"] = s["time_s"].to_numpy() + rng.uniform(-2e-4, 2e-4, len(s)) * (np.arange(len(s)) > 0)
    log = LogData(s, turning.metadata, None)
    traj = kinematics.prescribe(log, robot, rate_hz=rate_hz)
    grid = longlog._Grid.of(longlog.open_log(log), rate_hz, "log")
    assert grid.n == len(traj) and grid.dt_s == traj.dt_s
    for a, b in ((0, 1000), (1000, 5001), (5001, grid.n), (0, grid.n), (grid.n - 1, grid.n)):
        assert np.array_equal(grid.times(a, b), traj.time_s[a:b]), (a, b)


# --- reading ----------------------------------------------------------------


@pytest.fixture(scope="module")
def varied_csv(turning, tmp_path_factory):
    """24 s of the varied log as a CSV file."""
    path = tmp_path_factory.mktemp("csv") / "varied24.csv"
    write_log(varied(turning, 2), path)
    return path


def test_stream_reads_what_read_log_reads(varied_csv):
    # Fails if a block boundary, the fast pandas parse or the unit conversion
    # changes any sample bit, or the statistics the grid needs differ.
    ref = read_log(varied_csv)
    t = ref.time_s
    for block_bytes in (65536, longlog.READ_BLOCK_BYTES):
        s = longlog.LogStream(varied_csv, block_bytes=block_bytes)
        got = pd.concat(list(s.blocks()), ignore_index=True)
        pd.testing.assert_frame_equal(got, ref.samples, check_exact=True)
        assert s.metadata == ref.metadata and s.columns == tuple(ref.samples.columns)
        assert (s.n_samples, s.time_first_s, s.time_last_s) == (len(ref), t[0], t[-1])
        assert s.median_step_s == float(np.median(np.diff(t)))


@pytest.mark.parametrize("path", sorted(DATA.glob("*.csv")), ids=lambda p: p.name)
def test_stream_refuses_the_bundled_bad_logs_as_read_log(path):
    # Fails if the streamed reader accepts what read_log refuses (or the
    # reverse), or words the one-line message differently.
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


# What read_log reports first where a file has several defects (with limits for "gap" ones).
FIRST_REPORTED = {
    "nan_then_ragged": "ragged row",
    "numeric_then_nan": "non-numeric cell",
    "time_then_nan": "NaN or inf",
    "nul_after_ragged": "NUL byte",
    "bad_utf8_after_ragged": "non-UTF-8",
    "roll_beyond_then_gap": "time gap",
}


@pytest.mark.parametrize("name", list(_defects()))
def test_stream_refuses_defects_in_later_blocks_as_read_log(name, tmp_path):
    # 4 kB blocks: the defects sit in different blocks. read_log reports by
    # kind (binary, then the header, ragged rows, non-numeric cells, NaN, time
    # order, count, physical limits); fails if the streamed reader reports
    # another defect first, or words it differently.
    data = _defects()[name]
    path = tmp_path / f"{name}.csv"
    path.write_bytes(data.replace("\udcff".encode("utf-8", "surrogatepass"), b"\xff"))
    for limits in (None, pipeline.physical_limits(NE)):
        ref = _outcome(lambda: _read_log(path, limits))
        assert _outcome(lambda: _stream(path, 4096, limits)) == ref, limits
    if name.startswith("valid") or name == "blank_lines":
        assert ref[0] == "ok"
    if name in FIRST_REPORTED:
        assert FIRST_REPORTED[name] in ref[2]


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
        assert _outcome(lambda: _stream(path, block_bytes, limits)) == ref, data


def test_stream_agrees_with_read_log_on_damaged_logs(tmp_path):
    # Random bytes, cells, separators, line breaks and swapped rows in a 120-row
    # log read in blocks of 7 to 1000 bytes, with and without physical limits.
    # Fails on any file where the two readers disagree.
    _check_fuzz(100, 11, tmp_path)


@pytest.mark.slow
def test_stream_agrees_with_read_log_on_many_damaged_logs(tmp_path):
    # As above, 3000 files.
    _check_fuzz(3000, 12, tmp_path)


# --- Newton–Euler: chunked equals unchunked ---------------------------------

CHUNK = 5000  # 24 chunks over 120 s: 23 boundaries, each inside or near a turn


@pytest.fixture(scope="module")
def ne_pair(turning, robot):
    log = varied(turning, 10)
    full = pipeline.analyze(log, robot, options=NE)
    # The chunked trajectories with the cutoff the whole log chose (auto).
    chunks = list(longlog.iter_trajectories(log, robot, cutoff_hz=full.cutoff_hz, chunk_samples=CHUNK))
    ts = pd.concat(list(longlog.iter_timeseries(log, robot, NE, chunk_samples=CHUNK)))
    return full, chunks, ts


def test_newton_euler_chunked_equals_unchunked(ne_pair):
    # Tolerances at the top of this file. Fails if the overlap is too short,
    # the grid, the resampling or a logged column is chunked differently, or
    # a chunk's rows land in the wrong place.
    full, chunks, ts = ne_pair
    assert len(chunks) == 24
    assert np.array_equal(ts.index.to_numpy(), np.arange(len(full.timeseries)))
    _assert_columns_equal(ts.reset_index(drop=True), full.timeseries)
    assert float(np.max(np.abs(ts["zmp_y_m"].to_numpy() - full.timeseries["zmp_y_m"].to_numpy()))) < ZMP_TOL_M


@pytest.mark.parametrize("settings", [{"cutoff_hz": None}, {"cutoff_hz": 2.0}, {"rate_hz": 1234.5, "cutoff_hz": 8.0}],
                         ids=["unfiltered", "2Hz", "1234.5Hz-grid"])
def test_newton_euler_chunked_with_other_cutoffs_and_rates(turning, robot, settings):
    # A lower cutoff needs a longer overlap (2 Hz: 8.3 s), another rate a grid
    # that is not the log's own, no filter only the splines' margin. Fails if
    # the overlap or the grid rule is right for the defaults only. Chunks of
    # 3000 samples, shorter than the overlap; tolerances as above.
    log = varied(turning, 2)
    options = pipeline.AnalysisOptions(solver="newton-euler", **settings)
    full = pipeline.analyze(log, robot, options=options).timeseries
    ts = pd.concat(list(longlog.iter_timeseries(log, robot, options, chunk_samples=3000)))
    _assert_columns_equal(ts.reset_index(drop=True), full)


def test_every_trajectory_field_is_continued_across_chunks(ne_pair):
    # Generic over the fields of Trajectory: fails if a field is added that a
    # chunk cannot compute locally (e.g. another integral from the start) and
    # longlog does not continue it.
    full, chunks, _ = ne_pair
    for f in kinematics.Trajectory.__dataclass_fields__.values():
        ref = getattr(full.trajectory, f.name)
        if not isinstance(ref, np.ndarray):
            assert all(getattr(c.trajectory, f.name) == ref for c in chunks), f.name
            continue
        got = np.concatenate([getattr(c.trajectory, f.name) for c in chunks])
        tol = RELATIVE_TOL * max(1.0, float(np.max(np.abs(ref))))
        assert float(np.max(np.abs(got - ref))) <= tol, f.name


def test_heading_and_path_continue_across_chunk_boundaries(ne_pair):
    # Fails if a chunk restarts heading, wheel angles or position at zero or
    # at a wrong offset or rotation: every boundary would show a jump. The
    # steps across a boundary must be the whole log's to round-off
    # (1e-9 rad or m: the values reach 1e3 rad and 10 m, whose ulps are 1e-13).
    full, chunks, _ = ne_pair
    for prev, nxt in zip(chunks, chunks[1:]):
        k = nxt.start
        for name in longlog.INTEGRATED_FIELDS + longlog.POSITION_FIELDS:
            whole = getattr(full.trajectory, name)
            step = getattr(nxt.trajectory, name)[0] - getattr(prev.trajectory, name)[-1]
            assert abs(step - (whole[k] - whole[k - 1])) < 1e-9, (name, k)
    yaw = chunks[-1].trajectory.yaw_rad[-1]
    assert abs(yaw) > 10.0  # ten left turns: a restarted heading would be far off
    assert abs(yaw - full.trajectory.yaw_rad[-1]) < 1e-9


# --- exudyn: chunked equals unchunked ---------------------------------------


def _live_replay_closures() -> int:
    """Functions made inside zmp_analysis.dynamics.replay (a model's drive) still alive."""
    gc.collect()
    return sum(1 for o in gc.get_objects()
               if isinstance(o, types.FunctionType) and o.__module__ == "zmp_analysis.dynamics.replay"
               and "<locals>" in o.__qualname__)


def _check_exudyn_chunks(log, robot, chunk_samples, replay_jobs=1):
    """Chunked exudyn against unchunked exudyn and against Newton–Euler."""
    full = pipeline.analyze(log, robot, options=EXUDYN).timeseries
    ne = pipeline.analyze(log, robot, options=NE).timeseries
    before = _live_replay_closures()
    chunked = pipeline.AnalysisOptions(solver="exudyn", replay_jobs=replay_jobs)
    ts = pd.concat(list(longlog.iter_timeseries(log, robot, chunked, chunk_samples=chunk_samples)))
    # No chunk's model stays alive (a replay model that is not released keeps
    # ~0.6 kB per sample: 2.3 GB over an hour of chunks).
    assert _live_replay_closures() == before
    assert len(ts) == len(full)
    # The unchunked replay's own error against the independent Newton–Euler
    # path sets what a chunked replay can be held to; 1e-5 m is the README's
    # acceptance of exudyn against Newton–Euler.
    bound = max(1e-5, 2.0 * float(np.max(np.abs(full["zmp_y_m"].to_numpy() - ne["zmp_y_m"].to_numpy()))))
    for name in ("zmp_y_m", "zmp_x_m", "margin_m"):
        chunked = ts[name].to_numpy()
        assert np.max(np.abs(chunked - ne[name].to_numpy())) < bound, name
        assert np.max(np.abs(chunked - full[name].to_numpy())) < 2 * bound, name
    # The normal force that moves the ZMP by that much: M g x 2 bound / (b/2).
    force_tol = robot.total_mass_kg * GRAVITY_M_S2 * 2 * bound / (0.5 * robot.track_m)
    for name in ("fz_left_N", "fz_right_N", "fz_rear_N", "fx_left_N", "fx_right_N", "fy_front_N"):
        assert np.max(np.abs(ts[name].to_numpy() - full[name].to_numpy())) < force_tol, name


def test_exudyn_chunked_equals_unchunked(turning, robot):
    # The 12 s turning log in 3 chunks of 4001 samples: the second starts in the
    # turn-in, the third just after the turn-out (v·ω changing). Fails if a chunk's
    # replay does not start consistently (without the pre-roll a start with
    # 2 rad/s^2 of roll acceleration is 77 mm off) or the wrong warm-up rows are
    # dropped. What remains is the replay's own noise at its Newton tolerances:
    # two replays of the same motion that start at different samples differ by
    # ~1e-6 m of ZMP here (measured 8e-7 m), the order of exudyn against
    # Newton–Euler (6e-7 m); tolerances in _check_exudyn_chunks.
    _check_exudyn_chunks(turning, robot, 4001)


@pytest.mark.slow
def test_exudyn_chunked_equals_unchunked_over_a_minute(turning, robot):
    # Five varied turns (60 s) in 4 chunks, as above. At these wheel speeds the
    # integrator's high-frequency oscillation flares up now and then (1.1e-5 m
    # of ZMP against Newton–Euler, chunked or not, at different samples), which
    # is why the bound follows the unchunked replay's own error.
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
    # before tracing. Fails if anything is kept per chunk (results, the raw
    # window not trimmed): the peak of ten times the samples would be ~10x,
    # while a bounded working set gives ~1x (allow 1.5x).
    short, long_ = varied(turning, 2), varied(turning, 20)

    def run(log):
        return lambda: [None for _ in longlog.iter_timeseries(log, robot, NE, chunk_samples=8192)]

    assert _traced_peak(run(long_)) < 1.5 * _traced_peak(run(short))


def test_streamed_reading_memory_does_not_grow_with_the_file(tmp_path):
    # The same text, 20x and 200x the turning log's first 1200 rows (24k and
    # 240k rows), read in 1 MB blocks. Fails if the reader holds more than its
    # block (e.g. the step histogram or the lines grow with the file).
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
        return lambda: [len(b) for b in longlog.LogStream(path, block_bytes=1 << 20).blocks()]

    assert _traced_peak(run(large)) < 1.5 * _traced_peak(run(small))


# --- outputs ------------------------------------------------------------------


def test_csv_text_is_pandas_to_csv():
    # Fails if the fast writer's timeseries.csv differs by one character from
    # report.py's ts.to_csv(float_format="%.9g"), including NaN, inf, -0 and bools.
    rng = np.random.default_rng(3)
    ts = pd.DataFrame({
        "time_s": np.arange(50) * 1e-3,
        "zmp_y_m": rng.normal(0, 1e-2, 50),
        "fz_left_N": rng.normal(200, 50, 50) * 10.0 ** rng.integers(-12, 12, 50),
        "lift_off": rng.random(50) < 0.3,
        "count": np.arange(50),
    })
    ts.loc[3, "zmp_y_m"] = np.nan
    ts.loc[4, "zmp_y_m"] = -0.0
    ts.loc[5, "fz_left_N"] = np.inf
    for header in (True, False):
        assert longlog._csv_text(ts, header) == ts.to_csv(index=False, header=header, float_format="%.9g",
                                                          lineterminator="\n")


def test_plot_frame_keeps_each_buckets_minimum_and_maximum():
    # The figures of a long log get min/max rows per bucket, the buckets
    # report.decimate uses on the whole signal. Fails if a point report.py
    # would draw for the whole log (its peaks) is missing, whatever the chunking.
    rng = np.random.default_rng(5)
    n = 30001
    ts = pd.DataFrame({"time_s": np.arange(n) * 1e-3, "a": rng.normal(size=n), "b": np.cumsum(rng.normal(size=n))})
    ts.loc[12345, "a"] = 50.0
    ts.loc[777, "b"] = np.nan
    frame = longlog._MinMaxFrame(n)
    start = 0
    for size in (1000, 7, 5000, 1, 9000, 20000):
        part = ts.iloc[start:start + size]
        if len(part):
            frame.add(part)
        start += size
    got = frame.frame()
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


def test_long_report_equals_the_in_memory_report(varied_csv, robot, tmp_path):
    # write_long_report (3 chunks of 10000) against analyze + write_report on
    # the same 24 s file. Fails if summary.json differs beyond round-off, the
    # chunk-by-chunk timeseries.csv differs beyond its 9 digits, a report file
    # is missing, a temporary is left behind, or progress is not 0..1 in order.
    ref = pipeline.analyze(varied_csv, robot, options=NE)
    ref_page = report.write_report(ref, events.find_events(ref), tmp_path / "memory")
    seen = []
    analysis, found, page = longlog.write_long_report(varied_csv, tmp_path / "long", robot, NE,
                                                      chunk_samples=10000, progress=seen.append)
    assert page == tmp_path / "long" / "varied24" / "report.html"
    assert sorted(p.name for p in page.parent.iterdir()) == sorted(report.REPORT_FILES)
    assert [p.name for p in (tmp_path / "long").iterdir()] == ["varied24"]
    assert analysis.chunks == 3 and seen == sorted(seen) and seen[-1] == 1.0
    _compare_summaries(json.loads((ref_page.parent / "summary.json").read_text()),
                       json.loads((page.parent / "summary.json").read_text()))
    a = pd.read_csv(ref_page.parent / "timeseries.csv")
    b = pd.read_csv(page.parent / "timeseries.csv")
    assert list(a.columns) == list(b.columns) == list(analysis.columns)
    numeric = a.select_dtypes("number").columns
    # 9 significant digits: a round-off difference can move the last one.
    np.testing.assert_allclose(b[numeric].to_numpy(), a[numeric].to_numpy(), rtol=1e-8, atol=FORCE_TOL_N)
    assert (a["lift_off"] == b["lift_off"]).all()
    # The figures' frame holds the extremes of every signal.
    for name in ("zmp_y_m", "fz_left_N", "roll_rad", "lateral_accel_m_s2"):
        assert analysis.plot_timeseries[name].max() == pytest.approx(a[name].max(), abs=1e-6)
        assert analysis.plot_timeseries[name].min() == pytest.approx(a[name].min(), abs=1e-6)


def test_cli_takes_the_chunked_path(tmp_path, monkeypatch, capsys):
    # --chunk-samples forces the chunked path; without it, a log of more rows
    # than LONG_LOG_SAMPLES takes it by itself. Fails if either does not reach
    # longlog, or the chunked run does not write a complete report.
    out = tmp_path / "cli"
    rc = main([str(TURNING), "--out", str(out), "--solver", "newton-euler", "--chunk-samples", "5000"])
    assert rc == 0
    assert "analysed in 3 chunk(s) of 5000 samples" in capsys.readouterr().out
    assert sorted(p.name for p in (out / "turning_default").iterdir()) == sorted(report.REPORT_FILES)

    calls = []

    def fake(path, out_dir, **kwargs):
        calls.append(kwargs["chunk_samples"])
        raise ValueError("stop here")

    monkeypatch.setattr(longlog, "write_long_report", fake)
    monkeypatch.setattr(longlog, "LONG_LOG_SAMPLES", 1000)
    assert main([str(TURNING), "--out", str(out), "--solver", "newton-euler"]) == 2
    assert calls == [None]
    monkeypatch.setattr(longlog, "LONG_LOG_SAMPLES", 10**9)
    assert longlog.is_long_log(TURNING) is False
