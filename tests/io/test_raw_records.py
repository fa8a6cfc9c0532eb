"""The fixed-layout readers of raw IMU, odometry and LaserScan bytes against rosbags' deserialisation."""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
import pytest

from pipeslam.io.raw_records import imu_fields, laserscan_fields, odometry_fields
from pipeslam.io.records import (
    OdometryDistance,
    imu_from_msg,
    imu_from_values,
    imu_to_msg,
    odometry_to_msg,
    ring_from_msg,
    ring_from_values,
    ring_to_msg,
)
from pipeslam.io.rosmsgs import typestore_for
from pipeslam.types import ImuSample, RingFrame

T0 = 1_700_000_000_123_456_789
INVALID = 100.0

# (ROS version, little-endian): ROS 1, CDR little- and big-endian
ENCODINGS = [(1, True), (2, True), (2, False)]


def _serialise(msg: Any, msgtype: str, version: Literal[1, 2], little: bool) -> bytes:
    store = typestore_for(version)
    if version == 1:
        return bytes(store.serialize_ros1(msg, msgtype))
    return bytes(store.serialize_cdr(msg, msgtype, little_endian=little))


def _deserialise(raw: bytes, msgtype: str, version: Literal[1, 2]) -> Any:
    store = typestore_for(version)
    return (
        store.deserialize_ros1(raw, msgtype)
        if version == 1
        else store.deserialize_cdr(raw, msgtype)
    )


@pytest.mark.parametrize(("version", "little"), ENCODINGS)
@pytest.mark.parametrize("frame_id", ["", "i", "imu", "imu_link", "a_longer_frame"])
def test_imu_bytes_read_as_rosbags_reads_them(
    version: Literal[1, 2], little: bool, frame_id: str
) -> None:
    rng = np.random.default_rng(len(frame_id) + 10 * version + little)
    store = typestore_for(version)
    q = rng.normal(size=4)
    samples = [
        ImuSample(T0, q / np.linalg.norm(q), rng.normal(size=3), rng.normal(size=3)),
        ImuSample(T0 + 7, None, rng.normal(size=3), None),
        ImuSample(T0 + 9, None, None, rng.normal(size=3)),
    ]
    for sample in samples:
        raw = _serialise(
            imu_to_msg(sample, store, frame_id), "sensor_msgs/msg/Imu", version, little
        )
        fields = imu_fields(raw, version)
        assert fields is not None
        got = imu_from_values(*fields)
        exp = imu_from_msg(_deserialise(raw, "sensor_msgs/msg/Imu", version))
        assert got.t_ns == exp.t_ns == sample.t_ns
        for name in ("orientation_xyzw", "angular_velocity", "linear_acceleration"):
            g, e = getattr(got, name), getattr(exp, name)
            assert (g is None) == (e is None) == (getattr(sample, name) is None)
            if e is not None:
                np.testing.assert_array_equal(g, e)


@pytest.mark.parametrize(("version", "little"), ENCODINGS)
@pytest.mark.parametrize("frame_id", ["", "od", "odom", "odometry_frame"])
def test_odometry_bytes_give_the_same_distances(
    version: Literal[1, 2], little: bool, frame_id: str
) -> None:
    rng = np.random.default_rng(len(frame_id) + 10 * version + little)
    store = typestore_for(version)
    fast, slow = OdometryDistance(), OdometryDistance()
    distance = 0.0
    for k in range(20):
        distance += float(rng.uniform(-0.01, 0.03))
        msg = odometry_to_msg(T0 + k * 10_000_000, distance, float(rng.normal()), store)
        msg.header.frame_id = frame_id
        # a step off x: the distance is the norm of the position change
        msg.pose.pose.position.y = float(rng.normal())
        raw = _serialise(msg, "nav_msgs/msg/Odometry", version, little)
        fields = odometry_fields(raw, version)
        assert fields is not None
        got, exp = fast.step(*fields), slow(_deserialise(raw, "nav_msgs/msg/Odometry", version))
        assert got.t_ns == exp.t_ns == T0 + k * 10_000_000
        assert got.distance_m == pytest.approx(exp.distance_m, abs=1e-15)


@pytest.mark.parametrize(("version", "little"), ENCODINGS)
@pytest.mark.parametrize("n", [0, 1, 7, 64])
def test_laserscan_bytes_give_the_same_ring(version: Literal[1, 2], little: bool, n: int) -> None:
    rng = np.random.default_rng(n + 10 * version + little)
    store = typestore_for(version)
    radii = rng.uniform(100.0, 300.0, size=n)
    radii[::5] = np.nan
    frame = RingFrame(T0 + n, radii, 0.25 + np.arange(n) * (2 * np.pi / max(n, 1)))
    msg = ring_to_msg(frame, store, INVALID, frame_id="r" * (n % 5))
    msg.intensities = rng.uniform(0, 1, size=n % 3).astype(np.float32)
    raw = _serialise(msg, "sensor_msgs/msg/LaserScan", version, little)
    fields = laserscan_fields(raw, version)
    assert fields is not None
    got = ring_from_values(*fields, INVALID)
    exp = ring_from_msg(_deserialise(raw, "sensor_msgs/msg/LaserScan", version), INVALID)
    assert got.t_ns == exp.t_ns == frame.t_ns
    np.testing.assert_array_equal(got.radii_px, exp.radii_px)
    np.testing.assert_array_equal(got.angles_rad, exp.angles_rad)
    assert np.isnan(got.radii_px).sum() == np.isnan(radii).sum()


@pytest.mark.parametrize("version", [1, 2])
def test_bytes_without_the_standard_layout_are_left_to_rosbags(version: Literal[1, 2]) -> None:
    store = typestore_for(version)
    raw = _serialise(
        imu_to_msg(ImuSample(T0, None, np.ones(3), np.ones(3)), store),
        "sensor_msgs/msg/Imu",
        version,
        True,
    )
    assert imu_fields(raw, version) is not None
    assert imu_fields(raw[:-8], version) is None  # truncated
    assert imu_fields(raw + bytes(16), version) is None  # longer than an Imu
    assert imu_fields(raw[:10], version) is None  # not even a header
    odom = _serialise(odometry_to_msg(T0, 1.0, 0.1, store), "nav_msgs/msg/Odometry", version, True)
    assert odometry_fields(odom[:-1], version) is None
    scan = ring_to_msg(RingFrame(T0, np.ones(4), np.arange(4.0)), store, INVALID)
    scan_raw = _serialise(scan, "sensor_msgs/msg/LaserScan", version, True)
    assert laserscan_fields(scan_raw[:-4], version) is None
    # a LaserScan whose ranges count runs past the end of the message
    assert laserscan_fields(scan_raw[:-20], version) is None


@pytest.mark.parametrize("compression", [None, "BZ2", "LZ4"])
def test_ros1_messages_are_rosbags_messages_in_rosbags_order(tmp_path, compression) -> None:
    """Many small chunks overlapping in time, equal stamps across topics: same records, same order."""
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag1 import Writer

    from pipeslam.io.raw_records import ros1_messages

    rng = np.random.default_rng(7)
    store = typestore_for(1)
    path = tmp_path / "m.bag"
    writer = Writer(path)
    if compression is not None:
        writer.set_compression(getattr(Writer.CompressionFormat, compression))
    writer.chunk_threshold = 2000  # bytes: a chunk every few messages
    with writer:
        conns = [
            writer.add_connection(f"/imu{k}", "sensor_msgs/msg/Imu", typestore=store)
            for k in range(3)
        ]
        # stamps drawn from a few values, written out of order across topics: ties and overlaps
        for _ in range(120):
            k = int(rng.integers(3))
            t = T0 + int(rng.integers(40)) * 1000
            sample = ImuSample(t, None, rng.normal(size=3), rng.normal(size=3))
            raw = store.serialize_ros1(imu_to_msg(sample, store), "sensor_msgs/msg/Imu")
            writer.write(conns[k], t, bytes(raw))
    with AnyReader([path]) as reader:
        connections = list(reader.connections)
        assert len({c.id for c in connections}) == 3
        for chosen in (connections, connections[::-1], connections[1:2]):
            expected = [(c.id, t, bytes(raw)) for c, t, raw in reader.messages(connections=chosen)]
            stream = ros1_messages(chosen)
            assert stream is not None
            got = [(c.id, t, raw) for c, t, raw in stream]
            assert len(expected) > 0 and got == expected
