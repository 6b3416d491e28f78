"""Bags written by the tests from bundled logs with rosbags' writers (no committed binaries).

:func:`write_bag` records a log the way a robot would: an IMU (``sensor_msgs/msg/Imu``,
the roll as a quaternion about x, the roll rate as ``angular_velocity.x``), joint
states (``sensor_msgs/msg/JointState``: the wheel rates as velocities and the screw
strokes as positions, by joint name) and the posture input (``std_msgs/msg/Float64``,
no header, so its receive time is its stamp), which the bundled topic map
(logs/topics_example.toml) reads back.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

#: Joint order in the JointState messages: not the topic map's, so names are looked up.
JOINTS = ("screw_left", "wheel_left", "wheel_right", "screw_right")

KINDS = ("mcap", "sqlite3", "ros1")


def _ns(t_s: float) -> int:
    return int(round(t_s * 1e9))


def _typestore(kind: str):
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS1_NOETIC if kind == "ros1" else Stores.ROS2_HUMBLE)


def messages(log, typestore, *, imu_every: int = 1, joints_every: int = 1, tau_every: int = 1,
             start_ns: int = 0):
    """``(topic, msgtype, stamp_ns, message)`` of ``log``, in time order.

    ``*_every``: keep every n-th sample of that topic (a slower sensor).
    """
    t = typestore.types
    Header, Time = t["std_msgs/msg/Header"], t["builtin_interfaces/msg/Time"]
    Imu, Quaternion, Vector3 = t["sensor_msgs/msg/Imu"], t["geometry_msgs/msg/Quaternion"], t["geometry_msgs/msg/Vector3"]
    JointState, Float64 = t["sensor_msgs/msg/JointState"], t["std_msgs/msg/Float64"]
    s = log.samples
    zeros = np.zeros(len(s))
    col = {c: s[c].to_numpy() if c in s.columns else zeros
           for c in ("roll_rad", "roll_rate_rad_s", "wheel_left_rad_s", "wheel_right_rad_s",
                     "actuator_left_m", "actuator_right_m", "tau_Nm")}
    ros1 = "seq" in dict(typestore.fielddefs["std_msgs/msg/Header"][1])
    out = []
    for i, time_s in enumerate(s["time_s"].to_numpy()):
        ns = start_ns + _ns(float(time_s))
        stamp = Time(sec=ns // 10**9, nanosec=ns % 10**9)
        header = Header(seq=i, stamp=stamp, frame_id="base_link") if ros1 else Header(stamp=stamp, frame_id="base_link")
        if i % imu_every == 0:
            half = 0.5 * float(col["roll_rad"][i])
            out.append(("/imu/data", "sensor_msgs/msg/Imu", ns, Imu(
                header=header, orientation=Quaternion(x=math.sin(half), y=0.0, z=0.0, w=math.cos(half)),
                orientation_covariance=np.zeros(9), angular_velocity=Vector3(x=float(col["roll_rate_rad_s"][i]), y=0.0, z=0.0),
                angular_velocity_covariance=np.zeros(9), linear_acceleration=Vector3(x=0.0, y=0.0, z=9.81),
                linear_acceleration_covariance=np.zeros(9))))
        if i % joints_every == 0:
            position = [col["actuator_left_m"][i], 0.0, 0.0, col["actuator_right_m"][i]]
            velocity = [0.0, col["wheel_left_rad_s"][i], col["wheel_right_rad_s"][i], 0.0]
            out.append(("/joint_states", "sensor_msgs/msg/JointState", ns, JointState(
                header=header, name=list(JOINTS), position=np.array(position, dtype=np.float64),
                velocity=np.array(velocity, dtype=np.float64), effort=np.zeros(4))))
        if i % tau_every == 0:
            out.append(("/posture/tau", "std_msgs/msg/Float64", ns, Float64(data=float(col["tau_Nm"][i]))))
    return out


def write_records(records, path: Path, kind: str, typestore=None, extra_types=None) -> Path:
    """Write ``(topic, msgtype, receive_ns, message)`` records as a bag of ``kind``.

    ``extra_types``: ``{msgtype: msgdef text}`` to register (custom messages).
    """
    typestore = typestore or _typestore(kind)
    if extra_types:
        from rosbags.typesys import get_types_from_msg

        for name, text in extra_types.items():
            typestore.register(get_types_from_msg(text, name))
    if kind == "ros1":
        from rosbags.rosbag1 import Writer

        writer, serialize = Writer(path), typestore.serialize_ros1
    else:
        from rosbags.rosbag2 import StoragePlugin, Writer

        plugin = StoragePlugin.MCAP if kind == "mcap" else StoragePlugin.SQLITE3
        writer, serialize = Writer(path, version=9, storage_plugin=plugin), typestore.serialize_cdr
    with writer:
        connections = {}
        for topic, msgtype, ns, msg in records:
            if topic not in connections:
                connections[topic] = writer.add_connection(topic, msgtype, typestore=typestore)
            writer.write(connections[topic], ns, serialize(msg, msgtype))
    return path


def write_bag(log, path: Path, kind: str = "mcap", **every) -> Path:
    """Write ``log`` as a bag of ``kind`` (``mcap``, ``sqlite3``: rosbag2 directories; ``ros1``: a ``.bag``)."""
    typestore = _typestore(kind)
    return write_records(messages(log, typestore, **every), path, kind, typestore)


def storage_file(bag: Path) -> Path:
    """The one storage file of a rosbag2 directory (or the bag file itself)."""
    if bag.is_file():
        return bag
    (found,) = [p for p in bag.iterdir() if p.suffix in (".mcap", ".db3")]
    return found
