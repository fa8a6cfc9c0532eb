"""The few numbers of an evaluation a person reads first, as (metric, value) rows."""

from __future__ import annotations

from typing import Any

__all__ = ["summary_rows"]


def _fmt(value: Any, unit: str = "", scale: float = 1.0, digits: int = 3) -> str:
    if value is None:
        return "n/a"
    if isinstance(value, bool):
        return "yes" if value else "no"
    return f"{value * scale:.{digits}f}{unit}"


def summary_rows(result: dict[str, Any]) -> list[tuple[str, str]]:
    """Rows ``(metric, value)`` of :func:`~pipeslam.evaluation.evaluate_run`'s result, units included."""
    traj = result["trajectory"]
    ape_u, ape_a, rpe = traj["ape_unaligned"], traj["ape_aligned"], traj["rpe"]
    dia, anom, cons = result["diameter"], result["anomalies"], result["consistency"]
    delta = f"{rpe['delta']} {rpe['delta_unit']}" if rpe["delta"] is not None else "n/a"
    rows = [
        ("poses matched", f"{traj['matched_poses']} of {traj['estimated_poses']}"),
        (
            "APE unaligned rmse / max",
            f"{_fmt(ape_u['rmse_m'], ' mm', 1e3, 1)} / {_fmt(ape_u['max_m'], ' mm', 1e3, 1)}",
        ),
        (
            "  along / cross track rmse",
            f"{_fmt(ape_u['along_track_rmse_m'], ' mm', 1e3, 1)} / {_fmt(ape_u['cross_track_rmse_m'], ' mm', 1e3, 1)}",
        ),
        (
            "APE aligned rmse / max",
            f"{_fmt(ape_a['rmse_m'], ' mm', 1e3, 1)} / {_fmt(ape_a['max_m'], ' mm', 1e3, 1)}",
        ),
        (
            "  along / cross track rmse",
            f"{_fmt(ape_a['along_track_rmse_m'], ' mm', 1e3, 1)} / {_fmt(ape_a['cross_track_rmse_m'], ' mm', 1e3, 1)}",
        ),
        (f"RPE rmse per {delta}", _fmt(rpe["rmse_m"], " mm", 1e3, 1)),
        (
            "diameter error (2σ)",
            f"{_fmt(dia['error_m'], ' mm', 1e3, 2)} ({_fmt(dia['precision_2sigma_m'], ' mm', 1e3, 2)})",
        ),
        ("truth within ±2σ", _fmt(dia["covered"])),
        ("piece diameter rmse", _fmt(dia["pieces_rmse_m"], " mm", 1e3, 2)),
        (
            "anomalies P / R / F1",
            f"{anom['precision']:.2f} / {anom['recall']:.2f} / {anom['f1']:.2f}"
            f"  ({anom['matched']} of {anom['true']} true, {anom['reported']} reported)",
        ),
        ("anomaly chainage rmse", _fmt(anom["chainage_rmse_m"], " mm", 1e3, 1)),
    ]
    if cons is None:
        rows.append(("NEES", "n/a (no covariance.npz)"))
    else:
        for variant in ("unaligned", "aligned"):
            c = cons[variant]
            rows.append(
                (
                    f"NEES {variant} mean (÷6)",
                    f"{c['mean_nees']:.2f} ({c['ratio_to_dof']:.2f}), "
                    f"{100 * c['fraction_within_95']:.0f}% within χ²₆ 95%",
                )
            )
    return rows
