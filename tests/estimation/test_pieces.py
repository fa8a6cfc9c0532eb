"""When a new pipe piece starts: a turn in the graph's map frame or in the dead reckoning's."""

from __future__ import annotations

import numpy as np

from pipeslam.estimation.pieces import REFERENCE_FITS, PieceTracker


def _direction(yaw_deg: float) -> np.ndarray:
    yaw = np.radians(yaw_deg)
    return np.array([np.cos(yaw), np.sin(yaw), 0.0])


def _tracker_with_a_piece() -> PieceTracker:
    tracker = PieceTracker(np.radians(0.5), max_length_m=5.0)
    tracker.start(_direction(0.0), _direction(10.0), 0.15, 0.0, 0)
    for k in range(1, REFERENCE_FITS + 3):
        tracker.extend(0.1 * k, k, _direction(10.0 + 0.02 * (-1) ** k))  # the reference: a few fits' mean
    return tracker


def test_a_turn_the_graph_hid_in_the_map_frame_shows_in_the_dead_reckoning() -> None:
    """After a 0.6° joint the graph holds the fits to the old axis (map 0.03°); the gyro saw the robot turn."""
    tracker = _tracker_with_a_piece()
    sigma = np.radians(0.05)
    assert tracker.continues(_direction(0.03), _direction(10.05), sigma, 1.0)  # straight on
    assert not tracker.continues(_direction(0.03), _direction(10.6), sigma, 1.0)  # the joint
    assert not tracker.continues(_direction(0.6), _direction(10.05), sigma, 1.0)  # a turn in the map frame alone


def test_a_noisy_fit_and_a_long_piece() -> None:
    tracker = _tracker_with_a_piece()
    assert tracker.continues(_direction(0.0), _direction(10.6), np.radians(0.3), 1.0)  # within 3 sigma
    assert not tracker.continues(_direction(0.0), _direction(10.0), np.radians(0.05), 5.5)  # longer than 5 m


def test_the_reference_is_the_first_fits_only() -> None:
    """Fits after the first few do not drag the reference: a slow curve still adds up to a turn."""
    tracker = PieceTracker(np.radians(0.5), max_length_m=50.0)
    tracker.start(_direction(0.0), _direction(0.0), 0.15, 0.0, 0)
    sigma = np.radians(0.02)
    turned_at = None
    for k in range(1, 100):
        yaw = 0.01 * k  # 0.01° per keyframe
        if not tracker.continues(_direction(0.0), _direction(yaw), sigma, 0.1 * k):
            turned_at = yaw
            break
        tracker.extend(0.1 * k, k, _direction(yaw))
    assert turned_at is not None and 0.5 < turned_at < 0.56
