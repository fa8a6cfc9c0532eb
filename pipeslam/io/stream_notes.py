"""What ``pipeslam info`` says about each stream: count, time span, role and notes.

Time spans are bag receive times from the bag's indexes where it has them
(a log folder: its row times); the first message of each used stream is
decoded to say how it will be read (per-point time field, orientation present…).
"""

from __future__ import annotations

from typing import Any

from pipeslam.config import PipeslamConfig
from pipeslam.io.records import imu_from_msg
from pipeslam.io.rosmsgs import LIVOX_MSGTYPES, role_of
from pipeslam.io.sources import BagSource, LogSource, TopicEntry
from pipeslam.types import ImuSample, LidarScan, Role, StreamInfo

__all__ = ["describe_streams"]


def _lidar_notes(decoded: Any, msgtype: str) -> list[str]:
    scan: LidarScan
    if msgtype in LIVOX_MSGTYPES:
        scan, time_note = decoded, "per-point time from timebase + offset_time (Livox)"
    else:
        scan, time_note = decoded
    notes = [time_note, f"first frame: {len(scan)} points, {scan.dropped_nan} non-finite dropped"]
    if scan.tag is not None:
        notes.append("Livox tag present")
    return notes


def _imu_notes(sample: ImuSample) -> list[str]:
    notes = ["orientation present" if sample.orientation_xyzw is not None else "no orientation"]
    if sample.angular_velocity is None:
        notes.append("no angular velocity")
    return notes


def _bag_notes(
    source: BagSource, topic: str, msgtype: str, raw: bytes, config: PipeslamConfig
) -> list[str]:
    role = role_of(msgtype)
    decoded = source.decode_one(topic, msgtype, raw, config)
    if role is Role.LIDAR:
        return _lidar_notes(decoded, msgtype)
    if role is Role.IMU:
        return _imu_notes(imu_from_msg(decoded))
    if msgtype == "nav_msgs/msg/Odometry":
        return ["distance = |Δ pose.position| signed by twist.linear.x"]
    if msgtype == "sensor_msgs/msg/JointState":
        return [
            f"distance = mean joint angle × {config.encoder.wheel_radius_m} m (encoder.wheel_radius_m)"
        ]
    if role is Role.RING:
        return [f"{len(decoded.ranges)} image angles per frame"]
    if role is Role.CAMERA:
        return [f"encoding {getattr(decoded, 'encoding', None) or getattr(decoded, 'format', '?')}"]
    return []


def _log_info(
    source: LogSource, topic: str, msgtype: str, role: Role, config: PipeslamConfig
) -> StreamInfo:
    summary = source.summaries[topic]
    if summary.count == 0:
        notes = ["no messages"]
    elif topic == "imu.csv":
        notes = ["orientation only (roll, pitch, yaw in degrees), no rates"]
    elif topic == "encoder.csv":
        notes = [f"distance = ticks / {config.encoder.ticks_per_m} (encoder.ticks_per_m)"]
    else:
        notes = [f"{(summary.columns or 1) - 1} image angles per frame"]
    return StreamInfo(topic, msgtype, summary.count, role, summary.start_ns, summary.end_ns, notes)


def describe_streams(
    source: BagSource | LogSource,
    topics: list[TopicEntry],
    roles: dict[str, Role],
    ambiguous: dict[Role, list[str]],
    config: PipeslamConfig,
) -> list[StreamInfo]:
    """A :class:`StreamInfo` per topic, in topic order."""
    if isinstance(source, LogSource):
        return [_log_info(source, t, m, roles[t], config) for t, m, _ in topics]
    spans = source.spans()
    infos = []
    for topic, msgtype, count in topics:
        role = roles[topic]
        start, end = spans.get(topic, (None, None))
        notes: list[str] = []
        if count == 0:
            notes.append("no messages")
        elif role is Role.UNUSED and role_of(msgtype) is not Role.UNUSED:
            notes.append(f"not used: {role_of(msgtype).value}.topic selects another topic")
        if role in ambiguous:
            notes.append(
                f"one of {len(ambiguous[role])} {role.value} topics: set {role.value}.topic"
            )
        raw = source.first_raw(topic) if role is not Role.UNUSED and count else None
        if raw is not None:
            notes += _bag_notes(source, topic, msgtype, raw, config)
        infos.append(StreamInfo(topic, msgtype, count, role, start, end, notes))
    return infos
