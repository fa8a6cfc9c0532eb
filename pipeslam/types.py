"""Typed records that flow from the readers to the front ends.

Every record carries ``t_ns``, the sensor time stamp in integer nanoseconds
(the message header stamp where the format has one).  Arrays are numpy,
points are float64 metres in the named sensor frame, angles radians.

A mission is a time-ordered stream of :class:`Message` values, one record
each, tagged with the :class:`Role` its stream plays.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "EncoderSample",
    "ImageRef",
    "ImuSample",
    "LidarScan",
    "Message",
    "RingFrame",
    "Role",
    "StreamInfo",
    "Trajectory",
]

FloatArray = NDArray[np.float64]


class Role(enum.Enum):
    """What a stream is used as."""

    LIDAR = "lidar"
    RING = "ring"
    IMU = "imu"
    ENCODER = "encoder"
    CAMERA = "camera"
    UNUSED = "unused"


@dataclass(frozen=True, slots=True)
class ImuSample:
    """One IMU message, in the IMU frame.

    ``orientation_xyzw`` is the Hamilton quaternion of the IMU frame in a
    gravity-aligned world frame (z up, arbitrary yaw), or ``None`` when the
    message says it has none (``orientation_covariance[0] == -1``).
    ``angular_velocity`` is rad/s, ``linear_acceleration`` m/s² (specific
    force: about +9.81 along the IMU's up axis when still), either may be
    ``None`` for sources that log orientation only (the CSV ``imu.csv``).
    """

    t_ns: int
    orientation_xyzw: FloatArray | None
    angular_velocity: FloatArray | None
    linear_acceleration: FloatArray | None


@dataclass(frozen=True, slots=True)
class EncoderSample:
    """Wheel odometry as the signed distance travelled since the stream began.

    ``distance_m`` is cumulative along the wheel's rolling direction (base x);
    the difference of two samples is the distance between them.
    """

    t_ns: int
    distance_m: float


@dataclass(frozen=True, slots=True)
class LidarScan:
    """One LiDAR frame in the LiDAR frame.

    ``points`` (N, 3) float64 metres; ``point_offset_ns`` (N,) int64, each
    point's time relative to ``t_ns`` (may be negative); ``reflectivity`` (N,)
    float32 or None; ``tag`` (N,) uint8 Livox tag or None; ``line`` (N,) uint8
    laser line or None.  ``dropped_nan`` counts points removed for being
    non-finite when the frame was decoded.
    """

    t_ns: int
    points: FloatArray
    point_offset_ns: NDArray[np.int64]
    reflectivity: NDArray[np.float32] | None = None
    tag: NDArray[np.uint8] | None = None
    line: NDArray[np.uint8] | None = None
    dropped_nan: int = 0

    def __len__(self) -> int:
        return int(self.points.shape[0])


@dataclass(frozen=True, slots=True)
class RingFrame:
    """One laser-ring image, as image radii per image angle.

    ``radii_px`` (N,) float64 image radius r_c of the ring at ``angles_rad``
    (N,), measured from the image centre before any ``center_px`` correction;
    entries that mean "no laser seen" (NaN, inf, 0 or the configured sentinel)
    are already NaN here.
    """

    t_ns: int
    radii_px: FloatArray
    angles_rad: FloatArray

    @property
    def valid(self) -> NDArray[np.bool_]:
        return np.isfinite(self.radii_px)


@dataclass(frozen=True, slots=True)
class ImageRef:
    """A camera image kept by reference: where to read it again, not its pixels."""

    t_ns: int
    topic: str
    index: int
    encoding: str
    width: int = 0
    height: int = 0


Record = ImuSample | EncoderSample | LidarScan | RingFrame | ImageRef


@dataclass(frozen=True, slots=True)
class Message:
    """One record of a mission, with the stream it came from."""

    role: Role
    topic: str
    record: Record

    @property
    def t_ns(self) -> int:
        return self.record.t_ns


@dataclass(slots=True)
class StreamInfo:
    """What ``pipeslam info`` says about one stream of a mission."""

    topic: str
    msgtype: str
    count: int
    role: Role
    start_ns: int | None = None
    end_ns: int | None = None
    notes: list[str] = field(default_factory=list)

    @property
    def duration_s(self) -> float:
        if self.start_ns is None or self.end_ns is None:
            return 0.0
        return (self.end_ns - self.start_ns) * 1e-9

    @property
    def rate_hz(self) -> float:
        d = self.duration_s
        return (self.count - 1) / d if d > 0 and self.count > 1 else 0.0


@dataclass(slots=True)
class Trajectory:
    """Base poses in the map frame, optionally with their marginal covariances.

    ``t_ns`` (N,) int64 strictly increasing; ``T_map_base`` (N, 4, 4);
    ``covariance`` (N, 6, 6) in GTSAM's tangent order ``[rx ry rz tx ty tz]``
    of a right perturbation ``T_map_base · Exp(δ)`` (so in the base frame), or None.
    """

    t_ns: NDArray[np.int64]
    T_map_base: FloatArray
    covariance: FloatArray | None = None

    def __post_init__(self) -> None:
        self.t_ns = np.asarray(self.t_ns, dtype=np.int64)
        self.T_map_base = np.asarray(self.T_map_base, dtype=float)
        n = self.t_ns.shape[0]
        if self.T_map_base.shape != (n, 4, 4):
            raise ValueError(f"T_map_base must have shape ({n}, 4, 4), got {self.T_map_base.shape}")
        if self.covariance is not None:
            self.covariance = np.asarray(self.covariance, dtype=float)
            if self.covariance.shape != (n, 6, 6):
                raise ValueError(f"covariance must have shape ({n}, 6, 6), got {self.covariance.shape}")

    def __len__(self) -> int:
        return int(self.t_ns.shape[0])

    @property
    def positions(self) -> FloatArray:
        """(N, 3) base positions in the map frame."""
        return self.T_map_base[:, :3, 3]

    @property
    def distance_m(self) -> float:
        """Length of the path through the positions."""
        if len(self) < 2:
            return 0.0
        return float(np.linalg.norm(np.diff(self.positions, axis=0), axis=1).sum())
