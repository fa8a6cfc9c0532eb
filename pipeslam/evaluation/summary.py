"""The few numbers of an evaluation a person reads first, as (metric, value) rows."""

from __future__ import annotations

from typing import Any

__all__ = ["summary_rows"]


def _mm(value: float | None, digits: int = 1) -> str:
    return "n/a" if value is None else f"{value * 1e3:.{digits}f} mm"


def _pair_mm(a: float | None, b: float | None, digits: int = 1) -> str:
    return f"{_mm(a, digits)} / {_mm(b, digits)}"


def _trajectory_rows(traj: dict[str, Any]) -> list[tuple[str, str]]:
    rows = [("poses matched", f"{traj['matched_poses']} of {traj['estimated_poses']}")]
    for variant in ("unaligned", "aligned"):
        ape = traj[f"ape_{variant}"]
        rows.append((f"APE {variant} rmse / max", _pair_mm(ape["rmse_m"], ape["max_m"])))
        rows.append(
            (
                "  along / cross track rmse",
                _pair_mm(ape["along_track_rmse_m"], ape["cross_track_rmse_m"]),
            )
        )
    rpe = traj["rpe"]
    delta = "n/a" if rpe["delta"] is None else f"{rpe['delta']} {rpe['delta_unit']}"
    rows.append((f"RPE rmse per {delta}", _mm(rpe["rmse_m"])))
    return rows


def _diameter_rows(dia: dict[str, Any] | None) -> list[tuple[str, str]]:
    if dia is None:
        return [("diameter error", "n/a (not in report.json)")]
    covered = {True: "yes", False: "no", None: "n/a"}[dia["covered"]]
    return [
        ("diameter error (2σ)", f"{_mm(dia['error_m'], 2)} ({_mm(dia['precision_2sigma_m'], 2)})"),
        ("truth within ±2σ", covered),
        ("piece diameter rmse", _mm(dia["pieces_rmse_m"], 2)),
    ]


def _anomaly_rows(anom: dict[str, Any] | None) -> list[tuple[str, str]]:
    if anom is None:
        return [("anomalies", "n/a (not in report.json)")]
    return [
        (
            "anomalies P / R / F1",
            f"{anom['precision']:.2f} / {anom['recall']:.2f} / {anom['f1']:.2f}"
            f"  ({anom['matched']} of {anom['true']} true, {anom['reported']} reported)",
        ),
        ("anomaly chainage rmse", _mm(anom["chainage_rmse_m"])),
    ]


def _ovality_rows(ov: dict[str, Any] | None) -> list[tuple[str, str]]:
    if ov is None or ov["passed"] is None:
        return []
    worst = "n/a" if ov["oval_max_error_pp"] is None else f"{ov['oval_max_error_pp']:.2f} pp"
    verdict = "within" if ov["passed"] else "beyond"
    return [("oval pieces' ovality error", f"{worst} ({verdict} {ov['tolerance_pp']:.1f} pp)")]


def _profile_rows(prof: dict[str, Any] | None) -> list[tuple[str, str]]:
    if prof is None or not prof["slices"]:
        return []
    return [
        (
            "profile slices within ±2σ",
            f"{100 * prof['within_2sigma']:.0f}% of {prof['slices']} (rms z {prof['rms_z']:.2f})",
        )
    ]


def _nees_rows(cons: dict[str, Any] | None) -> list[tuple[str, str]]:
    if cons is None:
        return [("NEES", "n/a (no covariance.npz)")]
    return [
        (
            f"NEES {variant} mean (÷6)",
            f"{cons[variant]['mean_nees']:.2f} ({cons[variant]['ratio_to_dof']:.2f}), "
            f"{100 * cons[variant]['fraction_within_95']:.0f}% within χ²₆ 95%",
        )
        for variant in ("unaligned", "aligned")
    ]


def summary_rows(result: dict[str, Any]) -> list[tuple[str, str]]:
    """Rows ``(metric, value)`` of :func:`~pipeslam.evaluation.evaluate_run`'s result, units included."""
    return [
        *_trajectory_rows(result["trajectory"]),
        *_diameter_rows(result["diameter"]),
        *_ovality_rows(result.get("ovality")),
        *_profile_rows(result.get("profile")),
        *_anomaly_rows(result["anomalies"]),
        *_nees_rows(result["consistency"]),
    ]
