"""The laser-ring model against CONTRACT.md's triangulation, written out here."""

from __future__ import annotations

import numpy as np

from pipeslam.geometry import transform_from_xyz_rpy_deg
from pipeslam.sim.pipe import build_pipe
from pipeslam.sim.pipe_spec import PipeSpec
from pipeslam.sim.ring import simulate_rings
from pipeslam.sim.scenario import RingSim

RADIUS = 0.059


def _pipe():
    return build_pipe(PipeSpec.model_validate({"diameter_m": 2 * RADIUS, "pieces": [{"kind": "straight", "length_m": 3.0}]}))


def _poses(t: np.ndarray) -> np.ndarray:
    """A ring sensor off the axis and slightly tilted, moving along x."""
    T = np.stack([transform_from_xyz_rpy_deg([0.5 + 0.1 * ti, 0.004, -0.006], [3.0, 2.0, -1.5]) for ti in t])
    return T


def _triangulate(spec: RingSim, radii: np.ndarray, gamma: np.ndarray) -> np.ndarray:
    """CONTRACT.md: subtract center_px, then r_p = f·tan α; X = r_p·t_z/(r_c − r_p); R = r_c·X/f."""
    u = radii * np.cos(gamma) - spec.center_px[0]
    v = radii * np.sin(gamma) - spec.center_px[1]
    r_c, theta = np.hypot(u, v), np.arctan2(v, u)
    r_p = spec.focal_px * np.tan(np.radians(spec.cone_half_angle_deg))
    x = r_p * spec.baseline_m / (r_c - r_p)
    r = r_c * x / spec.focal_px
    return np.stack([x, r * np.cos(theta), r * np.sin(theta)], axis=-1)


def _noiseless(**kw: object) -> RingSim:
    base = {"focal_px": 200.0, "cone_half_angle_deg": 30.0, "baseline_m": 0.04, "center_px": (2.5, -1.5),
            "noise_px": 0.0, "no_laser_prob": 0.0, "reflection_prob": 0.0, "n_angles": 360}
    return RingSim.model_validate({**base, **kw})


def test_noiseless_ring_round_trip_puts_points_on_the_wall() -> None:
    spec = _noiseless()
    t = np.array([0.0, 0.5, 1.0])
    frames = simulate_rings(spec, _pipe(), _poses, t, np.arange(3, dtype=np.int64), np.random.default_rng(0),
                            np.zeros(3, dtype=bool))
    T = _poses(t)
    for frame, T_W_ring in zip(frames, T, strict=True):
        assert frame.valid.all()
        np.testing.assert_allclose(frame.angles_rad, 2 * np.pi * np.arange(360) / 360)
        p_ring = _triangulate(spec, frame.radii_px, frame.angles_rad)
        p_W = p_ring @ T_W_ring[:3, :3].T + T_W_ring[:3, 3]
        np.testing.assert_allclose(np.hypot(p_W[:, 1], p_W[:, 2]), RADIUS, atol=1e-4)


def test_ring_imperfections_shadows_noise_and_dark_frames() -> None:
    t = np.linspace(0.0, 1.0, 40)
    clean = simulate_rings(_noiseless(), _pipe(), _poses, t, np.arange(40, dtype=np.int64),
                           np.random.default_rng(1), np.zeros(40, dtype=bool))
    noisy_spec = _noiseless(noise_px=0.2, shadow_sectors_deg=[(80.0, 100.0)], no_laser_prob=0.1)
    noisy = simulate_rings(noisy_spec, _pipe(), _poses, t, np.arange(40, dtype=np.int64),
                           np.random.default_rng(1), np.zeros(40, dtype=bool))
    gamma = np.degrees(noisy[0].angles_rad)
    shadow = (gamma >= 80) & (gamma <= 100)
    dark = [f for f in noisy if not f.valid.any()]
    lit = [(c, f) for c, f in zip(clean, noisy, strict=True) if f.valid.any()]
    assert 0 < len(dark) < 15
    for _, f in lit:
        assert not f.valid[shadow].any() and f.valid[~shadow].all()
    diff = np.concatenate([f.radii_px[~shadow] - c.radii_px[~shadow] for c, f in lit])
    assert abs(np.std(diff) - 0.2) < 0.02


def test_reflection_shows_a_stretch_farther_than_the_wall() -> None:
    spec = _noiseless(reflection_prob=1.0, reflection_width_deg=(30.0, 30.0), reflection_scale=(2.0, 2.0))
    t = np.array([0.2])
    clean = simulate_rings(_noiseless(), _pipe(), _poses, t, np.zeros(1, dtype=np.int64), np.random.default_rng(2), np.zeros(1, dtype=bool))
    frame = simulate_rings(spec, _pipe(), _poses, t, np.zeros(1, dtype=np.int64), np.random.default_rng(2), np.zeros(1, dtype=bool))
    x_clean = _triangulate(spec, clean[0].radii_px, clean[0].angles_rad)[:, 0]
    x_refl = _triangulate(spec, frame[0].radii_px, frame[0].angles_rad)[:, 0]
    farther = x_refl > x_clean + 1e-6
    assert farther.sum() == 30
    np.testing.assert_allclose(x_refl[farther] / x_clean[farther], 2.0, rtol=0.05)
