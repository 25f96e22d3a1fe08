"""FACS-style action units as smooth, localised, anatomically directed displacement fields.

Each action unit is a few `Pull`s (a Gaussian neighbourhood of an anchor landmark moved along a
direction given in the subject's anatomical axes, scaled by its features) or, for the jaw, a
rotation about the temporomandibular axis. Bilateral units act on each side separately, so a
subject's asymmetry is a different activation per side.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .anatomy import Anatomy


@dataclass(frozen=True)
class Pull:
    """Move the neighbourhood of an anchor landmark.

    `move` and `offset` are (outward, up, forward) in mm for a reference face: outward is away
    from the midline (the right side mirrors the left); `radius` the Gaussian radii along the
    same axes. `mask` restricts the pull to one side of the lips or to one eyelid.
    """

    anchor: str
    move: tuple[float, float, float]
    radius: tuple[float, float, float]
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    mask: str | None = None


@dataclass(frozen=True)
class ActionUnit:
    code: str  # FACS number, e.g. "AU12"
    name: str
    pulls: tuple[Pull, ...]
    scale: str = "mouth"  # which anatomical measure scales it: mouth, eye or face
    bilateral: bool = True
    jaw_degrees: float = 0.0  # rotation of the lower face at activation 1


R = "right_"
ACTION_UNITS: tuple[ActionUnit, ...] = (
    ActionUnit(
        "AU1",
        "inner brow raiser",
        (
            Pull(R + "brow_inner", (0.0, 7.0, 0.5), (13.0, 20.0, 30.0)),
            Pull(R + "brow_inner", (0.0, 3.0, 0.0), (18.0, 18.0, 30.0), offset=(0.0, 18.0, 0.0)),
        ),
        scale="eye",
    ),
    ActionUnit(
        "AU2",
        "outer brow raiser",
        (
            Pull(R + "brow_outer", (0.0, 7.0, 0.0), (15.0, 18.0, 30.0)),
            Pull(R + "brow_mid", (0.0, 3.0, 0.0), (12.0, 14.0, 30.0)),
        ),
        scale="eye",
    ),
    ActionUnit(
        "AU4",
        "brow lowerer",
        (
            Pull(R + "brow_inner", (-3.5, -5.5, 1.0), (14.0, 12.0, 30.0)),
            Pull(R + "brow_mid", (-1.5, -3.0, 0.5), (12.0, 10.0, 30.0)),
        ),
        scale="eye",
    ),
    ActionUnit(
        "AU5",
        "upper lid raiser",
        (Pull(R + "upper_lid", (0.0, 3.0, 0.0), (12.0, 7.0, 20.0), mask="upper_lid"),),
        scale="eye",
    ),
    ActionUnit(
        "AU6",
        "cheek raiser",
        (
            Pull(R + "eye_outer", (1.0, 5.0, 2.5), (18.0, 14.0, 30.0), offset=(0.0, -22.0, 0.0)),
            Pull(R + "lower_lid", (0.0, 2.0, 0.5), (12.0, 6.0, 20.0), mask="lower_lid"),
        ),
        scale="eye",
    ),
    ActionUnit(
        "AU7",
        "lid tightener",
        (
            Pull(R + "lower_lid", (0.0, 2.5, 0.0), (12.0, 6.0, 20.0), mask="lower_lid"),
            Pull(R + "upper_lid", (0.0, -1.5, 0.0), (12.0, 6.0, 20.0), mask="upper_lid"),
        ),
        scale="eye",
    ),
    ActionUnit(
        "AU9",
        "nose wrinkler",
        (
            Pull(R + "nose_wing", (1.5, 8.0, 2.0), (14.0, 18.0, 30.0)),
            Pull(R + "brow_inner", (-1.5, -4.0, 0.0), (12.0, 10.0, 30.0)),
            Pull(
                R + "mouth_corner",
                (0.0, 3.0, 0.5),
                (14.0, 9.0, 30.0),
                offset=(-12.0, 2.0, 0.0),
                mask="above_lips",
            ),
        ),
        scale="face",
    ),
    ActionUnit(
        "AU10",
        "upper lip raiser",
        (
            Pull(
                R + "mouth_corner",
                (0.0, 9.0, 2.5),
                (20.0, 12.0, 30.0),
                offset=(-14.0, 2.0, 0.0),
                mask="above_lips",
            ),
            Pull(R + "nose_wing", (0.0, 3.5, 0.5), (12.0, 12.0, 30.0)),
        ),
    ),
    ActionUnit(
        "AU12",
        "lip corner puller",
        (
            Pull(R + "mouth_corner", (9.0, 11.0, -5.5), (16.0, 16.0, 40.0)),
            Pull(R + "mouth_corner", (0.5, 5.0, 3.5), (17.0, 15.0, 40.0), offset=(10.0, 18.0, 0.0)),
        ),
    ),
    ActionUnit(
        "AU15",
        "lip corner depressor",
        (Pull(R + "mouth_corner", (0.5, -6.0, -0.5), (12.0, 14.0, 40.0)),),
    ),
    ActionUnit(
        "AU16",
        "lower lip depressor",
        (
            Pull(
                R + "mouth_corner",
                (0.0, -6.0, 1.5),
                (16.0, 10.0, 30.0),
                offset=(-12.0, -4.0, 0.0),
                mask="below_lips",
            ),
        ),
    ),
    ActionUnit(
        "AU17",
        "chin raiser",
        (
            Pull(
                "chin",
                (0.0, 5.0, 2.5),
                (22.0, 16.0, 30.0),
                offset=(0.0, 8.0, 0.0),
                mask="below_lips",
            ),
            Pull("lower_lip", (0.0, 2.0, 3.0), (16.0, 6.0, 30.0), mask="below_lips"),
        ),
        bilateral=False,
    ),
    ActionUnit(
        "AU20", "lip stretcher", (Pull(R + "mouth_corner", (7.0, -1.5, -1.5), (14.0, 14.0, 40.0)),)
    ),
    ActionUnit(
        "AU23",
        "lip tightener",
        (
            Pull(R + "mouth_corner", (-3.0, 0.0, 1.0), (10.0, 10.0, 40.0)),
            Pull(
                R + "mouth_corner",
                (0.0, -1.0, 0.5),
                (14.0, 5.0, 30.0),
                offset=(-12.0, 3.0, 0.0),
                mask="above_lips",
            ),
            Pull(
                R + "mouth_corner",
                (0.0, 1.0, 0.5),
                (14.0, 5.0, 30.0),
                offset=(-12.0, -3.0, 0.0),
                mask="below_lips",
            ),
        ),
    ),
    ActionUnit(
        "AU24",
        "lip pressor",
        (
            Pull("upper_lip", (0.0, -1.5, -1.5), (18.0, 6.0, 30.0), mask="above_lips"),
            Pull("lower_lip", (0.0, 1.5, -1.5), (18.0, 6.0, 30.0), mask="below_lips"),
        ),
        bilateral=False,
    ),
    ActionUnit(
        "AU25",
        "lips part",
        (
            Pull("lower_lip", (0.0, -4.0, 0.0), (22.0, 7.0, 30.0), mask="below_lips"),
            Pull("upper_lip", (0.0, 1.5, 0.0), (22.0, 6.0, 30.0), mask="above_lips"),
        ),
        bilateral=False,
    ),
    ActionUnit("AU26", "jaw drop", (), bilateral=False, jaw_degrees=10.0),
    ActionUnit(
        "AU27",
        "mouth stretch",
        (Pull(R + "mouth_corner", (-3.0, -2.0, 0.0), (12.0, 12.0, 40.0)),),
        jaw_degrees=16.0,
    ),
    ActionUnit(
        "AU43",
        "eyes closed",
        (Pull(R + "upper_lid", (0.0, -9.0, 1.0), (13.0, 8.0, 20.0), mask="upper_lid"),),
        scale="eye",
    ),
)
AU_CODES: tuple[str, ...] = tuple(au.code for au in ACTION_UNITS)
AU_INDEX = {code: i for i, code in enumerate(AU_CODES)}
JAW_AXIS_POINT = (0.0, -30.0, -90.0)  # temporomandibular axis (outward, up, forward), mm
DIRECTION_SD = 30.0  # degrees: how much a subject's pull directions differ from the prototype
SPREAD_SD = 0.2  # log-sd of a subject's pull radii


def _mask(anatomy: Anatomy, name: str | None) -> np.ndarray:
    if name is None:
        return np.ones(len(anatomy.vertices))
    return {
        "above_lips": 1.0 - anatomy.below_lips,
        "below_lips": anatomy.below_lips,
        "upper_lid": anatomy.upper_lid,
        "lower_lid": anatomy.lower_lid,
    }[name]


def _scale(anatomy: Anatomy, kind: str) -> float:
    return {"mouth": anatomy.mouth_scale, "eye": anatomy.eye_scale, "face": anatomy.face_scale}[
        kind
    ]


def pull_field(
    anatomy: Anatomy,
    pull: Pull,
    side: str,
    scale: float,
    twist: np.ndarray | None = None,
    spread: float = 1.0,
) -> np.ndarray:
    """Displacement (Vd, 3) of one pull on one side ('right', 'left' or 'mid') at activation 1.

    `twist` (3, 3) rotates the pull's direction and `spread` scales its radii: how this
    subject's muscles differ from the prototype.
    """
    outward = {"right": -1.0, "left": 1.0, "mid": 1.0}[side]
    anchor = pull.anchor.replace("right_", "left_") if side == "left" else pull.anchor
    origin = anatomy.landmarks[anchor] + scale * anatomy.direction(
        outward * pull.offset[0], pull.offset[1], pull.offset[2]
    )
    local = anatomy.local(anatomy.vertices, origin) / (scale * spread * np.asarray(pull.radius))
    weight = np.exp(-0.5 * (local**2).sum(axis=1)) * _mask(anatomy, pull.mask) * anatomy.mobility
    move = scale * anatomy.direction(outward * pull.move[0], pull.move[1], pull.move[2])
    if twist is not None:
        move = twist @ move
    return weight[:, None] * move


def jaw_rotation(anatomy: Anatomy, degrees: float) -> np.ndarray:
    """Displacement (Vd, 3) of the lower face rotated open by `degrees` about the jaw axis."""
    axis_point = anatomy.face_scale * anatomy.direction(*JAW_AXIS_POINT)
    theta = np.deg2rad(degrees)
    lateral, up, forward = anatomy.axes
    rel = anatomy.vertices - axis_point
    u, f = rel @ up, rel @ forward
    # opening turns the chin down and back: rotate (up, forward) by theta
    u2 = u * np.cos(theta) - f * np.sin(theta)
    f2 = u * np.sin(theta) + f * np.cos(theta)
    moved = (u2 - u)[:, None] * up + (f2 - f)[:, None] * forward
    return anatomy.below_lips[:, None] * moved


@dataclass(frozen=True)
class SubjectActionUnits:
    """One subject's action-unit fields, precomputed per side at activation 1."""

    anatomy: Anatomy
    right: np.ndarray  # (A, Vd, 3)
    left: np.ndarray  # (A, Vd, 3)

    def displacement(self, right: np.ndarray, left: np.ndarray) -> np.ndarray:
        """Displacement (Vd, 3) for activations per side, each ndarray (A,) in 0..1."""
        out = np.tensordot(right, self.right, axes=1) + np.tensordot(left, self.left, axes=1)
        degrees = sum(
            au.jaw_degrees * 0.5 * (right[i] + left[i])
            for i, au in enumerate(ACTION_UNITS)
            if au.jaw_degrees
        )
        if degrees:
            out = out + jaw_rotation(self.anatomy, degrees)
        return out


def _small_rotation(rng: np.random.Generator, sd_degrees: float) -> np.ndarray:
    axis = rng.standard_normal(3)
    axis /= np.linalg.norm(axis)
    angle = np.deg2rad(sd_degrees) * rng.standard_normal()
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K  # Rodrigues


def subject_action_units(
    anatomy: Anatomy, rng: np.random.Generator | None = None
) -> SubjectActionUnits:
    """Evaluate every action unit's linear fields on one subject's neutral face.

    With `rng`, each unit's directions are turned (sd DIRECTION_SD degrees) and its radii
    scaled (log-sd SPREAD_SD) for this subject.
    """
    n = len(anatomy.vertices)
    right = np.zeros((len(ACTION_UNITS), n, 3))
    left = np.zeros((len(ACTION_UNITS), n, 3))
    for i, au in enumerate(ACTION_UNITS):
        scale = _scale(anatomy, au.scale)
        twist = _small_rotation(rng, DIRECTION_SD) if rng is not None else None
        spread = float(np.exp(SPREAD_SD * rng.standard_normal())) if rng is not None else 1.0
        for pull in au.pulls:
            if au.bilateral and pull.anchor.startswith("right_"):
                right[i] += pull_field(anatomy, pull, "right", scale, twist, spread)
                left[i] += pull_field(anatomy, pull, "left", scale, twist, spread)
            else:  # a midline pull: half its activation comes from each side
                field = pull_field(anatomy, pull, "mid", scale, twist, spread)
                right[i] += 0.5 * field
                left[i] += 0.5 * field
    return SubjectActionUnits(anatomy, right, left)
