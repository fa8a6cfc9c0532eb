"""Ovality errors: each true straight piece's ovality against the run's profile and segments.

Ovality is (D_max − D_min) / D_mean of the cross-section (truth.json pieces'
``ovality``; profile.csv's per-slice ``ovality``, see
:mod:`pipeslam.analysis.profile`).  For each true straight piece ``[s0, s1]``:

- ``profile_ovality``: the median of the profile's finite ovalities over the
  slices whose chainage lies in ``[s0 + trim_m, s1 − trim_m]`` and that are
  not in a bend (the slices at a joint mix the two pieces' walls and the gap);
- ``segment_ovality``: the report segments' ``ovality`` weighted by their
  overlap with the piece (what report.json says about the piece).

Errors are estimate − truth in percentage points (pp, 1 pp = 0.01), the unit
of issue #6's requirement (oval pipe within 0.3 pp).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["ovality_errors"]

FloatArray = NDArray[np.floating[Any]]
ISSUE_TOLERANCE_PP = 0.3


def _pp(estimate: float | None, truth: float) -> float | None:
    return None if estimate is None else 100.0 * (estimate - truth)


def _profile_median(profile: Mapping[str, FloatArray], lo: float, hi: float) -> float | None:
    s = np.asarray(profile["chainage_m"], dtype=float)
    ov = np.asarray(profile["ovality"], dtype=float)
    in_bend = np.asarray(profile.get("in_bend", np.zeros_like(s)), dtype=float)
    sel = (s >= lo) & (s <= hi) & np.isfinite(ov) & (in_bend == 0)
    return float(np.median(ov[sel])) if np.any(sel) else None


def _segment_mean(segments: Sequence[Mapping[str, Any]], lo: float, hi: float) -> float | None:
    w, v = [], []
    for seg in segments:
        ov = seg.get("ovality")
        overlap = min(float(seg["end_m"]), hi) - max(float(seg["start_m"]), lo)
        if ov is not None and np.isfinite(float(ov)) and overlap > 0:
            w.append(overlap)
            v.append(float(ov))
    return float(np.average(v, weights=w)) if w else None


def ovality_errors(
    profile: Mapping[str, FloatArray] | None,
    segments: Sequence[Mapping[str, Any]],
    pieces: Sequence[Mapping[str, Any]],
    trim_m: float = 0.1,
) -> dict[str, Any]:
    """Per true straight piece: its ovality from the profile and the segments, errors in pp.

    ``profile`` maps profile.csv's columns (``chainage_m``, ``ovality``,
    optionally ``in_bend``) to arrays, or is None (no profile.csv);
    ``segments`` are report.json segments, ``pieces`` truth.json pieces
    (``kind``, ``start_m``, ``end_m``, ``ovality``); chainages in metres.

    Returns ``pieces`` (rows: ``index``, ``start_m``, ``end_m``,
    ``true_ovality``, ``profile_ovality``, ``profile_error_pp``,
    ``segment_ovality``, ``segment_error_pp``; null where nothing was
    measured), ``oval_max_error_pp`` (largest |profile error| over the pieces
    whose true ovality is non-zero; null if none), ``tolerance_pp`` and
    ``passed`` (every oval piece within it; null without oval pieces).
    """
    rows = []
    for k, piece in enumerate(pieces):
        if piece.get("kind") != "straight":
            continue
        s0, s1 = float(piece["start_m"]), float(piece["end_m"])
        truth = float(piece.get("ovality") or 0.0)
        lo, hi = s0 + trim_m, s1 - trim_m
        prof = _profile_median(profile, lo, hi) if profile is not None and hi > lo else None
        seg = _segment_mean(segments, s0, s1)
        rows.append(
            {
                "index": piece.get("index", k),
                "start_m": s0,
                "end_m": s1,
                "true_ovality": truth,
                "profile_ovality": prof,
                "profile_error_pp": _pp(prof, truth),
                "segment_ovality": seg,
                "segment_error_pp": _pp(seg, truth),
            }
        )
    oval = [r for r in rows if r["true_ovality"] > 0]
    errors = [abs(r["profile_error_pp"]) for r in oval if r["profile_error_pp"] is not None]
    worst = max(errors) if len(errors) == len(oval) and errors else None
    return {
        "pieces": rows,
        "oval_max_error_pp": worst,
        "tolerance_pp": ISSUE_TOLERANCE_PP,
        "passed": None if not oval else bool(worst is not None and worst <= ISSUE_TOLERANCE_PP),
    }
