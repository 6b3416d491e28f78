"""ROS bags as logs: analysed like the CSV they were recorded from.

The bags are written here, from the bundled logs, with rosbags' writers
(tests/bag_fixtures.py): an IMU quaternion about x, JointState by joint name,
Float64 without a header; header stamps equal to the log's time_s. The reference
is always the CSV analysis of the same log, which never touches the bag code.
"""

import json
import math

import numpy as np
import pytest

pytest.importorskip("rosbags")

from zmp_analysis import AnalysisOptions, analyze
from zmp_analysis.cli.app import main
from zmp_analysis.io import LogData, read_log
from zmp_analysis.io.datasets import log_path
from zmp_analysis.io.topics import example_topic_map_path, load_topics
from zmp_analysis.reporting.batch import expand_paths, run_batch

from bag_fixtures import storage_file, write_bag, write_records

TOPICS = example_topic_map_path()
OPTIONS = AnalysisOptions(solver="newton-euler", cutoff_hz=5.0)
BAG_NAMES = {"mcap": "turn_mcap", "sqlite3": "turn_sqlite3", "ros1": "turn.bag"}


@pytest.fixture(scope="module")
def turning():
    return read_log(log_path("turning_default"))


def _short(log, seconds=3.0) -> LogData:
    rows = log.samples[log.samples["time_s"] <= seconds].reset_index(drop=True)
    return LogData(rows, dict(log.metadata))


@pytest.fixture(scope="module")
def turn_in(turning):
    """The first 6 s of the turning log: the turn-in and its overshoot flag."""
    return _short(turning, 6.0)


@pytest.fixture(scope="module")
def bags(turn_in, tmp_path_factory):
    folder = tmp_path_factory.mktemp("bags")
    return {kind: write_bag(turn_in, folder / name, kind) for kind, name in BAG_NAMES.items()}


def _flags(analysis):
    return [(f.kind, f.time_s) for f in analysis.events.flags]


def _check_same_analysis(bag, reference, flags: int):
    # The bag holds the CSV's samples: header stamps are time_s in whole nanoseconds
    # (the CSV's times come back to within 2e-15 s) and the roll goes through a
    # quaternion and atan2 (1e-17 rad), which move the ZMP by ~1e-12 m. 1e-9 m leaves
    # room for that round-off, while anything lost on the bag path (a sample, a sign,
    # a joint swapped) moves the ZMP by millimetres.
    ts, ref = bag.timeseries, reference.timeseries
    assert len(ts) == len(ref)
    for column in ("zmp_y_m", "zmp_x_m", "margin_m"):
        assert np.max(np.abs(ts[column].to_numpy() - ref[column].to_numpy())) < 1e-9, column
    # 1e-9 m of ZMP is ~1e-6 N of normal force at these loads
    assert np.max(np.abs(ts["fz_left_N"].to_numpy() - ref["fz_left_N"].to_numpy())) < 1e-6
    assert _flags(bag) == _flags(reference) and len(_flags(bag)) == flags


@pytest.mark.parametrize("kind", list(BAG_NAMES))
def test_bag_analyses_to_the_csv_zmp(kind, bags, turn_in):
    reference = analyze(turn_in, options=OPTIONS)
    _check_same_analysis(analyze(bags[kind], topics=TOPICS, options=OPTIONS), reference, flags=1)


@pytest.mark.slow
@pytest.mark.parametrize("kind", list(BAG_NAMES))
def test_whole_turning_bag_analyses_to_the_csv_zmp(kind, turning, tmp_path):
    # The whole bundled log (12 s, both transients), against the CSV file's own analysis.
    bag = write_bag(turning, tmp_path / BAG_NAMES[kind], kind)
    reference = analyze(log_path("turning_default"), options=OPTIONS)
    _check_same_analysis(analyze(bag, topics=TOPICS, options=OPTIONS), reference, flags=2)


def test_bag_columns_equal_the_logs(bags, turn_in):
    # The grid topic's values are taken as recorded; the others are interpolated at
    # their own stamps, where linear interpolation returns the sample itself.
    log = read_log(bags["mcap"], topics=TOPICS)
    for column in log.samples.columns:
        diff = np.max(np.abs(log.samples[column].to_numpy() - turn_in.samples[column].to_numpy()))
        assert diff < (1e-14 if column in ("time_s", "roll_rad") else 1e-300), (column, diff)
    assert log.name == "turn_mcap"
    assert log.metadata["recording_format"] == "rosbag2 directory, mcap storage"
    assert "/imu/data sensor_msgs/msg/Imu 6001 messages, header stamps 0.000000000 s..6.000000000 s" \
        in log.metadata["topics"]
    assert "/posture/tau std_msgs/msg/Float64 6001 messages, receive stamps" in log.metadata["topics"]
    assert log.source_columns["wheel_left_rad_s"] == "/joint_states velocity[wheel_left]"


def test_lone_storage_file_reads_as_its_directory(bags):
    # A .mcap or .db3 outside its rosbag2 directory is the same recording.
    for kind in ("mcap", "sqlite3"):
        whole = read_log(bags[kind], topics=TOPICS)
        lone = read_log(storage_file(bags[kind]), topics=TOPICS)
        assert lone.samples.equals(whole.samples)


@pytest.mark.parametrize("every", [{"imu_every": 5}, {"joints_every": 5}], ids=["imu_200Hz", "joints_200Hz"])
def test_slow_topic_is_resampled_within_a_millimetre(every, turn_in, tmp_path):
    # One topic at 200 Hz (every 5th sample), the others at 1 kHz: the grid is the
    # fast topics' stamps and the slow topic's fields are interpolated linearly
    # between samples 5 ms apart. Below the 5 Hz cutoff that is off by at most
    # (pi f dt)^2/2 of a component's amplitude (0.3 %), so the ZMP stays well within
    # 1 mm of the CSV's, a tenth of the 10 mm overshoot threshold. (The joint states
    # carry the strokes the model's roll comes from, so their rate matters more than
    # the IMU's.)
    bag = write_bag(turn_in, tmp_path / "slow", "mcap", **every)
    analysis = analyze(bag, topics=TOPICS, options=OPTIONS)
    reference = analyze(turn_in, options=OPTIONS)
    meta = analysis.log.metadata
    slow = "/imu/data" if "imu_every" in every else "/joint_states"
    fast = "/joint_states" if "imu_every" in every else "/imu/data"
    assert f"{slow} sensor_msgs/msg/" in meta["topics"] and " 1201 messages" in meta["topics"]
    assert meta["resampling"].startswith(f"onto the stamps of {fast} (1000 Hz)")
    diff = np.abs(analysis.timeseries["zmp_y_m"].to_numpy() - reference.timeseries["zmp_y_m"].to_numpy())
    print(f"{slow} at 200 Hz: max |zmp_y - csv| = {diff.max():.3g} m")
    assert 0 < diff.max() < 1e-3  # > 0: interpolated, not copied
    assert "overshoot" in [k for k, _ in _flags(analysis)]


def test_rate_hz_gives_a_uniform_grid(turning, tmp_path):
    # rate_hz = 500 on a 1 kHz recording: the grid falls on every other sample, where
    # interpolation returns the recorded values exactly.
    log = _short(turning)
    bag = write_bag(log, tmp_path / "b", "mcap")
    document = {"rate_hz": 500, **{c.column: {"topic": c.topic, "field": c.field}
                                   for c in load_topics(TOPICS).columns}}
    read = read_log(bag, topics=document)
    assert np.allclose(np.diff(read.time_s), 0.002, rtol=0, atol=1e-12)
    assert len(read) == 1501
    every_other = log.samples.iloc[::2].reset_index(drop=True)
    assert np.max(np.abs(read.samples["roll_rad"] - every_other["roll_rad"])) < 1e-15
    assert read.samples["wheel_left_rad_s"].equals(every_other["wheel_left_rad_s"])
    assert read.metadata["resampling"].startswith("onto a uniform 500 Hz grid")


def test_receive_stamps_and_header_stamps(turning, tmp_path):
    # The IMU's messages arrive 3 ms after their header stamp. With the header
    # stamps the log is the recorded one; with stamp = "receive" the roll lags by
    # those 3 ms (three samples of the 1 kHz log).
    from bag_fixtures import _typestore, messages

    log = _short(turning)
    typestore = _typestore("mcap")
    records = [(t, m, ns + (3_000_000 if t == "/imu/data" else 0), msg)
               for t, m, ns, msg in messages(log, typestore)]
    records.sort(key=lambda r: r[2])
    bag = write_records(records, tmp_path / "late_imu", "mcap", typestore)
    columns = {c.column: {"topic": c.topic, "field": c.field} for c in load_topics(TOPICS).columns}
    header = read_log(bag, topics=columns)
    receive = read_log(bag, topics={"stamp": "receive", **columns})
    assert np.max(np.abs(header.samples["roll_rad"] - log.samples["roll_rad"])) < 1e-15
    roll = log.samples["roll_rad"].to_numpy()
    # receive: the grid spans the overlap (IMU from 3 ms), time_s 0 at the first IMU receive
    assert np.max(np.abs(receive.samples["roll_rad"].to_numpy() - roll[: len(receive)])) < 1e-15
    assert receive.samples["wheel_left_rad_s"].to_numpy()[0] == log.samples["wheel_left_rad_s"].to_numpy()[3]


def _rotation_quaternion(roll, pitch, yaw):
    # q = qz(yaw) * qy(pitch) * qx(roll), the ZYX (yaw-pitch-roll) convention of the field names
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (cy * cp * sr - sy * sp * cr, cy * sp * cr + sy * cp * sr, sy * cp * cr - cy * sp * sr,
            cy * cp * cr + sy * sp * sr)


def test_quaternion_fields_give_the_euler_angles(turning, tmp_path):
    # An IMU turned by known yaw, pitch and roll: .roll, .pitch, .yaw return them
    # (to round-off), whatever the other two angles are.
    from bag_fixtures import _typestore, messages

    log = _short(turning, 1.0)
    typestore = _typestore("mcap")
    records = messages(log, typestore)
    n = len(log)
    angles = {"roll": np.linspace(-0.4, 0.4, n), "pitch": np.linspace(0.3, -0.2, n),
              "yaw": np.linspace(-3.0, 3.0, n)}
    i = 0
    for _t, msgtype, _ns, msg in records:
        if msgtype == "sensor_msgs/msg/Imu":
            q = _rotation_quaternion(angles["roll"][i], angles["pitch"][i], angles["yaw"][i])
            msg.orientation.x, msg.orientation.y, msg.orientation.z, msg.orientation.w = q
            i += 1
    bag = write_records(records, tmp_path / "turned", "mcap", typestore)
    columns = {c.column: {"topic": c.topic, "field": c.field} for c in load_topics(TOPICS).columns}
    columns["pitch_rad"] = {"topic": "/imu/data", "field": "orientation.pitch"}
    columns["yaw_rad"] = {"topic": "/imu/data", "field": "orientation.yaw"}
    read = read_log(bag, topics=columns)
    for name in ("roll", "pitch", "yaw"):
        assert np.max(np.abs(read.samples[f"{name}_rad"].to_numpy() - angles[name])) < 1e-12, name


def test_cli_run_on_a_bag_shows_its_source_in_the_report(turning, tmp_path, capsys):
    bag = write_bag(_short(turning), tmp_path / "run1.bag", "ros1")
    code = main([str(bag), "--topics", str(TOPICS), "--solver", "newton-euler", "--out", str(tmp_path / "out")])
    assert code == 0, capsys.readouterr().err
    summary = json.loads((tmp_path / "out" / "run1" / "summary.json").read_text())
    meta = summary["metadata"]
    assert meta["recording"] == str(bag) and meta["recording_format"] == "ROS 1 bag"
    assert meta["topic_map"] == str(TOPICS)
    assert "/joint_states sensor_msgs/msg/JointState 3001 messages" in meta["topics"]
    assert meta["recording_span_s"] == "3.0"
    html = (tmp_path / "out" / "run1" / "report.html").read_text()
    assert "recording_format" in html and "/posture/tau std_msgs/msg/Float64 3001 messages" in html


def test_batch_over_a_folder_of_bags(turning, tmp_path):
    # A folder holding a rosbag2 directory, a ROS 1 bag and a CSV: three logs found; a
    # batch over the rosbag2 directory (one report, to keep the test short; the ROS 1
    # bag's analysis is test_bag_analyses_to_the_csv_zmp's) gives the CSV's analysis.
    log = _short(turning)
    folder = tmp_path / "day"
    folder.mkdir()
    write_bag(log, folder / "morning", "sqlite3")
    write_bag(log, folder / "noon.bag", "ros1")
    from zmp_analysis.io import write_log

    write_log(log, folder / "evening.csv")
    (folder / "notes.txt").write_text("not a log")
    assert sorted(p.name for p in expand_paths(folder)) == ["evening.csv", "morning", "noon.bag"]
    assert [p.name for p in expand_paths(str(folder / "m*"))] == ["morning"]
    result = run_batch(str(folder / "m*"), tmp_path / "out", options=OPTIONS, topics=TOPICS, progress=False)
    assert result.n_ok == 1 and result.outcomes[0].name == "morning", result.describe()
    reference = analyze(log, options=OPTIONS).timeseries["zmp_y_m"]
    for o in result.outcomes:
        assert abs(o.summary["zmp_y_m"]["max"] - reference.max()) < 1e-9
        assert abs(o.summary["zmp_y_m"]["min"] - reference.min()) < 1e-9


def test_convert_bag_to_csv_reads_back_exactly(turning, tmp_path, capsys):
    bag = write_bag(_short(turning), tmp_path / "rec", "mcap")
    out = tmp_path / "rec.csv"
    assert main(["convert", str(bag), "--topics", str(TOPICS), "--out", str(out)]) == 0
    direct = read_log(bag, topics=TOPICS)
    back = read_log(out)
    assert back.samples.equals(direct.samples)
    assert back.metadata == direct.metadata


def test_a_topic_with_a_gap_is_refused_by_the_analysis(turning, tmp_path, capsys):
    # The CSV gap rule per topic: 0.3 s without IMU messages is longer than the 0.1 s
    # (half the period of 5 Hz) the replay may interpolate across. A plain read
    # applies no limits, as for a CSV.
    from bag_fixtures import _typestore, messages

    log = _short(turning)
    typestore = _typestore("mcap")
    records = [r for r in messages(log, typestore)
               if not (r[0] == "/imu/data" and 1_000_000_000 < r[2] < 1_300_000_000)]
    bag = write_records(records, tmp_path / "gap", "mcap", typestore)
    assert len(read_log(bag, topics=TOPICS)) == 3001
    out = tmp_path / "out"
    code = main([str(bag), "--topics", str(TOPICS), "--solver", "newton-euler", "--cutoff-hz", "5",
                 "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and len(err.splitlines()) == 1, err
    assert "topic '/imu/data': gap of 0.3 s between messages 1001 and 1002" in err
    assert "header stamps 1.000000000 s, 1.300000000 s" in err and not out.exists()


def test_chunked_analysis_of_a_bag_equals_the_held_one(bags):
    held = analyze(bags["mcap"], topics=TOPICS, options=OPTIONS)
    chunked = analyze(bags["mcap"], topics=TOPICS, options=OPTIONS, chunk_samples=2000)
    zmp_y = chunked.timeseries["zmp_y_m"].to_numpy()
    assert chunked.streamed and chunked.chunks == 4
    # the chunks overlap by the filter's decay; docs/accuracy.md gives their agreement as
    # round-off of the Newton-Euler path, far below the 1e-9 m of the bag path
    diff = np.abs(zmp_y - held.timeseries["zmp_y_m"].to_numpy())
    assert diff.max() < 1e-9


_MAP = {c.column: {"topic": c.topic, "field": c.field} for c in load_topics(TOPICS).columns}


@pytest.mark.parametrize("change, problem", [
    ({"rate_hz": 0}, "rate_hz must be a number > 0 [Hz], got 0"),
    ({"stamp": "sensor"}, "stamp must be \"header\" or \"receive\", got 'sensor'"),
    ({"wheel_left_rad_s": None}, "no table for the required column(s) [wheel_left_rad_s] (or wheel_left_deg_s"),
    ({"roll_deg": {"topic": "/imu/data", "field": "orientation.roll"}}, "[roll_rad] and [roll_deg] both give roll_rad"),
    ({"tau": {"topic": "/posture/tau", "field": "data"}}, "[tau]: not a log column name with a known unit suffix"),
    ({"time_s": {"topic": "/imu/data", "field": "header.stamp.sec"}}, "[time_s]: time comes from the messages' stamps"),
    ({"tau_Nm": {"topic": "/posture/tau", "field": "data..x"}}, "[tau_Nm]: field must be a dotted path"),
    ({"tau_Nm": {"topic": "", "field": "data"}}, "[tau_Nm]: topic must be a topic name"),
    ({"rate": 5}, "unknown setting 'rate'"),
])
def test_bad_topic_maps_name_the_table_and_the_problem(change, problem):
    from zmp_analysis.errors import LogFormatError

    document = {k: v for k, v in {**_MAP, **change}.items() if v is not None}
    with pytest.raises(LogFormatError) as info:
        load_topics(document)
    assert str(info.value).startswith(f"<topic map>: {problem}"), str(info.value)


def test_index_into_an_array_without_names(turning, tmp_path):
    # data[1] of a Float64MultiArray (no name[]): the element at index 1; a field that is
    # an array without an index, or a text field, is refused against the definition.
    from bag_fixtures import _typestore, messages

    log = _short(turning, 1.0)
    typestore = _typestore("mcap")
    Array = typestore.types["std_msgs/msg/Float64MultiArray"]
    Layout = typestore.types["std_msgs/msg/MultiArrayLayout"]
    records = [(t, "std_msgs/msg/Float64MultiArray", ns, Array(layout=Layout(dim=[], data_offset=0),
                                                               data=np.array([-1.0, msg.data])))
               if t == "/posture/tau" else (t, m, ns, msg) for t, m, ns, msg in messages(log, typestore)]
    bag = write_records(records, tmp_path / "array", "mcap", typestore)
    read = read_log(bag, topics={**_MAP, "tau_Nm": {"topic": "/posture/tau", "field": "data[1]"}})
    assert read.samples["tau_Nm"].equals(log.samples["tau_Nm"])
    from zmp_analysis.errors import LogFormatError

    for field, problem in (("data", "'data' is an array; pick an element"),
                           ("layout", "'layout' is a std_msgs/msg/MultiArrayLayout message, not a number"),
                           ("data[x]", "has no name[] to find 'x' in")):
        with pytest.raises(LogFormatError, match=re_escape(problem)):
            read_log(bag, topics={**_MAP, "tau_Nm": {"topic": "/posture/tau", "field": field}})
    with pytest.raises(LogFormatError, match=re_escape("field 'header.frame_id' (column actuator_left_m): "
                                                       "'frame_id' is a string, not a number")):
        read_log(bag, topics={**_MAP, "actuator_left_m": {"topic": "/joint_states", "field": "header.frame_id"}})


def re_escape(text):
    import re

    return re.escape(text)


def test_without_rosbags_a_bag_is_one_line_naming_the_extra(bags, monkeypatch, capsys, tmp_path):
    # The [ros] extra is optional: without it a bag is bad input with the install hint.
    import sys

    monkeypatch.setitem(sys.modules, "rosbags.highlevel", None)
    code = main([str(bags["mcap"]), "--topics", str(TOPICS), "--solver", "newton-euler", "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 2 and len(err.splitlines()) == 1
    assert "needs the rosbags package: pip install 'zmp_analysis[ros]'" in err
    assert list(tmp_path.iterdir()) == []


def test_slow_joint_states_on_their_own_rate_keep_the_csvs_flags(turn_in, tmp_path):
    # Joint states at 200 Hz put onto a 1 kHz grid leave interpolation images near
    # 400 Hz that the filter check reads as removed roll content (docs/log_format.md,
    # one time grid); rate_hz = 200 avoids them: the grid then falls on every 5th
    # 1 kHz sample, where the joint states are recorded and nothing is interpolated
    # but the faster IMU and tau. ZMP compared at the grid's times, within 1 mm as above.
    bag = write_bag(turn_in, tmp_path / "slow_joints", "mcap", joints_every=5)
    analysis = analyze(bag, topics={"rate_hz": 200, **_MAP}, options=OPTIONS)
    reference = analyze(turn_in, options=OPTIONS)
    ts, ref = analysis.timeseries, reference.timeseries
    assert len(ts) == 1201
    diff = np.abs(ts["zmp_y_m"].to_numpy() - np.interp(ts["time_s"], ref["time_s"], ref["zmp_y_m"]))
    assert diff.max() < 1e-3
    assert [k for k, _ in _flags(analysis)] == [k for k, _ in _flags(reference)]


@pytest.mark.parametrize("name, make", [
    ("empty.bag", lambda p: p.write_bytes(b"")),
    ("text.mcap", lambda p: p.write_text("time_s,roll_rad\n0,0\n")),
    ("random.db3", lambda p: p.write_bytes(bytes(range(256)) * 20)),
    ("bad_yaml", lambda p: (p.mkdir(), (p / "metadata.yaml").write_text("rosbag2_bagfile_information: ["))),
])
def test_what_is_no_bag_is_one_line(tmp_path, name, make):
    from zmp_analysis.errors import LogFormatError

    path = tmp_path / name
    make(path)
    with pytest.raises(LogFormatError) as info:
        read_log(path, topics=TOPICS)
    text = str(info.value)
    assert text.startswith(f"{path}: cannot read the bag, truncated or corrupt?") and "\n" not in text, text
