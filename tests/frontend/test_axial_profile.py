"""The axial wall signature: where a joint gap's hole and pile fall, nothing on a plain wall."""

from __future__ import annotations

import numpy as np
import pytest

from pipeslam.errors import InputError
from pipeslam.frontend.axial_profile import axial_profile

RADIUS = 0.15


def wall_points(rng: np.random.Generator, n: int, span: tuple[float, float], gaps_m: tuple[float, ...] = (),
                gap_width_m: float = 0.008) -> np.ndarray:
    """(n, 3) points on a cylinder along base x at radius 0.15, uniform in s over ``span``.

    Each gap at ``s0`` moves the points of ``[s0, s0 + width)`` onto its far face at ``s0 + width``
    (the grazing rays' shadow and the pile on the face behind it).
    """
    s = rng.uniform(*span, n)
    for s0 in gaps_m:
        inside = (s >= s0) & (s < s0 + gap_width_m)
        s[inside] = s0 + gap_width_m + rng.uniform(0.0, 0.002, int(inside.sum()))
    theta = rng.uniform(-np.pi, np.pi, n)
    r = RADIUS + rng.normal(0.0, 0.002, n)
    return np.column_stack([s, r * np.cos(theta), r * np.sin(theta)])


def test_a_gap_shows_as_a_hole_then_a_pile_at_its_place() -> None:
    rng = np.random.default_rng(3)
    gap = 1.2345
    p = wall_points(rng, 40_000, (0.3, 2.5), gaps_m=(gap,))
    prof = axial_profile(p, np.zeros(3), np.array([1.0, 0.0, 0.0]), RADIUS)
    assert prof is not None
    s = (prof.bins + 0.5) * prof.bin_m
    strong = np.abs(prof.scores) > 3.0
    # every strong bin is the gap's hole (negative) or its pile (positive), within a bin of where they are
    assert strong.sum() >= 3
    assert np.all(np.abs(s[strong] - (gap + 0.004)) < 0.004 + 2 * prof.bin_m)
    assert np.all(prof.scores[strong & (s < gap + 0.007)] < 0)
    assert np.any(prof.scores[strong & (s > gap + 0.008)] > 0)
    assert prof.extent_m[0] == pytest.approx(0.3 + 0.1, abs=0.01)  # the near 0.1 m is trimmed
    assert prof.extent_m[1] == pytest.approx(2.5, abs=0.03)


def test_s_is_measured_from_the_base_origins_foot_along_a_forward_axis() -> None:
    rng = np.random.default_rng(4)
    p = wall_points(rng, 40_000, (0.3, 2.5), gaps_m=(1.5,))
    # the base 0.1 m behind and 0.02 m beside the axis: s = p·d moves with the base only along d
    shifted = p + np.array([0.1, 0.02, -0.01])
    a = axial_profile(p, np.zeros(3), np.array([-1.0, 0.0, 0.0]), RADIUS)  # a backward axis is flipped
    b = axial_profile(shifted, np.array([0.1, 0.02, -0.01]), np.array([1.0, 0.0, 0.0]), RADIUS)
    assert a is not None and b is not None
    np.testing.assert_allclose(a.direction_base, [1.0, 0.0, 0.0])
    peak_a = a.bins[np.argmax(a.scores)] * a.bin_m
    peak_b = b.bins[np.argmax(b.scores)] * b.bin_m
    assert peak_b - peak_a == pytest.approx(0.1, abs=1.5 * a.bin_m)


def test_a_plain_wall_has_little_signature_and_bad_input_is_named() -> None:
    rng = np.random.default_rng(5)
    plain = axial_profile(wall_points(rng, 40_000, (0.3, 2.5)), np.zeros(3), np.array([1.0, 0, 0]), RADIUS)
    gapped = axial_profile(wall_points(rng, 40_000, (0.3, 2.5), gaps_m=(1.0, 1.9)), np.zeros(3),
                           np.array([1.0, 0, 0]), RADIUS)
    assert plain is not None and gapped is not None
    # Poisson noise soft-thresholded at 1.5 sigma: E[z^2] ~ 0.046 per bin over ~880 bins
    assert plain.energy < 0.1 * len(np.arange(0.3, 2.5, plain.bin_m))
    assert gapped.energy > plain.energy + 50.0
    assert axial_profile(np.zeros((0, 3)), np.zeros(3), np.array([1.0, 0, 0]), RADIUS) is None
    with pytest.raises(InputError, match=r"shape \(N, 3\), got shape \(4, 2\)"):
        axial_profile(np.zeros((4, 2)), np.zeros(3), np.array([1.0, 0, 0]), RADIUS)
