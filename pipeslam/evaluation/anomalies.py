"""Matching reported anomalies to true ones: one-to-one, by kind and chainage.

A reported anomaly can match a true one only when their kinds are equal
(a dent matches only a dent, an obstacle only an obstacle, a deposit only a
deposit, and so on) and their chainages differ by at most ``tol``.  Among the
admissible pairs, the Hungarian assignment
(:func:`scipy.optimize.linear_sum_assignment`) finds the largest set of
one-to-one matches with the least total ``|Δchainage|``.

True anomalies of kind ``end`` (where the pipe ends) are reported apart and
kept out of recall, unless the run reports ends itself.

How much of a chainage error is the trajectory's: :func:`trajectory_chainage_shift`
gives, per time-paired pose, the chainage of the estimated base position minus
that of the true one, both measured along the *true* centreline (the map frames
coincide); :func:`attribute_to_trajectory` interpolates that shift at each
matched anomaly's true chainage and leaves the residual, the analysis's own error.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import linear_sum_assignment
from scipy.spatial import cKDTree

from pipeslam.errors import InputError
from pipeslam.evaluation.association import associate
from pipeslam.types import Trajectory

__all__ = [
    "attribute_to_trajectory",
    "circular_difference_deg",
    "match_anomalies",
    "tolerance_check",
    "trajectory_chainage_shift",
]

END_KIND = "end"


def circular_difference_deg(a_deg: Any, b_deg: Any) -> Any:
    """Signed smallest angle ``a − b`` wrapped into [−180, 180) degrees (350 − 10 → −20)."""
    return (np.asarray(a_deg, dtype=float) - np.asarray(b_deg, dtype=float) + 180.0) % 360.0 - 180.0


def _value(item: Mapping[str, Any], key: str) -> float:
    """``item[key]`` as float, NaN when missing or null."""
    value = item.get(key)
    return float(value) if value is not None else float("nan")


def _finite_or_none(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None


def _rms(values: list[float | None]) -> float | None:
    v = np.array([x for x in values if x is not None], dtype=float)
    return float(np.sqrt(np.mean(v**2))) if v.size else None


def _rates(matched: int, reported: int, true: int) -> dict[str, float]:
    """Precision, recall, F1; an empty denominator counts as perfect (nothing false, nothing missed)."""
    precision = matched / reported if reported else 1.0
    recall = matched / true if true else 1.0
    f1 = 2 * precision * recall / (precision + recall) if precision + recall > 0 else 0.0
    return {"precision": precision, "recall": recall, "f1": f1}


def match_anomalies(
    reported: Sequence[Mapping[str, Any]], truth: Sequence[Mapping[str, Any]], tol: float = 0.10
) -> dict[str, Any]:
    """Match reported anomalies to true ones and score them.

    Parameters
    ----------
    reported
        report.json ``anomalies``: each with ``kind``, ``chainage_m`` and
        optionally ``clock_deg``, ``depth_m``, ``length_m``.
    truth
        truth.json ``anomalies``, same keys (kind may also be ``end``).
    tol
        Largest accepted chainage difference of a match, metres.

    Returns
    -------
    dict
        ``precision``, ``recall``, ``f1``, counts ``true``/``reported``/``matched``,
        ``matches`` (per pair: kind, both chainages, ``chainage_error_m`` =
        reported − true, ``clock_error_deg`` (circular, signed), ``depth_error_m``,
        ``length_error_m``, ``true_depth_m``; null where either side lacks the value),
        ``missed`` and ``false`` (the unmatched true and reported anomalies),
        ``per_kind`` counts, and ``ends`` (true ends kept out of recall, or
        ``null`` when the run reports ends and they were matched like the rest).
    """
    run_reports_ends = any(a.get("kind") == END_KIND for a in reported)
    ends = [dict(a) for a in truth if a.get("kind") == END_KIND]
    scored = list(truth) if run_reports_ends else [a for a in truth if a.get("kind") != END_KIND]
    kind_r = np.array([str(a.get("kind")) for a in reported], dtype=object)
    kind_t = np.array([str(a.get("kind")) for a in scored], dtype=object)
    s_r = np.array([_value(a, "chainage_m") for a in reported], dtype=float)
    s_t = np.array([_value(a, "chainage_m") for a in scored], dtype=float)
    gap = np.abs(s_r[:, None] - s_t[None, :])
    admissible = (kind_r[:, None] == kind_t[None, :]) & (gap <= tol)
    rows = cols = np.zeros(0, dtype=int)
    if admissible.any():
        # an inadmissible pair costs more than all admissible pairs together
        cost = np.where(admissible, gap, tol * (len(reported) + len(scored) + 1) + 1.0)
        rows, cols = linear_sum_assignment(cost)
        keep = admissible[rows, cols]
        rows, cols = rows[keep], cols[keep]
    matches = [_pair(reported[i], scored[j]) for i, j in zip(rows, cols, strict=True)]
    matched_r, matched_t = set(rows.tolist()), set(cols.tolist())
    per_kind = {
        kind: {
            "true": int(np.sum(kind_t == kind)),
            "reported": int(np.sum(kind_r == kind)),
            "matched": int(sum(1 for m in matches if m["kind"] == kind)),
        }
        for kind in sorted(set(kind_t.tolist()) | set(kind_r.tolist()))
    }
    return {
        **_rates(len(matches), len(reported), len(scored)),
        "tolerance_m": tol,
        "true": len(scored),
        "reported": len(reported),
        "matched": len(matches),
        "chainage_rmse_m": _rms([m["chainage_error_m"] for m in matches]),
        "clock_rmse_deg": _rms([m["clock_error_deg"] for m in matches]),
        "depth_rmse_m": _rms([m["depth_error_m"] for m in matches]),
        "matches": matches,
        "missed": [dict(scored[j]) for j in range(len(scored)) if j not in matched_t],
        "false": [dict(reported[i]) for i in range(len(reported)) if i not in matched_r],
        "per_kind": per_kind,
        "ends": None if run_reports_ends else {"count": len(ends), "items": ends},
    }


def _pair(rep: Mapping[str, Any], tru: Mapping[str, Any]) -> dict[str, Any]:
    """Errors of one matched pair (reported − true)."""
    clock = circular_difference_deg(_value(rep, "clock_deg"), _value(tru, "clock_deg"))
    return {
        "kind": str(tru.get("kind")),
        "true_chainage_m": _value(tru, "chainage_m"),
        "reported_chainage_m": _value(rep, "chainage_m"),
        "true_depth_m": _finite_or_none(_value(tru, "depth_m")),
        "chainage_error_m": _value(rep, "chainage_m") - _value(tru, "chainage_m"),
        "clock_error_deg": _finite_or_none(float(clock)),
        "depth_error_m": _finite_or_none(_value(rep, "depth_m") - _value(tru, "depth_m")),
        "length_error_m": _finite_or_none(_value(rep, "length_m") - _value(tru, "length_m")),
    }


def _chainage_on(
    line_xyz: NDArray[np.float64], line_s: NDArray[np.float64], p: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Chainage (K,) of points (K, 3) on a polyline: nearest vertex plus the offset along its segment direction."""
    j = cKDTree(line_xyz).query(p)[1]
    a, b = np.clip(j - 1, 0, len(line_xyz) - 1), np.clip(j + 1, 0, len(line_xyz) - 1)
    t = line_xyz[b] - line_xyz[a]
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    return line_s[j] + np.einsum("ij,ij->i", p - line_xyz[j], t)


def trajectory_chainage_shift(
    est: Trajectory,
    truth: Trajectory,
    centerline_xyz: ArrayLike,
    centerline_chainage_m: ArrayLike,
    max_dt_s: float = 0.01,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Along-track error of the estimated trajectory as a chainage shift.

    Parameters
    ----------
    est, truth
        ``T_map_base`` poses (same map frame), paired by time (:func:`associate`).
    centerline_xyz, centerline_chainage_m
        The true pipe axis in the map frame (M, 3) and its chainage (M,), as
        truth.json's ``centerline`` gives them.
    max_dt_s
        Largest stamp difference of a pair, s.

    Returns
    -------
    s_true, shift
        (K,) the true base's chainage at each pair, sorted, and
        ``s(est position) − s(true position)`` (m) there.

    Raises
    ------
    InputError
        When the centreline is not (M ≥ 2, 3) with M chainages, or no poses pair.
    """
    xyz = np.asarray(centerline_xyz, dtype=float)
    s_line = np.asarray(centerline_chainage_m, dtype=float)
    if xyz.ndim != 2 or xyz.shape[1] != 3 or len(xyz) < 2 or s_line.shape != (len(xyz),):
        raise InputError(
            f"centerline: expected xyz (M>=2, 3) and chainage_m (M,), got {xyz.shape} and {s_line.shape}"
        )
    pairs = associate(est, truth, max_dt_s=max_dt_s)
    p_est = est.T_map_base[pairs.idx_est, :3, 3]
    p_true = truth.T_map_base[pairs.idx_truth, :3, 3]
    s_true = _chainage_on(xyz, s_line, p_true)
    shift = _chainage_on(xyz, s_line, p_est) - s_true
    order = np.argsort(s_true)
    return s_true[order], shift[order]


def attribute_to_trajectory(
    matches: Sequence[Mapping[str, Any]], s_true: ArrayLike, shift: ArrayLike
) -> list[dict[str, Any]]:
    """Each match of :func:`match_anomalies` with ``trajectory_shift_m`` (the shift at its true
    chainage, linear between poses, held beyond them) and ``residual_chainage_error_m`` =
    ``chainage_error_m − trajectory_shift_m`` (what the analysis itself got wrong)."""
    s = np.asarray(s_true, dtype=float)
    d = np.asarray(shift, dtype=float)
    out = []
    for m in matches:
        at = float(np.interp(_value(m, "true_chainage_m"), s, d))
        out.append(
            {
                **m,
                "trajectory_shift_m": at,
                "residual_chainage_error_m": _value(m, "chainage_error_m") - at,
            }
        )
    return out


#: kinds the issue asks to be placed (chainage, clock, depth); the rest need only be found
PLACED_KINDS = ("dent", "obstacle", "deposit")
FOUND_KINDS = ("joint_gap", "bend", "junction")


def tolerance_check(
    scored: Mapping[str, Any],
    chainage_tol_m: float = 0.05,
    clock_tol_deg: float = 20.0,
    depth_tol_m: float = 0.002,
    min_depth_m: float = 0.005,
) -> dict[str, Any]:
    """Pass/fail of a :func:`match_anomalies` result at the inspection tolerances.

    Every true dent, obstacle and deposit with ``depth_m ≥ min_depth_m`` must be
    matched with ``|Δs| ≤ chainage_tol_m``, ``|Δclock| ≤ clock_tol_deg`` (circular)
    and ``|Δdepth| ≤ depth_tol_m`` (a missing value fails); every true joint gap,
    bend and junction must be matched (at the matching tolerance of ``scored``);
    nothing may be reported that matches no true anomaly.

    Returns
    -------
    dict
        The four tolerances, ``placed`` / ``found`` (``required``, ``passed``),
        ``false`` (count), ``failures`` (per failing true anomaly: ``kind``,
        ``true_chainage_m``, ``reason``) and ``passed`` (bool).
    """
    failures: list[dict[str, Any]] = []
    placed = found = placed_ok = found_ok = 0
    matched = [(m, True) for m in scored["matches"]] + [(m, False) for m in scored["missed"]]
    for m, hit in matched:
        kind = str(m.get("kind"))
        s_true = _value(m, "true_chainage_m" if hit else "chainage_m")
        if kind in FOUND_KINDS:
            found += 1
            found_ok += hit
            if not hit:
                failures.append({"kind": kind, "true_chainage_m": s_true, "reason": "not found"})
            continue
        depth_true = _value(m, "true_depth_m" if hit else "depth_m")
        if kind not in PLACED_KINDS or not depth_true >= min_depth_m:
            continue
        placed += 1
        reasons = _placement_failures(m, hit, chainage_tol_m, clock_tol_deg, depth_tol_m)
        placed_ok += not reasons
        if reasons:
            failures.append({"kind": kind, "true_chainage_m": s_true, "reason": "; ".join(reasons)})
    n_false = len(scored["false"])
    return {
        "chainage_tol_m": chainage_tol_m,
        "clock_tol_deg": clock_tol_deg,
        "depth_tol_m": depth_tol_m,
        "min_depth_m": min_depth_m,
        "placed": {"required": placed, "passed": placed_ok},
        "found": {"required": found, "passed": found_ok},
        "false": n_false,
        "failures": failures,
        "passed": not failures and n_false == 0,
    }


def _placement_failures(
    m: Mapping[str, Any], hit: bool, chainage_tol_m: float, clock_tol_deg: float, depth_tol_m: float
) -> list[str]:
    """Why a true wall defect fails the placement tolerances (empty when it passes)."""
    if not hit:
        return ["not found"]
    checks = (
        ("chainage", _value(m, "chainage_error_m"), chainage_tol_m, "m"),
        ("clock", _value(m, "clock_error_deg"), clock_tol_deg, "deg"),
        ("depth", _value(m, "depth_error_m"), depth_tol_m, "m"),
    )
    return [
        f"{name} error {err:+.4g} {unit} beyond {tol:g}" if np.isfinite(err) else f"no {name}"
        for name, err, tol, unit in checks
        if not abs(err) <= tol
    ]
