"""Diameter errors: the mission's diameter and each true straight piece's.

The mission diameter ``d̂ ± 2σ̂`` of report.json is compared with truth.json's
``diameter_m`` (both the length-weighted diameter of the straight pieces).
Each true straight piece ``[s0, s1]`` is compared with the report segments
overlapping it: their overlap-weighted diameter ``d̂ = Σ wₖ dₖ / Σ wₖ``
(``wₖ`` the overlap length) with ``σ̂ = sqrt(Σ wₖ² σₖ²) / Σ wₖ`` (segments
taken as independent).  A value "covers" the truth when
``|d̂ − d| ≤ 2σ̂``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

__all__ = ["diameter_errors", "piece_diameter_errors"]


def _covers(error: float, precision_2sigma: float | None) -> bool | None:
    return None if precision_2sigma is None else bool(abs(error) <= precision_2sigma)


def piece_diameter_errors(
    segments: Sequence[Mapping[str, Any]], pieces: Sequence[Mapping[str, Any]]
) -> list[dict[str, Any]]:
    """One row per true straight piece: the overlapping segments' diameter, its error and 2σ.

    ``segments`` are report.json segments (``start_m``, ``end_m``,
    ``diameter_m``, ``sigma_m``), ``pieces`` truth.json pieces (``kind``,
    ``start_m``, ``end_m``, ``diameter_m``); chainages in metres.  A piece no
    segment overlaps gets nulls and ``segments: []``.
    """
    straight = [p for p in pieces if p.get("kind") == "straight"]
    segments = [s for s in segments if s.get("diameter_m") is not None]  # unmeasured segments
    if not straight:
        return []
    s0 = np.array([float(s["start_m"]) for s in segments], dtype=float)
    s1 = np.array([float(s["end_m"]) for s in segments], dtype=float)
    d = np.array([float(s["diameter_m"]) for s in segments], dtype=float)
    sig = np.array([float(s.get("sigma_m") or 0.0) for s in segments], dtype=float)
    p0 = np.array([float(p["start_m"]) for p in straight], dtype=float)
    p1 = np.array([float(p["end_m"]) for p in straight], dtype=float)
    # overlap (pieces × segments), metres
    w = np.clip(
        np.minimum(p1[:, None], s1[None, :]) - np.maximum(p0[:, None], s0[None, :]), 0.0, None
    )
    total = w.sum(axis=1)
    rows = []
    for k, piece in enumerate(straight):
        truth_d = float(piece["diameter_m"])
        row: dict[str, Any] = {
            "index": piece.get("index", k),
            "start_m": float(p0[k]),
            "end_m": float(p1[k]),
            "true_diameter_m": truth_d,
            "segments": np.flatnonzero(w[k] > 0).tolist(),
            "diameter_m": None,
            "error_m": None,
            "precision_2sigma_m": None,
            "covered": None,
        }
        if total[k] > 0:
            est = float(w[k] @ d / total[k])
            two_sigma = float(2.0 * np.sqrt(np.sum(w[k] ** 2 * sig**2)) / total[k])
            row.update(
                diameter_m=est,
                error_m=est - truth_d,
                precision_2sigma_m=two_sigma,
                covered=_covers(est - truth_d, two_sigma),
            )
        rows.append(row)
    return rows


def diameter_errors(report: Mapping[str, Any], truth: Mapping[str, Any]) -> dict[str, Any]:
    """Mission and per-piece diameter errors (reported − true, metres).

    Returns ``value_m``, ``true_m``, ``error_m``, ``precision_2sigma_m``
    (report.json's, else twice its ``sigma_m``), ``covered`` (truth inside value ± 2σ), ``pieces`` (see
    :func:`piece_diameter_errors`) and ``pieces_rmse_m`` over the pieces
    that have an estimate.
    """
    value = float(report["diameter"]["value_m"])
    reported = report["diameter"]
    two_sigma = reported.get("precision_2sigma_m")
    if two_sigma is None and reported.get("sigma_m") is not None:
        two_sigma = 2.0 * reported["sigma_m"]
    two_sigma = None if two_sigma is None else float(two_sigma)
    true_d = float(truth["diameter_m"])
    pieces = piece_diameter_errors(report.get("segments") or [], truth.get("pieces") or [])
    errs = np.array([p["error_m"] for p in pieces if p["error_m"] is not None], dtype=float)
    return {
        "value_m": value,
        "true_m": true_d,
        "error_m": value - true_d,
        "precision_2sigma_m": two_sigma,
        "covered": _covers(value - true_d, two_sigma),
        "pieces_rmse_m": float(np.sqrt(np.mean(errs**2))) if errs.size else None,
        "pieces_covered_fraction": (
            float(np.mean([bool(p["covered"]) for p in pieces if p["covered"] is not None]))
            if any(p["covered"] is not None for p in pieces)
            else None
        ),
        "pieces": pieces,
    }
