"""Matching reported anomalies to true ones: one-to-one, by kind and chainage.

A reported anomaly can match a true one only when their kinds are equal
(a dent matches only a dent, an obstacle only an obstacle, a deposit only a
deposit, and so on) and their chainages differ by at most ``tol``.  Among the
admissible pairs, the Hungarian assignment
(:func:`scipy.optimize.linear_sum_assignment`) finds the largest set of
one-to-one matches with the least total ``|Δchainage|``.

True anomalies of kind ``end`` (where the pipe ends) are reported apart and
kept out of recall, unless the run reports ends itself.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from scipy.optimize import linear_sum_assignment

__all__ = ["circular_difference_deg", "match_anomalies"]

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
        ``length_error_m``; null where either side lacks the value),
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
        "chainage_error_m": _value(rep, "chainage_m") - _value(tru, "chainage_m"),
        "clock_error_deg": _finite_or_none(float(clock)),
        "depth_error_m": _finite_or_none(_value(rep, "depth_m") - _value(tru, "depth_m")),
        "length_error_m": _finite_or_none(_value(rep, "length_m") - _value(tru, "length_m")),
    }
