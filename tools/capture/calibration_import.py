"""Calibrations from other tools: OpenCV YAML/XML, JSON or NPZ files read into a `Rig`.

`load_calibration` takes the camera and projector matrices, distortions, sizes and their rigid
transform under the key names common tools write (`CALIBRATION_KEYS`), in either direction,
with the stripe code's parameters from the file or given.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path
from typing import Any, Literal

import numpy as np
import yaml

from .rig import PinholeIntrinsics, Rig

#: Accepted keys of a calibration file, first match wins.
CALIBRATION_KEYS: dict[str, tuple[str, ...]] = {
    "camera_matrix": ("camera_matrix", "K", "cameraMatrix", "camera_K", "K_cam", "M1", "K1"),
    "camera_dist_coeffs": (
        "dist_coeffs", "distortion", "distortion_coefficients", "distCoeffs",
        "camera_dist_coeffs", "camera_distortion", "D", "D1",
    ),
    "projector_matrix": (
        "projector_matrix", "projectorMatrix", "projector_K", "K_proj", "M2", "K2",
    ),
    "projector_dist_coeffs": (
        "projector_dist_coeffs", "projector_distortion", "projector_distortion_coefficients",
        "projectorDistCoeffs", "D2",
    ),
    "R": ("R", "rotation"),
    "T": ("T", "t", "translation"),
}  # fmt: skip

_OPTIONAL_INT_KEYS = {
    "camera_width": ("camera_width", "image_width", "cam_width"),
    "camera_height": ("camera_height", "image_height", "cam_height"),
    "projector_width": ("projector_width", "proj_width"),
    "projector_height": ("projector_height", "proj_height"),
}

_OPENCV_DTYPES = {
    "u": np.uint8, "c": np.int8, "w": np.uint16, "s": np.int16,
    "i": np.int32, "f": np.float32, "d": np.float64, "h": np.float16,
}  # fmt: skip


def _opencv_matrix(node: dict[str, Any], where: str) -> np.ndarray:
    """An ``opencv-matrix`` mapping (rows, cols, dt, data) to an ndarray."""
    try:
        rows, cols, dt, data = int(node["rows"]), int(node["cols"]), str(node["dt"]), node["data"]
    except KeyError as err:
        raise ValueError(f"{where}: opencv-matrix lacks {err.args[0]!r}") from None
    match = re.fullmatch(r"(\d*)([ucwsifdh])", dt.strip())
    if match is None:
        raise ValueError(f"{where}: unknown opencv-matrix dt {dt!r}")
    channels = int(match.group(1) or 1)
    values = np.asarray(data, dtype=_OPENCV_DTYPES[match.group(2)])
    if values.size != rows * cols * channels:
        raise ValueError(f"{where}: {values.size} values for a {rows}x{cols}x{channels} matrix")
    shape = (rows, cols) if channels == 1 else (rows, cols, channels)
    return values.reshape(shape)


class _OpenCVLoader(yaml.SafeLoader):
    """SafeLoader that understands ``!!opencv-matrix``."""


def _construct_opencv_matrix(loader: yaml.SafeLoader, node: yaml.Node) -> np.ndarray:
    mapping = loader.construct_mapping(node, deep=True)
    return _opencv_matrix(mapping, f"line {node.start_mark.line + 1}")


_OpenCVLoader.add_constructor("tag:yaml.org,2002:opencv-matrix", _construct_opencv_matrix)


def _read_calibration_file(path: Path) -> dict[str, Any]:
    text = path.read_text()
    if path.suffix.lower() == ".json" or text.lstrip().startswith("{"):
        try:
            data = json.loads(text)
        except json.JSONDecodeError as err:
            raise ValueError(f"{path}: not valid JSON: {err}") from None
        # cv::FileStorage JSON writes matrices as {"type_id": "opencv-matrix", rows, cols, dt, data}
        if isinstance(data, dict):
            data = {
                k: _opencv_matrix(v, f"{path}: {k}")
                if isinstance(v, dict) and v.get("type_id") == "opencv-matrix"
                else v
                for k, v in data.items()
            }
    else:
        # cv::FileStorage starts with "%YAML:1.0", a directive PyYAML rejects.
        text = re.sub(r"\A\s*%YAML[: ]\d+\.\d+[^\n]*\n", "", text)
        try:
            data = yaml.load(text, Loader=_OpenCVLoader)  # noqa: S506 (SafeLoader subclass)
        except yaml.YAMLError as err:
            raise ValueError(f"{path}: not valid YAML: {err}") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a mapping of calibration keys at the top level")
    return data


def _lookup(data: dict[str, Any], names: tuple[str, ...]) -> Any:
    for name in names:
        if name in data:
            return data[name]
    return None


def load_calibration(
    path: str | Path,
    transform: Literal["projector_to_camera", "camera_to_projector"] = "projector_to_camera",
    **code_params: Any,
) -> Rig:
    """Import a real rig's calibration from OpenCV-style YAML or JSON.

    Accepted keys (first alias found wins; see ``CALIBRATION_KEYS``):

    - camera matrix (3x3, required): ``camera_matrix``, ``K``, ``cameraMatrix``,
      ``camera_K``, ``K_cam``, ``M1``, ``K1``;
    - camera distortion (4, 5 or more coefficients, extra ones must be 0;
      optional, default 0): ``dist_coeffs``, ``distortion``,
      ``distortion_coefficients``, ``distCoeffs``, ``camera_dist_coeffs``,
      ``camera_distortion``, ``D``, ``D1``;
    - projector matrix (required): ``projector_matrix``, ``projectorMatrix``,
      ``projector_K``, ``K_proj``, ``M2``, ``K2``;
    - projector distortion (optional): ``projector_dist_coeffs``,
      ``projector_distortion``, ``projector_distortion_coefficients``,
      ``projectorDistCoeffs``, ``D2``;
    - rotation (3x3, required): ``R``, ``rotation``; translation (3, mm,
      required): ``T``, ``t``, ``translation``;
    - image sizes (optional, default 640x480 and 1024x768): ``camera_width``
      / ``image_width``, ``camera_height`` / ``image_height``,
      ``projector_width``, ``projector_height``;
    - stripe code (optional, default :class:`Rig`'s): ``n_colors``,
      ``n_patterns``, ``window_start``, ``window_count``, ``stripe_width_px``.

    Values may be ``!!opencv-matrix`` nodes (YAML), ``{"type_id":
    "opencv-matrix", ...}`` objects (JSON) or plain (nested) lists.

    Parameters
    ----------
    path : str or Path
        ``.json`` is read as JSON, anything else as (OpenCV) YAML.
    transform : {"projector_to_camera", "camera_to_projector"}
        Direction of the file's R, T: ``X_cam = R X_proj + T`` (default), or
        ``X_proj = R X_cam + T`` as ``cv::stereoCalibrate(camera, projector)``
        writes it (then inverted).
    **code_params
        Overrides of the stripe-code fields of :class:`Rig`.

    Returns
    -------
    Rig

    Raises
    ------
    ValueError
        On a missing required key (named), a malformed value, or a bad file.
    """
    path = Path(path)

    def required(key: str) -> np.ndarray:
        value = _lookup(data, CALIBRATION_KEYS[key])
        if value is None:
            aliases = ", ".join(CALIBRATION_KEYS[key])
            raise ValueError(f"{path}: missing calibration key {key!r} (any of: {aliases})")
        return np.asarray(value, dtype=np.float64)

    def size(device: str, default: tuple[int, int]) -> tuple[int, int]:
        w = _lookup(data, _OPTIONAL_INT_KEYS[f"{device}_width"])
        h = _lookup(data, _OPTIONAL_INT_KEYS[f"{device}_height"])
        return int(default[0] if w is None else w), int(default[1] if h is None else h)

    def optional_dist(key: str) -> np.ndarray | None:
        value = _lookup(data, CALIBRATION_KEYS[key])
        return None if value is None else np.asarray(value, dtype=np.float64)

    try:
        data = _read_calibration_file(path)
        camera = PinholeIntrinsics.from_matrix(
            required("camera_matrix"), *size("camera", (640, 480)),
            optional_dist("camera_dist_coeffs"),
        )  # fmt: skip
        projector = PinholeIntrinsics.from_matrix(
            required("projector_matrix"), *size("projector", (1024, 768)),
            optional_dist("projector_dist_coeffs"),
        )  # fmt: skip
        rotation, translation = required("R"), required("T").ravel()
        if rotation.shape != (3, 3) or translation.shape != (3,):
            raise ValueError(
                f"R must be 3x3 and T 3 values, got {rotation.shape} and {translation.shape}"
            )
        if transform == "camera_to_projector":
            rotation, translation = rotation.T, -rotation.T @ translation
        elif transform != "projector_to_camera":
            raise ValueError(f"unknown transform direction {transform!r}")
        params = {k: data[k] for k in _CODE_KEYS if k in data}
        params.update(code_params)
        unknown = set(params) - set(_CODE_KEYS)
        if unknown:
            raise ValueError(f"unknown stripe-code parameter(s) {sorted(unknown)}")
        return Rig(camera, projector, rotation, translation, **_cast_code(params))
    except ValueError as err:
        message = str(err)
        if not message.startswith(str(path)):
            message = f"{path}: {message}"
        raise ValueError(message) from None


_CODE_KEYS = ("n_colors", "n_patterns", "window_start", "window_count", "stripe_width_px")


def _cast_code(params: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in params.items():
        number = float(np.asarray(value))
        if key != "stripe_width_px":
            if not math.isfinite(number) or number != int(number):
                raise ValueError(f"{key} must be an integer, got {value!r}")
            out[key] = int(number)
        else:
            out[key] = number
    return out
