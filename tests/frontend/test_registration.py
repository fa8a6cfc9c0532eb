"""Point-to-plane registration: a real LiDAR pair, and the information a pipe gives."""

from __future__ import annotations

import numpy as np
import open3d as o3d
import pytest
from shared_paths import REAL_DATA
from test_lidar_synth import T_BASE_LIDAR, bend_pipe, pose_fn, simulate_scans, straight_pipe

from pipeslam.errors import EstimationError, InputError
from pipeslam.frontend.deskew import reference_covariance
from pipeslam.frontend.lidar_preprocess import range_mask, voxel_downsample
from pipeslam.frontend.registration import LocalMap, register, register_coarse_to_fine
from pipeslam.geometry import invert, make_transform, matrix_from_rpy, so3_log, transform_points

SMALL_GICP = REAL_DATA / "small_gicp"


def _angle_deg(R):
    return float(np.degrees(np.linalg.norm(so3_log(R))))


@pytest.mark.skipif(not SMALL_GICP.exists(), reason="real data folder not mounted")
def test_real_velodyne_pair_from_identity():
    src = np.asarray(o3d.io.read_point_cloud(str(SMALL_GICP / "source.ply")).points)
    tgt = np.asarray(o3d.io.read_point_cloud(str(SMALL_GICP / "target.ply")).points)
    T_true = np.loadtxt(SMALL_GICP / "T_target_source.txt")
    reg = register_coarse_to_fine(src, tgt, np.eye(4), voxels_m=(0.5, 0.25, 0.1))
    err = invert(T_true) @ reg.T_target_source
    assert np.linalg.norm(err[:3, 3]) < 0.03
    assert _angle_deg(err[:3, :3]) < 0.3
    assert reg.converged
    assert reg.fitness > 0.5
    # the information is symmetric positive definite and its eigen-decomposition reconstructs it
    np.testing.assert_allclose(reg.information, reg.information.T, rtol=1e-10)
    assert reg.eigenvalues[0] > 0
    recon = reg.eigenvectors @ np.diag(reg.eigenvalues) @ reg.eigenvectors.T
    np.testing.assert_allclose(recon, reg.information, rtol=1e-8, atol=1e-6 * reg.eigenvalues[-1])


def _pipe_cloud(world, x0, seed, n_frames=4):
    """Points (base frame) of a static sensor at axial position x0; pattern phase set by the seed."""
    poses = pose_fn(speed=0.0, x0=x0)
    scans = simulate_scans(world, poses, n_frames, seed=seed, t0_ns=seed * 10**9)
    pts_l = np.vstack([s.points for s in scans])
    pts_l = pts_l[range_mask(pts_l, 0.3, 8.0)]
    return voxel_downsample(transform_points(T_BASE_LIDAR, pts_l), 0.01)


def _pair(world):
    src, tgt = _pipe_cloud(world, 0.0, seed=1), _pipe_cloud(world, 0.05, seed=2)
    T_true = invert(pose_fn(x0=0.05)(np.array([0]))[0]) @ pose_fn(x0=0.0)(np.array([0]))[0]
    T_init = T_true @ make_transform(
        matrix_from_rpy([0.002, -0.001, 0.003]), [0.004, -0.002, 0.001]
    )
    reg = register(
        src,
        tgt,
        T_init,
        max_correspondence_m=0.05,
        robust_kernel_m=0.03,
        max_iterations=30,
        normal_radius_m=0.04,
    )
    return reg, T_true


def _axial_marginal_information(reg):
    """1 / Var(tx): information on translation along the pipe axis (base x) after marginalising."""
    return 1.0 / np.linalg.inv(reg.information)[3, 3]


def test_straight_pipe_weak_directions_are_axial_translation_and_roll():
    reg, _ = _pair(straight_pipe(radius=0.3))
    weak = reg.eigenvectors[:, :2]  # the two weakest eigen-directions
    axial_t = np.array([0, 0, 0, 1.0, 0, 0])
    axial_r = np.array([1.0, 0, 0, 0, 0, 0])
    # both axial directions lie (almost) in the span of the two weakest eigenvectors
    assert np.linalg.norm(weak.T @ axial_t) > 0.98
    assert np.linalg.norm(weak.T @ axial_r) > 0.98
    assert reg.eigenvalues[-1] / reg.eigenvalues[1] > 100
    assert reg.eigenvalues[-1] / reg.eigenvalues[0] > 100


def test_joint_gap_and_bend_add_axial_information():
    straight, _ = _pair(straight_pipe(radius=0.3))
    joint, T_joint = _pair(
        straight_pipe(radius=0.3, joints=(1.0, 2.0), gap_depth=0.03, gap_width=0.05)
    )
    bend, T_bend = _pair(bend_pipe(radius=0.3, straight_m=1.5))
    base = _axial_marginal_information(straight)
    assert _axial_marginal_information(joint) > 1.5 * base
    assert _axial_marginal_information(bend) > 3.0 * base
    # and with that information the axial offset is actually recovered
    for reg, T_true in ((joint, T_joint), (bend, T_bend)):
        err = invert(T_true) @ reg.T_target_source
        assert abs(err[0, 3]) < 0.003


def test_three_planes_recover_a_known_pose_and_noise():
    rng = np.random.default_rng(4)
    # three orthogonal planes: fully constrained, closed-form answer
    u, v = rng.uniform(-1, 1, (2, 3000))
    pts = np.vstack(
        [
            np.column_stack([u, v, np.zeros_like(u)]),
            np.column_stack([u, np.zeros_like(u), v]),
            np.column_stack([np.zeros_like(u), u, v]),
        ]
    )
    T = make_transform(matrix_from_rpy([0.01, -0.02, 0.015]), [0.02, -0.01, 0.03])
    src = transform_points(invert(T), pts + rng.normal(0, 0.001, pts.shape))
    tgt = pts + rng.normal(0, 0.001, pts.shape)
    reg = register(
        src,
        tgt,
        np.eye(4),
        max_correspondence_m=0.1,
        robust_kernel_m=0.05,
        max_iterations=50,
        normal_radius_m=0.15,
    )
    err = invert(T) @ reg.T_target_source
    assert np.linalg.norm(err[:3, 3]) < 5e-4
    assert _angle_deg(err[:3, :3]) < 0.02
    # residual scale recovers the simulated noise (point-to-plane, both clouds noisy: ~sqrt(2)·1 mm)
    assert 0.0008 < reg.residual_sigma_m < 0.002
    assert reg.eigenvalues[-1] / reg.eigenvalues[0] < 100  # well conditioned


def test_register_rejects_bad_shapes_and_empty_overlap():
    pts = np.random.default_rng(0).uniform(-1, 1, (100, 3))
    with pytest.raises(InputError, match=r"points_source: expected shape \(N, 3\)"):
        register(
            pts[:, :2],
            pts,
            np.eye(4),
            max_correspondence_m=0.1,
            robust_kernel_m=0.05,
            max_iterations=5,
        )
    with pytest.raises(InputError, match=r"T_target_source_init: expected shape \(4, 4\)"):
        register(
            pts, pts, np.eye(3), max_correspondence_m=0.1, robust_kernel_m=0.05, max_iterations=5
        )
    with pytest.raises(
        EstimationError, match=r"target points have a well-posed normal within 0\.2 m"
    ):
        register(
            pts, pts, np.eye(4), max_correspondence_m=0.1, robust_kernel_m=0.05, max_iterations=5
        )
    grid = np.stack(np.meshgrid(np.linspace(0, 1, 30), np.linspace(0, 1, 30), [0.0]), -1).reshape(
        -1, 3
    )
    with pytest.raises(EstimationError, match=r"correspondences within 0\.1 m"):
        register(
            grid + 100.0,
            grid,
            np.eye(4),
            max_correspondence_m=0.1,
            robust_kernel_m=0.05,
            max_iterations=5,
        )


def test_local_map_keeps_points_in_the_newest_frame():
    rng = np.random.default_rng(1)
    cloud_world = rng.uniform(-1, 1, (500, 3))
    T_w = [make_transform(matrix_from_rpy([0, 0, 0.1 * k]), [0.2 * k, 0, 0]) for k in range(4)]
    local = LocalMap(voxel_m=1e-6, max_keyframes=2)
    for k, T in enumerate(T_w):
        pts_k = transform_points(invert(T), cloud_world[k * 100 : (k + 1) * 100])
        local.add_keyframe(pts_k, None if k == 0 else invert(T_w[k - 1]) @ T)
    assert len(local) == 2
    expected = transform_points(invert(T_w[3]), cloud_world[200:400])
    got = local.points[np.lexsort(local.points.T)]
    np.testing.assert_allclose(got, expected[np.lexsort(expected.T)], atol=1e-9)
    with pytest.raises(InputError, match="T_prev_new is required"):
        local.add_keyframe(expected)


def _cylinder_cloud(rng, n=4000, radius=0.3, sigma=0.001):
    s = rng.uniform(0.3, 3.0, n)
    phi = rng.uniform(0.0, 2 * np.pi, n)
    r = radius + rng.normal(0.0, sigma, n)
    return np.column_stack([s, r * np.cos(phi), r * np.sin(phi)])


def test_point_to_cylinder_recovers_the_offset_and_leaves_the_axis_unseen():
    rng = np.random.default_rng(7)
    tgt, src_world = _cylinder_cloud(rng), _cylinder_cloud(rng)
    T_true = make_transform(matrix_from_rpy([0.0, 0.002, -0.003]), [0.02, 0.004, -0.003])
    src = transform_points(invert(T_true), src_world)
    normals = tgt * [0.0, 1.0, 1.0] / np.linalg.norm(tgt[:, 1:], axis=1)[:, None]
    cylinder = np.array([[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.3]])
    reg = register(
        src,
        tgt,
        np.eye(4),
        normals_target=normals,
        cylinder_index=np.zeros(len(tgt), int),
        cylinders=cylinder,
        max_correspondence_m=0.05,
        robust_kernel_m=0.02,
        max_iterations=30,
    )
    err = invert(T_true) @ reg.T_target_source
    # across the axis and its direction: recovered to the noise level (1 mm over 4000 points)
    assert np.all(np.abs(err[1:3, 3]) < 2e-4)
    assert np.all(np.abs(so3_log(err[:3, :3])[1:]) < 1e-4)  # pitch and yaw
    # along the axis and about it nothing is seen: the prediction stays, with ~no information
    assert abs(reg.T_target_source[0, 3]) < 1e-3
    weak = reg.eigenvectors[:, :2]
    assert np.linalg.norm(weak.T @ [0, 0, 0, 1.0, 0, 0]) > 0.99
    assert np.linalg.norm(weak.T @ [1.0, 0, 0, 0, 0, 0]) > 0.99
    assert reg.eigenvalues[-1] / max(reg.eigenvalues[1], 1e-30) > 1e6


def test_register_rejects_mismatched_surfaces_and_labels():
    pts = _cylinder_cloud(np.random.default_rng(3), n=200)
    kwargs = {"max_correspondence_m": 0.05, "robust_kernel_m": 0.02, "max_iterations": 3}
    normals = np.tile([0.0, 0.0, 1.0], (len(pts), 1))
    with pytest.raises(InputError, match=r"cylinder_index: expected shape \(200,\)"):
        register(
            pts,
            pts,
            np.eye(4),
            normals_target=normals,
            cylinder_index=np.zeros(5, int),
            cylinders=np.zeros((1, 7)),
            **kwargs,
        )
    with pytest.raises(InputError, match=r"labels_source: expected shape \(200,\)"):
        register(pts, pts, np.eye(4), normals_target=normals, labels_source=np.zeros(3), **kwargs)


def test_a_mis_set_source_frame_passes_whole_into_the_pose_and_the_prediction_term_covers_it():
    rng = np.random.default_rng(7)
    u, v = rng.uniform(-1, 1, (2, 3000))
    zero = np.zeros_like(u)
    pts = np.vstack(
        [np.column_stack([u, v, zero]), np.column_stack([u, zero, v]), np.column_stack([zero, u, v])]
    )
    tgt = pts + rng.normal(0, 0.001, pts.shape)
    src = pts + rng.normal(0, 0.001, pts.shape)
    # the source cloud expressed in a frame that is off by eta (a keyframe's predicted reference pose)
    eta = make_transform(matrix_from_rpy([0.002, -0.001, 0.0015]), [0.001, -0.002, 0.0005])
    kwargs = dict(max_correspondence_m=0.1, robust_kernel_m=0.05, max_iterations=50)
    exact = register(src, tgt, np.eye(4), normal_radius_m=0.15, **kwargs)
    off = register(transform_points(invert(eta), src), tgt, np.eye(4), normal_radius_m=0.15, **kwargs)
    # the residuals are the same, so the residual-based information cannot see the error...
    assert off.residual_sigma_m == pytest.approx(exact.residual_sigma_m, rel=1e-3)
    ratio = np.linalg.eigvals(np.linalg.solve(exact.information, off.information)).real
    assert 0.8 < ratio.min() and ratio.max() < 1.25, ratio
    # ...which the pose takes whole: T_reg = T_exact · eta
    err = invert(exact.T_target_source @ eta) @ off.T_target_source
    assert np.linalg.norm(err[:3, 3]) < 1e-5 and _angle_deg(err[:3, :3]) < 1e-3
    # the prediction term adds its covariance to the registration's: Cov = Λ⁻¹ + Σ
    sigma = np.diag(np.r_[np.full(3, 0.002), np.full(3, 0.001)] ** 2)
    covered = register(
        src, tgt, np.eye(4), normal_radius_m=0.15, prediction_covariance=sigma, **kwargs
    )
    np.testing.assert_allclose(
        np.linalg.inv(covered.information), np.linalg.inv(exact.information) + sigma, rtol=1e-6
    )
    np.testing.assert_allclose(covered.T_target_source, exact.T_target_source)
    with pytest.raises(InputError, match="prediction_covariance"):
        register(src, tgt, np.eye(4), prediction_covariance=np.eye(3), **kwargs)


def test_reference_covariance_follows_the_dead_reckoning_step_model():
    cov = reference_covariance(
        0.05,
        rotation_sigma_rad_per_m=0.003,
        rotation_floor_rad=2e-4,
        along_sigma_rel=0.003,
        across_sigma_rel=0.02,
        floor_m=3e-4,
    )
    expected = [3.5e-4] * 3 + [4.5e-4, 1.3e-3, 1.3e-3]
    np.testing.assert_allclose(np.sqrt(np.diag(cov)), expected)
    assert np.count_nonzero(cov - np.diag(np.diag(cov))) == 0
