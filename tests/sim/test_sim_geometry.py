"""Ray casting against the exact wall, checked with closed-form surfaces written here."""

from __future__ import annotations

import numpy as np
import pytest

from pipeslam.errors import ConfigError
from pipeslam.sim.pipe import build_pipe
from pipeslam.sim.pipe_spec import PipeSpec
from pipeslam.sim.raycast import cast_rays


def _rays(n: int, beta_range: tuple[float, float], seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    beta = rng.uniform(*beta_range, n)
    az = rng.uniform(0, 2 * np.pi, n)
    d = np.stack([np.cos(beta), np.sin(beta) * np.cos(az), np.sin(beta) * np.sin(az)], axis=1)
    return beta, d


def test_centred_sensor_sees_wall_at_r_over_sin_beta() -> None:
    radius = 0.15
    pipe = build_pipe(PipeSpec.model_validate({"diameter_m": 2 * radius, "pieces": [{"kind": "straight", "length_m": 30}]}))
    beta, d = _rays(5000, (0.02, 1.2), seed=0)
    hits = cast_rays(pipe, np.tile([1.0, 0.0, 0.0], (len(d), 1)), d, max_range_m=40.0)
    assert hits.hit.all()
    np.testing.assert_allclose(hits.range_m, radius / np.sin(beta), rtol=0, atol=1e-9)


def test_rays_out_of_open_end_miss_and_end_wall_is_hit() -> None:
    spec = {"diameter_m": 0.3, "pieces": [{"kind": "straight", "length_m": 2.0}]}
    d = np.array([[1.0, 0.0, 0.0], [np.cos(0.01), np.sin(0.01), 0.0]])
    o = np.array([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    open_end = cast_rays(build_pipe(PipeSpec.model_validate(spec)), o, d, 30.0)
    assert not open_end.hit.any()
    walled = build_pipe(PipeSpec.model_validate({**spec, "end": {"kind": "wall", "distance_m": 0.5}}))
    hits = cast_rays(walled, o, d, 30.0)
    np.testing.assert_allclose(hits.range_m, 1.5 / d[:, 0], atol=1e-9)


def test_bend_hits_lie_on_the_torus() -> None:
    radius, bend_r = 0.15, 0.6
    pipe = build_pipe(PipeSpec.model_validate({
        "diameter_m": 2 * radius,
        "pieces": [{"kind": "straight", "length_m": 1.0},
                   {"kind": "bend", "angle_deg": 90, "radius_m": bend_r, "direction_clock_deg": 90},
                   {"kind": "straight", "length_m": 3.0}],
    }))
    _, d = _rays(8000, (0.02, 0.9), seed=1)
    hits = cast_rays(pipe, np.tile([0.7, 0.0, 0.02], (len(d), 1)), d, 40.0)
    p = hits.points[hits.hit]
    # the bend turns right (towards −y) about the centre (1, −ρ_b, 0); torus in the z = 0 plane
    q = p - [1.0, -bend_r, 0.0]
    angle = np.arctan2(q[:, 0], q[:, 1])  # 0 at the bend's start, π/2 at its end
    inside = (angle > 0) & (angle < np.pi / 2)
    rho = np.hypot(np.hypot(q[inside, 0], q[inside, 1]) - bend_r, q[inside, 2])
    assert inside.sum() > 500
    np.testing.assert_allclose(rho, radius, atol=1e-5)


def _raised_cosine(x: np.ndarray) -> np.ndarray:
    return np.where(np.abs(x) < 1, 0.5 * (1 + np.cos(np.pi * x)), 0.0)


def test_dent_hits_lie_on_the_dent_surface() -> None:
    radius, depth, length, width = 0.15, 0.02, 0.3, np.radians(60)
    pipe = build_pipe(PipeSpec.model_validate({
        "diameter_m": 2 * radius, "pieces": [{"kind": "straight", "length_m": 4.0}],
        "anomalies": [{"kind": "dent", "station_m": 1.5, "clock_deg": 90, "depth_m": depth,
                       "length_m": length, "width_deg": 60}],
    }))
    _, d = _rays(20000, (0.1, 0.6), seed=2)
    hits = cast_rays(pipe, np.tile([1.0, 0.0, 0.0], (len(d), 1)), d, 10.0)
    p = hits.points[hits.hit]
    clock = np.arctan2(-p[:, 1], p[:, 2])  # 0 at the top (+z), 90° at the right (−y)
    d_phi = (clock - np.pi / 2 + np.pi) % (2 * np.pi) - np.pi
    expected = radius - depth * _raised_cosine((p[:, 0] - 1.5) / (length / 2)) * _raised_cosine(d_phi / (width / 2))
    dented = expected < radius - 1e-4
    assert dented.sum() > 200
    np.testing.assert_allclose(np.hypot(p[:, 1], p[:, 2]), expected, atol=1e-5)


def test_obstacle_occludes_the_wall_behind_it() -> None:
    pipe = build_pipe(PipeSpec.model_validate({
        "diameter_m": 0.3, "pieces": [{"kind": "straight", "length_m": 4.0}],
        "anomalies": [{"kind": "obstacle", "station_m": 1.0, "clock_deg": 180, "depth_m": 0.05,
                       "length_m": 0.04, "width_deg": 90}],
    }))
    # from the axis at x = 0 towards the bottom wall at x = 1.3: passes x = 1.0 at z = −0.115,
    # inside the obstacle's flat top (which reaches z = −0.10)
    target = np.array([1.3, 0.0, -0.15])
    d = target / np.linalg.norm(target)
    hits = cast_rays(pipe, np.zeros((1, 3)), d[None], 10.0)
    assert hits.hit[0]
    assert 0.975 < hits.points[0, 0] < 1.0
    assert hits.range_m[0] < np.linalg.norm(target) - 0.2


def test_bend_tighter_than_the_pipe_is_refused() -> None:
    spec = PipeSpec.model_validate({"diameter_m": 0.3, "pieces": [
        {"kind": "straight", "length_m": 1.0}, {"kind": "bend", "angle_deg": 90, "radius_m": 0.1}]})
    with pytest.raises(ConfigError, match=r"pipe.pieces\[1\].radius_m: bend radius 0.1 m must exceed"):
        build_pipe(spec)


def test_deposit_hits_lie_on_the_chord_plane() -> None:
    radius, depth = 0.15, 0.03
    pipe = build_pipe(PipeSpec.model_validate({
        "diameter_m": 2 * radius, "pieces": [{"kind": "straight", "length_m": 4.0}],
        "anomalies": [{"kind": "deposit", "station_m": 2.0, "clock_deg": 180, "depth_m": depth, "length_m": 1.0}],
    }))
    # rays from the axis at x = 1 to the invert between x = 1.9 and 2.1 (the deposit's flat middle)
    rng = np.random.default_rng(4)
    target = np.stack([rng.uniform(1.9, 2.1, 500), rng.uniform(-0.05, 0.05, 500), np.full(500, -radius)], axis=1)
    origin = np.array([1.0, 0.0, 0.0])
    d = (target - origin) / np.linalg.norm(target - origin, axis=1)[:, None]
    hits = cast_rays(pipe, np.tile(origin, (500, 1)), d, 10.0)
    assert hits.hit.all()
    np.testing.assert_allclose(hits.points[:, 2], -(radius - depth), atol=1e-5)


def test_deflected_joint_turns_the_axis_by_its_angle() -> None:
    pipe = build_pipe(PipeSpec.model_validate({
        "diameter_m": 0.3, "pieces": [{"kind": "straight", "length_m": 5.0}],
        "joints": [{"station_m": 2.5, "gap_m": 0.01, "gap_depth_m": 0.01, "deflection_deg": 3.0,
                    "deflection_clock_deg": 0.0}],
    }))
    _, tangent, _, _ = pipe.centerline.frame(np.array([1.0, 4.0]))
    assert abs(np.degrees(np.arccos(tangent[0] @ tangent[1])) - 3.0) < 1e-9
    assert tangent[1, 2] > 0  # clock 0: the next pipe points up
    assert abs(pipe.length_m - 5.0) < 1e-12
    # the gap: 1 cm deeper over its width, at the joint's station
    np.testing.assert_allclose(pipe.radius(np.array([2.5, 2.49]), np.zeros(2)), [0.16, 0.15], atol=1e-12)


def test_reducer_radius_is_linear_and_junction_opening_leads_into_the_branch() -> None:
    pipe = build_pipe(PipeSpec.model_validate({
        "diameter_m": 0.3, "pieces": [
            {"kind": "straight", "length_m": 1.0},
            {"kind": "reducer", "length_m": 0.5, "diameter_m": 0.2},
            {"kind": "straight", "length_m": 1.0},
            {"kind": "junction", "length_m": 0.4, "branch_diameter_m": 0.1, "branch_clock_deg": 90, "branch_depth_m": 0.3},
            {"kind": "straight", "length_m": 1.0}],
    }))
    np.testing.assert_allclose(pipe.nominal_radius(np.array([0.5, 1.0, 1.25, 1.5, 2.0])),
                               [0.15, 0.15, 0.125, 0.1, 0.1], atol=1e-12)
    # a ray from the axis to the right (clock 90 = −y) at the junction's middle enters the branch
    # and stops at its closed end, R + depth from the axis; 10 cm before it, it hits the wall
    c, _, _, _ = pipe.centerline.frame(np.array([2.7, 2.6]))
    hits = cast_rays(pipe, c, np.array([[0.0, -1.0, 0.0], [0.0, -1.0, 0.0]]), 5.0)
    np.testing.assert_allclose(hits.range_m, [0.1 + 0.3, 0.1], atol=1e-8)
