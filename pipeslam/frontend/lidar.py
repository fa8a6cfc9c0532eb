"""The LiDAR front end: scans in, keyframes with a local pipe fit and a registration out.

The recipe for each scan (``LidarFrontend.add_scan``):

1. preprocess in the LiDAR frame (tags, range gate; a dense scan thinned at
   random to about ``scan_max_points``),
2. deskew with per-point times and the caller's predicted motion into the
   odometry frame,
3. aggregate until the keyframe's travel, rotation or time limit is reached;

and for each keyframe that closes:

4. voxelise in the base frame at the keyframe time (centroids for the
   keyframe's points, one random measured point per voxel for registration,
   whose range and ray predict the voxel's noise; one sort,
   :func:`~pipeslam.frontend.lidar_preprocess.voxel_reduce`) and drop
   statistical outliers among the voxels, judged only where an outlier can
   be: single-return voxels alone in a ``sor_cell_m`` cube
   (:func:`~pipeslam.frontend.lidar_preprocess.isolated_outlier_mask`;
   ``sor_voxel_m`` > 0 judges coarser voxels instead: faster, but it kept
   outliers that cost NEES on lab),
5. fit the local pipe (on at most ``fit_max_points``) and label the points
   (wall, off-axis surface, debris, beyond the end); predict each point's
   radial noise from its range and incidence on the fitted wall, over
   ``√count`` for a centroid (so fits weight voxels by their returns), and
   move each wall centroid radially to its returns' mean radius
   (:mod:`pipeslam.frontend.voxel_wall`: one unweighted centroid per voxel
   read a 300 mm wall +15-18 µm long),
6. register the non-debris, non-beyond-end points (the wall thinned to one
   random point per ``source_voxel_m``) against the local map of the previous
   keyframes, seeded by the predicted relative pose
   (:func:`pipeslam.frontend.registration.register`): fitted-wall points are
   matched point-to-cylinder against the map keyframes' cylinders (with
   exact radial normals, a radius offset per cylinder, and the cylinders'
   fit covariance), other surface point-to-plane against PCA normals fixed
   when its keyframe entered the map, corrected to the ring shapes of a pipe
   (:func:`_snap_to_pipe`); the Tukey kernel is ``robust_kernel_m`` for the
   first registration and then ``min(robust_kernel_m, 4.685 σ̂)`` with σ̂ the
   previous registration's robust residual scale (1.4826 · MAD over all its
   correspondences; the kernel-weighted σ would shrink the kernel keyframe
   after keyframe); the covariance adds both keyframes' prediction
   error against their clouds (:func:`~pipeslam.frontend.deskew.reference_covariance`
   over the points' mean travel to the keyframe time, ``window_m``),
7. add the thinned keyframe, its normals and its cylinder to the local map
   at that relative pose.

``poses_at(t_ns: (K,) int64) -> (K, 4, 4)`` returns the predicted
``T_odom_base`` (encoder + IMU dead reckoning) at any times; the extrinsic
``T_base_lidar`` is ``config.lidar.extrinsic.T_base_sensor``.

Performance (``benchmarks/frontend_lidar.py --scans 150``: lab seed 1, 2 %
travel over-count, 14 keyframes of about 10 frames / 77k raw points; CPU
time, and in units of the benchmark's fixed baseline workload timed in the
same process, since the machine is shared).  Two versions ago: 206 ms per
second of data (3.35 baselines).  Previous version, re-measured at load
~13: 87.7 ms per keyframe, 1.29 baselines per second of data (17.2k voxels;
local fit 21.9, deskew 16.4 with the prediction, registration 11.3, outlier
removal 9.4, voxelising 7.2, preprocess 3.2).  Now, same load: 68.7 ms per
keyframe, 0.91 baselines per second of data (1.4x): scans thinned to ~2500
points (10.7k voxels), the fit's gate settled on 1500 points first and its
LM stopped when the predicted gain vanishes, the fit started from the last
one moved by the prediction; local fit 15.5, deskew 12.8 (mostly the
prediction), registration 12.2, outlier removal 8.2, preprocess 4.7,
voxelising 2.5.  Inside ``pipeslam run`` (estimator included) the estimate's
CPU per second of data fell 136 -> 95 ms on lab-31, 287 -> 162 ms on demo
seed 5 (twice lab's per second: the robot is 2.5x faster, so there are 2.7
keyframes per second against 1, and its off-wall points send the bend test
to a RANSAC), 158 -> 115 ms on lab-43; 20x real time needs 50.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from pipeslam.config import PipeslamConfig
from pipeslam.errors import EstimationError
from pipeslam.frontend.deskew import PosesAt, deskew_to_odom, reference_covariance, sample_poses
from pipeslam.frontend.keyframes import AggregatedKeyframe, KeyframeAggregator
from pipeslam.frontend.lidar_points import row_norms, transform
from pipeslam.frontend.lidar_preprocess import (
    isolated_outlier_mask,
    preprocess_scan,
    statistical_outlier_mask,
    voxel_downsample_indexed,
    voxel_reduce,
)
from pipeslam.frontend.local_fit import (
    LocalPipeFit,
    PointLabel,
    fit_local_pipe,
    predicted_radial_sigma,
    radial_normals,
)
from pipeslam.frontend.local_map import LocalMap, estimate_normals, first_per_voxel
from pipeslam.frontend.registration import Registration, register
from pipeslam.frontend.voxel_wall import centroid_sigma, centroids_at_mean_radius
from pipeslam.geometry import invert
from pipeslam.types import LidarScan

__all__ = ["LidarFrontend", "LidarKeyframe", "run_lidar_frontend"]

FloatArray = NDArray[np.float64]
log = logging.getLogger(__name__)
_TUKEY_95 = 4.685  # Tukey biweight constant for 95 % efficiency, in residual sigmas
_SNAP_DEG = 25.0  # off-wall normals this close to the axis or to radial are snapped to it


@dataclass(slots=True)
class LidarKeyframe:
    """One keyframe of the LiDAR front end.

    ``points_base`` (N, 3) all kept points, deskewed, in the base frame at
    ``t_ns``; ``labels`` (N,) :class:`PointLabel`; ``wall_mask`` (N,) True for
    pipe-wall inliers of ``fit`` (used for fits); ``point_sigma_m`` (N,)
    predicted radial noise; ``T_odom_base`` (4, 4) the predicted pose at
    ``t_ns``; ``registration`` the ICP of this keyframe against the local map
    held in the previous keyframe's base frame (``T_target_source`` =
    ``T_prev_curr``, information in ``[rx ry rz tx ty tz]`` for a right
    perturbation), None for the first keyframe or when ICP failed;
    ``points_raw_base`` (M, 3) the deskewed points before voxelising, in the
    same frame (the axial wall signature needs their density: voxel centroids
    erase the few-mm gaps of pipe joints); ``window_m`` the points' mean
    predicted travel between their frame and ``t_ns``
    (:func:`~pipeslam.frontend.deskew.reference_covariance`).
    """

    t_ns: int
    points_base: FloatArray
    labels: NDArray[np.uint8]
    wall_mask: NDArray[np.bool_]
    point_sigma_m: FloatArray
    n_frames: int
    fit: LocalPipeFit | None
    T_odom_base: FloatArray
    registration: Registration | None = None
    points_raw_base: FloatArray | None = None
    window_m: float = 0.0

    @property
    def registration_mask(self) -> NDArray[np.bool_]:
        """(N,) points used for registration: everything but debris and points beyond the end."""
        return (self.labels != PointLabel.DEBRIS) & (self.labels != PointLabel.BEYOND_END)


class LidarFrontend:
    """Streaming LiDAR front end (see the module docstring for the recipe)."""

    def __init__(self, config: PipeslamConfig) -> None:
        self.config = config
        self.cfg = config.frontend.lidar
        self.T_base_lidar = config.lidar.extrinsic.T_base_sensor
        self._aggregator = KeyframeAggregator(
            distance_m=self.cfg.keyframe_distance_m,
            rotation_deg=self.cfg.keyframe_rotation_deg,
            time_s=self.cfg.keyframe_time_s,
        )
        self._local_map = LocalMap(
            voxel_m=self.cfg.local_map_voxel_m,
            max_keyframes=self.cfg.local_map_keyframes,
            normal_radius_m=self.cfg.normal_radius_m,
        )
        self._last: LidarKeyframe | None = None
        self._kernel_m = self.cfg.robust_kernel_m
        nominal = config.pipe.nominal_diameter_m
        self._radius_range = None if nominal is None else (0.25 * nominal, 1.0 * nominal)

    def add_scan(self, scan: LidarScan, poses_at: PosesAt) -> LidarKeyframe | None:
        """Take one scan; return the keyframe it closes, if any."""
        clean = preprocess_scan(
            scan, self.config, outliers=False, max_points=self.cfg.scan_max_points
        )
        if len(clean.points_lidar) == 0:
            log.debug(
                "scan at t_ns=%d: no points left after preprocessing (%s)", scan.t_ns, clean.dropped
            )
            return None
        T_odom_base = sample_poses(poses_at, np.array([scan.t_ns], dtype=np.int64))[0]
        T_odom_lidar = T_odom_base @ self.T_base_lidar
        if self.cfg.deskew:
            points_odom = deskew_to_odom(
                clean.points_lidar,
                clean.point_t_ns,
                poses_at,
                self.T_base_lidar,
                knots=self.cfg.deskew_knots,
            )
        else:
            points_odom = transform(T_odom_lidar, clean.points_lidar)
        ranges = row_norms(clean.points_lidar)
        if self._aggregator.add(scan.t_ns, points_odom, ranges, T_odom_lidar, T_odom_base):
            return self._finish(self._aggregator.close())
        return None

    def flush(self, poses_at: PosesAt) -> LidarKeyframe | None:
        """Close the keyframe being gathered (at the end of a mission), if it holds any frame.

        ``poses_at`` is the streaming interface's; the frames gathered are
        already deskewed and posed, so it is not called again here.
        """
        del poses_at
        return self._finish(self._aggregator.close())

    def _finish(self, agg: AggregatedKeyframe | None) -> LidarKeyframe | None:
        if agg is None:
            return None
        cfg = self.cfg
        points_base = agg.points_base
        grid = voxel_reduce(points_base, cfg.voxel_m, agg.t_ns)
        points, picked = grid.centroids, points_base[grid.pick]
        range_m, ray = agg.range_m[grid.pick], agg.rays_base(grid.pick)
        rows = np.arange(len(points))  # each kept point's voxel
        if cfg.sor_enabled:  # outlier removal on the voxelised keyframe (lidar_preprocess, step 3)
            if cfg.sor_voxel_m > 0.0:
                coarse, parent = voxel_downsample_indexed(points, cfg.sor_voxel_m)
                keep = statistical_outlier_mask(coarse, cfg.sor_neighbors, cfg.sor_std_ratio)[
                    parent
                ]
            else:
                keep = isolated_outlier_mask(
                    points,
                    grid.counts,
                    cfg.sor_neighbors,
                    cfg.sor_std_ratio,
                    cell_m=cfg.sor_cell_m,
                    seed=agg.t_ns,
                )
            points, picked, range_m, ray = points[keep], picked[keep], range_m[keep], ray[keep]
            rows = rows[keep]
        divergence = np.radians(cfg.beam_divergence_deg)
        counts = grid.counts[rows]

        def sigma_for(fit: LocalPipeFit | None) -> FloatArray | None:
            if fit is None:
                return None
            normals = radial_normals(points, fit.point_base, fit.direction_base)
            one = predicted_radial_sigma(range_m, ray, normals, cfg.range_sigma_m, divergence)
            return centroid_sigma(one, counts)  # weights each centroid by its count (voxel_wall)

        prior = None
        if self._last is not None and self._last.fit is not None:  # moved by the prediction
            prior = _moved_fit(self._last.fit, invert(agg.T_odom_base) @ self._last.T_odom_base)
        fit, labels = fit_local_pipe(
            points,
            sigma_for(prior),
            cfg,
            init=prior,
            radius_range=self._radius_range,
            sensor_base=self.T_base_lidar[:3, 3],
            max_range_m=self.config.lidar.max_range_m,
        )
        sigma = sigma_for(fit)
        wall = labels == PointLabel.WALL
        if fit is not None:  # wall centroids moved to their points' mean radius (voxel_wall)
            lookup = np.full(len(grid.counts), -1, dtype=np.int64)
            lookup[rows[wall]] = np.arange(int(wall.sum()))
            points = points.copy()
            points[wall] = centroids_at_mean_radius(
                points[wall], lookup[grid.inverse], points_base, fit.point_base, fit.direction_base
            )
        keyframe = LidarKeyframe(
            t_ns=agg.t_ns,
            points_base=points,
            labels=labels,
            wall_mask=wall,
            point_sigma_m=centroid_sigma(np.full(len(points), cfg.range_sigma_m), counts)
            if sigma is None
            else sigma,
            n_frames=agg.n_frames,
            fit=fit,
            T_odom_base=agg.T_odom_base,
            points_raw_base=points_base,
            window_m=_window_m(agg),
        )
        self._register(keyframe, picked)
        self._last = keyframe
        return keyframe

    def _register(self, keyframe: LidarKeyframe, picked: FloatArray) -> None:
        cfg = self.cfg
        use = keyframe.registration_mask
        fit = keyframe.fit
        on_wall = keyframe.wall_mask[use] if fit is not None else np.zeros(int(use.sum()), bool)
        normals = self._map_normals(keyframe, picked[use], use)
        sel = self._thin(keyframe, picked[use], on_wall)
        points, normals, on_wall = picked[use][sel], normals[sel], on_wall[sel]
        surface = {
            "cylinder": None
            if fit is None
            else np.concatenate([fit.point_base, fit.direction_base, [fit.radius_m]]),
            "on_cylinder": on_wall,
            "cylinder_covariance": None if fit is None else _cylinder_covariance(fit),
        }
        if self._last is None:
            self._local_map.add_keyframe(points, normals_new=normals, **surface)
            return
        T_pred = invert(self._last.T_odom_base) @ keyframe.T_odom_base
        T_prev_curr = T_pred
        local = self._local_map
        map_normals, map_cylinder = local.normals, local.cylinder_index
        known = np.any(map_normals != 0.0, axis=1)
        try:
            keyframe.registration = register(
                points,
                local.points[known],
                T_pred,
                normals_target=map_normals[known],
                cylinder_index=map_cylinder[known],
                cylinders=local.cylinders,
                cylinder_covariances=local.cylinder_covariances,
                labels_source=(~on_wall).astype(int),
                labels_target=(map_cylinder[known] < 0).astype(int),
                max_correspondence_m=cfg.max_correspondence_m,
                robust_kernel_m=self._kernel_m,
                max_iterations=cfg.max_iterations,
                tolerance_chi2=cfg.icp_tolerance_chi2,
                normal_radius_m=cfg.normal_radius_m,
                patch_m=cfg.information_patch_m,
                plane_bias_rel=cfg.feature_bias_rel,
                prior_sigma_m=cfg.icp_prior_sigma_m,
                prior_sigma_rad=np.radians(cfg.icp_prior_sigma_deg),
                prediction_covariance=self._reference_covariance(keyframe.window_m)
                + self._reference_covariance(self._last.window_m),
            )
            T_prev_curr = keyframe.registration.T_target_source
            self._kernel_m = min(
                cfg.robust_kernel_m, _TUKEY_95 * keyframe.registration.residual_mad_m
            )
        except EstimationError as err:
            log.warning(
                "keyframe at t_ns=%d: registration failed (%s); using the prediction",
                keyframe.t_ns,
                err,
            )
        local.add_keyframe(points, T_prev_curr, normals, **surface)

    def _reference_covariance(self, window_m: float) -> FloatArray:
        """A keyframe frame's error against its cloud, by the dead reckoning's step model (config.estimator)."""
        est = self.config.estimator
        return reference_covariance(
            window_m,
            rotation_sigma_rad_per_m=est.gyro_sigma_rad_per_m,
            rotation_floor_rad=est.gyro_sigma_floor_rad,
            along_sigma_rel=est.encoder_sigma_rel,
            across_sigma_rel=est.nonholonomic_sigma_rel,
            floor_m=est.encoder_sigma_floor_m,
        )

    def _map_normals(
        self, keyframe: LidarKeyframe, points: FloatArray, use: NDArray[np.bool_]
    ) -> FloatArray:
        """Normals (K, 3) of the registration points ``use``: radial on the fitted wall, PCA elsewhere.

        The fitted cylinder's radial direction is the wall's exact normal (a
        PCA normal tilted by noise fakes information along a straight pipe's
        axis); off-wall surface (a joint gap, a bend, an opening) gets the PCA
        normal over ``normal_radius_m`` among all registration points, zero
        where ill-posed.
        """
        fit = keyframe.fit
        on_wall = keyframe.wall_mask[use] if fit is not None else np.zeros(len(points), bool)
        normals = np.zeros_like(points)
        if fit is not None:
            normals[on_wall] = radial_normals(points[on_wall], fit.point_base, fit.direction_base)
        if not on_wall.all():
            pca, valid = estimate_normals(
                points[~on_wall], self.cfg.normal_radius_m, min_spread=0.0, max_thickness=0.25
            )
            if fit is not None:
                pca = _snap_to_pipe(pca, points[~on_wall], fit)
            normals[~on_wall] = np.where(valid[:, None], pca, 0.0)
        return normals

    def _thin(
        self, keyframe: LidarKeyframe, points: FloatArray, on_wall: NDArray[np.bool_]
    ) -> NDArray[np.int64]:
        """Indices of the points registered and mapped: all off-wall surface, the wall thinned.

        One random fitted-wall point is kept per ``source_voxel_m``.  The wall's
        points are many and say the same thing (the cylinder's position and
        direction; they are matched point-to-cylinder, so a sparser wall in
        the map loses nothing).  A random draw (seeded by the keyframe time)
        stays on the wall with its noise as it is: a voxel's centroid lies
        inside a curved wall, and a rule such as "the first in key order"
        picks, on the top wall, the points that noise pushed inwards and on the
        bottom wall those pushed outwards, which shifts the registration by
        millimetres.
        """
        wall = np.flatnonzero(on_wall)
        wall = wall[np.random.default_rng(keyframe.t_ns).permutation(len(wall))]
        wall = wall[first_per_voxel(points[wall], self.cfg.source_voxel_m)]
        return np.sort(np.concatenate([wall, np.flatnonzero(~on_wall)]))


def _window_m(agg: AggregatedKeyframe) -> float:
    """Mean predicted travel (m) of a keyframe's points between their frame's LiDAR origin and the last one's."""
    counts = np.bincount(agg.frame_index, minlength=agg.n_frames)
    travel = row_norms(agg.origins_odom - agg.origins_odom[-1])
    return float(counts @ travel / max(int(counts.sum()), 1))


def _moved_fit(fit: LocalPipeFit, T_curr_prev: FloatArray) -> LocalPipeFit:
    """The previous keyframe's fit in the current base frame: ``p_curr = T_curr_prev · p_prev``.

    The start of the next fit: the axis stays put in the odometry frame while
    the base moves along it (and turns), so a start left in the previous base
    frame is off by the motion's rotation times the range.
    """
    R, t = T_curr_prev[:3, :3], T_curr_prev[:3, 3]
    second = None
    if fit.second is not None:
        point, direction, radius = fit.second
        second = (R @ point + t, R @ direction, radius)
    return replace(
        fit,
        point_base=R @ fit.point_base + t,
        direction_base=R @ fit.direction_base,
        T_base_axis=T_curr_prev @ fit.T_base_axis,
        second=second,
    )


def _cylinder_covariance(fit: LocalPipeFit) -> FloatArray:
    """Covariance (7, 7) of ``[point_base, direction_base, radius]`` from the fit's 5×5.

    With ``e₁, e₂`` the fit frame's axes across the axis, ``δP₀ = e₁ δy₀ + e₂ δz₀``,
    ``δd = e₁ δφ + e₂ δθ`` and ``δR``: ``C₇ = G C₅ Gᵀ``.
    """
    e1, e2 = fit.T_base_axis[:3, 1], fit.T_base_axis[:3, 2]
    G = np.zeros((7, 5))
    G[:3, 0], G[:3, 1], G[3:6, 2], G[3:6, 3], G[6, 4] = e1, e2, e1, e2, 1.0
    return G @ fit.covariance @ G.T


def _snap_to_pipe(normals: FloatArray, points: FloatArray, fit: LocalPipeFit) -> FloatArray:
    """PCA normals (K, 3) of off-wall points, corrected to the ring shapes a pipe is made of.

    A joint's gap, a flange or a step is a ring about the axis, bounded by
    faces across the axis and walls around it, a few centimetres each: PCA
    over ``normal_radius_m`` mixes them (by a share that changes with the
    viewpoint), and noise tilts the normal about the axis.  Such a normal
    biases the axial registration by millimetres and fakes information about
    the roll.  So, with ``a, ρ, τ`` the axial, radial and tangential unit
    directions at the point and ``δ = _SNAP_DEG``: a tangential component
    below ``sin δ`` is dropped (a ring has none; an opening's side wall has a
    large one and keeps it); then a normal within ``δ`` of ``a`` becomes
    ``±a`` (a face), and one within ``δ`` of ``±ρ`` becomes zero, i.e. no normal
    (a gap's floor: its tangent plane at the target point fakes roll
    information as a wall's would, and the radial direction is the fitted
    wall's business).
    """
    d = fit.direction_base
    radial = radial_normals(points, fit.point_base, d)
    tangential = np.cross(d, radial)
    out = normals.copy()
    tan = np.einsum("ij,ij->i", out, tangential)
    ring = np.abs(tan) < np.sin(np.radians(_SNAP_DEG))
    out[ring] -= tan[ring, None] * tangential[ring]
    out /= np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1e-12)
    along = out @ d
    axial = ring & (np.abs(along) >= np.cos(np.radians(_SNAP_DEG)))
    out[axial] = np.sign(along[axial])[:, None] * d
    across = ring & (np.abs(along) <= np.sin(np.radians(_SNAP_DEG)))
    out[across] = 0.0
    return out


def run_lidar_frontend(
    scans: Iterable[LidarScan], poses_at: PosesAt, config: PipeslamConfig
) -> list[LidarKeyframe]:
    """All keyframes of a sequence of scans (batch use of :class:`LidarFrontend`)."""
    frontend = LidarFrontend(config)
    keyframes = [kf for scan in scans if (kf := frontend.add_scan(scan, poses_at)) is not None]
    last = frontend.flush(poses_at)
    return keyframes if last is None else [*keyframes, last]
