"""Writing synthetic subjects: the `subjects` file, or a complete `database` straight from truth.

`write_subjects` streams one subject and one video at a time into a `subjects` file.
`write_direct_database` skips capture and registration: meshes, pose, labels and ground truth
go straight into a `database` (no raw fields, no per-frame texture or range data), for method
development and for scales where raw fields would not fit on disk.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any

import numpy as np

from gem3d.dataset.schema import EXPRESSIONS
from gem3d.dataset.splits import leave_one_subject_out
from gem3d.dataset.writer import FileWriter, create
from gem3d.tools.capture.rig import Rig, default_rig, field_camera
from gem3d.tools.capture.rig_file import add_simulated_session
from gem3d.tools.face import scene
from gem3d.tools.face.render import Camera, render
from gem3d.tools.face.topology import FaceModel, generic_model

from . import population
from .action_units import AU_CODES
from .identity import PARAMETER_NAMES

Progress = Callable[[int], None]  # called with the number of videos just written
SESSION = "synthetic"


def model_tree(model: FaceModel) -> dict[str, Any]:
    """The generic model as the file schema's /model group."""
    return {
        "coarse": {
            "vertices": model.coarse_vertices,
            "faces": model.coarse_faces,
            "uv": model.coarse_texcoords,
        },
        "dense": {
            "vertices": model.dense_vertices,
            "faces": model.dense_faces,
            "uv": model.dense_texcoords,
        },
        "correspondence": {
            "coarse_to_dense": model.coarse_to_dense,
            "dense_parent": model.dense_parent,
            "dense_bilinear": model.dense_bilinear,
        },
        "feature_points": {
            "names": list(model.feature_names),
            "coarse_index": model.coarse_features,
            "dense_index": model.dense_features,
        },
        "rigid": {"coarse_index": model.coarse_rigid, "dense_index": model.dense_rigid},
        "regions": {
            name: {
                "coarse_index": model.coarse_regions[name],
                "dense_index": model.dense_regions[name],
            }
            for name in model.coarse_regions
        },
    }


MODEL_NAME = "gem3d generic face model 1 (generator mean face)"


def _write_subject_truth(out: FileWriter, model: FaceModel, s: population.Subject) -> None:
    base = f"/subjects/{s.id}"
    out.add_subject(s.id, sex=s.sex)
    out.write(f"{base}/identity/names", list(PARAMETER_NAMES))
    out.write(f"{base}/identity/values", s.identity)
    p = s.performance
    out.write(f"{base}/performance/action_units", list(AU_CODES))
    out.write(f"{base}/performance/gain", p.gain)
    out.write(f"{base}/performance/styles", [p.styles[e] for e in EXPRESSIONS])
    out.set_attrs(f"{base}/performance", intensity_scale=p.intensity_scale, asymmetry=p.asymmetry)
    out.write(f"{base}/texture/albedo", s.texture)
    out.write(f"{base}/neutral/coarse", s.neutral[model.coarse_to_dense])
    out.write(f"{base}/neutral/dense", s.neutral)


def _video_attrs(v: population.Video) -> dict[str, Any]:
    return {"kind": v.kind, "style": v.style, "second_expression": v.second_expression}


def _labels(video: Any, v: population.Video, source: str) -> None:
    video.write("labels/intensity", v.intensity)
    video.write("labels/expression_weights", v.weights)
    video.set_attrs("labels", source=source, apex_frame=int(apex_frame(v.intensity)))


def apex_frame(intensity: np.ndarray) -> int:
    """The middle frame of the plateau of highest intensity."""
    top = np.flatnonzero(intensity >= intensity.max() - 1e-6)
    return int(top[len(top) // 2])


def write_subjects(
    path: str | os.PathLike, plan: population.Plan, *, progress: Progress | None = None
) -> str:
    """Write a `subjects` file of the plan; returns its content id."""
    model = generic_model()
    with create(
        path,
        "subjects",
        description=f"gem3d synthetic subjects, preset {plan.preset.name}, seed {plan.seed}",
    ) as out:
        out.h5.attrs["synthetic_plan"] = plan.to_json()
        out.set_model(model_tree(model), name=MODEL_NAME)
        for subject, seq in population.subjects(plan, model):
            _write_subject_truth(out, model, subject)
            for v in population.videos(subject, seq, plan.preset):
                video = out.add_video(
                    v.id,
                    subject=v.subject,
                    expression=v.expression,
                    fps=population.FPS,
                    **_video_attrs(v),
                )
                for t in range(v.n_frames):
                    video.append(
                        {
                            "coarse": v.dense[t][model.coarse_to_dense],
                            "dense": v.dense[t],
                            "pose/rotation": v.rotation[t],
                            "pose/translation": v.translation[t],
                            "action_units/activation": v.activation[t],
                        }
                    )
                video.write("action_units/names", list(AU_CODES))
                _labels(video, v, "generator")
                if progress:
                    progress(1)
    return out.content_id


def render_texture(
    vertices_camera: np.ndarray, model: FaceModel, albedo: np.ndarray, camera: Camera
) -> np.ndarray:
    """The face as the camera sees it under even light: (H, W, 3) uint8."""
    image = render(
        vertices_camera, model.dense_faces, camera, uv=model.dense_texcoords, texture=albedo
    ).image
    return np.clip(np.round(image * 255.0), 0, 255).astype(np.uint8)


def write_direct_database(
    path: str | os.PathLike,
    plan: population.Plan,
    *,
    rig: Rig | None = None,
    progress: Progress | None = None,
) -> str:
    """Write a complete `database` straight from the ground truth; returns its content id."""
    model, rig = generic_model(), rig or default_rig()
    camera = field_camera(rig)
    features = np.asarray(model.dense_features)
    with create(
        path,
        "database",
        description=f"gem3d synthetic database (direct), {plan.preset.name}, seed {plan.seed}",
    ) as out:
        out.h5.attrs["synthetic_plan"] = plan.to_json()
        out.set_model(model_tree(model), name=MODEL_NAME)
        add_simulated_session(out, SESSION, rig)
        ids = []
        for subject, seq in population.subjects(plan, model):
            ids.append(subject.id)
            out.add_subject(subject.id, sex=subject.sex)
            rest = scene.world_to_camera(subject.neutral)
            base = f"/subjects/{subject.id}/neutral"
            out.write(f"{base}/coarse", subject.neutral[model.coarse_to_dense])
            out.write(f"{base}/dense", subject.neutral)
            out.write(f"{base}/texture", render_texture(rest, model, subject.texture, camera))
            out.write(f"{base}/rotation", scene.WORLD_TO_CAMERA_ROTATION)
            out.write(f"{base}/translation", scene.world_to_camera(np.zeros(3)))
            first = True
            for v in population.videos(subject, seq, plan.preset):
                if first:
                    out.set_attrs(base, source="generator", video=v.id, frame=0)
                    first = False
                rotation, translation = scene.pose_to_camera(v.rotation, v.translation)
                dense = scene.posed(v.dense, rotation, translation)
                video = out.add_video(
                    v.id,
                    subject=v.subject,
                    expression=v.expression,
                    fps=population.FPS,
                    session=SESSION,
                    direct=True,
                    **_video_attrs(v),
                )
                for t in range(v.n_frames):
                    video.append(
                        {
                            "coarse": dense[t][model.coarse_to_dense],
                            "dense": dense[t],
                            "feature_points": camera.project(dense[t][features]),
                            "pose/rotation": rotation[t],
                            "pose/translation": translation[t],
                            "flags/valid": True,
                            "flags/reason": 0,
                            "ground_truth/coarse": v.dense[t][model.coarse_to_dense],
                            "ground_truth/dense": v.dense[t],
                            "ground_truth/rotation": rotation[t],
                            "ground_truth/translation": translation[t],
                            "ground_truth/intensity": v.intensity[t],
                        }
                    )
                _labels(video, v, "generator")
                if progress:
                    progress(1)
        out.add_split("loso", "leave_one_subject_out", leave_one_subject_out(ids))
    return out.content_id
