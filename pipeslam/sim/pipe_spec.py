"""The pipe part of a scenario: pieces, joints, anomalies, surfaces, the end.

Positions along the pipe are *pipe stations* ``s`` in metres from the pipe's
start (not chainage: chainage in ``truth.json`` is measured from the axis
point nearest the robot's first pose).  Clock positions follow CONTRACT.md:
0° at the top, clockwise looking in the direction of travel (90° = 3 o'clock),
measured in the pipe's gravity-referenced cross-section frame (``e_y`` left and
horizontal, ``e_z`` the upward normal).  Depths are positive into the pipe.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field

__all__ = [
    "AnomalySpec",
    "BendSpec",
    "EndSpec",
    "JointAt",
    "JointSpec",
    "JunctionSpec",
    "PieceSpec",
    "PipeSpec",
    "ReducerSpec",
    "StraightSpec",
    "SurfaceSpec",
]


class _Spec(BaseModel):
    model_config = ConfigDict(extra="forbid", validate_assignment=True)


class SurfaceSpec(_Spec):
    """How the wall returns light (LiDAR noise, drop-outs, reflectivity).

    Attributes
    ----------
    reflectivity : diffuse reflectance in [0, 1]; Livox reflectivity ≈ 150·reflectivity·cos(incidence).
    specular : in [0, 1]; probability scale of a drop-out at oblique incidence,
        p_drop = specular · sin²(incidence) (polished steel ≈ 0.6, matte ≈ 0).
    noise_scale : multiplies the LiDAR range noise on this surface (wet or shiny ≥ 1).
    dropout : base probability that a return is lost regardless of incidence.
    """

    reflectivity: float = Field(default=0.5, ge=0.0, le=1.0)
    specular: float = Field(default=0.0, ge=0.0, le=1.0)
    noise_scale: float = Field(default=1.0, gt=0.0)
    dropout: float = Field(default=0.0, ge=0.0, lt=1.0)


class JointSpec(_Spec):
    """A joint between two pipes (a sleeve or spigot-socket), at the start of the next piece.

    Attributes
    ----------
    gap_m : axial width of the annular gap between the pipe ends.
    gap_depth_m : radial depth of the gap (outward, into the wall).
    deflection_deg : angle between the two pipes' axes; realised as a short arc of
        the centerline over max(gap_m, 1.5·R·angle) so the wall stays a smooth function.
    deflection_clock_deg : clock direction the next pipe turns towards.
    offset_m : radial displacement of the following pipe's wall (lasting to the next joint).
    offset_clock_deg : clock direction of that displacement.
    """

    gap_m: float = Field(default=0.01, ge=0.0)
    gap_depth_m: float = Field(default=0.01, ge=0.0)
    deflection_deg: float = Field(default=0.0, ge=0.0, le=10.0)
    deflection_clock_deg: float = 90.0
    offset_m: float = Field(default=0.0, ge=0.0)
    offset_clock_deg: float = 180.0


class StraightSpec(_Spec):
    """A straight run of pipe, optionally made of jointed pipes.

    Attributes
    ----------
    length_m : length of the run along its axis.
    diameter_m : inner diameter; ``None`` keeps the previous piece's (or ``pipe.diameter_m``).
    ovality : (D_max − D_min)/D_mean of the cross-section; r(φ) = R·(1 + ovality/2·cos 2(φ − φ_major)).
    ovality_clock_deg : clock of the major axis φ_major.
    joint_spacing_m : pipe length between joints inside the run (``None``: no joints inside).
    joint : the joints inside the run; their deflection and offset are the maxima of
        values drawn uniformly from ``pipe.seed`` (clock drawn uniformly too).
    surface : overrides ``pipe.surface`` on this piece.
    """

    kind: Literal["straight"] = "straight"
    length_m: float = Field(gt=0.0)
    diameter_m: float | None = Field(default=None, gt=0.0)
    ovality: float = Field(default=0.0, ge=0.0, lt=0.5)
    ovality_clock_deg: float = 0.0
    joint_spacing_m: float | None = Field(default=None, gt=0.0)
    joint: JointSpec = JointSpec()
    surface: SurfaceSpec | None = None


class BendSpec(_Spec):
    """A bend (elbow): a circular arc of the centerline.

    Attributes
    ----------
    angle_deg : bend angle (90 for an elbow).
    radius_m : bend (centerline) radius; must exceed the pipe radius.
    direction_clock_deg : clock direction the pipe turns towards (90 = right, 270 = left, 0 = up).
    diameter_m, surface : as for a straight piece.
    """

    kind: Literal["bend"] = "bend"
    angle_deg: float = Field(gt=0.0, le=180.0)
    radius_m: float = Field(gt=0.0)
    direction_clock_deg: float = 90.0
    diameter_m: float | None = Field(default=None, gt=0.0)
    surface: SurfaceSpec | None = None


class JunctionSpec(_Spec):
    """A straight piece with a branch opening (T-junction) at its middle.

    Attributes
    ----------
    length_m : length of the piece.
    branch_diameter_m : inner diameter of the branch (at most the main pipe's).
    branch_clock_deg : clock position of the opening.
    branch_depth_m : how far the branch runs before a closed end (what rays into it hit).
    diameter_m, surface : as for a straight piece.
    """

    kind: Literal["junction"] = "junction"
    length_m: float = Field(gt=0.0)
    branch_diameter_m: float = Field(gt=0.0)
    branch_clock_deg: float = 270.0
    branch_depth_m: float = Field(default=0.5, gt=0.0)
    diameter_m: float | None = Field(default=None, gt=0.0)
    surface: SurfaceSpec | None = None


class ReducerSpec(_Spec):
    """A diameter change: the radius varies linearly over ``length_m`` to ``diameter_m``."""

    kind: Literal["reducer"] = "reducer"
    length_m: float = Field(gt=0.0)
    diameter_m: float = Field(gt=0.0)
    surface: SurfaceSpec | None = None


PieceSpec = Annotated[
    StraightSpec | BendSpec | JunctionSpec | ReducerSpec, Field(discriminator="kind")
]


class AnomalySpec(_Spec):
    """A local change of the wall.

    Attributes
    ----------
    kind : ``dent`` (raised-cosine inward bump), ``obstacle`` (flat-topped inward bump,
        steep flanks) or ``deposit`` (a flat layer: the wall is replaced by the chord
        plane at height ``depth_m`` above the wall at ``clock_deg``, tapered at both ends).
    station_m : pipe station of the anomaly's middle.
    clock_deg : clock position of its deepest point (180 = bottom).
    depth_m : how far it reaches into the pipe, radially.
    length_m : extent along the axis.
    width_deg : angular extent around the axis (dent and obstacle; for a deposit
        the width follows from the depth: 2·acos(1 − depth/R)).
    """

    kind: Literal["dent", "obstacle", "deposit"]
    station_m: float
    clock_deg: float = 180.0
    depth_m: float = Field(gt=0.0)
    length_m: float = Field(gt=0.0)
    width_deg: float = Field(default=40.0, gt=0.0, le=360.0)


class EndSpec(_Spec):
    """The end of the pipe: ``open`` (rays leave) or a ``wall`` ``distance_m`` beyond it."""

    kind: Literal["open", "wall"] = "open"
    distance_m: float = Field(default=0.0, ge=0.0)


class JointAt(JointSpec):
    """An explicit joint at pipe station ``station_m`` (e.g. a sleeve gap in a straight run)."""

    station_m: float


class PipeSpec(_Spec):
    """The pipe: a chain of pieces with joints between them.

    Attributes
    ----------
    diameter_m : inner diameter of the first piece (pieces may change it).
    slope_deg : upward slope of the first piece's axis (sewers fall a little: negative).
    pieces : the chain, in order of travel (straight, bend, junction, reducer).
    joints_between_pieces : whether a joint (``joint``) separates consecutive pieces.
    joint : the joint used between pieces.
    joints : explicit extra joints at given stations.
    anomalies : dents, obstacles and deposits.
    surface : the wall's default surface.
    end : the end of the pipe.
    seed : seed of the random joint deflections/offsets and of the robot's leg speeds and
        vibration phases (independent of the noise seed, so Monte-Carlo runs share one
        pipe and one true path).
    """

    diameter_m: float = Field(default=0.3, gt=0.0)
    slope_deg: float = Field(default=0.0, ge=-30.0, le=30.0)
    pieces: list[PieceSpec] = Field(min_length=1)
    joints_between_pieces: bool = False
    joint: JointSpec = JointSpec()
    joints: list[JointAt] = []
    anomalies: list[AnomalySpec] = []
    surface: SurfaceSpec = SurfaceSpec()
    end: EndSpec = EndSpec()
    seed: int = 0
