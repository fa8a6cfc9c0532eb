"""The laser-ring front end for a stack of frames at once (a keyframe's worth).

The recipe of :meth:`pipeslam.frontend.ring.RingFrontend.process`, vectorised
over F frames × N image angles (no loop over frames or points):

1. centre-correct all radii, put each row in ring order and triangulate
   (:func:`~pipeslam.frontend.ring_triangulation.triangulate_corrected`);
   a frame with fewer than ``min_valid_points`` valid points is skipped;
2. a RANSAC circle per frame in the y–z plane (band: the wall band floor or
   k σ of the points' radial noise), its algebraic refit as the start;
3. a Gauss–Newton fit of each frame's circular wall (axis offset, tilt with
   the mounting's prior, radius) on the circle's inliers;
4. residuals against it, the band t = max(t_min, k·1.4826·MAD), and in ring
   order the reflections (outward segments, rejected) and inward stretches
   (obstacles, kept, not wall), a seed also standing out from the previous
   frames' fits (the earlier frames of the stack and the last ones before it);
5. a few more Gauss–Newton steps on the remaining wall points.

What it leaves out against the per-frame path: the Levenberg–Marquardt
damping and the mirrored-tilt second start of
:func:`~pipeslam.frontend.ring_fit.fit_ring` and the per-frame covariance.
The estimator needs only the masks and the points' noise; the keyframe's
cylinder fit over all its frames measures the pipe.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from pipeslam.config import RingFrontendConfig
from pipeslam.frontend.ring_batch_fit import batch_circles, fit_walls, wall_residuals_batch
from pipeslam.frontend.ring_batch_reflections import reject_reflections_batch, ring_order
from pipeslam.frontend.ring_triangulation import (
    RingCalibration,
    centre_correct,
    triangulate_corrected,
)
from pipeslam.types import RingFrame

__all__ = ["RingBatch", "process_frames"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

_RANSAC_HYPOTHESES = 32
_ROUGH_ITERATIONS = 4
_FINAL_ITERATIONS = 2


@dataclass(frozen=True, slots=True)
class RingBatch:
    """F processed frames, in the ring frame, each row in ring order (valid points first).

    ``t_ns`` (F,) of the frames that were kept; ``points_ring`` (F, N, 3) m
    (NaN where not valid); ``gradient`` (F, N, 3) ∂P/∂r_c in m/px, so a
    point's covariance is ``σ_rc²·g gᵀ``; ``valid``, ``wall``,
    ``reflection``, ``inward`` (F, N) masks; ``residual_m`` (F, N) signed
    distance from the frame's wall fit (+ outward, NaN where not valid);
    ``walls`` (F, 5) the fits (a_y, a_z, τ_y, τ_z, R) of
    :mod:`pipeslam.frontend.ring_batch_fit`; ``source_index`` (F, N) the
    column of each entry in its frame's ``radii_px`` (rows are reordered).
    """

    t_ns: NDArray[np.int64]
    points_ring: FloatArray
    gradient: FloatArray
    valid: BoolArray
    wall: BoolArray
    reflection: BoolArray
    inward: BoolArray
    residual_m: FloatArray
    walls: FloatArray
    source_index: NDArray[np.intp]

    def __len__(self) -> int:
        return int(self.t_ns.shape[0])


def _stack(frames: Sequence[RingFrame]) -> tuple[FloatArray, FloatArray]:
    n = max(len(f.radii_px) for f in frames)
    radii = np.full((len(frames), n), np.nan)
    angles = np.zeros((len(frames), n))
    for i, f in enumerate(frames):  # one row copy per frame, not per point
        radii[i, : len(f.radii_px)] = f.radii_px
        angles[i, : len(f.angles_rad)] = f.angles_rad
    return radii, angles


def process_frames(
    frames: Sequence[RingFrame],
    calib: RingCalibration,
    settings: RingFrontendConfig,
    tilt_prior_rad: FloatArray,
    history: FloatArray,
    rng: np.random.Generator,
) -> tuple[RingBatch, FloatArray, dict[str, int]]:
    """Process F frames (module docstring); returns the batch, the new history and counts.

    Parameters
    ----------
    frames : ring frames in time order (any image-angle counts; shorter rows are padded).
    calib : the rig's intrinsics.
    settings : ``frontend.ring``.
    tilt_prior_rad : (2,) prior mean of the axis tilt (the mounting).
    history : (K, 5) the last frames' wall fits before these (K ≤ ``history_frames``).
    rng : source of the RANSAC triplets (seeded by the caller).
    """
    s = settings
    radii, angles = _stack(frames)
    r_c, theta = centre_correct(radii, angles, calib.center_px)
    valid = np.isfinite(r_c) & (r_c > calib.r_p)
    laser = np.isfinite(radii).any(axis=1)
    counts = {"frames": len(frames), "skipped_no_laser": int((~laser).sum()), "points_invalid": 0}
    counts["points_invalid"] = int((np.isfinite(radii) & ~valid).sum())
    n_valid = valid.sum(axis=1)
    keep = laser & (n_valid >= s.min_valid_points)
    counts["skipped_few_points"] = int((laser & ~keep).sum())
    r_c, theta, valid = r_c[keep], theta[keep], valid[keep]
    t_ns = np.array([f.t_ns for f in frames], dtype=np.int64)[keep]
    # ring order first, so the triangulation writes its (F, N, 3) arrays in their final order
    order = ring_order(theta, valid)
    r_c, theta = np.take_along_axis(r_c, order, axis=1), np.take_along_axis(theta, order, axis=1)
    points, grad, valid = triangulate_corrected(r_c, theta, calib)
    if not len(t_ns):
        empty = np.zeros(valid.shape, dtype=bool)
        counts.update(fits=0, fits_failed=0, points_valid=0, points_reflection=0, points_inward=0)
        nan = np.full(valid.shape, np.nan)
        batch = RingBatch(
            t_ns,
            points,
            grad,
            valid,
            empty,
            empty,
            empty,
            nan,
            np.zeros((0, 5)),
            np.zeros(valid.shape, np.intp),
        )
        return batch, history, counts
    n_valid = valid.sum(axis=1)
    counts["points_valid"] = int(n_valid.sum())
    safe = np.where(valid[..., None], points, 0.0)
    sigma_radial = s.sigma_rc_px * np.hypot(grad[..., 1], grad[..., 2])
    band = np.maximum(s.deviation_min_m, s.deviation_sigma * _masked_median(sigma_radial, valid))
    centre, radius, inliers = batch_circles(safe[..., 1:], valid, band, _RANSAC_HYPOTHESES, rng)
    x_bar = (safe[..., 0] * valid).sum(axis=1) / np.maximum(n_valid, 1)
    tau = np.broadcast_to(tilt_prior_rad, (len(t_ns), 2))
    p0 = np.column_stack([centre - x_bar[:, None] * np.tan(tau), tau, radius])
    sig_tau = float(np.radians(s.tilt_prior_sigma_deg))
    rough = fit_walls(p0, safe, inliers.astype(float), tilt_prior_rad, sig_tau, _ROUGH_ITERATIONS)
    e = np.where(valid, wall_residuals_batch(rough, safe), np.nan)
    med = _masked_median(e, valid)
    mad = _masked_median(np.abs(e - med[:, None]), valid)
    t = np.maximum(s.deviation_min_m, s.deviation_sigma * 1.4826 * mad)
    history_median = None
    if s.history_frames > 0 and len(history):
        history_median = _history_median(
            history[-s.history_frames :], rough, safe, valid & (e > t[:, None])
        )
    reflection, inward = reject_reflections_batch(np.nan_to_num(e), t, n_valid, history_median)
    wall = valid & ~(reflection | inward)
    final = fit_walls(rough, safe, wall.astype(float), tilt_prior_rad, sig_tau, _FINAL_ITERATIONS)
    residual = np.where(valid, wall_residuals_batch(final, safe), np.nan)
    counts.update(
        fits=len(t_ns),
        fits_failed=0,
        points_reflection=int(reflection.sum()),
        points_inward=int(inward.sum()),
    )
    new_history = np.concatenate([history, final])[-max(s.history_frames, 1) :]
    batch = RingBatch(
        t_ns,
        points,  # NaN where not valid (triangulate_corrected)
        grad,
        valid,
        wall,
        reflection,
        inward,
        residual,
        final,
        order,
    )
    return batch, new_history, counts


def _masked_median(values: FloatArray, mask: BoolArray) -> FloatArray:
    """Row medians (F,) of ``values`` (F, N) over ``mask`` (NaN for an empty row)."""
    ordered = np.sort(np.where(mask, values, np.inf), axis=1)
    n = mask.sum(axis=1)
    lo, hi = np.maximum((n - 1) // 2, 0), np.maximum(n // 2, 0)
    rows = np.arange(len(n))
    return np.where(n > 0, 0.5 * (ordered[rows, lo] + ordered[rows, hi]), np.nan)


def _history_median(
    history: FloatArray, walls: FloatArray, points: FloatArray, candidate: BoolArray
) -> FloatArray:
    """Median residual (F, N) of the ``candidate`` points against each frame's K previous walls.

    Frame f's previous walls are the K before it in ``history`` (K, 5)
    followed by ``walls`` (F, 5); elsewhere the result is +inf.
    """
    K = len(history)
    chain = np.concatenate([history, walls])
    f, n = np.nonzero(candidate)
    out = np.full(candidate.shape, np.inf)
    if len(f):
        fits = chain[f[:, None] + np.arange(K)[None, :]]  # (M, K, 5): frame f's K predecessors
        e = wall_residuals_batch(fits, points[f, n][:, None, None, :])[..., 0]
        out[f, n] = np.median(e, axis=1)
    return out
