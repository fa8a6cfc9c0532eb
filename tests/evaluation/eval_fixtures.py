"""Truth built inside the tests: a straight-then-curving path and a small pipe with anomalies."""

from __future__ import annotations

from typing import Any

import numpy as np

from pipeslam.geometry import make_transform
from pipeslam.types import Trajectory

SPEED_MPS = 0.2


def path_and_tangent(s: np.ndarray, straight_m: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Positions (N, 3) and unit tangents (N, 3) at arc parameter ``s``: straight along x, then
    a smooth rising, turning curve ``y = a(1 − cos k(s−s0))``, ``z = b(1 − cos k(s−s0))``."""
    a, b, k = 0.3, 0.1, 2.0
    u = np.clip(s - straight_m, 0.0, None)
    p = np.stack([s, a * (1 - np.cos(k * u)), b * (1 - np.cos(k * u))], axis=1)
    d = np.stack([np.ones_like(s), a * k * np.sin(k * u), b * k * np.sin(k * u)], axis=1)
    return p, d / np.linalg.norm(d, axis=1, keepdims=True)


def frames_from_tangent(tangent: np.ndarray) -> np.ndarray:
    """Rotations (N, 3, 3) with base x along the tangent and base y horizontal (left)."""
    x = tangent
    y = np.cross([0.0, 0.0, 1.0], x)
    y /= np.linalg.norm(y, axis=1, keepdims=True)
    z = np.cross(x, y)
    return np.stack([x, y, z], axis=2)


def make_truth(duration_s: float = 10.0, rate_hz: float = 100.0, t0_s: float = 1700000000.0,
               straight_m: float = 1.0) -> Trajectory:
    """True ``T_map_base`` at ``rate_hz``: first pose at the origin with identity rotation."""
    n = round(duration_s * rate_hz) + 1
    t_ns = np.int64(round(t0_s * 1e9)) + np.round(np.arange(n) * 1e9 / rate_hz).astype(np.int64)
    s = np.arange(n) / rate_hz * SPEED_MPS
    p, u = path_and_tangent(s, straight_m)
    return Trajectory(t_ns=t_ns, T_map_base=make_transform(frames_from_tangent(u), p))


def subsample(truth: Trajectory, step: int) -> Trajectory:
    """Every ``step``-th pose of ``truth`` (a run at a lower rate)."""
    return Trajectory(t_ns=truth.t_ns[::step], T_map_base=truth.T_map_base[::step].copy())


def truth_document(distance_m: float) -> dict[str, Any]:
    """A truth.json: straight, bend, straight, with anomalies including an end."""
    return {
        "scenario": "test", "seed": 0, "sensor": "lidar", "format": "ros1",
        "duration_s": 10.0, "distance_m": distance_m, "diameter_m": 0.30,
        "pieces": [
            {"index": 0, "kind": "straight", "start_m": 0.0, "end_m": 1.0, "diameter_m": 0.30, "ovality": 0.0},
            {"index": 1, "kind": "bend", "start_m": 1.0, "end_m": 1.4, "diameter_m": 0.30, "ovality": 0.0,
             "bend_angle_deg": 45.0, "bend_radius_m": 0.5},
            {"index": 2, "kind": "straight", "start_m": 1.4, "end_m": 2.0, "diameter_m": 0.30, "ovality": 0.0},
        ],
        "anomalies": [
            {"kind": "dent", "chainage_m": 0.5, "clock_deg": 350.0, "depth_m": 0.01, "length_m": 0.05},
            {"kind": "joint_gap", "chainage_m": 0.9, "clock_deg": 0.0, "depth_m": 0.0, "length_m": 0.005},
            {"kind": "bend", "chainage_m": 1.2, "clock_deg": 0.0, "depth_m": 0.0, "length_m": 0.4},
            {"kind": "deposit", "chainage_m": 1.7, "clock_deg": 180.0, "depth_m": 0.02, "length_m": 0.2},
            {"kind": "end", "chainage_m": 2.0, "clock_deg": 0.0, "depth_m": 0.0, "length_m": 0.0},
        ],
        "slips": [],
        "extrinsics": {},
        "centerline": {"chainage_m": [], "xyz": []},
    }


def report_from_truth(doc: dict[str, Any]) -> dict[str, Any]:
    """A report.json that says exactly what the truth says (σ = 0), ends left out."""
    return {
        "diameter": {"value_m": doc["diameter_m"], "sigma_m": 0.0, "precision_2sigma_m": 0.0},
        "rmse_m": 0.0,
        "segments": [{"start_m": p["start_m"], "end_m": p["end_m"], "kind": p["kind"],
                      "diameter_m": p["diameter_m"], "sigma_m": 0.0, "ovality": 0.0} for p in doc["pieces"]],
        "anomalies": [dict(a) for a in doc["anomalies"] if a["kind"] != "end"],
        "poses": 0, "distance_m": doc["distance_m"], "runtime_s": 0.0, "mode": "batch",
    }
