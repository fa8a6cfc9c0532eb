"""The pipe's centerline: a chain of straight lines and circular arcs with exact frames.

Every quantity is closed-form in the pipe station ``s`` (metres of arc length
from the pipe's start): the axis point ``c(s)``, the unit tangent ``t(s)`` and
the gravity-referenced cross-section frame ``e_y = ẑ × t / |ẑ × t|`` (left,
horizontal), ``e_z = t × e_y`` (the upward normal).  A straight segment is
``c = c0 + u·t0``; an arc of radius ``ρ_b`` turning towards the unit normal
``n0`` is ``c = c0 + ρ_b(sin θ·t0 + (1 − cos θ)·n0)``, ``t = cos θ·t0 + sin θ·n0``
with ``θ = u/ρ_b``.  The world frame W is z-up; the axis must never be vertical.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["Centerline", "CenterlineProjection", "clock_direction", "cross_section_frame"]

FloatArray = NDArray[np.float64]
_Z = np.array([0.0, 0.0, 1.0])


def cross_section_frame(tangent: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``(e_y, e_z)`` (..., 3) of unit tangents (..., 3): ``e_y = ẑ × t`` normalised, ``e_z = t × e_y``.

    Written out: with h = √(t_x² + t_y²), e_y = (−t_y, t_x, 0)/h and
    e_z = (−t_z t_x, −t_z t_y, h²)/h.
    """
    tx, ty, tz = tangent[..., 0], tangent[..., 1], tangent[..., 2]
    h = np.hypot(tx, ty)
    e_y = np.stack([-ty / h, tx / h, np.zeros_like(tx)], axis=-1)
    e_z = np.stack([-tz * tx / h, -tz * ty / h, h], axis=-1)
    return e_y, e_z


def clock_direction(clock_rad: FloatArray, e_y: FloatArray, e_z: FloatArray) -> FloatArray:
    """Unit radial direction at clock angle φ: ``cos φ·e_z − sin φ·e_y`` (0 = top, 90° = right)."""
    c = np.asarray(clock_rad)[..., None]
    return np.cos(c) * e_z - np.sin(c) * e_y


@dataclass(frozen=True, slots=True)
class CenterlineProjection:
    """Points projected on the centerline (all arrays over the N points).

    ``s`` station (clamped to the pipe), ``axis`` (N, 3) nearest axis point,
    ``tangent`` (N, 3), ``radial`` (N, 3) point − axis point (⊥ tangent),
    ``rho`` (N,) its norm, ``clock`` (N,) clock angle in rad in [0, 2π),
    ``segment`` (N,) int index, ``outside`` (N,) bool: beyond either end.
    """

    s: FloatArray
    axis: FloatArray
    tangent: FloatArray
    radial: FloatArray
    rho: FloatArray
    clock: FloatArray
    segment: NDArray[np.int64]
    outside: NDArray[np.bool_]


class Centerline:
    """A tangent-continuous chain of segments; build it with :meth:`append_straight`/:meth:`append_arc`."""

    def __init__(self, start: FloatArray, tangent: FloatArray) -> None:
        self._c0: list[FloatArray] = []
        self._t0: list[FloatArray] = []
        self._n0: list[FloatArray] = []
        self._s0: list[float] = []
        self._len: list[float] = []
        self._rb: list[float] = []  # 0 for a straight segment
        self._end = np.asarray(start, dtype=float)
        self._tangent = np.asarray(tangent, dtype=float) / np.linalg.norm(tangent)
        self.length = 0.0
        self._arrays: tuple[FloatArray, ...] | None = None

    @property
    def end_tangent(self) -> FloatArray:
        return self._tangent.copy()

    def append_straight(self, length: float) -> None:
        """Extend by a straight segment of ``length`` m along the current tangent."""
        self._push(length, 0.0, np.zeros(3))
        self._end = self._end + length * self._tangent

    def append_arc(self, length: float, radius: float, clock_rad: float) -> None:
        """Extend by an arc of ``radius`` turning towards clock ``clock_rad`` over ``length`` m."""
        e_y, e_z = cross_section_frame(self._tangent)
        n0 = clock_direction(np.asarray(clock_rad, dtype=float), e_y, e_z)
        self._push(length, radius, n0)
        th = length / radius
        self._end = self._end + radius * (np.sin(th) * self._tangent + (1 - np.cos(th)) * n0)
        self._tangent = np.cos(th) * self._tangent + np.sin(th) * n0

    def _push(self, length: float, radius: float, n0: FloatArray) -> None:
        self._c0.append(self._end.copy())
        self._t0.append(self._tangent.copy())
        self._n0.append(n0)
        self._s0.append(self.length)
        self._len.append(float(length))
        self._rb.append(float(radius))
        self.length += float(length)
        self._arrays = None

    def _arr(self) -> tuple[FloatArray, ...]:
        if self._arrays is None:
            self._arrays = tuple(
                np.asarray(v, dtype=float)
                for v in (self._c0, self._t0, self._n0, self._s0, self._len, self._rb)
            )
        return self._arrays

    def segment_of(self, s: FloatArray) -> NDArray[np.int64]:
        """Index of the segment holding station ``s`` (clipped to the first/last)."""
        s0 = self._arr()[3]
        return np.clip(np.searchsorted(s0, s, side="right") - 1, 0, len(s0) - 1).astype(np.int64)

    def _eval(self, seg: NDArray[np.int64], u: FloatArray) -> tuple[FloatArray, FloatArray]:
        c0, t0, n0, _, _, rb = self._arr()
        c = c0[seg]
        t = t0[seg].copy()
        r = rb[seg]
        arc = np.flatnonzero(r > 0)
        line = np.flatnonzero(r <= 0)
        c[line] += u[line, None] * t[line]
        if arc.size:
            ra = r[arc][:, None]
            th = u[arc, None] / ra
            ta, na = t0[seg[arc]], n0[seg[arc]]
            c[arc] += ra * (np.sin(th) * ta + (1 - np.cos(th)) * na)
            t[arc] = np.cos(th) * ta + np.sin(th) * na
        return c, t

    def frame(self, s: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Axis point, tangent, ``e_y``, ``e_z`` (each (N, 3)) at stations ``s`` (N,).

        Stations beyond either end continue the end tangent in a straight line.
        """
        s = np.atleast_1d(np.asarray(s, dtype=float))
        _, _, _, s0, length, _ = self._arr()
        seg = self.segment_of(s)
        u = s - s0[seg]
        uc = np.clip(u, 0.0, length[seg])
        c, t = self._eval(seg, uc)
        c = c + (u - uc)[:, None] * t
        e_y, e_z = cross_section_frame(t)
        return c, t, e_y, e_z

    def _param(self, p: FloatArray, seg: NDArray[np.int64]) -> FloatArray:
        """Unclamped arc-length parameter u of the foot of p on segment ``seg`` (its normal plane)."""
        c0, t0, n0, _, _, rb = self._arr()
        q = p - c0[seg]
        u = np.einsum("ij,ij->i", q, t0[seg])
        r = rb[seg]
        arc = np.flatnonzero(r > 0)
        if arc.size:
            # arc: centre C = c0 + ρ_b n0; angle θ = atan2(q·t0, ρ_b − q·n0)
            qn = np.einsum("ij,ij->i", q[arc], n0[seg[arc]])
            u[arc] = np.arctan2(u[arc], r[arc] - qn) * r[arc]
        return u

    def project(self, points: FloatArray, guess: NDArray[np.int64] | None = None) -> CenterlineProjection:
        """Nearest axis point of each point (N, 3), walking the chain from ``guess``.

        A point whose foot on its segment falls before the segment's start
        (u < 0) moves to the previous segment, after its end (u > L) to the next,
        until every foot lies on its segment.  The chain is tangent-continuous,
        so the segments' end planes coincide and, for points inside the pipe
        (closer to the axis than any bend radius), the foot found is the
        nearest axis point.  ``guess`` defaults to the segment at the station
        of the point's projection on the first tangent.
        """
        p = np.asarray(points, dtype=float)
        c0, t0, _, s0, length, _ = self._arr()
        nseg = len(s0)
        if guess is None:
            guess = self.segment_of((p - c0[0]) @ t0[0])
        seg = np.clip(np.asarray(guess, dtype=np.int64), 0, nseg - 1)
        u = self._param(p, seg)
        active = np.arange(len(p))
        last = np.zeros(len(p), dtype=np.int64)
        for _ in range(nseg + 1):
            a = active
            move = np.where((u[a] < 0) & (seg[a] > 0), -1, 0)
            move = np.where((u[a] > length[seg[a]]) & (seg[a] < nseg - 1), 1, move)
            move = np.where(move == -last[a], 0, move)  # never step back (a point on an end plane)
            keep = move != 0
            active, move = a[keep], move[keep]
            if active.size == 0:
                break
            seg[active] += move
            last[active] = move
            u[active] = self._param(p[active], seg[active])
        outside = ((seg == 0) & (u < 0)) | ((seg == nseg - 1) & (u > length[-1]))
        uc = np.clip(u, 0.0, length[seg])
        axis, tangent = self._eval(seg, uc)
        radial = p - axis
        radial -= np.einsum("ij,ij->i", radial, tangent)[:, None] * tangent * outside[:, None]
        rho = np.linalg.norm(radial, axis=1)
        e_y, e_z = cross_section_frame(tangent)
        clock = np.mod(
            np.arctan2(-np.einsum("ij,ij->i", radial, e_y), np.einsum("ij,ij->i", radial, e_z)),
            2 * np.pi,
        )
        return CenterlineProjection(
            s=s0[seg] + uc, axis=axis, tangent=tangent, radial=radial, rho=rho,
            clock=clock, segment=seg, outside=outside,
        )
