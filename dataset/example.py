"""Small, seeded example files of every kind: the format filled with smooth random data.

They show the layout and exercise readers, validators and curation; they are not faces (the
synthetic-subject generator in `gem3d.tools` makes those).
"""

from __future__ import annotations

import os

import numpy as np

from .schema import EXPRESSIONS
from .writer import FileWriter, create

FEATURES = ("right_eye_inner", "left_eye_inner", "nose_tip")


def grid_mesh(n: int, size: float = 100.0) -> tuple[np.ndarray, np.ndarray]:
    """A square quad grid of n x n vertices over [-size/2, size/2]^2 at z = 0."""
    s = np.linspace(-size / 2, size / 2, n)
    x, y = np.meshgrid(s, s)
    vertices = np.stack([x.ravel(), y.ravel(), np.zeros(n * n)], axis=1)
    i, j = np.meshgrid(np.arange(n - 1), np.arange(n - 1))
    a = (j * n + i).ravel()
    faces = np.stack([a, a + 1, a + n + 1, a + n], axis=1)
    return vertices.astype(np.float32), faces.astype(np.int32)


def example_model(coarse_n: int = 4, refine: int = 2) -> dict:
    """A tiny two-resolution model: a coarse grid and its exact refinement."""
    cv, cf = grid_mesh(coarse_n)
    dn = (coarse_n - 1) * refine + 1
    dv, df = grid_mesh(dn)
    coarse_to_dense = np.array(
        [(r * refine) * dn + c * refine for r in range(coarse_n) for c in range(coarse_n)], np.int32
    )
    rows, cols = np.divmod(np.arange(dn * dn), dn)
    qr, qc = np.minimum(rows // refine, coarse_n - 2), np.minimum(cols // refine, coarse_n - 2)
    parent = (qr * (coarse_n - 1) + qc).astype(np.int32)
    bilinear = np.stack([cols / refine - qc, rows / refine - qr], axis=1).astype(np.float32)
    feature = np.array([0, 1, coarse_n + 1], np.int32)
    return {
        "coarse": {"vertices": cv, "faces": cf, "uv": (cv[:, :2] / 100 + 0.5)},
        "dense": {"vertices": dv, "faces": df, "uv": (dv[:, :2] / 100 + 0.5)},
        "correspondence": {
            "coarse_to_dense": coarse_to_dense,
            "dense_parent": parent,
            "dense_bilinear": bilinear,
        },
        "feature_points": {
            "names": list(FEATURES),
            "coarse_index": feature,
            "dense_index": coarse_to_dense[feature],
        },
        "rigid": {"coarse_index": feature[:2], "dense_index": coarse_to_dense[feature[:2]]},
        "regions": {
            "mouth": {"coarse_index": feature[2:], "dense_index": coarse_to_dense[feature[2:]]}
        },
    }


def example_calibration() -> tuple[dict, dict]:
    k = np.array([[800.0, 0, 319.5], [0, 800.0, 239.5], [0, 0, 1]])
    kp = np.array([[1500.0, 0, 511.5], [0, 1500.0, 383.5], [0, 0, 1]])
    calibration = {
        "camera": {
            "matrix": k,
            "distortion": np.zeros(5),
            "resolution": np.array([640, 480], np.int32),
        },
        "projector": {
            "matrix": kp,
            "distortion": np.zeros(5),
            "resolution": np.array([1024, 768], np.int32),
        },
        "projector_to_camera": {"rotation": np.eye(3), "translation": np.array([250.0, 0, 0])},
    }
    code = {
        "n_colors": 6,
        "n_patterns": 2,
        "alphabet": "RGBCMY",
        "window_start": 0,
        "window_count": 64,
        "stripe_width_px": 16.0,
    }
    return calibration, code


def _video_meta(s: int, e: int) -> tuple[str, str, str]:
    subject = f"S{s + 1:02d}"
    expression = EXPRESSIONS[e % len(EXPRESSIONS)]
    return subject, expression, f"{subject}_{expression}"


def _intensity(n_frames: int) -> np.ndarray:
    return np.sin(np.linspace(0, np.pi, n_frames)).astype(np.float32)


def _poses(rng: np.random.Generator, n_frames: int) -> tuple[np.ndarray, np.ndarray]:
    angles = rng.normal(0, 0.05, n_frames)
    c, s = np.cos(angles), np.sin(angles)
    rot = np.zeros((n_frames, 3, 3), np.float32)
    rot[:, 0, 0], rot[:, 0, 2], rot[:, 1, 1], rot[:, 2, 0], rot[:, 2, 2] = c, s, 1, -s, c
    trans = (rng.normal(0, 2, (n_frames, 3)) + [0, 0, 700]).astype(np.float32)
    return rot, trans


def write_example(
    path: str | os.PathLike,
    kind: str = "database",
    *,
    n_subjects: int = 2,
    n_expressions: int = 2,
    n_frames: int = 4,
    field_shape: tuple[int, int] = (24, 32),
    seed: int = 0,
    ground_truth: bool = True,
    overwrite: bool = False,
) -> str:
    """Write a small valid file of `kind`; returns its content id."""
    rng = np.random.default_rng(seed)
    model = example_model()
    calibration, code = example_calibration()
    h, w = field_shape
    with create(path, kind, overwrite=overwrite, description=f"gem3d example {kind} file") as out:
        if kind in ("subjects", "database"):
            out.set_model(model, name="gem3d example grid model")
        if kind in ("captures", "database"):
            out.add_session(
                "session1",
                calibration,
                date="2026-01-01",
                rig="example rig",
                simulated=True,
                code=code,
            )
        for s in range(n_subjects):
            subject = f"S{s + 1:02d}"
            _example_subject(out, kind, subject, rng, model, (h, w))
            for e in range(n_expressions):
                _, expression, video_id = _video_meta(s, e)
                video = out.add_video(
                    video_id,
                    subject=subject,
                    expression=expression,
                    fps=30.0,
                    session="session1" if kind != "subjects" else None,
                )
                _example_video(video, kind, rng, model, n_frames, (h, w), ground_truth)
        if kind == "database":
            subjects = [f"S{s + 1:02d}" for s in range(n_subjects)]
            out.add_split("holdout", "holdout", {"fold0": (subjects[:-1], subjects[-1:])})
            for s in range(n_subjects):
                out.set_attrs(
                    f"/subjects/{subjects[s]}/neutral",
                    source="first_frame",
                    video=_video_meta(s, 0)[2],
                    frame=0,
                )
    return out.content_id


def _example_subject(
    out: FileWriter, kind: str, subject: str, rng, model: dict, field: tuple
) -> None:
    out.add_subject(subject, sex="female" if subject.endswith(("1", "3", "5")) else "male")
    base = f"/subjects/{subject}"
    if kind in ("subjects", "database"):
        out.write(
            f"{base}/neutral/coarse",
            model["coarse"]["vertices"] + rng.normal(0, 1, model["coarse"]["vertices"].shape),
        )
        out.write(
            f"{base}/neutral/dense",
            model["dense"]["vertices"] + rng.normal(0, 1, model["dense"]["vertices"].shape),
        )
    if kind == "subjects":
        out.write(f"{base}/identity/names", ["face_width", "face_height"])
        out.write(f"{base}/identity/values", rng.normal(size=2))
        out.write(f"{base}/performance/action_units", ["AU12", "AU26"])
        out.write(f"{base}/performance/gain", rng.uniform(0.5, 1.5, 2))
        out.write(f"{base}/performance/styles", ["default"] * len(EXPRESSIONS))
        out.set_attrs(f"{base}/performance", intensity_scale=1.0, asymmetry=0.0)
        out.write(f"{base}/texture/albedo", rng.integers(0, 256, (16, 16, 3), dtype=np.uint8))
    if kind == "database":
        out.write(f"{base}/neutral/texture", rng.integers(0, 256, (*field, 3), dtype=np.uint8))
        out.write(f"{base}/neutral/rotation", np.eye(3))
        out.write(f"{base}/neutral/translation", [0.0, 0.0, 700.0])


def _example_video(
    video, kind: str, rng, model: dict, n_frames: int, field: tuple, ground_truth: bool
) -> None:
    cv, dv = model["coarse"]["vertices"], model["dense"]["vertices"]
    nl = len(model["feature_points"]["names"])
    rot, trans = _poses(rng, n_frames)
    intensity = _intensity(n_frames)
    for t in range(n_frames):
        frame: dict = {}
        if kind in ("subjects", "database"):
            frame["coarse"] = cv + rng.normal(0, 0.5, cv.shape)
            frame["dense"] = dv + rng.normal(0, 0.5, dv.shape)
            frame["pose/rotation"], frame["pose/translation"] = rot[t], trans[t]
        if kind == "subjects":
            frame["action_units/activation"] = rng.uniform(0, 1, 2)
        if kind == "captures":
            frame["raw_fields"] = rng.integers(0, 256, (2, *field, 3), dtype=np.uint8)
        if kind == "database":
            n = int(rng.integers(5, 20))
            frame["texture"] = rng.integers(0, 256, (*field, 3), dtype=np.uint8)
            frame["feature_points"] = rng.uniform(0, field[1], (nl, 2))
            frame["range"] = {
                "points": rng.normal(0, 50, (n, 3)) + [0, 0, 700],
                "pixels": rng.uniform(0, field[1], (n, 2)),
            }
            frame["flags/valid"] = t > 0
            frame["flags/reason"] = 0 if t > 0 else 5
        if kind != "subjects" and ground_truth:
            frame["ground_truth/coarse"] = cv
            frame["ground_truth/dense"] = dv
            frame["ground_truth/rotation"], frame["ground_truth/translation"] = rot[t], trans[t]
            frame["ground_truth/intensity"] = intensity[t]
        video.append(frame)
    if kind == "subjects":
        video.write("action_units/names", ["AU12", "AU26"])
    if kind == "captures":
        video.write("annotation/names", list(model["feature_points"]["names"]))
        video.write("annotation/feature_points", rng.uniform(0, field[1], (nl, 2)))
        video.set_attrs("annotation", frame=0, source="simulated hand annotation")
    if kind in ("subjects", "database"):
        video.write("labels/intensity", intensity)
        video.set_attrs(
            "labels",
            source="generator" if kind == "subjects" else "derived",
            apex_frame=int(np.argmax(intensity)),
        )
