"""The `model` file: a trained manifold as arrays and documented attributes (no pickle).

`write_model` lays a `TrainedManifold` out as the schema's `model` kind (standard model,
training, manifold and clusters groups, and the database's generic model); `read_model`
gives it back, with the embedding and the probabilistic model ready to apply to new frames.
"""

from __future__ import annotations

import os

import numpy as np

from gem3d.dataset.reader import GemFile
from gem3d.dataset.writer import create

from .expression_model import ExpressionModel
from .lipschitz import LipschitzEmbedding
from .training import TrainedManifold, TrainingParams

CLUSTER_TABLES = {  # dataset name -> ExpressionModel attribute
    "centres": "centres_",
    "sigma": "sigma_",
    "intensity": "intensity_",
    "transition_counts": "transition_counts_",
    "transition": "cluster_transition_",
    "cluster_given_expression": "cluster_given_expression_",
    "expression_given_cluster": "expression_given_cluster_",
    "expression_prior": "expression_prior_",
    "expression_transition": "expression_transition_",
}


def write_model(path: str | os.PathLike, trained: TrainedManifold, database: GemFile) -> str:
    """Write `trained` (learned from `database`) as a model file; returns its content id."""
    emb, em = trained.embedding, trained.expression_model
    with create(path, "model", description="gem3d generalized expression manifold") as out:
        database.h5.copy(database.h5["model"], out.h5, name="model")
        out.write("/standard/coarse", trained.standard_coarse)
        out.write("/standard/dense", trained.standard_dense)
        out.set_attrs("/standard", pinned=trained.params.pinned)
        out.write("/training/subjects", trained.subjects)
        out.write("/training/held_out", trained.held_out)
        out.write("/training/videos", trained.videos)
        out.write("/training/video_expression", trained.video_expression)
        out.write("/training/video_frames", trained.video_frames)
        out.set_attrs(
            "/training",
            database_content_id=trained.database_content_id,
            parameters=trained.params.to_json(),
            split=trained.split,
            fold=trained.fold,
            solver=trained.solver,
        )
        out.write("/manifold/pca_mean", emb.mean_)
        out.write("/manifold/pca_components", emb.components_)
        out.write("/manifold/points", emb.points_)
        out.write("/manifold/embedding", emb.embedding_)
        out.write("/manifold/reference", trained.reference)
        out.write("/manifold/video", trained.point_video)
        out.write("/manifold/frame", trained.point_frame)
        out.write("/manifold/expression", trained.point_expression)
        out.write("/manifold/intensity", trained.point_intensity)
        out.write("/manifold/cluster", em.labels_)
        out.set_attrs("/manifold", n_neighbors=emb.n_neighbors)
        for name, attr in CLUSTER_TABLES.items():
            out.write(f"/clusters/{name}", getattr(em, attr))
        out.h5.attrs["source_ids"] = np.array(trained.source_ids, dtype=object)
    return out.content_id


def read_model(path: str | os.PathLike) -> TrainedManifold:
    """The trained manifold of a model file."""
    with GemFile(path, ("model",)) as f:
        h5 = f.h5
        training = f["training"].attrs
        params = TrainingParams.from_json(training["parameters"])
        emb = LipschitzEmbedding(
            n_neighbors=int(h5["manifold"].attrs["n_neighbors"]),
            n_components=params.n_components,
            seed=params.seed,
            metric=params.metric,
        )
        emb.reference_ = h5["manifold/reference"][()].astype(bool)
        emb.mean_ = h5["manifold/pca_mean"][()]
        emb.components_ = h5["manifold/pca_components"][()]
        emb.points_ = h5["manifold/points"][()]
        emb.embedding_ = h5["manifold/embedding"][()]
        emb.index_for_search()
        em = ExpressionModel(
            n_clusters=params.n_clusters,
            delta=params.delta,
            neutral_floor=params.neutral_floor,
            seed=params.seed,
        )
        for name, attr in CLUSTER_TABLES.items():
            setattr(em, attr, h5[f"clusters/{name}"][()])
        em.labels_ = h5["manifold/cluster"][()]
        return TrainedManifold(
            params=params,
            subjects=list(f["training/subjects"][()]),
            held_out=list(f["training/held_out"][()]),
            videos=list(f["training/videos"][()]),
            video_expression=h5["training/video_expression"][()],
            video_frames=h5["training/video_frames"][()],
            standard_coarse=h5["standard/coarse"][()].astype(np.float64),
            standard_dense=h5["standard/dense"][()].astype(np.float64),
            embedding=emb,
            expression_model=em,
            point_video=h5["manifold/video"][()],
            point_frame=h5["manifold/frame"][()].astype(np.float64),
            point_expression=h5["manifold/expression"][()],
            point_intensity=h5["manifold/intensity"][()].astype(np.float64),
            reference=h5["manifold/reference"][()],
            solver=training["solver"],
            database_content_id=training["database_content_id"],
            split=training.get("split"),
            fold=training.get("fold"),
            source_ids=list(f.attrs.get("source_ids", [])),
        )
