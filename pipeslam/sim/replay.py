"""Replay a simulated mission's sensors the way ``pipeslam run`` feeds them, and score registrations.

Benchmarks and tests that drive one stage by hand (a front end, a baseline)
need the mission's scans in time order and the dead reckoning its own encoder
and IMU give; :func:`replay_sensors` builds both.  :func:`registration_errors`
scores every keyframe-to-keyframe registration against the true motion, and
:func:`errors_in_claimed_sigmas` expresses those errors in the sigmas the information claims.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import NDArray

from pipeslam.config import PipeslamConfig
from pipeslam.estimation.deadreckoning import DeadReckoning
from pipeslam.frontend.lidar import LidarKeyframe
from pipeslam.geometry import invert, so3_log
from pipeslam.sim.mission import SimulatedMission
from pipeslam.types import EncoderSample, ImuSample, LidarScan, RingFrame

__all__ = ["errors_in_claimed_sigmas", "registration_errors", "replay_sensors"]

PoseFunction = Callable[[NDArray[np.int64]], NDArray[np.float64]]


def replay_sensors(
    sim: SimulatedMission, config: PipeslamConfig
) -> tuple[list[LidarScan | RingFrame], DeadReckoning]:
    """The mission's LiDAR scans / ring frames in time order and its encoder + IMU dead reckoning.

    The dead reckoning is fed every encoder and IMU sample in stream order and
    finished, as :func:`pipeslam.pipeline.estimate` does before a baseline runs.
    """
    records: list[LidarScan | RingFrame] = []
    dead_reckoning = DeadReckoning(config.imu.extrinsic.T_base_sensor)
    for msg in sim.messages():
        if isinstance(msg.record, LidarScan | RingFrame):
            records.append(msg.record)
        elif isinstance(msg.record, ImuSample):
            dead_reckoning.add_imu(msg.record)
        elif isinstance(msg.record, EncoderSample):
            dead_reckoning.add_encoder(msg.record)
    dead_reckoning.finish_imu()
    return records, dead_reckoning


def registration_errors(
    keyframes: Sequence[LidarKeyframe], truth_pose: PoseFunction
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Errors, informations and true steps of consecutive keyframes' registrations.

    For each pair with a registration ``T_prev_curr`` (information ``Λ``) the
    true relative pose is ``T_true = T_map_prev⁻¹ · T_map_curr`` from
    ``truth_pose(t_ns) -> (N, 4, 4)``; the error is
    ``ξ = Log(T_true⁻¹ · T_prev_curr)`` in ``[rx ry rz tx ty tz]``, so that
    ``ξᵀ Λ ξ`` is the pair's NEES.  Returns ``ξ`` (K, 6), ``Λ`` (K, 6, 6) and
    the true translations (K, 3).
    """
    errors, informations, steps = [], [], []
    for prev, kf in itertools.pairwise(keyframes):
        if kf.registration is None:
            continue
        T_true = invert(truth_pose(np.array([prev.t_ns]))[0]) @ truth_pose(np.array([kf.t_ns]))[0]
        err = invert(T_true) @ kf.registration.T_target_source
        errors.append(np.concatenate([so3_log(err[:3, :3]), err[:3, 3]]))
        informations.append(kf.registration.information)
        steps.append(T_true[:3, 3])
    return (
        np.array(errors).reshape(-1, 6),
        np.array(informations).reshape(-1, 6, 6),
        np.array(steps).reshape(-1, 3),
    )


def errors_in_claimed_sigmas(
    errors: NDArray[np.float64], informations: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Errors ``ξ`` (K, 6) along each information ``Λ`` (K, 6, 6)'s eigen-directions, in its claimed sigmas.

    With ``Λ = V diag(λ) Vᵀ`` (λ ascending: weakest direction first),
    ``z = diag(√λ) Vᵀ ξ`` (K, 6); ``Σ z² = ξᵀ Λ ξ`` is the NEES, and each
    ``z`` has unit variance where the information is honest.
    """
    values, vectors = np.linalg.eigh(informations)
    return np.einsum("kij,ki->kj", vectors, errors) * np.sqrt(np.clip(values, 0.0, None))
