"""Reading and writing files: experiment logs and atomic output.

The public log API::

    from zmp_analysis.io import read_log, write_log, LogData, PhysicalLimits

``read_log`` reads CSV, Parquet (``.parquet``) and ROS bags (with ``topics=``, a
topic map: :func:`load_topics`); ``write_log`` writes CSV or Parquet.
"""

from zmp_analysis.io.blocks import BlockReader, LogStream
from zmp_analysis.io.rawfile import MAX_LINE_BYTES, READ_BLOCK_BYTES, SNIFF_BYTES
from zmp_analysis.io.csvtext import MAX_METADATA_CHARS
from zmp_analysis.io.logfile import LogData, read_log, write_log
from zmp_analysis.io.formats import log_format
from zmp_analysis.io.topics import TopicMap, load_topics
from zmp_analysis.io.units import (
    COLUMNS,
    MAX_ABS_ROLL_RAD,
    MAX_ABS_WHEEL_RATE_RAD_S,
    MAX_TIME_STEP_S,
    MIN_MEDIAN_TIME_STEP_S,
    OPTIONAL_COLUMNS,
    REQUIRED_COLUMNS,
    UNIT_SUFFIXES,
    PhysicalLimits,
    UnitSuffix,
    max_time_step_for,
    split_unit_suffix,
)

__all__ = [
    "LogData",
    "read_log",
    "write_log",
    "log_format",
    "TopicMap",
    "load_topics",
    "LogStream",
    "BlockReader",
    "PhysicalLimits",
    "REQUIRED_COLUMNS",
    "OPTIONAL_COLUMNS",
    "COLUMNS",
    "UnitSuffix",
    "UNIT_SUFFIXES",
    "split_unit_suffix",
    "MAX_ABS_ROLL_RAD",
    "MAX_ABS_WHEEL_RATE_RAD_S",
    "MIN_MEDIAN_TIME_STEP_S",
    "MAX_TIME_STEP_S",
    "max_time_step_for",
    "SNIFF_BYTES",
    "MAX_LINE_BYTES",
    "MAX_METADATA_CHARS",
    "READ_BLOCK_BYTES",
]
