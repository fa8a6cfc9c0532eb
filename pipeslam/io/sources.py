"""Raw sources under a mission: a ROS bag through rosbags' AnyReader, or a CSV log folder.

Each source lists its topics ``(topic, msgtype, count)``, and yields decoded
:class:`~pipeslam.types.Message` values of chosen topics in time order, one at
a time.  Third-party failures (a truncated bag, a message that does not
deserialise) become :class:`~pipeslam.errors.InputError` naming the path or topic.
"""

from __future__ import annotations

import contextlib
import heapq
import itertools
import sqlite3
import struct
from collections.abc import Callable, Collection, Iterator
from pathlib import Path
from typing import Any, ClassVar, Literal

from rosbags.highlevel import AnyReader, AnyReaderError

from pipeslam.config import PipeslamConfig
from pipeslam.errors import InputError
from pipeslam.io import logs
from pipeslam.io.livox import decode_livox
from pipeslam.io.pointcloud2 import decode_pointcloud2
from pipeslam.io.raw_records import (
    ROS1_MD5,
    imu_fields,
    laserscan_fields,
    odometry_fields,
    ros1_messages,
)
from pipeslam.io.records import (
    JointStateDistance,
    OdometryDistance,
    image_ref_from_msg,
    imu_from_msg,
    imu_from_values,
    ring_from_msg,
    ring_from_values,
)
from pipeslam.io.rosmsgs import LIVOX_MSGTYPES, role_of, typestore_for
from pipeslam.types import Message, Record, Role

__all__ = ["BagSource", "LogSource", "TopicEntry"]

TopicEntry = tuple[str, str, int]


_DECODE_ERRORS = (AnyReaderError, ValueError, IndexError, struct.error)


def _one_line(err: BaseException) -> str:
    return " ".join(str(err).split()) or type(err).__name__


class BagSource:
    """A ROS 1 bag, or a ROS 2 bag folder / single ``.db3`` / ``.mcap`` file."""

    def __init__(self, path: Path) -> None:
        self.path = path
        # the standard types for ROS 2 bags without embedded definitions; ROS 1 bags always carry
        # theirs, so their reads skip building the Humble typestore (~0.07 s CPU)
        default = None if path.suffix == ".bag" else typestore_for(2)
        try:
            self._reader = AnyReader([path], default_typestore=default)
            self._reader.open()
        except FileNotFoundError as err:
            raise InputError(f"{path}: no such file or folder") from err
        except Exception as err:  # rosbags, sqlite3 and mcap raise many types on damaged files
            raise InputError(f"{path}: not a readable ROS bag ({_one_line(err)})") from err

    def close(self) -> None:
        self._reader.close()

    def topics(self) -> list[TopicEntry]:
        out = []
        for topic, info in sorted(self._reader.topics.items()):
            out.append((topic, info.msgtype or "(mixed types)", int(info.msgcount)))
        return out

    def _decoder(
        self, topic: str, msgtype: str, config: PipeslamConfig, standard: bool
    ) -> Callable[[bytes], Record]:
        """Raw bytes → record; ``standard``: the fixed-layout readers of :mod:`raw_records` first."""
        reader = self._reader
        version: Literal[1, 2] = 2 if reader.is2 else 1

        def deser(raw: bytes) -> Any:
            return reader.deserialize(raw, msgtype)

        if msgtype in LIVOX_MSGTYPES:
            return lambda raw: decode_livox(raw, version, topic)
        if msgtype == "sensor_msgs/msg/PointCloud2":
            return lambda raw: decode_pointcloud2(deser(raw), topic)[0]
        if msgtype == "sensor_msgs/msg/LaserScan":
            invalid = config.ring.invalid_value

            def ring(raw: bytes) -> Record:
                fields = laserscan_fields(raw, version) if standard else None
                if fields is None:
                    return ring_from_msg(deser(raw), invalid)
                return ring_from_values(*fields, invalid)

            return ring
        if msgtype == "sensor_msgs/msg/Imu":

            def imu(raw: bytes) -> Record:
                fields = imu_fields(raw, version) if standard else None
                return imu_from_msg(deser(raw)) if fields is None else imu_from_values(*fields)

            return imu
        if msgtype == "nav_msgs/msg/Odometry":
            odom = OdometryDistance()

            def odometry(raw: bytes) -> Record:
                fields = odometry_fields(raw, version) if standard else None
                return odom(deser(raw)) if fields is None else odom.step(*fields)

            return odometry
        if msgtype == "sensor_msgs/msg/JointState":
            assert config.encoder.wheel_radius_m is not None  # checked when the stream was chosen
            joints = JointStateDistance(config.encoder.wheel_radius_m)
            return lambda raw: joints(deser(raw))
        counter = itertools.count()
        return lambda raw: image_ref_from_msg(deser(raw), topic, next(counter))

    def spans(self) -> dict[str, tuple[int, int]]:
        """First and last bag time (ns) of each topic, read from indexes where the format has them.

        ROS 1: the per-connection index; sqlite3: one SQL aggregate per file;
        mcap: one pass over the messages without decoding them.
        """
        try:
            if not self._reader.is2:
                return self._spans_ros1()
            dbs = [self.path] if self.path.suffix == ".db3" else sorted(self.path.glob("*.db3"))
            if dbs:
                return self._spans_sqlite(dbs)
            spans: dict[str, tuple[int, int]] = {}
            for conn, t, _ in self._reader.messages():
                lo, hi = spans.get(conn.topic, (t, t))
                spans[conn.topic] = (min(lo, t), max(hi, t))
            return spans
        except Exception as err:  # rosbags, sqlite3 and mcap raise many types on damaged files
            raise InputError(
                f"{self.path}: bag is damaged or truncated ({_one_line(err)})"
            ) from err

    def _spans_ros1(self) -> dict[str, tuple[int, int]]:
        spans: dict[str, tuple[int, int]] = {}
        for conn in self._reader.connections:
            owner: Any = conn.owner  # the rosbag1 Reader, with its per-connection index
            entries = owner.indexes.get(conn.id, [])
            if entries:
                lo, hi = min(e.time for e in entries), max(e.time for e in entries)
                old = spans.get(conn.topic, (lo, hi))
                spans[conn.topic] = (min(old[0], lo), max(old[1], hi))
        return spans

    @staticmethod
    def _spans_sqlite(dbs: list[Path]) -> dict[str, tuple[int, int]]:
        spans: dict[str, tuple[int, int]] = {}
        query = (
            "SELECT topics.name, MIN(messages.timestamp), MAX(messages.timestamp) "
            "FROM messages JOIN topics ON messages.topic_id = topics.id GROUP BY topics.name"
        )
        for db in dbs:
            with contextlib.closing(sqlite3.connect(f"file:{db}?mode=ro", uri=True)) as conn:
                for topic, lo, hi in conn.execute(query):
                    old = spans.get(topic, (lo, hi))
                    spans[topic] = (min(old[0], lo), max(old[1], hi))
        return spans

    def first_raw(self, topic: str) -> bytes | None:
        """The raw bytes of the first message on ``topic`` (None when it has none)."""
        conns = [c for c in self._reader.connections if c.topic == topic]
        if not conns:
            return None
        try:
            for _, _, raw in self._reader.messages(connections=conns):
                return bytes(raw)
        except Exception as err:  # rosbags, sqlite3 and mcap raise many types on damaged files
            raise InputError(
                f"{self.path}: bag is damaged or truncated ({_one_line(err)})"
            ) from err
        return None

    def decode_one(self, topic: str, msgtype: str, raw: bytes, config: PipeslamConfig) -> Any:
        """The deserialised message (PointCloud2 → (scan, time note)) of one raw message."""
        if msgtype == "sensor_msgs/msg/PointCloud2":
            return decode_pointcloud2(self._reader.deserialize(raw, msgtype), topic)
        if msgtype in LIVOX_MSGTYPES:
            return decode_livox(raw, 2 if self._reader.is2 else 1, topic)
        return self._reader.deserialize(raw, msgtype)

    def messages(self, topics: Collection[str], config: PipeslamConfig) -> Iterator[Message]:
        conns = [c for c in self._reader.connections if c.topic in topics]
        if not conns:  # rosbags reads every connection when given none
            return
        decoders = {}
        for conn in conns:
            if conn.topic not in decoders:
                # ROS 1 connections carry their definition's MD5; ROS 2's standard types share one layout
                standard = self._reader.is2 or all(
                    c.digest == ROS1_MD5.get(c.msgtype) for c in conns if c.topic == conn.topic
                )
                decoders[conn.topic] = self._decoder(conn.topic, conn.msgtype, config, standard)
        roles = {c.topic: role_of(c.msgtype) for c in conns}
        stream = (None if self._reader.is2 else ros1_messages(conns)) or self._reader.messages(
            connections=conns
        )
        while True:
            try:
                conn, _, raw = next(stream)
            except StopIteration:
                return
            except Exception as err:  # rosbags, sqlite3 and mcap raise many types on damaged files
                raise InputError(
                    f"{self.path}: bag is damaged or truncated ({_one_line(err)})"
                ) from err
            try:
                record = decoders[conn.topic](raw)
            except _DECODE_ERRORS as err:
                raise InputError(
                    f"{conn.topic}: message does not deserialise as {conn.msgtype} ({_one_line(err)})"
                ) from err
            yield Message(roles[conn.topic], conn.topic, record)


class LogSource:
    """A folder of ``ring.csv``, ``encoder.csv``, ``imu.csv`` (topics are the file names)."""

    MSGTYPE = "csv"
    ROLES: ClassVar[dict[str, Role]] = {
        "ring.csv": Role.RING,
        "encoder.csv": Role.ENCODER,
        "imu.csv": Role.IMU,
    }

    def __init__(self, path: Path) -> None:
        self.path = path
        self.summaries: dict[str, logs.LogSummary] = {}

    def close(self) -> None:
        """Nothing stays open between iterations."""

    def _records(self, name: str, config: PipeslamConfig) -> Iterator[Record]:
        file = self.path / name
        if name == "ring.csv":
            return logs.read_ring_csv(file, config.ring.invalid_value)
        if name == "encoder.csv":
            return logs.read_encoder_csv(file, config.encoder.ticks_per_m)
        return logs.read_imu_csv(file)

    def topics(self) -> list[TopicEntry]:
        self.summaries = {
            name: logs.scan_log(self.path / name, logs.LOG_COLUMNS[name])
            for name in logs.LOG_FILES
            if (self.path / name).is_file()
        }
        return [
            (name, f"{self.MSGTYPE}:{name.removesuffix('.csv')}", summary.count)
            for name, summary in self.summaries.items()
        ]

    def _stream(self, name: str, config: PipeslamConfig) -> Iterator[Message]:
        role = self.ROLES[name]
        for record in self._records(name, config):
            yield Message(role, name, record)

    def messages(self, topics: Collection[str], config: PipeslamConfig) -> Iterator[Message]:
        streams = [self._stream(name, config) for name in logs.LOG_FILES if name in topics]
        yield from heapq.merge(*streams, key=lambda m: m.t_ns)
