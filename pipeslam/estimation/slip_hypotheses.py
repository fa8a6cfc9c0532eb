"""Batch: a wheel slip the solve kept, found by the axial links it contradicts, undone where that costs less.

A slip adds travel to one encoder step.  When a keyframe after it enters
the graph it starts where the encoder puts it, so the slipped step is an
inlier of its robust kernel and the axial links that cross it
(:mod:`pipeslam.estimation.axial_links`) sit far in theirs; Gauss–Newton, a
local method, stays in that basin however many links disagree (the 450 mm
sewer variant: six links across a 15 cm slip, each right to 1 mm, all
ignored).  After the batch solve the links are read back:

* a link ``(j, k)`` is an outlier when its residual ``r = dᵀ R_jᵀ (t_k − t_j) − Δ``
  exceeds ``n_sigma`` of its σ;
* outliers whose residuals agree (within 3 of their σ and 5 % of ``r``) form a
  group; a slip explains the group when one encoder step lies inside every
  one of its links, ``max j < s ≤ min k``, the group's links end at two or
  more keyframes (a slip is seen by every keyframe after it; one keyframe's
  signature matched to a look-alike feature gives several links that agree
  and are all wrong: sewer-98's keyframe 93, three links 18 cm off, and
  sewer-92's keyframe 92, three 6 cm off), and it holds at least
  :data:`MAJORITY` of all the links crossing ``s``;
* for each such step ``s`` a start is made: every pose from ``X(s)`` on moved
  back by the group's median ``r`` along the first link's axis.

:class:`~pipeslam.estimation.smoother.BatchSmoother` solves from each start
and keeps the solution of lowest total robust cost.  Moving the poses
after ``s`` leaves every factor among them as it was: only the links and
the encoder step across ``s`` change, so the comparison is the crossing
links' evidence against the one step's.  Look-alike links (sewer-98: two
wrong links at one keyframe, −58 and −183 mm) do not agree with each other
or are outvoted by the right links crossing the same step, and the
solution stays.  Landmarks (end rims, axis frames) are not moved; the solve
from the start moves them, as they are linear in the poses that see them.
"""

from __future__ import annotations

from dataclasses import dataclass

import gtsam
import numpy as np
from numpy.typing import NDArray

from pipeslam.factors.keys import X

__all__ = ["AxialLinkRecord", "SlipStart", "labelled_slip_starts", "slip_starts"]

MAJORITY = 2.0 / 3.0  # share of the links crossing a step that must be in the group
_MAX_STEPS_PER_GROUP = 4  # candidate steps tried per group (evenly over the steps its links share)
_MAX_GROUPS = 2


@dataclass(frozen=True, slots=True)
class AxialLinkRecord:
    """One axial link in the graph: keyframes ``j < k``, its factor, σ (m) and the axis ``d`` in base j."""

    j: int
    k: int
    factor: gtsam.CustomFactor
    sigma_m: float
    direction_base: NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class SlipStart:
    """A start for the batch solve: poses from ``first_keyframe`` on moved back by ``shift_m``."""

    first_keyframe: int
    shift_m: float
    n_links: int
    values: gtsam.Values

    @property
    def label(self) -> str:
        return (
            f"a wheel slip of {self.shift_m * 100:+.1f} cm undone before keyframe {self.first_keyframe} "
            f"({self.n_links} axial links crossing it disagreed with the encoder)"
        )


def _residual_m(link: AxialLinkRecord, values: gtsam.Values) -> float:
    return float(np.asarray(link.factor.unwhitenedError(values))[0])


def slip_starts(
    values: gtsam.Values,
    links: list[AxialLinkRecord],
    n_keyframes: int,
    *,
    n_sigma: float = 5.0,
    min_links: int = 3,
) -> list[SlipStart]:
    """Starts that undo a slip the solution ``values`` kept (empty when no group of links asks for one)."""
    outliers = []
    for link in links:
        if not (values.exists(X(link.j)) and values.exists(X(link.k))):
            continue
        r = _residual_m(link, values)
        if abs(r) > n_sigma * link.sigma_m:
            outliers.append((link, r))
    groups: list[tuple[list[tuple[AxialLinkRecord, float]], float, int, int]] = []  # members, shift, max j, min k
    used: set[int] = set()
    for seed_link, seed_r in sorted(outliers, key=lambda o: -abs(o[1])):
        if id(seed_link) in used:
            continue
        members = [
            (link, r) for link, r in outliers
            if id(link) not in used
            and abs(r - seed_r) <= 3.0 * max(link.sigma_m, seed_link.sigma_m) + 0.05 * abs(seed_r)
        ]
        first, last = max(link.j for link, _ in members), min(link.k for link, _ in members)
        seen_from = {link.k for link, _ in members}
        if len(members) >= min_links and first < last and len(seen_from) >= 2:
            used.update(id(link) for link, _ in members)
            groups.append((members, float(np.median([r for _, r in members])), first, last))
    starts = []
    for members, shift, first, last in sorted(groups, key=lambda g: -len(g[0]))[:_MAX_GROUPS]:
        steps = np.unique(np.round(np.linspace(first + 1, last, min(_MAX_STEPS_PER_GROUP, last - first))).astype(int))
        anchor = members[0][0]
        u = values.atPose3(X(anchor.j)).rotation().matrix() @ anchor.direction_base  # the axis in the map
        for s in steps:
            crossing = sum(1 for link in links if link.j < s <= link.k and values.exists(X(link.k)))
            if len(members) < MAJORITY * crossing:  # the other links across this step saw no slip
                continue
            moved = gtsam.Values(values)
            for m in range(int(s), n_keyframes):
                if moved.exists(X(m)):
                    pose = moved.atPose3(X(m))
                    moved.update(X(m), gtsam.Pose3(pose.rotation(), pose.translation() - shift * u))
            starts.append(SlipStart(int(s), shift, len(members), moved))
    return starts


def labelled_slip_starts(
    values: gtsam.Values, links: list[AxialLinkRecord], n_keyframes: int
) -> list[tuple[str, gtsam.Values]]:
    """:func:`slip_starts` as ``(label, start)`` pairs, the form ``BatchSmoother.finish`` takes."""
    return [(start.label, start.values) for start in slip_starts(values, links, n_keyframes)]
