"""The profile's per-slice σ scored against the truth on clean slices."""

from __future__ import annotations

import numpy as np
import pytest

from pipeslam.evaluation.profile import profile_consistency

PIECES = [
    {"kind": "straight", "start_m": 0.0, "end_m": 10.0, "diameter_m": 0.300, "diameter_end_m": 0.300},
    {"kind": "straight", "start_m": 10.0, "end_m": 20.0, "diameter_m": 0.300, "diameter_end_m": 0.302},
    {"kind": "bend", "start_m": 20.0, "end_m": 21.0, "diameter_m": 0.300},
]
DENT = {"kind": "dent", "chainage_m": 5.0, "length_m": 0.2, "depth_m": 0.01}


def _profile(sigma_claimed: float, sigma_true: float, seed: int) -> dict[str, np.ndarray]:
    """Slices every 0.1 m on 0 … 21 m: the true diameter (a 2 mm taper on the second piece)
    plus N(0, sigma_true); a 5 mm bump at the dent; NaN in the bend."""
    rng = np.random.default_rng(seed)
    s = np.arange(0.05, 21.0, 0.1)
    d = np.where(s < 10.0, 0.300, 0.300 + 0.002 * (s - 10.0) / 10.0) + rng.normal(0.0, sigma_true, len(s))
    d[np.abs(s - 5.0) < 0.1] -= 0.005
    in_bend = (s >= 20.0).astype(float)
    d[in_bend > 0] = np.nan
    return {
        "chainage_m": s,
        "diameter_m": d,
        "diameter_sigma_m": np.full(len(s), sigma_claimed),
        "in_bend": in_bend,
    }


def test_an_honest_sigma_scores_rms_z_near_one_and_about_95_percent_inside() -> None:
    res = profile_consistency(_profile(2e-5, 2e-5, seed=1), PIECES, [DENT])
    # 200 slices on straight pipe, less the dent's ±0.25 m (5 slices)
    assert res["slices"] == 195
    assert res["rms_z"] == pytest.approx(1.0, abs=0.15)
    assert 0.9 <= res["within_2sigma"] <= 1.0
    assert res["error_rmse_m"] == pytest.approx(2e-5, rel=0.15)


def test_an_overconfident_sigma_is_seen() -> None:
    res = profile_consistency(_profile(2e-5, 6e-5, seed=2), PIECES, [DENT])
    assert res["rms_z"] == pytest.approx(3.0, rel=0.15)
    assert res["within_2sigma"] < 0.6


def test_the_dent_would_be_scored_as_an_error_if_not_kept_out() -> None:
    prof = _profile(2e-5, 2e-5, seed=3)
    assert profile_consistency(prof, PIECES, [])["rms_z"] > 20.0
    assert profile_consistency(prof, PIECES, [DENT])["rms_z"] < 1.3


def test_no_profile_or_no_sigma_column_is_not_scored() -> None:
    assert profile_consistency(None, PIECES, []) is None
    prof = _profile(2e-5, 2e-5, seed=4)
    del prof["diameter_sigma_m"]
    assert profile_consistency(prof, PIECES, []) is None
    empty = profile_consistency(_profile(2e-5, 2e-5, seed=5), PIECES[2:], [])
    assert empty["slices"] == 0 and empty["rms_z"] is None
