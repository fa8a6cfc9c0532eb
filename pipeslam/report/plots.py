"""The report's figures, drawn from a run's files and returned as base64 PNG.

Each ``plot_*`` takes :class:`~pipeslam.report.runfiles.RunFiles` and returns
the PNG (base64 text) ready for an ``<img src="data:image/png;base64,…">``.
Chainage is in metres along the estimated axis, clock in degrees (0 = top,
clockwise looking along travel), deviation positive into the pipe.
"""

from __future__ import annotations

import base64
import io
from typing import cast

import numpy as np
from matplotlib import rcParams
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Ellipse
from matplotlib.projections.polar import PolarAxes
from matplotlib.ticker import MaxNLocator
from scipy.spatial import cKDTree

from pipeslam.report.runfiles import RunFiles

__all__ = [
    "plot_plan_side",
    "plot_precision",
    "plot_profile",
    "plot_sections",
    "plot_wall",
    "pose_sigmas",
]

_KIND_COLOURS = {
    "dent": "tab:orange",
    "obstacle": "tab:red",
    "deposit": "tab:brown",
    "joint_gap": "tab:blue",
    "junction": "tab:purple",
    "bend": "tab:green",
    "end": "black",
}


def _disc_area(s_pt2: float) -> float:
    """Area (pt²) of an unstroked disc covering what a default scatter dot of area ``s_pt2`` covers.

    A default scatter dot of area ``s`` is a disc of diameter √s stroked with a
    face-coloured edge ``patch.linewidth`` wide (half of it outside), so it
    covers a disc of diameter √s + linewidth; filling that disc without the
    stroke draws the same picture (0.3 of 255 mean pixel difference on a lab
    map's 30 000 dots) in half Agg's time.
    """
    return float((np.sqrt(s_pt2) + rcParams["patch.linewidth"]) ** 2)


def _png(fig: Figure) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90, bbox_inches="tight")
    return base64.b64encode(buf.getvalue()).decode("ascii")


def _axis_frames(run: RunFiles, positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Chainage (K,) of positions and the (K, 3, 3) rows [tangent, left, up] of their nearest stations."""
    c = run.centerline
    pts = np.column_stack([c["x"], c["y"], c["z"]])
    t = np.column_stack([c["tx"], c["ty"], c["tz"]])
    up = np.column_stack([c["ux"], c["uy"], c["uz"]])
    _, k = cKDTree(pts).query(positions)
    s = c["chainage_m"][k] + np.einsum("ij,ij->i", positions - pts[k], t[k])
    return s, np.stack([t[k], np.cross(up[k], t[k]), up[k]], axis=1)


def pose_sigmas(run: RunFiles) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per pose: chainage (N,), 1σ (N, 3) of axial/lateral/vertical position (m, axis frame),
    and 1σ (N, 3) of roll/pitch/yaw (rad, base-frame rotation perturbation)."""
    T, cov = run.keyframes["T_map_base"], run.keyframes["covariance"]
    s, A = _axis_frames(run, T[:, :3, 3])
    R = T[:, :3, :3]
    cov_t_map = R @ cov[:, 3:, 3:] @ np.swapaxes(R, 1, 2)
    cov_axis = A @ cov_t_map @ np.swapaxes(A, 1, 2)
    trans = np.sqrt(np.clip(np.diagonal(cov_axis, axis1=1, axis2=2), 0, None))
    rot = np.sqrt(np.clip(np.diagonal(cov[:, :3, :3], axis1=1, axis2=2), 0, None))
    return s, trans, rot


def _ellipses(ax: Axes, centres: np.ndarray, covs: np.ndarray, scale: float) -> None:
    for c, P in zip(centres, covs, strict=True):
        if not np.all(np.isfinite(P)):
            continue
        w, v = np.linalg.eigh(P)
        angle = np.degrees(np.arctan2(v[1, 1], v[0, 1]))
        size = 2 * 2 * scale * np.sqrt(np.clip(w, 0, None))
        ax.add_patch(Ellipse(c, size[1], size[0], angle=angle, fill=False, color="crimson", lw=0.8))


def plot_plan_side(run: RunFiles, colormap: str, range_m: float) -> str:
    """The pipe from above (x, y) and from the side (chainage, z) with trajectory and 2σ pose ellipses."""
    xyz, dev = run.wall["sample_xyz"].astype(float), run.wall["sample_deviation_m"].astype(float)
    T, cov = run.keyframes["T_map_base"], run.keyframes["covariance"]
    pos = T[:, :3, 3]
    cmap = "viridis" if colormap == "thesis" else colormap
    s_pts, _ = _axis_frames(run, xyz)
    s_pose, _ = _axis_frames(run, pos)
    cov_map = T[:, :3, :3] @ cov[:, 3:, 3:] @ np.swapaxes(T[:, :3, :3], 1, 2)
    radius = (
        float(np.nanmedian(run.centerline["radius_m"]))
        if np.any(np.isfinite(run.centerline["radius_m"]))
        else 0.1
    )
    sig_max = (
        float(np.sqrt(np.nanmax(np.diagonal(cov_map, axis1=1, axis2=2))))
        if np.any(np.isfinite(cov_map))
        else 0.0
    )
    scale = max(1.0, round(0.25 * radius / (2 * sig_max))) if sig_max > 0 else 1.0
    every = max(1, len(pos) // 40)
    fig = Figure(figsize=(11, 7.5))
    a1, a2 = fig.subplots(2, 1, gridspec_kw={"hspace": 0.35})  # the side view's title clears x [m]
    for ax, (u, v), label in (
        (a1, (xyz[:, 0], xyz[:, 1]), ("x [m]", "y [m]")),
        (a2, (s_pts, xyz[:, 2]), ("chainage [m]", "z [m]")),
    ):
        sc = ax.scatter(
            u,
            v,
            c=dev * 1000,
            s=_disc_area(0.5),
            linewidths=0,
            cmap=cmap,
            vmin=-range_m * 1000,
            vmax=range_m * 1000,
        )
        ax.set_xlabel(label[0])
        ax.set_ylabel(label[1])
        ax.set_aspect("equal", adjustable="datalim")
    a1.plot(pos[:, 0], pos[:, 1], "k-", lw=1, label="trajectory")
    a2.plot(s_pose, pos[:, 2], "k-", lw=1, label="trajectory")
    _ellipses(a1, pos[::every, :2], cov_map[::every, :2, :2], scale)
    side = cov_map[::every][:, [0, 2]][:, :, [0, 2]]
    _ellipses(a2, np.column_stack([s_pose[::every], pos[::every, 2]]), side, scale)
    a1.set_title(f"From above (map x, y); pose 2σ ellipses ×{scale:g}")
    a2.set_title("From the side (chainage, height)")
    a1.legend(loc="upper right")
    fig.colorbar(sc, ax=[a1, a2], label="deviation [mm] (+ into the pipe)", shrink=0.8)
    return _png(fig)


def plot_profile(run: RunFiles) -> str:
    """Diameter with its 2σ band and the segments' diameters ± 2σ; ovality; capacity loss; bends shaded."""
    p = run.profile
    s, d, sd = p["chainage_m"], p["diameter_m"] * 1000, p["diameter_sigma_m"] * 1000
    fig = Figure(figsize=(11, 8))
    a1, a2, a3 = fig.subplots(3, 1, sharex=True, height_ratios=[2, 1, 1])
    a1.fill_between(s, d - 2 * sd, d + 2 * sd, color="tab:blue", alpha=0.3, label="±2σ (slice)")
    a1.plot(s, d, color="tab:blue", lw=1, label="mean diameter")
    a1.plot(s, p["min_diameter_m"] * 1000, color="0.5", lw=0.6, label="min / max diameter")
    a1.plot(s, p["max_diameter_m"] * 1000, color="0.5", lw=0.6)
    for seg in run.report["segments"]:
        if seg["diameter_m"] is not None and seg["sigma_m"] is not None:
            y, e = seg["diameter_m"] * 1000, 2 * seg["sigma_m"] * 1000
            a1.plot([seg["start_m"], seg["end_m"]], [y, y], color="k", lw=1.5)
            a1.fill_between([seg["start_m"], seg["end_m"]], y - e, y + e, color="k", alpha=0.15)
    a1.set_ylabel("diameter [mm]")
    a1.legend(loc="best", fontsize=8)
    a1.set_title("Diameter along the pipe (black: segments ± 2σ)")
    a2.plot(s, p["ovality"] * 100, color="tab:green", lw=1)
    a2.set_ylabel("ovality [%]")
    a3.plot(s, p["capacity_loss"] * 100, color="tab:red", lw=1)
    a3.set_ylabel("capacity loss [%]")
    a3.set_xlabel("chainage [m]")
    bends = [a for a in run.report.get("anomalies", []) if a.get("kind") == "bend"]
    for i, b in enumerate(bends):  # the profile is masked there: the wall is no straight cylinder
        for ax in (a1, a2, a3):
            ax.axvspan(
                b["start_m"],
                b["end_m"],
                color="tab:orange",
                alpha=0.15,
                lw=0,
                label="in bend (not profiled)" if ax is a1 and i == 0 else None,
            )
    if bends:
        a1.legend(loc="best", fontsize=8)
    return _png(fig)


def plot_wall(run: RunFiles, range_m: float) -> str:
    """The unrolled wall (chainage × clock) coloured by deviation, anomalies marked."""
    w = run.wall
    g = w["grid_deviation_m"].astype(float) * 1000
    s0, step, cstep = (
        float(w["grid_s0_m"]),
        float(w["grid_step_m"]),
        float(w["grid_clock_step_deg"]),
    )
    fig = Figure(figsize=(11, 3.8))
    ax = fig.subplots()
    extent = (s0, s0 + g.shape[0] * step, 360.0, 0.0)
    im = ax.imshow(
        g.T,
        aspect="auto",
        extent=extent,
        cmap="RdBu_r",
        vmin=-range_m * 1000,
        vmax=range_m * 1000,
        interpolation="nearest",
    )
    for a in run.report["anomalies"]:
        if a["kind"] in ("bend", "end"):
            ax.axvline(a["chainage_m"], color=_KIND_COLOURS[a["kind"]], lw=0.8, ls="--")
        else:
            ax.plot(
                a["chainage_m"],
                a["clock_deg"],
                "o",
                mfc="none",
                color=_KIND_COLOURS.get(a["kind"], "k"),
                ms=9,
            )
        ax.annotate(
            a["kind"],
            (a["chainage_m"], a["clock_deg"]),
            fontsize=7,
            xytext=(4, 4),
            textcoords="offset points",
        )
    ax.set_yticks([0, 90, 180, 270, 360], ["12", "3", "6", "9", "12"])
    ax.set_ylabel("clock (o'clock)")
    ax.set_xlabel("chainage [m]")
    ax.set_title(f"Unrolled wall, cells {step * 100:g} cm × {cstep:g}°, grey = no data")
    ax.set_facecolor("0.8")
    fig.colorbar(im, ax=ax, label="deviation [mm] (+ into the pipe)")
    return _png(fig)


def plot_sections(run: RunFiles) -> str | None:
    """Cross-sections at the anomalies: points ρ(θ) and the clean-wall reference (None if none)."""
    w = run.wall
    anomaly_ids = w["section_anomaly"]
    if len(anomaly_ids) == 0:
        return None
    n = len(anomaly_ids)
    cols = min(4, n)
    rows = int(np.ceil(n / cols))
    fig = Figure(figsize=(3.0 * cols, 3.2 * rows))
    theta = np.radians(np.arange(0.0, 360.0, 1.0))
    for k, ai in enumerate(anomaly_ids):
        a = run.report["anomalies"][int(ai)]
        ax = cast(PolarAxes, fig.add_subplot(rows, cols, k + 1, projection="polar"))
        ax.set_theta_zero_location("N")
        ax.set_theta_direction(-1)
        sel = w["section_index"] == k
        ax.scatter(
            np.radians(w["section_clock_deg"][sel]),
            w["section_rho_m"][sel] * 1000,
            s=_disc_area(0.8),
            linewidths=0,
            color="tab:blue",
        )
        ref = w["section_reference_m"][k] * 1000
        ax.plot(theta, ref, color="k", lw=0.8)
        span = max(3.0 * abs(a["depth_m"] or 0.0) * 1000, 0.05 * float(np.median(ref)), 5.0)
        ax.set_rlim(max(float(ref.min()) - span, 0.0), float(ref.max()) + span)
        ax.set_title(f"{a['kind']} @ {a['chainage_m']:.2f} m, {a['clock_deg']:.0f}°", fontsize=8)
        ax.tick_params(labelsize=6)
        ax.yaxis.set_major_locator(MaxNLocator(3))  # radius labels: more crowd the zoomed ring
    fig.subplots_adjust(wspace=0.55, hspace=0.5)  # neighbours' 90° and 270° labels stay apart
    fig.suptitle(
        "Cross-sections at the anomalies (radius in mm, zoomed on the wall; black: clean wall)",
        fontsize=10,
        y=1.0 + 0.12 / rows,
    )
    return _png(fig)


def plot_precision(run: RunFiles) -> str:
    """Each pose's 1σ along the chainage: position (axial, lateral, vertical) and attitude (roll, pitch, yaw)."""
    s, trans, rot = pose_sigmas(run)
    fig = Figure(figsize=(11, 6))
    a1, a2 = fig.subplots(2, 1, sharex=True)
    if not np.any(np.isfinite(trans)):
        for ax in (a1, a2):
            ax.text(
                0.5,
                0.5,
                "the method gave no pose covariance",
                ha="center",
                va="center",
                transform=ax.transAxes,
            )
    for i, name in enumerate(("axial", "lateral", "vertical")):
        a1.plot(s, trans[:, i] * 1000, label=name)
    for i, name in enumerate(("roll", "pitch", "yaw")):
        a2.plot(s, np.degrees(rot[:, i]), label=name)
    a1.set_ylabel("position 1σ [mm]")
    a2.set_ylabel("attitude 1σ [deg]")
    a2.set_xlabel("chainage [m]")
    for ax in (a1, a2):
        ax.legend(loc="upper left", fontsize=8)
        ax.grid(alpha=0.3)
    a1.set_title("Pose precision along the pipe (marginal 1σ)")
    return _png(fig)
