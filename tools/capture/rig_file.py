"""A rig's calibration as the file schema's `calibration` group, and back."""

from __future__ import annotations

from typing import Any

import numpy as np

from gem3d.dataset.writer import FileWriter

from .rig import Rig

CODE_KEYS = ("n_colors", "n_patterns", "window_start", "window_count", "stripe_width_px")
ALPHABET = "RGBCMY"


def calibration_tree(rig: Rig) -> tuple[dict[str, Any], dict[str, Any]]:
    """The session's calibration arrays and the code attributes, laid out as the schema says."""
    d = rig.to_dict()
    tree = {
        name: {
            "matrix": d[f"{name}_matrix"],
            "distortion": d[f"{name}_dist_coeffs"],
            "resolution": d[f"{name}_size"].astype(np.int32),
        }
        for name in ("camera", "projector")
    }
    tree["projector_to_camera"] = {"rotation": d["R"], "translation": d["t"]}
    code = {k: d[k] for k in CODE_KEYS} | {"alphabet": ALPHABET[: d["n_colors"]]}
    return tree, code


def add_simulated_session(out: FileWriter, session: str, rig: Rig) -> None:
    """A session of the simulated scanner with the rig's calibration."""
    tree, code = calibration_tree(rig)
    out.add_session(
        session, tree, date="2026-01-01", rig="gem3d simulator", simulated=True, code=code
    )


def rig_from_calibration(calibration: Any) -> Rig:
    """The Rig of a session's `calibration` group (an h5py group or a gem3d Node)."""
    d: dict[str, Any] = {}
    for name in ("camera", "projector"):
        d[f"{name}_matrix"] = np.asarray(calibration[f"{name}/matrix"][()])
        d[f"{name}_dist_coeffs"] = np.asarray(calibration[f"{name}/distortion"][()])
        d[f"{name}_size"] = np.asarray(calibration[f"{name}/resolution"][()])
    d["R"] = np.asarray(calibration["projector_to_camera/rotation"][()])
    d["t"] = np.asarray(calibration["projector_to_camera/translation"][()])
    attrs = calibration["code"].attrs
    for key in CODE_KEYS:
        d[key] = attrs[key]
    return Rig.from_dict(d)
