"""Records to and from ROS message objects: IMU, laser ring, wheel encoder, camera.

LiDAR frames are in :mod:`pipeslam.io.pointcloud2` and :mod:`pipeslam.io.livox`.
Every message's header stamp is the record's ``t_ns``.

- ``sensor_msgs/Imu``: ``orientation_covariance[0] = -1`` means "no orientation"
  (``orientation_xyzw`` None); likewise ``angular_velocity_covariance[0]`` and
  ``linear_acceleration_covariance[0]`` for missing rates or accelerations.
- ``sensor_msgs/LaserScan`` (laser ring): ``ranges[i]`` is the image radius r_c
  (px) at image angle ``angle_min + i·angle_increment``; NaN, ±inf, 0 and the
  sentinel ``invalid_value`` read as NaN, and NaN is written as the sentinel.
- ``nav_msgs/Odometry``: the distance increment between two messages is
  ``|p_k − p_{k−1}|`` signed by ``twist.linear.x`` (negative → backwards);
  written with ``pose.position.x`` = cumulative distance and ``twist.linear.x``
  the finite-difference speed.
- ``sensor_msgs/JointState``: distance = mean wheel angle (rad) × wheel radius.
  Encoder records are cumulative from the stream's first message (which reads 0).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pipeslam.io.rosmsgs import header, stamp_ns
from pipeslam.types import EncoderSample, ImageRef, ImuSample, RingFrame

__all__ = [
    "JointStateDistance",
    "OdometryDistance",
    "image_ref_from_msg",
    "imu_from_msg",
    "imu_from_values",
    "imu_to_msg",
    "joint_state_to_msg",
    "odometry_to_msg",
    "ring_from_msg",
    "ring_from_values",
    "ring_to_msg",
]


def _vec(store: Any, values: np.ndarray | None) -> Any:
    v = np.zeros(3) if values is None else np.asarray(values, dtype=float)
    return store.types["geometry_msgs/msg/Vector3"](x=float(v[0]), y=float(v[1]), z=float(v[2]))


def _cov(missing: bool) -> np.ndarray:
    cov = np.zeros(9)
    if missing:
        cov[0] = -1.0
    return cov


def imu_to_msg(sample: ImuSample, store: Any, frame_id: str = "imu") -> Any:
    """A ``sensor_msgs/Imu`` for ``sample`` (missing parts flagged by covariance[0] = -1)."""
    q = (
        np.array([0.0, 0.0, 0.0, 1.0])
        if sample.orientation_xyzw is None
        else sample.orientation_xyzw
    )
    quat = store.types["geometry_msgs/msg/Quaternion"](
        x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])
    )
    return store.types["sensor_msgs/msg/Imu"](
        header=header(store, sample.t_ns, frame_id),
        orientation=quat,
        orientation_covariance=_cov(sample.orientation_xyzw is None),
        angular_velocity=_vec(store, sample.angular_velocity),
        angular_velocity_covariance=_cov(sample.angular_velocity is None),
        linear_acceleration=_vec(store, sample.linear_acceleration),
        linear_acceleration_covariance=_cov(sample.linear_acceleration is None),
    )


def imu_from_msg(msg: Any) -> ImuSample:
    """An :class:`ImuSample` from a deserialised ``sensor_msgs/Imu``."""
    o, w, a = msg.orientation, msg.angular_velocity, msg.linear_acceleration
    return ImuSample(
        t_ns=stamp_ns(msg.header),
        orientation_xyzw=None
        if msg.orientation_covariance[0] == -1
        else np.array([o.x, o.y, o.z, o.w]),
        angular_velocity=None
        if msg.angular_velocity_covariance[0] == -1
        else np.array([w.x, w.y, w.z]),
        linear_acceleration=(
            None if msg.linear_acceleration_covariance[0] == -1 else np.array([a.x, a.y, a.z])
        ),
    )


def imu_from_values(t_ns: int, v: Sequence[float]) -> ImuSample:
    """An :class:`ImuSample` from a ``sensor_msgs/Imu``'s 37 doubles in message order.

    ``v`` = orientation x y z w (0–3), its covariance (4–12), angular velocity
    (13–15), its covariance (16–24), linear acceleration (25–27), its
    covariance (28–36); as :func:`imu_from_msg`, covariance[0] = -1 means absent.
    """
    return ImuSample(
        t_ns=t_ns,
        orientation_xyzw=None if v[4] == -1 else np.array(v[0:4]),
        angular_velocity=None if v[16] == -1 else np.array(v[13:16]),
        linear_acceleration=None if v[28] == -1 else np.array(v[25:28]),
    )


def ring_to_msg(frame: RingFrame, store: Any, invalid_value: float, frame_id: str = "ring") -> Any:
    """A ``sensor_msgs/LaserScan`` of image radii; angles from ``frame.angles_rad`` (equally spaced)."""
    n = frame.radii_px.shape[0]
    start = float(frame.angles_rad[0]) if n else 0.0
    step = float(frame.angles_rad[1] - frame.angles_rad[0]) if n > 1 else 0.0
    ranges = np.where(np.isfinite(frame.radii_px), frame.radii_px, invalid_value).astype(np.float32)
    return store.types["sensor_msgs/msg/LaserScan"](
        header=header(store, frame.t_ns, frame_id),
        angle_min=start,
        angle_max=start + step * max(n - 1, 0),
        angle_increment=step,
        time_increment=0.0,
        scan_time=0.0,
        range_min=0.0,
        range_max=float(np.finfo(np.float32).max),
        ranges=ranges,
        intensities=np.zeros(0, dtype=np.float32),
    )


def ring_from_msg(msg: Any, invalid_value: float) -> RingFrame:
    """A :class:`RingFrame` from a LaserScan: sentinel, 0, NaN and inf become NaN."""
    return ring_from_values(
        stamp_ns(msg.header),
        float(msg.angle_min),
        float(msg.angle_increment),
        np.asarray(msg.ranges, dtype=np.float64),
        invalid_value,
    )


def ring_from_values(
    t_ns: int,
    angle_min: float,
    angle_increment: float,
    ranges: NDArray[np.float64],
    invalid_value: float,
) -> RingFrame:
    """A :class:`RingFrame` from a LaserScan's fields: radii (N,) px at ``angle_min + i·angle_increment`` rad.

    The sentinel ``invalid_value`` (as float32 or float64), 0, NaN and ±inf become NaN.
    """
    r = ranges
    sentinel = float(np.float32(invalid_value))
    bad = ~np.isfinite(r) | (r == 0.0) | (r == sentinel) | (r == invalid_value)
    n = r.shape[0]
    angles = angle_min + np.arange(n, dtype=np.float64) * angle_increment
    return RingFrame(t_ns=t_ns, radii_px=np.where(bad, np.nan, r), angles_rad=angles)


def odometry_to_msg(
    t_ns: int, distance_m: float, speed_mps: float, store: Any, frame_id: str = "odom"
) -> Any:
    """A ``nav_msgs/Odometry`` with ``pose.position.x = distance_m``, ``twist.linear.x = speed_mps``."""
    t = store.types
    pose = t["geometry_msgs/msg/Pose"](
        position=t["geometry_msgs/msg/Point"](x=float(distance_m), y=0.0, z=0.0),
        orientation=t["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
    )
    twist = t["geometry_msgs/msg/Twist"](
        linear=_vec(store, np.array([speed_mps, 0.0, 0.0])), angular=_vec(store, None)
    )
    return t["nav_msgs/msg/Odometry"](
        header=header(store, t_ns, frame_id),
        child_frame_id="base_link",
        pose=t["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
        twist=t["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=np.zeros(36)),
    )


def joint_state_to_msg(t_ns: int, angle_rad: float, store: Any) -> Any:
    """A ``sensor_msgs/JointState`` with one joint ``wheel`` at ``angle_rad``."""
    return store.types["sensor_msgs/msg/JointState"](
        header=header(store, t_ns, ""),
        name=["wheel"],
        position=np.array([float(angle_rad)]),
        velocity=np.zeros(0),
        effort=np.zeros(0),
    )


class OdometryDistance:
    """Accumulates signed distance over a stream of ``nav_msgs/Odometry`` messages."""

    def __init__(self) -> None:
        self._last: tuple[float, float, float] | None = None
        self._distance = 0.0

    def __call__(self, msg: Any) -> EncoderSample:
        p = msg.pose.pose.position
        return self.step(stamp_ns(msg.header), (p.x, p.y, p.z), msg.twist.twist.linear.x)

    def step(
        self, t_ns: int, position: tuple[float, float, float], forward_mps: float
    ) -> EncoderSample:
        """The sample of one message: ``pose.pose.position`` (m) and ``twist.twist.linear.x`` (m/s)."""
        x, y, z = (float(c) for c in position)
        if self._last is not None:
            dx, dy, dz = x - self._last[0], y - self._last[1], z - self._last[2]
            step = math.sqrt(dx * dx + dy * dy + dz * dz)
            self._distance += -step if forward_mps < 0 else step
        self._last = (x, y, z)
        return EncoderSample(t_ns=t_ns, distance_m=self._distance)


class JointStateDistance:
    """Distance from ``sensor_msgs/JointState``: (mean angle − first mean angle) × radius."""

    def __init__(self, wheel_radius_m: float) -> None:
        self._radius = wheel_radius_m
        self._first: float | None = None

    def __call__(self, msg: Any) -> EncoderSample:
        angle = float(np.mean(msg.position)) if len(msg.position) else 0.0
        if self._first is None:
            self._first = angle
        return EncoderSample(
            t_ns=stamp_ns(msg.header), distance_m=(angle - self._first) * self._radius
        )


def image_ref_from_msg(msg: Any, topic: str, index: int) -> ImageRef:
    """An :class:`ImageRef` for message ``index`` of an Image or CompressedImage stream."""
    encoding = getattr(msg, "encoding", None) or getattr(msg, "format", "")
    return ImageRef(
        t_ns=stamp_ns(msg.header),
        topic=topic,
        index=index,
        encoding=str(encoding),
        width=int(getattr(msg, "width", 0)),
        height=int(getattr(msg, "height", 0)),
    )
