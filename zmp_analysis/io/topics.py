"""Topic maps: which topic and message field of a recording feeds which log column.

A topic map is a TOML file (``--topics FILE``; docs/log_format.md, and the
bundled example :func:`example_topic_map_path`)::

    rate_hz = 1000            # optional: the common time grid [Hz]
    stamp = "header"          # or "receive"
    [roll_rad]
    topic = "/imu/data"
    field = "orientation.roll"
    [wheel_left_rad_s]
    topic = "/joint_states"
    field = "velocity[wheel_left]"

Each table is named after a log column (so units and optional columns follow
the CSV rules: ``roll_deg`` is converted as in a CSV header). ``field`` is a
dotted path into the message; ``name[key]`` picks the element of the array
``name`` whose joint name (the message's ``name[]``) is ``key``, or, in a
message without names, the element at index ``key``; a last ``roll``,
``pitch`` or ``yaw`` on a quaternion gives that Euler angle. Time comes from
the stamps, never from a column.

This module only parses and checks the map; reading a recording with it is
:mod:`zmp_analysis.io.bags`.
"""

from __future__ import annotations

import importlib.resources
import math
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from zmp_analysis.io.rules import log_error, read_toml
from zmp_analysis.io.units import REQUIRED_COLUMNS, accepted_names, split_unit_suffix

__all__ = ["STAMPS", "FieldStep", "TopicField", "TopicMap", "load_topics", "parse_field",
           "example_topic_map_path"]

#: Values of ``stamp``: the message's ``header.stamp``, or the time the
#: recorder received it (the bag's own time stamp).
STAMPS = ("header", "receive")

_IDENT = r"[A-Za-z_][A-Za-z0-9_]*"
_STEP_RE = re.compile(rf"({_IDENT})(?:\[([^\[\]]+)\])?")
_COLUMN_RE = re.compile(r"[A-Za-z0-9_]+")


@dataclass(frozen=True)
class FieldStep:
    """One step of a field path: the attribute ``name``, then (``key`` not None) one element of it."""

    name: str
    key: str | None = None

    def __str__(self) -> str:
        return self.name if self.key is None else f"{self.name}[{self.key}]"


@dataclass(frozen=True)
class TopicField:
    """One log column fed by one field of one topic.

    Attributes
    ----------
    column : str
        Log column name as written in the map (``roll_rad``, ``roll_deg``).
    topic : str
        Topic name (``/imu/data``).
    field : str
        Field path as written (``orientation.roll``).
    steps : tuple of FieldStep
        The path, parsed.
    """

    column: str
    topic: str
    field: str
    steps: tuple[FieldStep, ...]


@dataclass(frozen=True)
class TopicMap:
    """A parsed, checked topic map (picklable: a batch sends it to its workers).

    Attributes
    ----------
    columns : tuple of TopicField
        In the map's order.
    rate_hz : float or None
        Rate of the common time grid [Hz]; None: the stamps of the fastest mapped topic.
    stamp : {"header", "receive"}
        Which time stamps to use; ``header`` falls back to the receive time for
        a message type without a header.
    source : str
        The map's file (or ``<topic map>``), for messages and the log's metadata.
    """

    columns: tuple[TopicField, ...]
    rate_hz: float | None = None
    stamp: str = "header"
    source: str = "<topic map>"

    @property
    def topics(self) -> list[str]:
        """The mapped topics, each once, in the map's order."""
        return list(dict.fromkeys(c.topic for c in self.columns))


def parse_field(text: str) -> tuple[FieldStep, ...] | None:
    """The steps of a field path, or None if ``text`` is not one (``a.b``, ``velocity[wheel_left]``)."""
    if not isinstance(text, str) or not text:
        return None
    steps = []
    for part in text.split("."):
        match = _STEP_RE.fullmatch(part)
        if match is None or (match.group(2) is not None and match.group(2) != match.group(2).strip()):
            return None
        steps.append(FieldStep(match.group(1), match.group(2)))
    return tuple(steps)


def _check_column(name: str, source: str) -> None:
    if not _COLUMN_RE.fullmatch(name) or split_unit_suffix(name) is None:
        raise log_error(source, f"[{name}]: not a log column name with a known unit suffix "
                                "(the tables are named after log columns: roll_rad, wheel_left_rad_s, ...)")
    if split_unit_suffix(name)[0] == "time":
        raise log_error(source, f"[{name}]: time comes from the messages' stamps (stamp = "
                                "\"header\" or \"receive\"), not from a field")


def _checked(document: Mapping, source: str) -> TopicMap:
    rate_hz, stamp, columns = None, "header", []
    by_canonical: dict[str, str] = {}
    for key, value in document.items():
        if key == "rate_hz":
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value) or value <= 0:
                raise log_error(source, f"rate_hz must be a number > 0 [Hz], got {value!r}")
            rate_hz = float(value)
        elif key == "stamp":
            if value not in STAMPS:
                raise log_error(source, f"stamp must be \"header\" or \"receive\", got {value!r}")
            stamp = value
        elif isinstance(value, Mapping):
            _check_column(key, source)
            base, unit = split_unit_suffix(key)
            canonical = base + unit.si_suffix
            if canonical in by_canonical:
                raise log_error(source, f"[{by_canonical[canonical]}] and [{key}] both give {canonical}")
            by_canonical[canonical] = key
            unknown = sorted(set(value) - {"topic", "field"})
            if unknown:
                raise log_error(source, f"[{key}]: unknown key(s) {', '.join(unknown)} "
                                        "(a column has topic and field)")
            topic, field_text = value.get("topic"), value.get("field")
            if not isinstance(topic, str) or not topic.strip() or topic != topic.strip():
                raise log_error(source, f"[{key}]: topic must be a topic name such as \"/imu/data\", "
                                        f"got {topic!r}")
            steps = parse_field(field_text)
            if steps is None:
                raise log_error(source, f"[{key}]: field must be a dotted path such as "
                                        "\"angular_velocity.x\", \"velocity[wheel_left]\" or "
                                        f"\"orientation.roll\", got {field_text!r}")
            columns.append(TopicField(key, topic, field_text, steps))
        else:
            raise log_error(source, f"unknown setting {key!r} (the settings are rate_hz and stamp; "
                                    "a column is a table [column_name] with topic and field)")
    missing = [c for c in REQUIRED_COLUMNS if c != "time_s" and c not in by_canonical]
    if missing:
        wanted = "; ".join(f"[{c}] (or {', '.join(n for n in accepted_names(c) if n != c)})" for c in missing)
        raise log_error(source, f"no table for the required column(s) {wanted}")
    return TopicMap(tuple(columns), rate_hz, stamp, source)


def load_topics(topics) -> TopicMap:
    """A :class:`TopicMap` from a TOML file, a mapping of the same shape, or a TopicMap.

    Raises
    ------
    LogFormatError
        One line naming the map's file (``<topic map>`` for a mapping), the
        table and the problem: the file missing or not TOML, a setting or key
        unknown, a column name without a known unit suffix or two giving one
        column, a topic or field path that is not one, a required column
        (roll, both wheel rates) without a table.
    """
    if isinstance(topics, TopicMap):
        return topics
    if isinstance(topics, (str, os.PathLike)):
        source = os.fsdecode(topics)
        return _checked(read_toml(topics, source, "topic map", "topic map"), source)
    if isinstance(topics, Mapping):
        return _checked(topics, "<topic map>")
    raise TypeError(f"topics must be a TOML path, a mapping or a TopicMap, got {type(topics).__name__}")


def example_topic_map_path() -> Path:
    """The bundled example topic map (``topics_example.toml`` beside the bundled logs)."""
    return Path(str(importlib.resources.files("zmp_analysis.logs") / "topics_example.toml"))
