"""Synthetic identities: a neutral face from a vector of anatomical parameters.

The vector holds named anatomical parameters (face width and height, brow ridge, eye spacing,
nose length, width and protrusion, cheekbones, lip thickness, mouth width, chin, jaw, ...)
and the coefficients of smooth low-frequency shape modes. Each anatomical parameter either
changes a term of the mean face (`topology.mean_face`) or moves a region of the face in its
plane (eye spacing, nose length, mouth width), so feature points move with the anatomy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gem3d.tools.face.mean_face import MEAN_FACE_PARAMS, mean_face, uv_to_plane
from gem3d.tools.face.render import vertex_normals
from gem3d.tools.face.topology import FaceModel, triangulate


@dataclass(frozen=True)
class Parameter:
    name: str
    sd: float  # population standard deviation, in the parameter's unit
    male: float  # offset of the male mean from the population mean (female: minus this)
    unit: str
    doc: str


ANATOMY: tuple[Parameter, ...] = (
    Parameter("face_width", 0.045, 0.02, "relative", "overall width (scale of x)"),
    Parameter("face_height", 0.045, 0.025, "relative", "overall height (scale of y)"),
    Parameter("face_depth", 0.06, 0.02, "relative", "overall depth (scale of z)"),
    Parameter("brow_ridge", 2.5, 1.5, "mm", "height of the superciliary arches"),
    Parameter("eye_spacing", 2.0, 0.5, "mm", "half inter-eye distance change"),
    Parameter("eye_socket", 2.0, 0.5, "mm", "depth of the orbits"),
    Parameter("nose_length", 3.5, 1.5, "mm", "nose tip lower (longer nose)"),
    Parameter("nose_width", 0.12, 0.06, "relative", "nose and alar width"),
    Parameter("nose_protrusion", 2.5, 1.0, "mm", "height of the nasal dorsum"),
    Parameter("cheekbones", 2.0, 0.3, "mm", "zygomatic prominence"),
    Parameter("lip_thickness", 0.25, -0.08, "relative", "fullness of both lips"),
    Parameter("mouth_width", 3.0, 1.0, "mm", "half mouth width change"),
    Parameter("chin", 2.5, 1.0, "mm", "forward chin"),
    Parameter("jaw_width", 6.0, 3.0, "mm", "radius of the lower face (jaw width)"),
    Parameter("forehead_slope", 12.0, -4.0, "mm", "radius of the forehead curve"),
)
N_SHAPE_MODES = 15
SHAPE_MODE_MM = 1.1  # amplitude of one shape-mode coefficient of 1 along the surface normal
PARAMETER_NAMES: tuple[str, ...] = tuple(p.name for p in ANATOMY) + tuple(
    f"shape_mode_{k:02d}" for k in range(N_SHAPE_MODES)
)


def sample_identity(rng: np.random.Generator, sex: str) -> np.ndarray:
    """Draw one identity vector (anatomy in its units, shape modes ~ N(0, 1)).

    Returns
    -------
    ndarray of shape (n_parameters,), in the order of `PARAMETER_NAMES`.
    """
    sign = {"male": 1.0, "female": -1.0}.get(sex, 0.0)
    anatomy = [sign * p.male + p.sd * rng.standard_normal() for p in ANATOMY]
    return np.concatenate([anatomy, rng.standard_normal(N_SHAPE_MODES)])


def _shape_modes(xy: np.ndarray) -> np.ndarray:
    """Low-frequency cosine modes over the face plane, ndarray (n, 2) -> (n, N_SHAPE_MODES)."""
    xs, ys = xy[:, 0] / 160.0, (xy[:, 1] + 30.0) / 200.0
    orders = [(a, b) for a in range(4) for b in range(4) if (a, b) != (0, 0)]
    return np.stack([np.cos(a * np.pi * xs) * np.cos(b * np.pi * (ys + 0.5)) for a, b in orders], 1)


def _bump(xy: np.ndarray, cx: float, cy: float, sx: float, sy: float) -> np.ndarray:
    return np.exp(-0.5 * (((xy[:, 0] - cx) / sx) ** 2 + ((xy[:, 1] - cy) / sy) ** 2))


def neutral_face(model: FaceModel, identity: np.ndarray) -> np.ndarray:
    """The neutral dense mesh of an identity in its head frame.

    Parameters
    ----------
    model : FaceModel
        The generic model (its dense uv parameterisation is evaluated).
    identity : ndarray of shape (n_parameters,)

    Returns
    -------
    ndarray of shape (n_dense, 3), float64, mm; the inner eye corners' midpoint at the origin.
    Coarse vertices are ``result[model.coarse_to_dense]``.
    """
    a = dict(zip(PARAMETER_NAMES, np.asarray(identity, dtype=float), strict=True))
    p = dict(MEAN_FACE_PARAMS)
    p["width_scale"] = 1.0 + a["face_width"]
    p["height_scale"] = 1.0 + a["face_height"]
    p["depth_scale"] = 1.0 + a["face_depth"]
    p["brow_ridge"] += a["brow_ridge"]
    p["socket_depth"] += a["eye_socket"]
    p["nose_width"] *= 1.0 + a["nose_width"]
    p["alae"] *= 1.0 + 0.5 * a["nose_width"]
    p["nose_height"] += a["nose_protrusion"]
    p["cheekbone"] += a["cheekbones"]
    p["upper_lip"] *= 1.0 + a["lip_thickness"]
    p["lower_lip"] *= 1.0 + a["lip_thickness"]
    p["chin"] += a["chin"]
    p["jaw_radius"] += a["jaw_width"]
    p["forehead_radius"] += a["forehead_slope"]
    uv = model.dense_uv
    xy = uv_to_plane(uv)
    V = mean_face(uv, p)
    # In-plane moves of whole regions: the geometry and its feature points move together.
    mirrored = np.column_stack([np.abs(xy[:, 0]), xy[:, 1]])
    eyes = _bump(mirrored, 31.0, 2.0, 26.0, 20.0)  # both eye regions, brows included
    V[:, 0] += a["eye_spacing"] * np.tanh(xy[:, 0] / 8.0) * eyes
    V[:, 1] -= a["nose_length"] * _bump(xy, 0.0, -44.0, 16.0, 12.0)
    V[:, 1] -= 0.5 * a["nose_length"] * _bump(xy, 0.0, -75.0, 40.0, 25.0)
    V[:, 0] += a["mouth_width"] * np.tanh(xy[:, 0] / 20.0) * _bump(xy, 0.0, -68.0, 30.0, 14.0)
    normals = vertex_normals(V, triangulate(model.dense_faces))
    coeffs = np.asarray(identity[len(ANATOMY) :], dtype=float)
    V += SHAPE_MODE_MM * (_shape_modes(xy) @ coeffs)[:, None] * normals
    inner = V[
        [model.feature("right_eye_inner", dense=True), model.feature("left_eye_inner", dense=True)]
    ]
    return V - inner.mean(axis=0)
