"""ROS bags as logs: a rosbag2 directory (MCAP or SQLite3 storage), a lone ``.mcap``
or ``.db3`` file, or a ROS 1 ``.bag``, read with ``rosbags`` (the ``[ros]`` extra).

A :class:`~zmp_analysis.io.topics.TopicMap` says which field of which topic feeds
which log column. :func:`read_bag` reads the mapped topics, takes each message's
time stamp (``header.stamp``, or the receive time), puts every column onto one
time grid and builds a :class:`~zmp_analysis.io.logfile.LogData` through the same
checks a CSV's rows go through, so everything downstream is unchanged.

The grid is the stamps of the fastest mapped topic (or a uniform grid of the
map's ``rate_hz``) over the span every topic covers; every other topic is
interpolated linearly onto it, never extrapolated. ``time_s`` is the time since
the grid's first stamp, computed in integer nanoseconds. Linear interpolation
is safe here because the analysis low-pass filters the log (a few Hz) before it
differentiates: between two samples Δt apart linear interpolation is off by at
most Δt²/8 times the signal's curvature, for a component at the cutoff f a
fraction (π f Δt)²/2 of its amplitude (0.3 % at 5 Hz from a 200 Hz topic), and
what it adds at the kinks lies near multiples of the topic's rate, far above the
cutoff, where the filter removes it (docs/log_format.md).

Every bad recording is a :class:`~zmp_analysis.errors.LogFormatError` with one
line naming the bag, the topic, the field and the problem.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd

from zmp_analysis.errors import LogFormatError, one_line
from zmp_analysis.io.formats import BAG_SUFFIXES, is_bag
from zmp_analysis.io.logfile import LogData
from zmp_analysis.io.rules import check_reader_arguments, log_error
from zmp_analysis.io.topics import TopicField, TopicMap, load_topics
from zmp_analysis.io.units import PhysicalLimits, split_unit_suffix

__all__ = ["BAG_SUFFIXES", "is_bag", "bag_format", "read_bag"]

_QUATERNION = "geometry_msgs/msg/Quaternion"
_HEADER = "std_msgs/msg/Header"
_EULER = ("roll", "pitch", "yaw")
_NUMBERS = {"bool", "byte", "char", "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64",
            "uint64", "float32", "float64"}
# rosbags' node types of a message definition (rosbags.interfaces.Nodetype).
_BASE, _NAME, _ARRAY, _SEQUENCE = 1, 2, 3, 4
# Largest departure of an orientation quaternion's norm from 1: a driver's
# float32 rounding is 1e-7; an all-zero quaternion (no orientation) is not one.
_QUATERNION_NORM_TOLERANCE = 0.01


def bag_format(path) -> str:
    """What kind of bag ``path`` is, in words (for the log's metadata)."""
    p = Path(os.fsdecode(path))
    if p.is_dir():
        storage = {f.suffix for f in p.iterdir()}
        kind = "mcap" if ".mcap" in storage else "sqlite3" if ".db3" in storage else "unknown"
        return f"rosbag2 directory, {kind} storage"
    return {".mcap": "rosbag2 MCAP file", ".db3": "rosbag2 SQLite3 file",
            ".bag": "ROS 1 bag"}.get(p.suffix.lower(), "bag")


class _Refused(Exception):
    """A problem found while reading one message (turned into a one-line error by the caller)."""


def _euler(which: str) -> Callable[[object], float]:
    def angle(q) -> float:
        x, y, z, w = float(q.x), float(q.y), float(q.z), float(q.w)
        n2 = x * x + y * y + z * z + w * w
        if not abs(math.sqrt(n2) - 1.0) <= _QUATERNION_NORM_TOLERANCE:
            raise _Refused(f"not a unit quaternion (norm {math.sqrt(n2):.6g}; x {x:g}, y {y:g}, z {z:g}, "
                           f"w {w:g}): no orientation in this message?")
        # The homogeneous forms: exact for any scale of the quaternion.
        if which == "roll":
            return math.atan2(2.0 * (w * x + y * z), w * w - x * x - y * y + z * z)
        if which == "pitch":
            return math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x) / n2)))
        return math.atan2(2.0 * (w * z + x * y), w * w + x * x - y * y - z * z)

    return angle


def _fields(fielddefs, msgtype: str) -> dict:
    return dict(fielddefs[msgtype][1])


def _field_getter(fielddefs, msgtype: str, item: TopicField) -> Callable[[object], float]:
    """A function message -> float for ``item.field`` of ``msgtype``; LogFormatError text if it cannot be."""
    ops: list[Callable[[object], object]] = []
    current = msgtype
    steps = item.steps
    for i, step in enumerate(steps):
        last = i == len(steps) - 1
        fields = _fields(fielddefs, current)
        if current == _QUATERNION and step.name in _EULER and step.key is None and step.name not in fields:
            if not last:
                raise _Refused(f"'{step.name}' is a number; nothing can follow it")
            ops.append(_euler(step.name))
            break
        if step.name not in fields:
            known = ", ".join(fields) + (", or roll, pitch, yaw of the quaternion" if current == _QUATERNION else "")
            raise _Refused(f"{current} has no field '{step.name}' (its fields: {known})")
        nodetype, spec = fields[step.name]
        ops.append(lambda obj, name=step.name: getattr(obj, name))
        if step.key is not None:
            if nodetype not in (_ARRAY, _SEQUENCE):
                raise _Refused(f"'{step.name}' of {current} is not an array; [{step.key}] cannot pick from it")
            names = fields.get("name")
            by_name = (names is not None and names[0] == _SEQUENCE and names[1][0][0] == _BASE
                       and names[1][0][1][0] == "string")
            if not by_name and not step.key.isdigit():
                raise _Refused(f"{current} has no name[] to find '{step.key}' in; give an index "
                               f"({step.name}[0])")
            ops[-1] = _keyed(step.name, step.key, by_name)
            (nodetype, spec), _length = spec
        if nodetype == _BASE:
            if spec[0] not in _NUMBERS:
                raise _Refused(f"'{step}' is a {spec[0]}, not a number")
            if not last:
                raise _Refused(f"'{step}' is a number; nothing can follow it")
        elif nodetype == _NAME:
            current = spec
            if last:
                hint = " (add .roll, .pitch or .yaw)" if current == _QUATERNION else ""
                raise _Refused(f"'{step}' is a {current} message, not a number{hint}")
        else:
            raise _Refused(f"'{step}' is an array; pick an element: {step.name}[joint name or index]")

    def get(msg) -> float:
        obj = msg
        for op in ops:
            obj = op(obj)
        return float(obj)

    return get


def _keyed(name: str, key: str, by_name: bool) -> Callable[[object], object]:
    """The element of the array ``name`` whose joint name (``by_name``) or index is ``key``."""
    def pick(obj):
        values = getattr(obj, name)
        if by_name:
            names = list(obj.name)
            if key not in names:
                raise _Refused(f"joint name '{key}' not in name[] ({', '.join(names) or 'empty'})")
            index = names.index(key)
        else:
            index = int(key)
        if index >= len(values):
            raise _Refused(f"{name}[] has {len(values)} value(s), no element {index} "
                           + (f"for '{key}' ({len(obj.name)} names)" if by_name else ""))
        return values[index]

    return pick


def _has_header(fielddefs, msgtype: str) -> bool:
    field = _fields(fielddefs, msgtype).get("header")
    return field is not None and field[0] == _NAME and field[1] == _HEADER


def _stamp_s(ns: int) -> str:
    return f"{ns // 10**9}.{ns % 10**9:09d} s" if ns >= 0 else f"{ns / 1e9:.9f} s"


class _Topic:
    """What is read of one mapped topic."""

    def __init__(self, name: str, msgtype: str, connections, items: list[TopicField], header: bool,
                 getters: list[Callable]) -> None:
        self.name = name
        self.msgtype = msgtype
        self.connections = connections
        self.items = items
        self.header = header
        self.getters = getters
        self.stamps: list[int] = []
        self.values: list[list[float]] = [[] for _ in items]


def _open_reader(path: Path, label: str):
    try:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise log_error(label, "reading a ROS bag needs the rosbags package: "
                               "pip install 'zmp_analysis[ros]'") from None
    # The standard ROS 2 types decode a rosbag2 that carries no definitions;
    # a type that is neither in the bag nor standard is refused by name.
    return AnyReader([path], default_typestore=get_typestore(Stores.LATEST))


def _corrupt(label: str, exc: BaseException) -> LogFormatError:
    return log_error(label, f"cannot read the bag, truncated or corrupt? ({type(exc).__name__}: "
                            f"{one_line(exc)})")


def _plan_topics(reader, topic_map: TopicMap, label: str) -> list[_Topic]:
    infos = reader.topics
    fielddefs = reader.typestore.fielddefs
    planned = []
    for name in topic_map.topics:
        items = [c for c in topic_map.columns if c.topic == name]
        where = f"topic {name!r}"
        columns = ", ".join(c.column for c in items)
        info = infos.get(name)
        if info is None:
            present = "; ".join(f"{t} ({i.msgtype})" for t, i in sorted(infos.items())) or "none"
            raise log_error(label, f"{where} (column {columns}): no such topic in the bag; its topics: {present}")
        if info.msgtype is None:
            raise log_error(label, f"{where}: recorded with several message types; map a topic of one type")
        if info.msgtype not in fielddefs:
            raise log_error(label, f"{where}: message type {info.msgtype} has no definition in the bag "
                                   "and is not a standard ROS 2 type: record with a recorder that stores "
                                   "message definitions (rosbag2 >= Iron, MCAP, ROS 1)")
        getters = []
        for item in items:
            try:
                getters.append(_field_getter(fielddefs, info.msgtype, item))
            except _Refused as exc:
                raise log_error(label, f"{where} ({info.msgtype}), field {item.field!r} "
                                       f"(column {item.column}): {exc}") from None
        header = topic_map.stamp == "header" and _has_header(fielddefs, info.msgtype)
        planned.append(_Topic(name, info.msgtype, info.connections, items, header, getters))
    return planned


def _read_messages(reader, topics: list[_Topic], label: str) -> None:
    by_connection = {c.id: t for t in topics for c in t.connections}
    counts = {t.name: 0 for t in topics}
    for connection, receive_ns, raw in reader.messages(connections=[c for t in topics for c in t.connections]):
        topic = by_connection[connection.id]
        counts[topic.name] += 1
        number = counts[topic.name]
        try:
            msg = reader.deserialize(raw, connection.msgtype)
        except Exception as exc:
            raise log_error(label, f"topic {topic.name!r}, message {number}: cannot decode it as "
                                   f"{topic.msgtype}, truncated or corrupt? ({one_line(exc)})") from None
        if topic.header:
            stamp = msg.header.stamp
            ns = int(stamp.sec) * 10**9 + int(stamp.nanosec)
        else:
            ns = int(receive_ns)
        topic.stamps.append(ns)
        for item, getter, values in zip(topic.items, topic.getters, topic.values):
            try:
                values.append(getter(msg))
            except _Refused as exc:
                raise log_error(label, f"topic {topic.name!r} ({topic.msgtype}), field {item.field!r}, "
                                       f"message {number} (stamp {_stamp_s(ns)}): {exc}") from None


def _check_topic(topic: _Topic, label: str, min_samples: int, limits: PhysicalLimits | None) -> np.ndarray:
    """The topic's stamps [ns] as int64, after its count, order, values and gaps are checked."""
    kind = "header" if topic.header else "receive"
    where = f"topic {topic.name!r}"
    n = len(topic.stamps)
    if n < min_samples:
        raise log_error(label, f"{where} (column {', '.join(c.column for c in topic.items)}): "
                               f"too few messages: {n}, at least {min_samples} needed")
    stamps = np.asarray(topic.stamps, dtype=np.int64)
    back = np.flatnonzero(np.diff(stamps) <= 0)
    if back.size:
        i = int(back[0]) + 1
        raise log_error(label, f"{where}: {kind} stamp {_stamp_s(int(stamps[i]))} of message {i + 1} is not "
                               f"after {_stamp_s(int(stamps[i - 1]))} of message {i} (stamps going "
                               "backwards or repeated"
                               + ("; stamp = \"receive\" in the topic map uses the receive times)"
                                  if topic.header else ")"))
    for item, values in zip(topic.items, topic.values):
        bad = np.flatnonzero(~np.isfinite(np.asarray(values, dtype=np.float64)))
        if bad.size:
            i = int(bad[0])
            raise log_error(label, f"{where}, field {item.field!r}, message {i + 1} (stamp "
                                   f"{_stamp_s(int(stamps[i]))}): NaN or inf value {values[i]!r}")
    if limits is not None:
        steps_s = np.diff(stamps) / 1e9
        gaps = np.flatnonzero(steps_s > limits.max_time_step_s)
        if gaps.size:
            i = int(gaps[0])
            raise log_error(label, f"{where}: gap of {steps_s[i]:.6g} s between messages {i + 1} and {i + 2} "
                                   f"({kind} stamps {_stamp_s(int(stamps[i]))}, {_stamp_s(int(stamps[i + 1]))}), "
                                   f"longer than the {limits.max_time_step_s:g} s the replay may interpolate "
                                   "across (half the period of the low-pass cutoff): the motion in the gap is "
                                   "unknown")
    return stamps


def _grid(topics: list[_Topic], stamps: list[np.ndarray], rate_hz: float | None, label: str
          ) -> tuple[np.ndarray, int | None, str]:
    """The grid [ns], the index of the topic whose stamps it is (None: uniform), and how it was made."""
    start = max(int(s[0]) for s in stamps)
    stop = min(int(s[-1]) for s in stamps)
    if stop <= start:
        spans = "; ".join(f"{t.name} {_stamp_s(int(s[0]))}..{_stamp_s(int(s[-1]))}" for t, s in zip(topics, stamps))
        raise log_error(label, f"the topics do not overlap in time ({spans})")
    if rate_hz is not None:
        count = int(math.floor((stop - start) * rate_hz / 1e9 + 1e-9)) + 1
        grid = start + np.rint(np.arange(count) * (1e9 / rate_hz)).astype(np.int64)
        return grid[grid <= stop], None, (f"onto a uniform {rate_hz:g} Hz grid over the span every topic "
                                          "covers; every topic interpolated linearly")
    rates = [(len(s) - 1) / ((int(s[-1]) - int(s[0])) / 1e9) for s in stamps]
    fastest = int(np.argmax(rates))
    s = stamps[fastest]
    grid = s[(s >= start) & (s <= stop)]
    others = "the other topics interpolated linearly" if len(topics) > 1 else "no interpolation"
    return grid, fastest, (f"onto the stamps of {topics[fastest].name} ({rates[fastest]:.6g} Hz) over the span "
                           f"every topic covers; {others}")


def read_bag(path: str | os.PathLike, topics, *, min_samples: int = 10,
             limits: PhysicalLimits | None = None) -> LogData:
    """Read a bag as a log through a topic map.

    Parameters
    ----------
    path : path-like
        A rosbag2 directory, a ``.mcap`` or ``.db3`` file, or a ROS 1 ``.bag``.
    topics : path-like, mapping or TopicMap
        The topic map (:func:`~zmp_analysis.io.topics.load_topics`).
    min_samples : int
        Fewest messages each mapped topic, and fewest samples the log, may have [-].
    limits : PhysicalLimits, optional
        Also refuse a topic with a gap longer than ``limits.max_time_step_s``
        and a log beyond the limits (as :func:`~zmp_analysis.io.logfile.read_log`).

    Returns
    -------
    LogData
        SI columns on one grid, ``time_s`` from 0 at the grid's first stamp; the
        metadata names the bag, its format, the topic map, each topic's type,
        message count and stamps, and the resampling.

    Raises
    ------
    LogFormatError
        One line naming the bag, the topic, the field and the problem: no topic
        map, a missing topic, a field not in the message type, a joint name not
        in ``name[]``, an unknown message type without its definition, a topic
        with fewer than ``min_samples`` messages, stamps going backwards or
        repeated, a NaN, topics that do not overlap, a truncated or corrupt bag;
        with ``limits`` a gap or a value beyond them.
    """
    check_reader_arguments(min_samples, limits)
    label = os.fsdecode(path)
    if topics is None:
        raise log_error(label, "a bag needs a topic map saying which field feeds which column "
                               "(--topics FILE, analyze(..., topics=FILE); docs/log_format.md)")
    topic_map = load_topics(topics)
    bag = Path(label)
    if not os.path.lexists(bag):
        raise log_error(label, "file not found")
    try:
        reader = _open_reader(bag, label)
        reader.open()
    except LogFormatError:
        raise
    except Exception as exc:
        raise _corrupt(label, exc) from None
    try:
        planned = _plan_topics(reader, topic_map, label)
        _read_messages(reader, planned, label)
    except LogFormatError:
        raise
    except Exception as exc:
        raise _corrupt(label, exc) from None
    finally:
        try:
            reader.close()
        except Exception:
            pass
    stamps = [_check_topic(t, label, min_samples, limits) for t in planned]
    grid_ns, grid_topic, resampling = _grid(planned, stamps, topic_map.rate_hz, label)
    origin = int(grid_ns[0])
    time_s = (grid_ns - origin) / 1e9
    columns = {"time_s": time_s}
    sources = {}
    for index, (topic, topic_ns) in enumerate(zip(planned, stamps)):
        on_grid = np.isin(topic_ns, grid_ns) if index == grid_topic else None
        topic_s = (topic_ns - origin) / 1e9
        for item, values in zip(topic.items, topic.values):
            values = np.asarray(values, dtype=np.float64)
            # The grid's own topic keeps its samples as recorded, bit for bit.
            columns[item.column] = values[on_grid] if on_grid is not None else np.interp(time_s, topic_s, values)
            base, unit = split_unit_suffix(item.column)
            sources[base + unit.si_suffix] = f"{topic.name} {item.field}"
    sources["time_s"] = "the stamps"
    metadata = {
        "recording": label,
        "recording_format": bag_format(bag),
        "topic_map": topic_map.source,
        "topics": "; ".join(
            f"{t.name} {t.msgtype} {len(s)} messages, {'header' if t.header else 'receive'} stamps "
            f"{_stamp_s(int(s[0]))}..{_stamp_s(int(s[-1]))}" for t, s in zip(planned, stamps)),
        "recording_start_stamp": _stamp_s(origin) + " (time_s 0)",
        "recording_span_s": repr(float(time_s[-1])),
        "resampling": resampling,
    }
    log = LogData.from_frame(pd.DataFrame(columns), metadata, path=bag, min_samples=min_samples)
    log.source_columns = {c: sources.get(c, c) for c in log.samples.columns}
    if limits is not None:
        log.check_limits(limits)
    return log
